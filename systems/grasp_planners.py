"""One interface for every grasp planner, so that any of them runs on the same views.

A planner takes a :class:`GraspObservation` (what the robot knows after one
look: the RGB-D view, the background pair, the object mask, the camera and
its believed pose, the table height) and returns :class:`RankedGrasps`, a
list of :class:`GraspCandidate` (best first) that also carries the planning
time and, when it is empty, the reason. Every pose is ``X_CG``, the pose of
OUR gripper's tool frame G (``motion.TOOL_FRAME``, ``left_gripper_tool``) in
the camera frame C: origin on the centre line between the fingertips, +z the
approach direction (palm to fingertips), +y the closing direction. The
world target is ``observation.X_WC @ candidate.X_CG``, whatever the planner.

Planners by name (:func:`make_grasp_planner`):

- ``fgm``, ``single_gaussian``, ``exhaustive``: ours (:class:`FgmGraspPlanner`,
  the core's :func:`fgm_drake.plan_grasp` and the grasp-to-pose conversion of
  :class:`~fgm_drake.systems.perception.GraspToGripperPose`);
- ``antipodal``: the point-cloud sampler of Drake's manipulation course
  (:mod:`fgm_drake.systems.antipodal`);
- ``contact_graspnet``: the pretrained Contact-GraspNet, run in its own
  environment (:mod:`fgm_drake.systems.contact_graspnet`; ``make peers``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context
from pydrake.systems.sensors import CameraInfo

from fgm_drake.camera import back_project_pixels, valid_depth
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.models.dimensions import PAD_SIZE_M, PAD_Z0_M, PALM_SIZE_M, TABLE_TOP_Z_M
from fgm_drake.planner import GraspPlan, plan_grasp
from fgm_drake.systems.perception import correct_with_support_plane, intrinsics_from_camera_info
from fgm_drake.systems.planner_names import PLANNERS
from fgm_drake.systems.scenario import Scenario

# Every planner make_grasp_planner knows: ours, then the peers (as the trials run them).
GRASP_PLANNERS = PLANNERS
# The fingertips in the gripper base frame [m] (models/baxter_like: the tool frame G).
_TOOL_Z_M = PAD_Z0_M + PAD_SIZE_M[2]


@dataclass(frozen=True)
class GraspObservation:
    """What a planner may use: one look at the object and what the robot knows.

    ``color`` (H, W, 3) uint8 RGB; ``depth`` (H, W) float32 [m] (0, NaN or
    inf where invalid); ``background_color`` and ``background_depth`` the
    same view without the object; ``mask`` (H, W) bool, the object's pixels
    (our ``RgbdSegmenter``'s, so that every planner grasps the same object);
    ``camera_info`` the camera's intrinsics [px]; ``X_WC`` the camera's
    pose in world as the robot believes it (calibration error included);
    ``table_top_z_m`` the table top's height in world [m]; ``seed`` the
    seed of a planner's random draws for this look (a trial's own, so that
    the trial is repeatable), or None for the planner's configured seed.
    """

    color: np.ndarray
    depth: np.ndarray
    background_color: np.ndarray
    background_depth: np.ndarray
    mask: np.ndarray
    camera_info: CameraInfo
    X_WC: RigidTransform
    table_top_z_m: float
    seed: int | None = None

    def seed_or(self, default: int) -> int:
        """The observation's seed, else ``default`` (the planner's own)."""
        return default if self.seed is None else self.seed


@dataclass(frozen=True)
class GraspCandidate:
    """One grasp: ``X_CG`` our tool frame in the camera frame [m],
    ``opening_m`` the opening to command before closing [m], ``score`` the
    planner's own score (higher is better; comparable within one planner
    only)."""

    X_CG: RigidTransform
    opening_m: float
    score: float


class RankedGrasps(list):
    """A planner's answer: its :class:`GraspCandidate` s, best first (empty
    when it found none), with ``planning_ms`` the wall time of the plan [ms],
    ``reason`` what was found or why nothing was, and ``details`` the
    planner's own record (ours: the :class:`fgm_drake.GraspPlan`) or None."""

    def __init__(self, candidates=(), *, planning_ms: float, reason: str,
                 details: object | None = None) -> None:
        super().__init__(candidates)
        self.planning_ms = float(planning_ms)
        self.reason = reason
        self.details = details

    @property
    def found(self) -> bool:
        return len(self) > 0

    @property
    def best(self) -> GraspCandidate | None:
        return self[0] if self else None


@runtime_checkable
class GraspPlanner(Protocol):
    """What the trials, ``show`` and the benchmarks call."""

    name: str

    def plan(self, observation: GraspObservation) -> RankedGrasps:
        """The ranked grasps for one observation."""
        ...

    def close(self) -> None:
        """Frees what the planner holds (a worker process); idempotent."""
        ...


