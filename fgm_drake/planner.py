"""The adaptive-K grasp planner (paper Sect. 4.3 and Eq. 25).

Mask and depth in, the best grasping rectangle and its 7-D gripper
configuration (``X_CG`` and opening width) out. K starts at ``k_min``; each
component's rectangle is checked for (1) width within the gripper's opening,
(2) fingers clear of the object, (3) ``S(R) > tau``; the first K with a
feasible rectangle wins, with its best ``S(R)``. At ``k_max`` the plan says
that no grasp was found and why each candidate failed.

Speed: what every candidate shares is computed once per plan (``_Scene``:
the crop, the shape points, the support plane, the object's points sorted by
height and along the plane, the smoothed mask), and the rectangles of one K
are judged together (``_judge``: one batched height, width and finger test,
one S(R) over all rectangles and pairs), with the same numbers as judging
them one by one (``tests/test_reference_plans.py``).
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from dataclasses import dataclass, field

import cv2
import numpy as np

from fgm_drake._validation import as_depth, as_mask, require_same_shape, require_some_valid_depth
from fgm_drake.camera import CameraIntrinsics, back_project_pixels, valid_depth
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.geometry import SupportPlane, support_plane
from fgm_drake.mixture import (
    ConvergenceWarning,
    FuzzyGaussianMixture,
    single_gaussian,
    split_widest,
)
from fgm_drake.quality import (
    MaskWindow,
    batch_finger_strips,
    batch_quality,
    count_points_in_quads,
    finger_overlap_px,
)
from fgm_drake.rectangle import GraspRectangle, RectangleBatch, rectangle_from_gaussian

logger = logging.getLogger(__name__)

# The support plane is fitted to valid depth this far outside the mask [px].
_RING_INNER_PX = 4
_RING_OUTER_PX = 16
# At most this many ring pixels go into the plane fit.
_MAX_RING_POINTS = 800
# At most this many object pixels give the object's heights.
_MAX_OBJECT_POINTS = 4000
# Object points this far below the fingertips cannot be hit by them [m].
_FINGER_HEIGHT_MARGIN_M = 0.002
# The space hidden behind a visible point is sampled down its camera ray at
# this height step [m] (finger_check="hidden").
_HIDDEN_STEP_M = 0.003
# Widths tried when the opening is widened beyond the rectangle.
_OPENING_STEPS = 5
# The exhaustive search judges this many rectangles at a time (memory: a
# few (batch, object points) arrays).
_EXHAUSTIVE_BATCH = 128


@dataclass
class Candidate:
    """One grasping rectangle tried, with its verdict.

    Rules are checked in the paper's order and stop at the first failure:
    ``width_m`` is the rectangle's width at the object's top [m];
    ``top_height_m`` and ``fingertip_height_m`` are heights above the
    support plane [m];
    ``finger_overlap_px`` the object pixels under the finger strips (0 when
    not checked; at most ``max_finger_overlap`` of their area is allowed);
    ``quality`` is S(R), None when an earlier rule failed;
    ``rejected`` is None for a feasible candidate, else the reason.
    """

    k: int
    component: int
    rectangle: GraspRectangle
    width_m: float
    quality: float | None
    finger_overlap_px: int
    top_height_m: float
    fingertip_height_m: float
    rejected: str | None

    @property
    def feasible(self) -> bool:
        return self.rejected is None

    def to_dict(self) -> dict:
        return {
            "k": self.k,
            "component": self.component,
            "center_px": [float(c) for c in self.rectangle.center_px],
            "angle_rad": float(self.rectangle.angle_rad),
            "width_px": float(self.rectangle.width_px),
            "height_px": float(self.rectangle.height_px),
            "width_m": float(self.width_m),
            "quality": None if self.quality is None else float(self.quality),
            "finger_overlap_px": int(self.finger_overlap_px),
            "top_height_m": float(self.top_height_m),
            "fingertip_height_m": float(self.fingertip_height_m),
            "feasible": self.feasible,
            "rejected": self.rejected,
        }


@dataclass
class Grasp:
    """The chosen grasp: its rectangle and its 7-D gripper configuration.

    ``X_CG`` (4, 4) is the pose of the gripper tool frame G in the camera
    frame C [m]: origin between the fingertips, +z the approach direction
    (into the support surface), +y the closing direction. ``opening_m`` is
    the opening to command before closing [m].
    """

    candidate: Candidate
    X_CG: np.ndarray
    opening_m: float

    def to_dict(self) -> dict:
        rect = self.candidate.rectangle
        return {
            "k": self.candidate.k,
            "component": self.candidate.component,
            "center_px": [float(c) for c in rect.center_px],
            "angle_rad": float(rect.angle_rad),
            "width_px": float(rect.width_px),
            "height_px": float(rect.height_px),
            "width_m": float(self.candidate.width_m),
            "quality": float(self.candidate.quality),
            "opening_m": float(self.opening_m),
            "X_CG": self.X_CG.tolist(),
        }


@dataclass
class MixtureFit:
    """The fitted mixture for one K: (K,), (K, 2) [px], (K, 2, 2) [px^2]."""

    k: int
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    n_iter: int
    converged: bool

    def to_dict(self) -> dict:
        return {
            "k": self.k,
            "weights": self.weights.tolist(),
            "means_px": self.means.tolist(),
            "covariances_px2": self.covariances.tolist(),
            "iterations": self.n_iter,
            "converged": self.converged,
        }


@dataclass
class GraspPlan:
    """What the planner found, and everything it tried on the way.

    ``k`` is the K of the chosen grasp (the last K tried when none was
    found); ``timing_ms`` holds the time of each stage [ms].
    """

    found: bool
    k: int
    grasp: Grasp | None
    candidates: list[Candidate]
    fits: list[MixtureFit]
    support_plane: SupportPlane | None
    n_points: int
    reason: str
    timing_ms: dict[str, float] = field(default_factory=dict)

    @classmethod
    def nothing(cls, reason: str) -> GraspPlan:
        """A plan with no grasp and nothing tried, e.g. when no object is in view."""
        return cls(False, 0, None, [], [], None, 0, reason, {})

    @property
    def iterations(self) -> dict[int, int]:
        """EM iterations per K (0 for the closed form of K = 1)."""
        return {fit.k: fit.n_iter for fit in self.fits}

    def to_dict(self) -> dict:
        """JSON-ready data: numbers, lists, strings, booleans and None."""
        return {
            "found": self.found,
            "k": self.k,
            "reason": self.reason,
            "grasp": None if self.grasp is None else self.grasp.to_dict(),
            "candidates": [c.to_dict() for c in self.candidates],
            "iterations": {str(k): n for k, n in self.iterations.items()},
            "converged": {str(f.k): f.converged for f in self.fits},
            "mixtures": [f.to_dict() for f in self.fits],
            "support_plane": None
            if self.support_plane is None
            else {
                "normal_C": self.support_plane.normal_C.tolist(),
                "offset_m": float(self.support_plane.offset_m),
                "fitted": self.support_plane.fitted,
            },
            "n_points": self.n_points,
            "timing_ms": {name: float(ms) for name, ms in self.timing_ms.items()},
        }


def _ring_points(
    mask: np.ndarray,
    valid: np.ndarray,
    depth: np.ndarray,
    origin_px: tuple[int, int],
    intrinsics: CameraIntrinsics,
    rng: np.random.Generator,
) -> np.ndarray:
    """Valid camera-frame points (N, 3) [m] in a ring just outside the mask.

    All images are the same crop, whose top-left pixel is ``origin_px``.
    """
    mask_u8 = mask.astype(np.uint8)
    near = cv2.dilate(mask_u8, np.ones((2 * _RING_INNER_PX + 1,) * 2, np.uint8))
    far = cv2.dilate(mask_u8, np.ones((2 * _RING_OUTER_PX + 1,) * 2, np.uint8))
    rows, cols = np.nonzero((far > near) & valid)  # near lies inside far
    if rows.size > _MAX_RING_POINTS:
        pick = rng.choice(rows.size, _MAX_RING_POINTS, replace=False)
        rows, cols = rows[pick], cols[pick]
    uv = np.stack([cols + origin_px[0], rows + origin_px[1]], axis=1).astype(float)
    return back_project_pixels(uv, depth[rows, cols], intrinsics)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors, without its per-call overhead."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two orthonormal axes (3, 2) spanning the plane with this normal."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, _cross(normal, e1)])


def _subsample(count: int, limit: int, rng: np.random.Generator) -> np.ndarray | slice:
    """Indices of at most ``limit`` of ``count`` items, chosen without replacement."""
    if count <= limit:
        return slice(None)
    return rng.choice(count, limit, replace=False)


class _Scene:
    """What every candidate of one plan shares: the mask window with its
    normals, the shape points, the object's 3-D heights and the support
    plane. Everything is computed on a crop around the mask."""

    def __init__(
        self,
        mask: np.ndarray,
        depth: np.ndarray,
        intrinsics: CameraIntrinsics,
        gripper: GripperSpec,
        config: PlannerConfig,
        rng: np.random.Generator,
    ) -> None:
        # The mask's bounding box: columns u_min.., rows v_min.. [px].
        u_min, v_min, box_w, box_h = cv2.boundingRect(mask.view(np.uint8))
        margin = max(_RING_OUTER_PX, int(math.ceil(3 * config.normal_smoothing_px)) + 2)
        v0, v1 = max(v_min - margin, 0), min(v_min + box_h + margin, mask.shape[0])
        u0, u1 = max(u_min - margin, 0), min(u_min + box_w + margin, mask.shape[1])
        origin = (int(u0), int(v0))
        mask_c = np.ascontiguousarray(mask[v0:v1, u0:u1])
        depth_c = depth[v0:v1, u0:u1]
        valid_c = valid_depth(depth_c)
        mask_rows, mask_cols = np.nonzero(mask_c)
        # The mask's pixels with valid depth, in the same (row-major) order.
        with_depth = valid_c[mask_rows, mask_cols]
        n_with_depth = int(np.count_nonzero(with_depth))
        if n_with_depth == 0:
            require_some_valid_depth(depth, "depth")
            raise ValueError(
                "the mask covers no pixel with valid depth, so the grasp cannot be placed "
                "in 3-D; check that the mask and the depth image are registered"
            )

        # Shape points for the mixture: every mask pixel, subsampled.
        pick = _subsample(mask_rows.size, config.max_points, rng)
        self.points_px = np.stack([mask_cols[pick] + u0, mask_rows[pick] + v0], axis=1).astype(
            float
        )
        # Object points with depth, for heights above the support.
        obj_rows, obj_cols = mask_rows[with_depth], mask_cols[with_depth]
        pick = _subsample(obj_rows.size, _MAX_OBJECT_POINTS, rng)
        obj_rows, obj_cols = obj_rows[pick], obj_cols[pick]
        self.object_uv = np.stack([obj_cols + u0, obj_rows + v0], axis=1).astype(float)
        object_points = back_project_pixels(
            self.object_uv, depth_c[obj_rows, obj_cols], intrinsics
        )
        self.plane = support_plane(
            _ring_points(mask_c, valid_c, depth_c, origin, intrinsics, rng), object_points
        )
        self.object_heights = self.plane.height(object_points)
        by_height = np.argsort(self.object_heights)
        self._heights_sorted = self.object_heights[by_height]
        self._uv_by_height = self.object_uv[by_height]
        self.object_depths_m = object_points[:, 2]
        # Object points in the support plane (for the 3-D finger test), and
        # how many object pixels each kept point stands for.
        self._plane_basis = _plane_basis(self.plane.normal_C)
        self.object_in_plane = object_points @ self._plane_basis
        # What the finger test counts (with finger_check="hidden" also the
        # space hidden behind the points), sorted along the plane's first
        # axis for its searches.
        in_plane, heights = self.object_in_plane, self.object_heights
        if config.finger_check == "hidden":
            hidden_in_plane, hidden_heights = self._hidden_points(object_points)
            in_plane = np.vstack([in_plane, hidden_in_plane])
            heights = np.concatenate([heights, hidden_heights])
        by_x = np.argsort(in_plane[:, 0])
        self._in_plane_by_x, self._heights_by_x = in_plane[by_x], heights[by_x]
        self.pixels_per_point = n_with_depth / len(obj_rows)
        self.window = MaskWindow.from_crop(mask_c, origin, config.normal_smoothing_px)
        self.intrinsics = intrinsics
        self.gripper = gripper

    def _hidden_points(self, object_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Samples of the space the camera cannot see: behind each visible
        object point ``p_C`` (N, 3) [m], its camera ray goes on down to the
        support, and whatever lies there may be object. Returns the samples
        in the plane (M, 2) [m] and their heights (M,) [m], every
        ``_HIDDEN_STEP_M`` of height below each point."""
        heights = self.object_heights
        # How fast the height falls per unit of ray parameter t, at p (1 + t).
        fall = -(object_points @ self.plane.normal_C)
        steps = np.floor(np.maximum(heights, 0.0) / _HIDDEN_STEP_M).astype(int)
        keep = (fall > 1e-9) & (steps > 0)
        point, k = np.nonzero(np.arange(1, max(int(steps.max(initial=0)), 1) + 1)[None]
                              <= np.where(keep, steps, 0)[:, None])
        k = k + 1
        sample_heights = heights[point] - k * _HIDDEN_STEP_M
        t = k * _HIDDEN_STEP_M / fall[point]
        samples = object_points[point] * (1.0 + t)[:, None]
        return samples @ self._plane_basis, sample_heights

    def heights(self, rects: RectangleBatch) -> tuple[np.ndarray, np.ndarray]:
        """``(top, fingertips)`` (R,) above the support plane [m] per rectangle.

        ``top`` is the object's median height inside the rectangle (all of
        the object when none lies inside): the silhouette seen by the camera
        is that surface, so pixels map into 3-D there. The fingertips go the
        grasp depth below it, never closer than the clearance to the support.
        The object's points are sorted by height once per plan, so each
        median is read off at its rank among the points inside.
        """
        s, t = rects.to_local(self._uv_by_height)
        inside = ((np.abs(s) <= (rects.widths_px / 2)[:, None])
                  & (np.abs(t) <= (rects.heights_px / 2)[:, None]))
        inside[~inside.any(axis=1)] = True
        count = inside.sum(axis=1)
        rank = np.cumsum(inside, axis=1)
        lower = np.argmax(rank > ((count - 1) // 2)[:, None], axis=1)
        upper = np.argmax(rank > (count // 2)[:, None], axis=1)
        median = (self._heights_sorted[lower] + self._heights_sorted[upper]) / 2
        top = np.maximum(median, 0.0)
        fingertips = np.maximum(top - self.gripper.grasp_depth_m, self.gripper.min_clearance_m)
        return top, fingertips

    def finger_overlaps(self, rects: RectangleBatch, finger_thickness_px: np.ndarray,
                        top_m: np.ndarray, fingertips_m: np.ndarray,
                        method: str) -> tuple[np.ndarray, np.ndarray]:
        """Object under the finger strips and the strips' area, (R,) each, in pixels.

        ``"pixels"`` is the paper's test in the image. ``"points"`` maps the
        strips to where the fingers will really descend (the strip corners
        on the object's top surface) and counts the object's 3-D points
        above the fingertips that lie in them, so a tilted camera's view of
        a hole's inner wall is not mistaken for free space. ``"hidden"``
        counts the samples of the space hidden behind those points too
        (:meth:`_hidden_points`). Thicknesses, tops and fingertips are (R,)
        [px, m, m].
        """
        strips, strip_area = batch_finger_strips(rects, finger_thickness_px)  # (R, 2, 4, 2)
        if method == "pixels":
            counted = [finger_overlap_px(rects.rectangle(i), self.window,
                                         float(finger_thickness_px[i]))
                       for i in range(len(rects))]
            return (np.array([c[0] for c in counted], dtype=np.int64),
                    np.array([c[1] for c in counted], dtype=np.int64))
        area = np.rint(strip_area).astype(np.int64)
        corners = self.plane.intersect(strips.reshape(-1, 2), np.repeat(top_m, 8),
                                       self.intrinsics) @ self._plane_basis
        floor = fingertips_m - _FINGER_HEIGHT_MARGIN_M
        heights = self._heights_by_x

        def above_fingertips(strip: np.ndarray, point: np.ndarray) -> np.ndarray:
            return heights[point] > floor[strip // 2]

        hits = count_points_in_quads(self._in_plane_by_x, corners.reshape(-1, 4, 2),
                                     above_fingertips)
        hits = hits.reshape(-1, 2).sum(axis=1)
        return np.rint(hits * self.pixels_per_point).astype(np.int64), area

    def grasp(self, candidate: Candidate, config: PlannerConfig) -> Grasp:
        """The chosen candidate as a gripper configuration: pose and opening."""
        X_CG = self.pose(candidate.rectangle, candidate.top_height_m,
                         candidate.fingertip_height_m)
        return Grasp(candidate, X_CG, self.free_opening(candidate, config))

    def free_opening(self, candidate: Candidate, config: PlannerConfig) -> float:
        """The opening to command [m]: the rectangle's width plus as much of
        the gripper's ``opening_margin_m`` as keeps both widened finger
        strips clear (the rectangle's own width was checked already), within
        the gripper's maximum. Clearance absorbs pose error; a finger inside
        a tape roll's hole gets only what the hole allows. The widths tried
        are judged together; the widest clear one wins."""
        rect, gripper = candidate.rectangle, self.gripper
        px_per_m = rect.width_px / candidate.width_m if candidate.width_m > 0 else 0.0
        finger_px = gripper.finger_thickness_m * px_per_m
        limit = min(gripper.opening_margin_m, gripper.max_opening_m - candidate.width_m)
        extras_m = np.linspace(limit, 0.0, _OPENING_STEPS)
        wider = RectangleBatch.of([rect.widened(extra_m * px_per_m) for extra_m in extras_m])
        overlap, area = self.finger_overlaps(
            wider, np.full(_OPENING_STEPS, finger_px),
            np.full(_OPENING_STEPS, candidate.top_height_m),
            np.full(_OPENING_STEPS, candidate.fingertip_height_m), config.finger_check)
        clear = np.flatnonzero(overlap <= config.max_finger_overlap * area)
        if clear.size:
            return candidate.width_m + float(extras_m[clear[0]])
        return candidate.width_m

    def widths_m(self, rects: RectangleBatch, heights_m: np.ndarray) -> np.ndarray:
        """The rectangles' widths (R,) [m] in the planes ``heights_m`` (R,)
        above the support."""
        half = (rects.widths_px / 2)[:, None]
        ends = rects.to_image(np.hstack([-half, half]), np.zeros((len(rects), 2)))
        p = self.plane.intersect(ends.reshape(-1, 2), np.repeat(heights_m, 2),
                                 self.intrinsics).reshape(-1, 2, 3)
        delta = p[:, 1] - p[:, 0]
        return np.sqrt((delta * delta).sum(axis=1))

    def pose(self, rect: GraspRectangle, top_m: float, fingertips_m: float) -> np.ndarray:
        """``X_CG`` (4, 4): origin on the support normal through the point of
        the top surface under the rectangle centre, at the fingertip height;
        +z along the support normal into the surface, +y along the
        rectangle's closing axis."""
        center = np.asarray(rect.center_px, dtype=float)[None]
        ends = np.vstack([center - rect.closing_axis, center + rect.closing_axis])
        normal = self.plane.normal_C
        p_top = self.plane.intersect(center, top_m, self.intrinsics)[0]
        p_CG = p_top - (top_m - fingertips_m) * normal
        p_ends = self.plane.intersect(ends, top_m, self.intrinsics)
        z = -normal
        y = p_ends[1] - p_ends[0]
        y -= (y @ z) * z
        y /= np.linalg.norm(y)
        x = _cross(y, z)
        X_CG = np.eye(4)
        X_CG[:3, :3] = np.column_stack([x, y, z])
        X_CG[:3, 3] = p_CG
        return X_CG


def _fit(
    points: np.ndarray, k: int, config: PlannerConfig, previous: MixtureFit | None
) -> MixtureFit:
    if k == 1:
        # Eq. 19-20 in closed form, as FuzzyGaussianMixture(1) fits it,
        # without the estimator's log-likelihood the planner does not use.
        mean, covariance = single_gaussian(points, config.reg_covar)
        return MixtureFit(1, np.ones(1), mean[None], covariance[None], 0, True)
    init: dict = {}
    if config.init == "split" and previous is not None and previous.k == k - 1:
        weights, means, covariances = split_widest(
            previous.weights, previous.means, previous.covariances
        )
        init = {"weights_init": weights, "means_init": means, "covariances_init": covariances}
    model = FuzzyGaussianMixture(
        k,
        method=config.mixture,
        fuzziness=config.fuzziness,
        tol=config.tol,
        max_iter=config.max_iter,
        reg_covar=config.reg_covar,
        random_state=np.random.default_rng([config.seed, k]),
        **init,
    )
    with warnings.catch_warnings():
        # Non-convergence is reported in the plan, per K.
        warnings.simplefilter("ignore", ConvergenceWarning)
        model.fit(points)
    return MixtureFit(
        k, model.weights_, model.means_, model.covariances_, model.n_iter_, model.converged_
    )


def _judge(
    k: int,
    rects: list[GraspRectangle],
    scene: _Scene,
    config: PlannerConfig,
    rngs: list[np.random.Generator],
    first_component: int = 0,
) -> list[Candidate]:
    """Every rule of Eq. 25 on rectangles ``rects`` (component
    ``first_component + i`` of K = ``k``)
    at once: the widths, one finger test for those narrow enough, one S(R)
    for those whose fingers are clear (pairs drawn from ``rngs[i]``)."""
    batch = RectangleBatch.of(rects)
    top, fingertips = scene.heights(batch)
    width_m = scene.widths_m(batch, top)
    max_opening = scene.gripper.max_opening_m
    narrow = np.flatnonzero(width_m <= max_opening)
    overlap = np.zeros(len(rects), dtype=np.int64)
    strip_area = np.zeros(len(rects), dtype=np.int64)
    if narrow.size:
        sub = batch.take(narrow)
        px_per_m = np.where(width_m[narrow] > 0,
                            sub.widths_px / np.where(width_m[narrow] > 0, width_m[narrow], 1.0),
                            0.0)
        overlap[narrow], strip_area[narrow] = scene.finger_overlaps(
            sub, scene.gripper.finger_thickness_m * px_per_m, top[narrow], fingertips[narrow],
            config.finger_check)
    if config.finger_check == "hidden" and narrow.size:
        rects = _widen_to_clear(rects, width_m, narrow, overlap, strip_area, top, fingertips,
                                scene, config)
    clear = narrow[overlap[narrow] <= config.max_finger_overlap * strip_area[narrow]]
    quality = np.full(len(rects), np.nan)
    if clear.size:
        quality[clear] = batch_quality(
            [rects[i] for i in clear], scene.window, scene.plane, top[clear], scene.intrinsics,
            config.n_pairs, [rngs[i] for i in clear], config.contact_model)
    candidates = []
    for i, rect in enumerate(rects):
        q: float | None = None
        if width_m[i] > max_opening:
            rejected = (
                f"too wide: {width_m[i] * 1000:.1f} mm > gripper opening "
                f"{max_opening * 1000:.1f} mm"
            )
        elif overlap[i] > config.max_finger_overlap * strip_area[i]:
            rejected = (
                f"finger lands on the object ({overlap[i]} of {strip_area[i]} px under the "
                "finger strips)"
            )
        else:
            q = float(quality[i])
            rejected = (
                None
                if q > config.quality_threshold
                else f"quality S(R) = {q:.3f} <= {config.quality_threshold:.2f}"
            )
        candidates.append(Candidate(k, first_component + i, rect, float(width_m[i]), q,
                                    int(overlap[i]), float(top[i]), float(fingertips[i]),
                                    rejected))
    return candidates


def _widen_to_clear(rects, width_m, narrow, overlap, strip_area, top, fingertips,
                    scene: _Scene, config: PlannerConfig) -> list[GraspRectangle]:
    """Opens wider, by up to the gripper's ``opening_margin_m`` in
    ``_OPENING_STEPS`` steps and within its maximum, the rectangles among
    ``narrow`` whose fingers land (finger_check="hidden": the hidden space
    beside an object is often only its unseen far side). The first width
    that clears replaces the rectangle; ``width_m``, ``overlap`` and
    ``strip_area`` (R,) are updated in place. Returns the rectangles."""
    rects = list(rects)
    gripper = scene.gripper
    limit = config.max_finger_overlap
    landed = narrow[overlap[narrow] > limit * strip_area[narrow]]
    px_per_m = np.array([r.width_px for r in rects]) / np.where(width_m > 0, width_m, 1.0)
    for extra_m in np.linspace(0.0, gripper.opening_margin_m, _OPENING_STEPS)[1:]:
        landed = landed[width_m[landed] + extra_m <= gripper.max_opening_m]
        if not landed.size:
            break
        wider = [rects[i].widened(extra_m * px_per_m[i]) for i in landed]
        new_overlap, new_area = scene.finger_overlaps(
            RectangleBatch.of(wider), gripper.finger_thickness_m * px_per_m[landed],
            top[landed], fingertips[landed], config.finger_check)
        cleared = new_overlap <= limit * new_area
        for j in np.flatnonzero(cleared):
            i = landed[j]
            rects[i], width_m[i] = wider[j], width_m[i] + extra_m
            overlap[i], strip_area[i] = new_overlap[j], new_area[j]
        landed = landed[~cleared]
    return rects


def _exhaustive_rectangles(scene: _Scene, config: PlannerConfig) -> list[GraspRectangle]:
    """Rectangles slid over the object: centres on a grid of object pixels,
    closing angles every ``exhaustive_angle_step_deg``, widths from 1 cm to
    the gripper's opening every ``exhaustive_width_step_m``; height = width / 2
    as for the mixture's rectangles."""
    stride = config.exhaustive_stride_px
    centres = scene.points_px[
        (np.rint(scene.points_px[:, 0]).astype(int) % stride == 0)
        & (np.rint(scene.points_px[:, 1]).astype(int) % stride == 0)
    ]
    if centres.shape[0] == 0:
        centres = scene.points_px[:1]
    # Pixels per metre at the object, from its median depth.
    px_per_m = scene.intrinsics.fx / float(np.median(scene.object_depths_m))
    widths_m = np.arange(0.01, scene.gripper.max_opening_m + 1e-9, config.exhaustive_width_step_m)
    angles = np.radians(np.arange(-90.0, 90.0, config.exhaustive_angle_step_deg))
    return [
        GraspRectangle((float(u), float(v)), float(angle), float(w * px_per_m),
                       float(w * px_per_m * config.height_ratio))
        for u, v in centres for angle in angles for w in widths_m
    ]


def _plan_exhaustive(
    scene: _Scene, config: PlannerConfig, start: float, prepared: float
) -> GraspPlan:
    """The sliding-window baseline in the style of Jiang et al. and Lenz et
    al.: every rectangle of :func:`_exhaustive_rectangles` is judged by the
    same rules and S(R); the best feasible one wins. Not the paper's method:
    it measures what the shape approximation saves."""
    rectangles = _exhaustive_rectangles(scene, config)
    judged: list[Candidate] = []
    for first in range(0, len(rectangles), _EXHAUSTIVE_BATCH):
        chunk = rectangles[first:first + _EXHAUSTIVE_BATCH]
        rngs = [np.random.default_rng([config.seed, 0, first + i]) for i in range(len(chunk))]
        judged += _judge(0, chunk, scene, config, rngs, first_component=first)
    scored = time.perf_counter()
    feasible = [c for c in judged if c.feasible]
    best = max(feasible, key=lambda c: c.quality or 0.0) if feasible else None
    grasp = None
    if best is not None:
        grasp = scene.grasp(best, config)
        reason = (f"exhaustive search: best of {len(feasible)} feasible rectangles "
                  f"(of {len(judged)}) has S(R) = {best.quality:.3f}")
    else:
        reason = f"exhaustive search: none of {len(judged)} rectangles is feasible"
    # Keep the plan small: the best few and a count, not every rectangle.
    kept = sorted(feasible, key=lambda c: -(c.quality or 0.0))[:20]
    end = time.perf_counter()
    return GraspPlan(
        found=best is not None, k=0, grasp=grasp, candidates=kept, fits=[],
        support_plane=scene.plane, n_points=int(scene.points_px.shape[0]), reason=reason,
        timing_ms={"prepare": (prepared - start) * 1e3, "fit": 0.0,
                   "score": (scored - prepared) * 1e3, "total": (end - start) * 1e3,
                   "rectangles": float(len(judged))},
    )


def plan_grasp(
    mask: np.ndarray,
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    gripper: GripperSpec | None = None,
    config: PlannerConfig | None = None,
) -> GraspPlan:
    """Plans a parallel-jaw grasp on a segmented object.

    Parameters
    ----------
    mask : (H, W) bool object mask (from :func:`fgm_drake.segment`).
    depth : (H, W) float depth image [m]; 0, NaN or inf where invalid.
    intrinsics : the camera that took ``depth``.
    gripper : opening, finger thickness, grasp depth [m].
    config : planner parameters; the defaults are the paper's.

    Returns
    -------
    A :class:`GraspPlan`. ``found`` is False, with every candidate's reason,
    when no K up to ``config.k_max`` gives a feasible rectangle.

    Raises
    ------
    ValueError
        For inputs of the wrong type or shape, an empty mask, or no valid
        depth on the object.
    """
    start = time.perf_counter()
    gripper = gripper or GripperSpec()
    config = config or PlannerConfig()
    mask = as_mask(mask)
    depth = as_depth(depth, "depth")
    require_same_shape({"mask": mask, "depth": depth})
    intrinsics.check_image_shape(mask.shape, "mask")
    n_object = int(np.count_nonzero(mask))
    if n_object < config.min_object_area_px:
        raise ValueError(
            f"the mask has {n_object} object pixels, fewer than min_object_area_px = "
            f"{config.min_object_area_px}; segmentation found no object (check the background "
            "images and thresholds)"
        )
    rng = np.random.default_rng(config.seed)
    scene = _Scene(mask, depth, intrinsics, gripper, config, rng)
    points = scene.points_px
    prepared = time.perf_counter()
    if config.search == "exhaustive":
        return _plan_exhaustive(scene, config, start, prepared)

    candidates: list[Candidate] = []
    fits: list[MixtureFit] = []
    fit_s = score_s = 0.0
    best: Candidate | None = None
    previous: MixtureFit | None = None
    k = config.k_min
    for k in range(config.k_min, config.k_max + 1):
        tick = time.perf_counter()
        fit = _fit(points, k, config, previous)
        fits.append(fit)
        previous = fit
        tock = time.perf_counter()
        fit_s += tock - tick
        rects = [
            rectangle_from_gaussian(
                fit.means[i], fit.covariances[i], config.width_scale, config.height_ratio
            )
            for i in range(k)
        ]
        judged = _judge(k, rects, scene, config,
                        [np.random.default_rng([config.seed, k, i]) for i in range(k)])
        candidates.extend(judged)
        score_s += time.perf_counter() - tock
        feasible = [c for c in judged if c.feasible]
        if feasible:
            best = max(feasible, key=lambda c: c.quality or 0.0)
            break

    if best is None:
        grasp = None
        reason = (
            f"no feasible grasp for K = {config.k_min}..{config.k_max}: "
            + "; ".join(f"K={c.k}#{c.component}: {c.rejected}" for c in candidates)
        )
        logger.info(reason)
    else:
        grasp = scene.grasp(best, config)
        reason = f"feasible grasp at K = {k} with S(R) = {best.quality:.3f}"
    end = time.perf_counter()
    timing = {
        "prepare": (prepared - start) * 1e3,
        "fit": fit_s * 1e3,
        "score": score_s * 1e3,
        "total": (end - start) * 1e3,
    }
    return GraspPlan(
        found=best is not None,
        k=k,
        grasp=grasp,
        candidates=candidates,
        fits=fits,
        support_plane=scene.plane,
        n_points=int(points.shape[0]),
        reason=reason,
        timing_ms=timing,
    )
