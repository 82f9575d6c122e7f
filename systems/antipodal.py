"""The antipodal grasp sampler of Drake's manipulation course, for our gripper.

After ``GenerateAntipodalGraspCandidate`` and ``GraspCandidateCost`` in Russ
Tedrake's ``manipulation/clutter.py`` (our own code): the object's points
become a Drake ``PointCloud`` in world, down-sampled, with normals estimated
and turned towards the camera. Each sampled surface point puts one pad on
itself with the closing direction along its normal and the approach as near
straight down as that allows, then tilted about the closing axis; the grasp
is centred on the points between the pads and opened a margin wider, as the
course's ``adjust_X_G`` does. A pose is kept when neither pad nor the palm
holds a point of the cloud and every corner of them is above the table; its
score is the antipodality of its two contacts. The best ones come first.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.perception import BaseField, Fields, PointCloud

from fgm_drake.config import GripperSpec
from fgm_drake.systems.grasp_planners import (
    GraspCandidate,
    GraspObservation,
    GripperBoxes,
    RankedGrasps,
    no_object_in_view,
    object_points_C,
)


@dataclass(frozen=True)
class AntipodalConfig:
    """Parameters of the antipodal sampler (metres, radians)."""

    # Seed of the surface points drawn, where the observation brings none
    # (a trial brings its own: GraspObservation.seed).
    seed: int = 0
    # Surface points tried, each giving at most one grasp (the course: 100).
    n_samples: int = 100
    # Turns about the closing axis tried in this order, the first free one
    # kept (the course tries -60..60 degrees from the middle out) [rad].
    tilts_rad: tuple[float, ...] = (0.0, 0.25, -0.25, 0.5, -0.5)
    # The approach is at most this far from straight down [rad]: the arm
    # grasps from above.
    max_tilt_rad: float = 0.7
    # The cloud is down-sampled to one point per voxel of this size [m].
    voxel_size_m: float = 0.003
    # Normals are fitted to at most this many neighbours within this radius.
    normal_radius_m: float = 0.015
    normal_neighbours: int = 30
    # The sampled point touches the pad this far above the fingertips [m].
    contact_depth_m: float = 0.015
    # Points within this of the outermost point on either side are that
    # pad's contact [m].
    contact_band_m: float = 0.004
    # At most this many grasps are returned, best first.
    max_candidates: int = 10

    def __post_init__(self) -> None:
        for name in ("voxel_size_m", "normal_radius_m", "contact_depth_m", "contact_band_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"AntipodalConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.n_samples < 1 or self.max_candidates < 1 or self.normal_neighbours < 3:
            raise ValueError("AntipodalConfig needs n_samples >= 1, max_candidates >= 1 and "
                             f"normal_neighbours >= 3; got {self.n_samples}, "
                             f"{self.max_candidates}, {self.normal_neighbours}")


def object_cloud_W(observation: GraspObservation, config: AntipodalConfig) -> PointCloud:
    """The object's points in world as a down-sampled Drake ``PointCloud``
    with unit normals turned towards the camera (points whose normal could
    not be fitted are dropped)."""
    p_WO = observation.X_WC @ object_points_C(observation).T
    cloud = PointCloud(p_WO.shape[1], Fields(BaseField.kXYZs))
    cloud.mutable_xyzs()[:] = p_WO
    cloud = cloud.VoxelizedDownSample(config.voxel_size_m)
    cloud.EstimateNormals(config.normal_radius_m, config.normal_neighbours)
    cloud.FlipNormalsTowardPoint(observation.X_WC.translation())
    keep = np.all(np.isfinite(cloud.normals()), axis=0)
    kept = PointCloud(int(keep.sum()), Fields(BaseField.kXYZs | BaseField.kNormals))
    kept.mutable_xyzs()[:] = cloud.xyzs()[:, keep]
    kept.mutable_normals()[:] = cloud.normals()[:, keep]
    return kept


class AntipodalGraspPlanner:
    """The course's antipodal sampler behind the common interface.

    ``plan`` returns up to ``config.max_candidates`` collision-free grasps,
    highest antipodality first; ``score`` in [0, 1] is the mean over the two
    contacts of the mean squared alignment of their normals with the
    closing direction (1: both faces square to the pads).
    """

    def __init__(self, gripper: GripperSpec | None = None,
                 config: AntipodalConfig | None = None, *, name: str = "antipodal") -> None:
        self.name = name
        self._gripper = gripper or GripperSpec()
        self._config = config or AntipodalConfig()
        self._boxes = GripperBoxes()

    def plan(self, observation: GraspObservation) -> RankedGrasps:
        start, config = time.perf_counter(), self._config
        if (empty := no_object_in_view(observation, start)) is not None:
            return empty
        cloud = object_cloud_W(observation, config)
        p_W, n_W = cloud.xyzs().T.copy(), cloud.normals().T.copy()
        if len(p_W) < config.normal_neighbours:
            return RankedGrasps(planning_ms=(time.perf_counter() - start) * 1e3,
                                reason=f"too few object points with normals ({len(p_W)})")
        rng = np.random.default_rng(observation.seed_or(config.seed))
        samples = rng.choice(len(p_W), size=min(config.n_samples, len(p_W)), replace=False)
        found = []
        for index in samples:
            grasp = self._grasp_at(p_W, n_W, int(index), observation.table_top_z_m)
            if grasp is not None:
                found.append(grasp)
        found.sort(key=lambda g: -g[2])
        X_CW = observation.X_WC.inverse()
        candidates = [GraspCandidate(X_CW @ X_WG, opening, score)
                      for X_WG, opening, score in found[:config.max_candidates]]
        reason = (f"{len(found)} collision-free grasps from {len(samples)} sampled points"
                  if found else f"no collision-free grasp from {len(samples)} sampled points")
        return RankedGrasps(candidates, planning_ms=(time.perf_counter() - start) * 1e3,
                            reason=reason)

    def close(self) -> None:
        pass

    def _grasp_at(self, p_W: np.ndarray, n_W: np.ndarray, index: int,
                  table_z_m: float) -> tuple[RigidTransform, float, float] | None:
        """The first free grasp with a pad on point ``index``, as
        ``(X_WG, opening [m], score)``, or None."""
        config, gripper = self._config, self._gripper
        y_W = n_W[index]  # the closing direction: the +y pad on this point
        down = np.array([0.0, 0.0, -1.0])
        # The approach nearest straight down that is square to the closing
        # direction; turning about that direction only tilts it further.
        if math.asin(min(1.0, abs(float(y_W @ down)))) > config.max_tilt_rad:
            return None
        z0_W = down - (down @ y_W) * y_W
        z0_W /= np.linalg.norm(z0_W)
        for tilt in config.tilts_rad:
            z_W = math.cos(tilt) * z0_W + math.sin(tilt) * np.cross(y_W, z0_W)
            if math.acos(min(1.0, float(z_W @ down))) > config.max_tilt_rad:
                continue
            R_WG = RotationMatrix(np.column_stack([np.cross(y_W, z_W), y_W, z_W]))
            # The sampled point on the +y pad's face at full opening,
            # contact_depth above the fingertips.
            p_WG = p_W[index] - R_WG @ np.array(
                [0.0, gripper.max_opening_m / 2, -config.contact_depth_m])
            grasp = self._checked(p_W, n_W, R_WG, p_WG, table_z_m)
            if grasp is not None:
                return grasp
        return None

    def _between_pads(self, p_G: np.ndarray, opening_m: float) -> np.ndarray:
        """(N,) bool: the points (N, 3) in G between the pads at ``opening_m``."""
        boxes = self._boxes
        return ((np.abs(p_G[:, 0]) <= boxes.pad_half_width_m)
                & (p_G[:, 2] >= boxes.pad_top_z_m) & (p_G[:, 2] <= 0.0)
                & (np.abs(p_G[:, 1]) <= opening_m / 2 + 1e-9))

    def _checked(self, p_W, n_W, R_WG: RotationMatrix, p_WG: np.ndarray,
                 table_z_m: float) -> tuple[RigidTransform, float, float] | None:
        """The grasp centred on the points between the pads (the course's
        ``adjust_X_G``), opened by the margin, raised along its approach
        above the table, checked for collisions and scored."""
        config, gripper, boxes = self._config, self._gripper, self._boxes
        R_GW = R_WG.inverse().matrix()
        p_G = (p_W - p_WG) @ R_GW.T
        between = self._between_pads(p_G, gripper.max_opening_m)
        if not between.any():
            return None
        y_min, y_max = float(p_G[between, 1].min()), float(p_G[between, 1].max())
        width = y_max - y_min
        opening = min(gripper.max_opening_m, width + gripper.opening_margin_m)
        if width >= opening:
            return None
        shift = np.array([0.0, (y_min + y_max) / 2, 0.0])
        # Fingers and palm above the table: the gripper backs off along its
        # approach, while the sampled point stays on the pads.
        shift[2] = -boxes.back_off_above(R_WG, p_WG + R_WG @ shift, opening,
                                         table_z_m + gripper.min_clearance_m)
        if -shift[2] > config.contact_depth_m:
            return None
        p_WG = p_WG + R_WG @ shift
        p_G = p_G - shift
        if boxes.hits(p_G, opening):
            return None
        between = self._between_pads(p_G, opening)
        n_y = n_W[between] @ R_WG.col(1)
        y_between = p_G[between, 1]
        plus = y_between >= y_between.max() - config.contact_band_m
        minus = y_between <= y_between.min() + config.contact_band_m
        score = 0.5 * (float(np.mean(np.clip(n_y[plus], 0, 1) ** 2))
                       + float(np.mean(np.clip(-n_y[minus], 0, 1) ** 2)))
        return RigidTransform(R_WG, p_WG), opening, score