@dataclass(frozen=True)
class GripperBoxes:
    """Our gripper's pads and palm as boxes in the tool frame G [m]
    (``models/dimensions.py``): pads 9 cm long ending at the fingertips
    (z = 0), the palm above them, at ``opening_m`` between the pads."""

    pad_half_width_m: float = PAD_SIZE_M[0] / 2
    pad_thickness_m: float = PAD_SIZE_M[1]
    pad_top_z_m: float = PAD_Z0_M - _TOOL_Z_M
    palm_half_size_m: tuple[float, float] = (PALM_SIZE_M[0] / 2, PALM_SIZE_M[1] / 2)
    palm_z_m: tuple[float, float] = (-_TOOL_Z_M, PALM_SIZE_M[2] - _TOOL_Z_M)

    def boxes(self, opening_m: float) -> np.ndarray:
        """(3, 2, 3): lower and upper corners of the +y pad, the -y pad and
        the palm in G [m]."""
        w, t, top = self.pad_half_width_m, self.pad_thickness_m, self.pad_top_z_m
        half = opening_m / 2
        px, py = self.palm_half_size_m
        return np.array([
            [[-w, half, top], [w, half + t, 0.0]],
            [[-w, -half - t, top], [w, -half, 0.0]],
            [[-px, -py, self.palm_z_m[0]], [px, py, self.palm_z_m[1]]],
        ])

    def corners(self, opening_m: float) -> np.ndarray:
        """(24, 3): every corner of the three boxes in G [m]."""
        boxes = self.boxes(opening_m)
        pick = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
        return np.concatenate([box[pick, [0, 1, 2]] for box in boxes])

    def back_off_above(self, R_WG: RotationMatrix, p_WG: np.ndarray, opening_m: float,
                       floor_z_m: float) -> float:
        """How far [m] the gripper at ``(R_WG, p_WG)`` must back off along its
        approach (-z of G) for every corner of its pads and palm to be at or
        above the world height ``floor_z_m``; 0 when they already are."""
        lowest = min(float((R_WG @ corner)[2]) for corner in self.corners(opening_m))
        below = floor_z_m - (float(p_WG[2]) + lowest)
        up_per_metre = -float(R_WG.col(2)[2])  # the height gained per metre backed off
        if below <= 0:
            return 0.0
        return below / up_per_metre if up_per_metre > 1e-9 else math.inf

    def hits(self, p_G: np.ndarray, opening_m: float) -> bool:
        """Whether any point (N, 3) in G lies inside a pad or the palm."""
        for lower, upper in self.boxes(opening_m):
            if np.any(np.all((p_G > lower) & (p_G < upper), axis=1)):
                return True
        return False


def object_points_C(observation: GraspObservation) -> np.ndarray:
    """The object's points: every mask pixel with valid depth, back-projected
    into the camera frame, (N, 3) [m]."""
    usable = observation.mask & valid_depth(observation.depth)
    v, u = np.nonzero(usable)
    uv = np.column_stack([u, v]).astype(float)
    intrinsics = intrinsics_from_camera_info(observation.camera_info)
    return back_project_pixels(uv, observation.depth[v, u], intrinsics)


def no_object_in_view(observation: GraspObservation, start_s: float,
                      min_pixels: int = 1) -> RankedGrasps | None:
    """The empty answer when the mask has fewer than ``min_pixels`` pixels,
    timed from ``start_s`` (``time.perf_counter()``); None when there is an
    object to plan on."""
    if np.count_nonzero(observation.mask) >= min_pixels:
        return None
    return RankedGrasps(planning_ms=(time.perf_counter() - start_s) * 1e3,
                        reason="no object in view: the mask is empty")


class FgmGraspPlanner:
    """Our planner behind the common interface: the core's ``plan_grasp`` on
    the observation's mask and depth, its grasp turned into ``X_CG`` as
    :class:`~fgm_drake.systems.perception.GraspToGripperPose` does.

    With ``correct_with_table`` (the scenario's ``calibration_error.correction:
    table_plane``) the believed camera pose is corrected so that the support
    plane the planner fitted lies at the table's height; the correction is
    folded into ``X_CG``, so ``observation.X_WC @ X_CG`` is the corrected
    world target, as for every planner. One candidate: the chosen grasp.
    """

    def __init__(self, gripper: GripperSpec, config: PlannerConfig, *,
                 correct_with_table: bool = False, name: str = "fgm") -> None:
        self.name = name
        self._gripper = gripper
        self._config = config
        self._correct_with_table = correct_with_table

    def plan(self, observation: GraspObservation) -> RankedGrasps:
        empty = no_object_in_view(observation, time.perf_counter(),
                                  self._config.min_object_area_px)
        if empty is not None:
            empty.details = GraspPlan.nothing(empty.reason)
            return empty
        plan = plan_grasp(observation.mask, observation.depth,
                          intrinsics_from_camera_info(observation.camera_info),
                          self._gripper, self._config)
        planning_ms = plan.timing_ms["total"]
        if plan.grasp is None:
            return RankedGrasps(planning_ms=planning_ms, reason=plan.reason, details=plan)
        X_CG = RigidTransform(plan.grasp.X_CG)
        if self._correct_with_table and plan.support_plane.fitted:
            X_WCb = correct_with_support_plane(
                observation.X_WC, plan.support_plane.normal_C, plan.support_plane.offset_m,
                observation.table_top_z_m)
            X_CG = observation.X_WC.inverse() @ X_WCb @ X_CG
        candidate = GraspCandidate(X_CG, plan.grasp.opening_m, float(plan.grasp.candidate.quality))
        return RankedGrasps([candidate], planning_ms=planning_ms, reason=plan.reason,
                            details=plan)

    def close(self) -> None:
        pass


def make_grasp_planner(name: str, scenario: Scenario) -> GraspPlanner:
    """The planner called ``name`` (one of :data:`GRASP_PLANNERS`) with the
    scenario's gripper and settings. ``contact_graspnet`` starts its worker
    process on its first plan; call ``close()`` when done with it."""
    if name in ("fgm", "single_gaussian", "exhaustive"):
        # Imported here: trials imports the station, which a peer need not load.
        from fgm_drake.systems.trials import planner_scenario

        variant = planner_scenario(scenario, name)
        return FgmGraspPlanner(
            variant.gripper, variant.planner, name=name,
            correct_with_table=scenario.calibration_error.correction == "table_plane")
    if name == "antipodal":
        from fgm_drake.systems.antipodal import AntipodalConfig, AntipodalGraspPlanner

        return AntipodalGraspPlanner(scenario.gripper,
                                     AntipodalConfig(seed=scenario.planner.seed))
    if name == "contact_graspnet":
        from fgm_drake.systems.contact_graspnet import (
            ContactGraspNetConfig,
            ContactGraspNetPlanner,
        )

        return ContactGraspNetPlanner(scenario.gripper,
                                      ContactGraspNetConfig(seed=scenario.planner.seed))
    raise ValueError(f"unknown grasp planner {name!r}; choose from {', '.join(GRASP_PLANNERS)}")


def observation_from_view(station, context: Context, background, view, *,
                          seed: int | None = None) -> GraspObservation:
    """The observation of a station after ``capture_background`` and
    ``capture`` (as :func:`fgm_drake.systems.trials.setup_trial` leaves it):
    the station segmenter's mask, and the camera pose as the robot believes
    it (the true pose times the trial's calibration error, less the robot's
    own estimate of it with ``correction: self_calibration``); ``seed`` as
    :class:`GraspObservation` has it."""
    X_WCb = station.X_WC_believed(context)
    return GraspObservation(
        color=view.color, depth=view.depth, background_color=background.color,
        background_depth=background.depth,
        mask=station.mask(context),
        camera_info=station.camera_info, X_WC=X_WCb,
        table_top_z_m=TABLE_TOP_Z_M, seed=seed)


def observation_from_setup(setup) -> GraspObservation:
    """The observation of a :class:`fgm_drake.systems.trials.TrialSetup`:
    the views every planner of that trial plans on, with the trial's
    planner seed."""
    return observation_from_view(setup.station, setup.context, setup.background, setup.view,
                                 seed=setup.planner_seed)


def closing_line_depth_m(station, context: Context, X_WG: RigidTransform, opening_m: float,
                         above_fingertips_m: float = 0.005) -> float:
    """How deep [m] the line between the pads, ``above_fingertips_m`` above
    the fingertips of a gripper at ``X_WG``, runs inside the station's object
    (its true collision geometry at its pose in ``context``): > 0 when it
    crosses the object, < 0 how far it passes from it (within 5 cm). A
    measurement against the truth, for tests and benchmarks."""
    query = station.scene_graph.get_query_output_port().Eval(
        station.scene_graph.GetMyContextFromRoot(context))
    object_geometries = set(station.plant.GetCollisionGeometriesForBody(station.object.body))
    deepest = -math.inf
    for y in np.linspace(-opening_m / 2, opening_m / 2, 41):
        p_WQ = X_WG @ np.array([0.0, y, -above_fingertips_m])
        for distance in query.ComputeSignedDistanceToPoint(p_WQ, threshold=0.05):
            if distance.id_G in object_geometries:
                deepest = max(deepest, -distance.distance)
    return deepest
