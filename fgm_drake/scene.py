"""The measurements every candidate of one plan shares (paper Sect. 4.3).

:class:`ObjectScene` turns an object mask and its depth into what the
grasp search judges rectangles on: the shape points for the mixture, the
object's 3-D points and their heights above the support plane fitted
around the mask, and the smoothed mask window for the contact normals.
It then measures rectangles on them, in batches: heights (top and
fingertips), widths in metres, the fingers' overlap with the object, the
opening to command and the gripper pose ``X_CG``.

Everything is computed once per plan on a crop around the mask, and only
read after that: measuring rectangles changes nothing the next measure
reads (the scene keeps only indexes of its own points, sorted or in a grid,
made when first needed). The verdicts on rectangles are
``fgm_drake/judge.py``'s; the widths tried beyond a rectangle's own are
``fgm_drake/opening.py``'s. ``ObjectScene.from_mask`` is the public seam,
mask in, points out, that :func:`fgm_drake.plan_grasp`, tests and
benchmarks share.
"""

from __future__ import annotations

import math
import sys
from typing import NamedTuple

import cv2
import numpy as np

from fgm_drake import kernels
from fgm_drake._seeded import fresh_rng
from fgm_drake._validation import as_depth, as_mask, require_same_shape, require_some_valid_depth
from fgm_drake.camera import CameraIntrinsics, back_project_pixels, valid_depth
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.geometry import (
    MIN_PLANE_POINTS,
    SupportPlane,
    accepted_support,
    fallback_support,
    support_plane_and_heights,
)
from fgm_drake.grasp_plan import Candidate, Grasp
from fgm_drake.opening import OPENING_STEPS, opening_extras
from fgm_drake.quality import (
    MaskWindow,
    batch_finger_strips,
    batch_quality,
    count_points_above_in_quads,
    finger_overlap_px,
    finger_strips_area,
)
from fgm_drake.rectangle import GraspRectangle, RectangleBatch, normalize_axis_angle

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
HIDDEN_STEP_M = 0.003
# width_rule="grip": the pads stand this far outside what they close on [m].
GRIP_CLEARANCE_M = 0.005
# ... and the band they close on reaches this far beyond the pad's half
# width on either side, for pose error [m].
_GRIP_BAND_MARGIN_M = 0.005
# A gap along the closing line splits the grip where a finger fits into it
# with this much room on either side [m].
_GAP_ROOM_M = 0.002
# A part of the grip needs this many object points (fewer: depth noise).
_MIN_GRIP_POINTS = 3
# The palm meets the object where more than this many of its points stand
# higher than the fingers reach (flying pixels stay below it).
_PALM_POINTS = 3
# The object's top, for its top layer: this quantile of its heights (a
# speck of depth noise above it does not count).
_TOP_QUANTILE = 0.98
# No pixel is excluded from the ring (the compiled pass's empty exclusion).
_NOWHERE = np.zeros((0, 0), np.uint8)
# No grid yet (the compiled finger test's grid of points, not made).
_NO_GRID = (np.zeros(1, np.int64), np.zeros((0, 2)), np.zeros(0), 0.0, 0.0, 1, 0.0, 0.0, 1)


def _mask_pixels(mask: np.ndarray) -> np.ndarray:
    """The object pixels (M, 2) int32 ``(u, v)`` [px] of a bool mask, row
    after row (np.nonzero's order), in one pass over the image."""
    found = cv2.findNonZero(mask.view(np.uint8))
    return np.empty((0, 2), np.int32) if found is None else found.reshape(-1, 2)


def _as_words(mask: np.ndarray) -> np.ndarray | None:
    """A bool mask (H, W) as its bytes eight at a time, (H, W / 8) uint64
    (``_compiled.mask_extent``), or None where it cannot be viewed so (a
    width not a multiple of 8, a strided view, a big-endian machine)."""
    if mask.shape[1] % 8 or not mask.flags.c_contiguous or sys.byteorder != "little":
        return None
    return mask.view(np.uint64)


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
    # The chessboard distance to the mask: within r of it is the mask
    # dilated by a (2 r + 1)-square, so the ring is one transform.
    distance = cv2.distanceTransform(np.logical_not(mask).view(np.uint8), cv2.DIST_C, 3)
    ring = distance > _RING_INNER_PX
    ring &= distance <= _RING_OUTER_PX
    ring &= valid
    # Its pixels (u, v) in the crop, in np.nonzero's row-major order.
    px = _mask_pixels(ring).astype(np.int64)
    if px.shape[0] > _MAX_RING_POINTS:
        px = np.take(px, rng.choice(px.shape[0], _MAX_RING_POINTS, replace=False), axis=0)
    depth_m = depth[px[:, 1], px[:, 0]]
    px += origin_px
    return back_project_pixels(px.astype(float), depth_m, intrinsics)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors, without its per-call overhead."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two orthonormal axes (3, 2) spanning the plane with this normal."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _cross(normal, helper)
    e1 /= math.sqrt(float(e1 @ e1))  # np.linalg.norm's sum of squares
    basis = np.empty((3, 2))
    basis[:, 0] = e1
    basis[:, 1] = _cross(normal, e1)
    return basis


def _subsample(count: int, limit: int, rng: np.random.Generator) -> np.ndarray | slice:
    """Indices of at most ``limit`` of ``count`` items, chosen without
    replacement (``rng.choice``, on both kernel paths: the draws are numpy's)."""
    if count <= limit:
        return slice(None)
    return rng.choice(count, limit, replace=False)


class Measures(NamedTuple):
    """What :meth:`ObjectScene.measure` gives rectangles (R,): the heights
    of their top surfaces and fingertips above the support [m], their
    widths [m], the object's pixels under their finger strips and the
    strips' area [px] (0 and 0 for those wider than the gripper), and the
    opening each would command [m] (NaN where not measured: the wider ones,
    and every one with ``finger_check="pixels"``)."""

    top_m: np.ndarray
    fingertips_m: np.ndarray
    width_m: np.ndarray
    overlap_px: np.ndarray
    strip_area_px: np.ndarray
    opening_m: np.ndarray


class ObjectScene:
    """What every candidate of one plan shares: the mask window with its
    normals, the shape points, the object's 3-D heights and the support
    plane. Everything is computed on a crop around the mask.

    Attributes
    ----------
    points_px : (P, 2) shape points for the mixture, ``(u, v)`` [px]: the
        mask's pixels, at most ``config.max_points`` of them.
    object_uv : (N, 2) object pixels with valid depth, ``(u, v)`` [px].
    object_heights : (N,) their heights above the support plane [m].
    object_depths_m : (N,) their depths [m].
    plane : the support plane, camera frame.
    plane_basis : (3, 2) two orthonormal axes spanning the plane.
    window : the smoothed mask around the object, for contact normals.

    Build it with :meth:`from_mask`, which checks its inputs; the
    constructor takes them checked, with the random generator that picks
    the subsamples.
    """

    @classmethod
    def from_mask(
        cls,
        mask: np.ndarray,
        depth: np.ndarray,
        intrinsics: CameraIntrinsics,
        gripper: GripperSpec | None = None,
        config: PlannerConfig | None = None,
        obstacles: np.ndarray | None = None,
        support: SupportPlane | None = None,
    ) -> ObjectScene:
        """The scene of one object, as :func:`fgm_drake.plan_grasp` measures it
        from the same arguments (mask (H, W) bool, depth (H, W) [m], and
        ``obstacles`` (H, W) bool, the pixels of other objects), with the
        subsamples drawn from ``config.seed``. ``support``, when given, is
        the support plane to measure heights from (the whole object's, for
        its top layer) instead of the one fitted around the mask.

        Raises ValueError, as ``plan_grasp`` does, for inputs of the wrong
        type or shape, a mask under ``config.min_object_area_px`` pixels, or
        no valid depth on it.
        """
        gripper = gripper or GripperSpec()
        config = config or PlannerConfig()
        mask = as_mask(mask)
        depth = as_depth(depth, "depth")
        require_same_shape({"mask": mask, "depth": depth})
        intrinsics.check_image_shape(mask.shape, "mask")
        compiled = kernels.compiled()
        words = _as_words(mask) if compiled is not None else None
        if words is not None:
            # The count and the bounding box in one pass, not the pixels' list.
            n_object, *box = compiled.mask_extent(words)
            mask_px = None
        else:
            mask_px, box = _mask_pixels(mask), None
            n_object = mask_px.shape[0]
        if n_object < config.min_object_area_px:
            raise ValueError(
                f"the mask has {n_object} object pixels, fewer than min_object_area_px = "
                f"{config.min_object_area_px}; segmentation found no object (check the "
                "background images and thresholds)"
            )
        if obstacles is not None:
            obstacles = as_mask(obstacles, "obstacles")
            require_same_shape({"mask": mask, "obstacles": obstacles})
        return cls(mask, depth, intrinsics, gripper, config, fresh_rng(config.seed),
                   obstacles, mask_px, box, support)

    def __init__(
        self,
        mask: np.ndarray,
        depth: np.ndarray,
        intrinsics: CameraIntrinsics,
        gripper: GripperSpec,
        config: PlannerConfig,
        rng: np.random.Generator,
        obstacles: np.ndarray | None = None,
        mask_px: np.ndarray | None = None,
        box: tuple[int, int, int, int] | None = None,
        support: SupportPlane | None = None,
    ) -> None:
        self.intrinsics = intrinsics
        self.gripper = gripper
        compiled = kernels.compiled()
        # The mask's pixels (M, 2) (u, v) in row-major order, unless given
        # (the numba path reads them off the crop instead).
        if mask_px is None and (compiled is None or box is None):
            mask_px = _mask_pixels(mask)
        # The mask's bounding box: columns u_min.., rows v_min.. [px].
        u_min, v_min, box_w, box_h = cv2.boundingRect(mask_px) if box is None else box
        margin = max(_RING_OUTER_PX, int(math.ceil(3 * config.normal_smoothing_px)) + 2)
        v0, v1 = max(v_min - margin, 0), min(v_min + box_h + margin, mask.shape[0])
        u0, u1 = max(u_min - margin, 0), min(u_min + box_w + margin, mask.shape[1])
        origin = (int(u0), int(v0))
        mask_c = np.ascontiguousarray(mask[v0:v1, u0:u1])
        depth_c = depth[v0:v1, u0:u1]
        # The ring for the support is fitted on the table around the object,
        # not on its neighbours: a neighbour in the ring tilts the plane, and
        # the approach with it (a finger met the table 2 cm from a flashlight
        # with a stapler and a clip beside it, clutter scene 016).
        near_obstacle = None
        if obstacles is not None:
            near_obstacle = cv2.dilate(
                np.ascontiguousarray(obstacles[v0:v1, u0:u1]).view(np.uint8),
                np.ones((2 * _RING_INNER_PX + 1,) * 2, np.uint8))
        self._by_height: np.ndarray | None = None
        self._sorted: tuple[np.ndarray, np.ndarray] | None = None
        set_up = self._set_up_compiled if compiled is not None else self._set_up_numpy
        object_points, n_with_depth, n_kept = set_up(
            mask_px, mask_c, depth, depth_c, origin, near_obstacle, config, rng)
        if support is not None:
            # Heights from the plane given, and everything measured on them.
            self.plane = support
            self.object_heights = support.height(object_points)
            self._by_height = np.argsort(self.object_heights)
            self._in_plane(object_points, config)
        self.object_points_C = object_points
        self.object_depths_m = object_points[:, 2]
        if obstacles is not None:
            # Other objects within the fingers' reach are occupied too, and
            # so is the space hidden behind them.
            near = self._obstacle_points(obstacles, depth, (u0, v0, u1, v1), intrinsics, rng)
            near_heights = self.plane.height(near)
            in_plane = [self._finger_points, near @ self.plane_basis]
            heights = [self._finger_heights, near_heights]
            if config.finger_check == "hidden":
                hidden_in_plane, hidden_heights = self.hidden_points(near, near_heights)
                in_plane.append(hidden_in_plane)
                heights.append(hidden_heights)
            self._finger_points = np.ascontiguousarray(np.vstack(in_plane))
            self._finger_heights = np.concatenate(heights)
        # The numpy path sorts them along the plane's first axis for its
        # searches, and then by the second, for the strips that span less
        # of it; the numba path puts them in a grid instead. All when first
        # needed (_sorted_by_x, _points_by_y, _finger_grid).
        self._by_x: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._by_y: tuple[np.ndarray, np.ndarray] | None = None
        self._grid: tuple | None = None
        self.pixels_per_point = n_with_depth / n_kept
        self.window = MaskWindow.from_crop(mask_c, origin, config.normal_smoothing_px)

    def _set_up_numpy(self, mask_px: np.ndarray, mask_c: np.ndarray, depth: np.ndarray,
                      depth_c: np.ndarray, origin: tuple[int, int],
                      near_obstacle: np.ndarray | None, config: PlannerConfig,
                      rng: np.random.Generator) -> tuple[np.ndarray, int, int]:
        """The scene's points, support plane and heights in numpy (the
        reference of :meth:`_set_up_compiled`), from the mask's pixels
        ``mask_px`` (M, 2) and its crop ``mask_c`` (h, w) with ``depth_c``,
        whose top-left pixel is ``origin``, ``near_obstacle`` (h, w) uint8
        or None where no ring pixel may be. Returns the object's points
        (n, 3) [m], how many mask pixels have valid depth, and n."""
        intrinsics = self.intrinsics
        valid_c = valid_depth(depth_c)
        # The mask's pixels and their depths (np.nonzero's row-major order),
        # read through flat indices (numpy's fast one-index path).
        mask_uv = mask_px.astype(np.int64)
        flat = mask_uv[:, 1] * depth.shape[1]
        flat += mask_uv[:, 0]
        mask_depth = (depth.reshape(-1)[flat] if depth.flags.c_contiguous
                      else depth[mask_uv[:, 1], mask_uv[:, 0]])
        # The mask's pixels with valid depth, in the same order.
        with_depth = valid_depth(mask_depth)
        n_with_depth = int(np.count_nonzero(with_depth))
        if n_with_depth == 0:
            self._no_depth(depth)
        # Shape points for the mixture: every mask pixel, subsampled.
        mask_uv = mask_uv.astype(float)
        pick = _subsample(mask_uv.shape[0], config.max_points, rng)
        self.points_px = mask_uv if isinstance(pick, slice) else np.take(mask_uv, pick, axis=0)
        # Object points with depth, for heights above the support.
        obj_index = np.flatnonzero(with_depth)
        pick = _subsample(obj_index.size, _MAX_OBJECT_POINTS, rng)
        obj_index = obj_index[pick]
        self.object_uv = np.take(mask_uv, obj_index, axis=0)
        object_points = back_project_pixels(self.object_uv, mask_depth[obj_index], intrinsics)
        ring_valid = valid_c if near_obstacle is None else valid_c & (near_obstacle == 0)
        self.plane, self.object_heights, by_height = support_plane_and_heights(
            _ring_points(mask_c, ring_valid, depth_c, origin, intrinsics, rng), object_points
        )
        self._by_height = by_height
        self._in_plane(object_points, config)
        return object_points, n_with_depth, obj_index.size

    def _in_plane(self, object_points: np.ndarray, config: PlannerConfig) -> None:
        """The plane's axes, the object's points (n, 3) [m] in them, their
        centroid and the finger test's points, on the support plane and
        heights already set (``_compiled.scene_in_plane`` on the numba path)."""
        compiled = kernels.compiled()
        if compiled is not None:
            (self.plane_basis, self.object_in_plane, self.centroid_in_plane,
             self._finger_points, self._finger_heights) = compiled.scene_in_plane(
                object_points, self.object_heights, self.plane.normal_C,
                config.finger_check == "hidden", HIDDEN_STEP_M)
            return
        # Object points in the support plane (for the 3-D finger test).
        self.plane_basis = _plane_basis(self.plane.normal_C)
        self.object_in_plane = object_points @ self.plane_basis
        # The visible surface's centroid in the plane: each pixel covers an
        # area growing with its depth squared, so far parts are not underweighted.
        area = object_points[:, 2] ** 2
        self.centroid_in_plane = (area @ self.object_in_plane) / area.sum()
        # What the finger test counts (with finger_check="hidden" also the
        # space hidden behind the points).
        in_plane, heights = self.object_in_plane, self.object_heights
        if config.finger_check == "hidden":
            hidden_in_plane, hidden_heights = self.hidden_points(object_points)
            in_plane = np.vstack([in_plane, hidden_in_plane])
            heights = np.concatenate([heights, hidden_heights])
        self._finger_points = np.ascontiguousarray(in_plane)
        self._finger_heights = heights

    def _set_up_compiled(self, mask_px: np.ndarray | None, mask_c: np.ndarray, depth: np.ndarray,
                         depth_c: np.ndarray, origin: tuple[int, int],
                         near_obstacle: np.ndarray | None, config: PlannerConfig,
                         rng: np.random.Generator) -> tuple[np.ndarray, int, int]:
        """:meth:`_set_up_numpy` in two compiled calls around numpy's draws:
        the pass over the crop (``_compiled.scene_pixels``; the mask's
        pixels are read off the crop, ``mask_px`` is not needed), the
        subsamples drawn from ``rng`` by numpy as :meth:`_set_up_numpy`
        draws them (the same indices, in the same order), then the points,
        the plane and its coordinates (``_compiled.scene_from_pixels``), and
        a third call for the plane's coordinates when the fitted plane is
        rejected."""
        compiled = kernels.compiled()
        intrinsics = self.intrinsics
        hidden = config.finger_check == "hidden"
        mask_uv, mask_depth, with_depth, ring_uv, ring_depth = compiled.scene_pixels(
            mask_c, np.ascontiguousarray(depth_c, dtype=np.float64),
            _NOWHERE if near_obstacle is None else near_obstacle, origin[0], origin[1],
            _RING_INNER_PX, _RING_OUTER_PX)
        n_with_depth = with_depth.shape[0]
        if n_with_depth == 0:
            self._no_depth(depth)
        # The shape points, the object points with depth, the ring: drawn in
        # the numpy path's order.
        pick = _subsample(mask_uv.shape[0], config.max_points, rng)
        self.points_px = mask_uv if isinstance(pick, slice) else np.take(mask_uv, pick, axis=0)
        pick = _subsample(n_with_depth, _MAX_OBJECT_POINTS, rng)
        object_index = with_depth if isinstance(pick, slice) else with_depth[pick]
        pick = _subsample(ring_uv.shape[0], _MAX_RING_POINTS, rng)
        ring_index = np.arange(ring_uv.shape[0]) if isinstance(pick, slice) else pick
        (self.object_uv, object_points, normal, offset, fitted, median_height, heights,
         *in_plane) = compiled.scene_from_pixels(
            mask_uv, mask_depth, object_index, ring_uv, ring_depth, ring_index,
            float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
            float(intrinsics.cy), MIN_PLANE_POINTS, hidden, HIDDEN_STEP_M)
        plane = accepted_support(normal, offset, median_height) if fitted else None
        if plane is None:
            plane, heights, _ = fallback_support(object_points)
            in_plane = compiled.scene_in_plane(object_points, heights, plane.normal_C, hidden,
                                               HIDDEN_STEP_M)
        self.plane, self.object_heights = plane, heights
        (self.plane_basis, self.object_in_plane, self.centroid_in_plane, self._finger_points,
         self._finger_heights) = in_plane
        return object_points, n_with_depth, self.object_uv.shape[0]

    @staticmethod
    def _no_depth(depth: np.ndarray) -> None:
        """Raises ValueError: the mask covers no pixel with valid depth."""
        require_some_valid_depth(depth, "depth")
        raise ValueError(
            "the mask covers no pixel with valid depth, so the grasp cannot be placed "
            "in 3-D; check that the mask and the depth image are registered"
        )

    def _obstacle_points(self, obstacles: np.ndarray, depth: np.ndarray,
                         crop: tuple[int, int, int, int], intrinsics: CameraIntrinsics,
                         rng: np.random.Generator) -> np.ndarray:
        """Camera-frame points (N, 3) [m] of the ``obstacles`` pixels with
        valid depth near the object: in its crop ``(u0, v0, u1, v1)`` [px]
        widened by the gripper's opening, at most ``_MAX_OBJECT_POINTS``."""
        u0, v0, u1, v1 = crop
        z = float(np.median(self.object_depths_m))
        reach = int(math.ceil(self.gripper.max_opening_m * max(intrinsics.fx, intrinsics.fy) / z))
        v0, v1 = max(v0 - reach, 0), min(v1 + reach, obstacles.shape[0])
        u0, u1 = max(u0 - reach, 0), min(u1 + reach, obstacles.shape[1])
        found = _mask_pixels(obstacles[v0:v1, u0:u1] & valid_depth(depth[v0:v1, u0:u1]))
        rows, cols = found[:, 1], found[:, 0]
        pick = _subsample(rows.size, _MAX_OBJECT_POINTS, rng)
        rows, cols = rows[pick] + v0, cols[pick] + u0
        uv = np.stack([cols, rows], axis=1).astype(float)
        return back_project_pixels(uv, depth[rows, cols], intrinsics).reshape(-1, 3)

    def hidden_points(self, object_points: np.ndarray,
                      heights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Samples of the space the camera cannot see: behind each visible
        point ``p_C`` (N, 3) [m] (the object's, whose ``heights`` (N,) [m]
        above the support are the object's by default), its camera ray goes
        on down to the support, and whatever lies there may be object.
        Returns the samples in the plane (M, 2) [m] and their heights (M,)
        [m], every ``HIDDEN_STEP_M`` of height below each point."""
        heights = self.object_heights if heights is None else heights
        compiled = kernels.compiled()
        if compiled is not None:
            return compiled.hidden_points(np.ascontiguousarray(object_points, dtype=float),
                                          np.ascontiguousarray(heights, dtype=float),
                                          self.plane.normal_C, self.plane_basis, HIDDEN_STEP_M)
        # How fast the height falls per unit of ray parameter t, at p (1 + t).
        fall = -(object_points @ self.plane.normal_C)
        steps = np.floor(np.maximum(heights, 0.0) / HIDDEN_STEP_M).astype(int)
        keep = (fall > 1e-9) & (steps > 0)
        point, k = np.nonzero(np.arange(1, max(int(steps.max(initial=0)), 1) + 1)[None]
                              <= np.where(keep, steps, 0)[:, None])
        k = k + 1
        sample_heights = heights[point] - k * HIDDEN_STEP_M
        t = k * HIDDEN_STEP_M / fall[point]
        samples = object_points[point] * (1.0 + t)[:, None]
        return samples @ self.plane_basis, sample_heights

    def heights(self, rects: RectangleBatch) -> tuple[np.ndarray, np.ndarray]:
        """``(top, fingertips)`` (R,) above the support plane [m] per rectangle.

        ``top`` is the object's median height inside the rectangle (all of
        the object when none lies inside): the silhouette seen by the camera
        is that surface, so pixels map into 3-D there. The fingertips go the
        grasp depth below it, never closer than the clearance to the support.
        The compiled path selects each median from the heights inside; the
        numpy path sorts the points by height once per plan and reads each
        median off at its rank among the points inside.
        """
        compiled = kernels.compiled()
        if compiled is not None:
            medians = compiled.median_heights(self.object_uv, self.object_heights,
                                              rects.centers_px, rects.cos, rects.sin,
                                              rects.widths_px, rects.heights_px)
        else:
            medians = self._median_heights(rects)
        top = np.maximum(medians, 0.0)
        fingertips = np.maximum(top - self.gripper.grasp_depth_m, self.gripper.min_clearance_m)
        return top, fingertips

    @property
    def _heights_sorted(self) -> np.ndarray:
        """The object points' heights (M,) [m] in height order."""
        return self._by_height_sorted()[0]

    @property
    def _uv_by_height(self) -> np.ndarray:
        """The object points' pixels (M, 2) [px] in height order."""
        return self._by_height_sorted()[1]

    def _by_height_sorted(self) -> tuple[np.ndarray, np.ndarray]:
        """The heights and pixels in height order, made on first use: in the
        order the numpy set-up sorted for the support plane's median, or
        (the compiled set-up sorts nothing) ``np.argsort``'s."""
        if self._sorted is None:
            order = np.argsort(self.object_heights) if self._by_height is None else self._by_height
            self._sorted = self.object_heights[order], np.take(self.object_uv, order, axis=0)
        return self._sorted

    def _median_heights(self, rects: RectangleBatch) -> np.ndarray:
        """The median height (R,) [m] of the object points inside each
        rectangle (all points where none is inside), in numpy (the twin of
        ``_compiled.median_heights``)."""
        s, t = rects.to_local(self._uv_by_height)
        np.abs(s, out=s)
        np.abs(t, out=t)
        inside = s <= (rects.widths_px / 2)[:, None]
        inside &= t <= (rects.heights_px / 2)[:, None]
        count = np.count_nonzero(inside, axis=1)
        n_points = inside.shape[1]
        if not count.all():
            inside[count == 0] = True
            count[count == 0] = n_points
        # The points inside, rectangle after rectangle, each in height order:
        # the median's ranks are read off at each rectangle's offset.
        inside_at = np.flatnonzero(inside)
        first = np.cumsum(count)
        first -= count
        row_start = np.arange(0, len(rects) * n_points, n_points)
        lower = inside_at[first + (count - 1) // 2] - row_start
        upper = inside_at[first + count // 2] - row_start
        return (self._heights_sorted[lower] + self._heights_sorted[upper]) / 2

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
        (:meth:`hidden_points`). Thicknesses, tops and fingertips are (R,)
        [px, m, m].
        """
        if method == "pixels":
            counted = [finger_overlap_px(rects.rectangle(i), self.window,
                                         float(finger_thickness_px[i]))
                       for i in range(len(rects))]
            return (np.array([c[0] for c in counted], dtype=np.int64),
                    np.array([c[1] for c in counted], dtype=np.int64))
        compiled = kernels.compiled()
        if compiled is not None:
            # The strips and their corners on the plane in one compiled loop.
            strip_area = finger_strips_area(rects, finger_thickness_px)
            intrinsics = self.intrinsics
            corners = compiled.finger_strip_corners(
                rects.centers_px, rects.cos, rects.sin, rects.widths_px, rects.heights_px,
                np.ascontiguousarray(finger_thickness_px, dtype=float),
                np.ascontiguousarray(top_m, dtype=float),
                self.plane.normal_C, float(self.plane.offset_m), self.plane_basis,
                float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
                float(intrinsics.cy))
        else:
            strips, strip_area = batch_finger_strips(rects, finger_thickness_px)  # (R, 2, 4, 2)
            corners = self.plane.intersect(strips.reshape(-1, 2), np.repeat(top_m, 8),
                                           self.intrinsics) @ self.plane_basis
        area = np.rint(strip_area).astype(np.int64)
        # Both strips of a rectangle count the points above its fingertips.
        floor = np.repeat(fingertips_m - _FINGER_HEIGHT_MARGIN_M, 2)
        if compiled is not None:
            hits = count_points_above_in_quads(self._finger_points, corners.reshape(-1, 4, 2),
                                               self._finger_heights, floor,
                                               grid=self._finger_grid())
        else:
            points, heights, xs = self._sorted_by_x()
            hits = count_points_above_in_quads(points, corners.reshape(-1, 4, 2), heights,
                                               floor, xs, self._points_by_y)
        hits = hits.reshape(-1, 2).sum(axis=1)
        return np.rint(hits * self.pixels_per_point).astype(np.int64), area

    def _sorted_by_x(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The finger test's points (M, 2) sorted along the plane's first
        axis, their heights (M,) and that axis (M,), contiguous (kept)."""
        if self._by_x is None:
            by_x = np.argsort(self._finger_points[:, 0])
            points = np.take(self._finger_points, by_x, axis=0)
            self._by_x = points, self._finger_heights[by_x], np.ascontiguousarray(points[:, 0])
        return self._by_x

    def _points_by_y(self) -> tuple[np.ndarray, np.ndarray]:
        """The order (M,) that sorts the finger test's points (as
        :meth:`_sorted_by_x` sorts them) along the plane's second axis, and
        their coordinates so sorted (kept)."""
        if self._by_y is None:
            y = self._sorted_by_x()[0][:, 1]
            order = np.argsort(y)
            self._by_y = order, y[order]
        return self._by_y

    def _finger_grid(self) -> tuple:
        """The finger test's points in a grid (``_compiled.grid_points``,
        the numba path's stand-in for the sorts; kept)."""
        if self._grid is None:
            self._grid = kernels.compiled().grid_points(self._finger_points,
                                                        self._finger_heights)
        return self._grid

    def _plane_lines(self, rects: RectangleBatch, top_m: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each rectangle's centre (R, 2) [m] in the support plane's axes, in
        the plane ``top_m`` (R,) [m] above the support, with its closing
        axis (R, 2) there (unit) and the metres per pixel (R,) along it."""
        n = len(rects)
        axis = np.stack([rects.cos, rects.sin], axis=1)
        uv = np.concatenate([rects.centers_px, rects.centers_px + axis])
        q = self.plane.intersect(uv, np.concatenate([top_m, top_m]),
                                 self.intrinsics) @ self.plane_basis
        along = q[n:] - q[:n]
        m_per_px = np.linalg.norm(along, axis=1)
        return q[:n], along / m_per_px[:, None], m_per_px

    def _plane_to_image(self, q: np.ndarray, height_m: float) -> np.ndarray:
        """Pixels (N, 2) of points ``q`` (N, 2) [m] in the plane's axes, at
        ``height_m`` [m] above the support."""
        normal = self.plane.normal_C
        p_C = q @ self.plane_basis.T + (height_m - self.plane.offset_m) * normal
        return self.intrinsics.project(p_C)

    def grip_rectangles(self, rects: list[GraspRectangle], config: PlannerConfig
                        ) -> list[tuple[int, GraspRectangle]]:
        """``width_rule="grip"``: each rectangle refitted to what the pads
        would close on. Along its closing line (in the plane of its top,
        :meth:`heights`), within the pads' band (``GripperSpec.pad_width_m``
        and a margin), the object's visible points above its fingertips,
        up to the gripper's opening from its centre, fall into parts
        separated by gaps a finger fits into (a cup's wall and its inside,
        a U's arms). The parts the rectangle covers give the refitted
        rectangle: their span, ``GRIP_CLEARANCE_M`` beyond it on either
        side, and, when they are several, each part on its own too (one
        finger in the gap), with the pads' band as their height. A
        rectangle over no part is kept as it is. Returns ``(index of the
        source rectangle, rectangle)`` pairs, in the sources' order."""
        if not rects:
            return []
        gripper = self.gripper
        batch = RectangleBatch.of(rects)
        top, fingertips = self.heights(batch)
        centres, axes, m_per_px = self._plane_lines(batch, top)
        band_m = gripper.pad_width_m / 2 + _GRIP_BAND_MARGIN_M
        gap_m = gripper.finger_thickness_m + 2 * _GAP_ROOM_M
        points, heights = self.object_in_plane, self.object_heights
        out: list[tuple[int, GraspRectangle]] = []
        for i, rect in enumerate(rects):
            s, t = _line_coordinates(points, centres[i], axes[i])
            near = ((np.abs(t) <= band_m) & (heights > fingertips[i])
                    & (np.abs(s) <= gripper.max_opening_m))
            parts = _parts(np.sort(s[near]), gap_m)
            half = rect.width_px * m_per_px[i] / 2
            covered = [(lo, hi) for lo, hi in parts if hi >= -half and lo <= half]
            if not covered:
                out.append((i, rect))
                continue
            span = (covered[0][0], covered[-1][1])
            pieces = [span] + (covered if len(covered) > 1 else [])
            for j, (lo, hi) in enumerate(pieces):
                ends = centres[i] + np.outer([lo - GRIP_CLEARANCE_M, hi + GRIP_CLEARANCE_M],
                                             axes[i])
                uv = self._plane_to_image(ends, float(top[i]))
                delta = uv[1] - uv[0]
                width_px = float(math.hypot(delta[0], delta[1]))
                height_px = rect.height_px
                if j > 0:
                    height_px = min(height_px, 2 * band_m / m_per_px[i])
                centre = (uv[0] + uv[1]) / 2
                out.append((i, GraspRectangle(
                    (float(centre[0]), float(centre[1])),
                    normalize_axis_angle(math.atan2(delta[1], delta[0])), width_px,
                    float(height_px))))
        return out

    def held_heights(self, rects: RectangleBatch, top_m: np.ndarray,
                     fingertips_m: np.ndarray) -> np.ndarray:
        """How much of the object's side the pads of each rectangle's grasp
        would hold (R,) [m]: the median height of the object's visible points
        in the pads' band along its closing line (``GripperSpec.pad_width_m``
        and a margin, within the rectangle's width; in the plane of its top
        ``top_m`` (R,) [m]) above its fingertips ``fingertips_m`` (R,) [m];
        0 where no point lies in the band. The rectangle's own median height
        (:meth:`heights`) mixes what lies beside the line: a spatula's
        handle beside the 3 mm neck the pads close on."""
        centres, axes, m_per_px = self._plane_lines(rects, top_m)
        band_m = self.gripper.pad_width_m / 2 + _GRIP_BAND_MARGIN_M
        points, heights = self.object_in_plane, self.object_heights
        held = np.zeros(len(rects))
        for i in range(len(rects)):
            s, t = _line_coordinates(points, centres[i], axes[i])
            near = (np.abs(t) <= band_m) & (np.abs(s) <= rects.widths_px[i] * m_per_px[i] / 2)
            if near.any():
                held[i] = max(float(np.median(heights[near])) - float(fingertips_m[i]), 0.0)
        return held

    def palm_hits(self, rects: RectangleBatch, top_m: np.ndarray,
                  fingertips_m: np.ndarray) -> np.ndarray:
        """``palm_check``: whether the palm of each rectangle's grasp (R,)
        would meet the object: more than a few of the finger test's points
        (the object's, its neighbours', and with ``finger_check="hidden"``
        the space behind them) under the palm's footprint stand higher than
        ``GripperSpec.finger_length_m`` above the fingertips ``fingertips_m``
        (R,) [m]. The footprint is centred on the rectangle's centre in the
        plane of its top ``top_m`` (R,) [m], its length along the closing
        axis."""
        gripper = self.gripper
        centres, axes, _ = self._plane_lines(rects, top_m)
        across = np.stack([-axes[:, 1], axes[:, 0]], axis=1)
        s = gripper.palm_length_m / 2 * np.array([-1.0, 1.0, 1.0, -1.0])
        t = gripper.palm_width_m / 2 * np.array([-1.0, -1.0, 1.0, 1.0])
        corners = (centres[:, None] + s[None, :, None] * axes[:, None]
                   + t[None, :, None] * across[:, None])
        floor = fingertips_m + gripper.finger_length_m
        if kernels.compiled() is not None:
            hits = count_points_above_in_quads(self._finger_points, corners,
                                               self._finger_heights, floor,
                                               grid=self._finger_grid())
        else:
            points, heights, xs = self._sorted_by_x()
            hits = count_points_above_in_quads(points, corners, heights, floor, xs,
                                               self._points_by_y)
        return hits > _PALM_POINTS

    def top_layer(self, mask: np.ndarray, depth: np.ndarray, depth_m: float) -> np.ndarray:
        """The mask's (H, W) pixels within ``depth_m`` [m] of the object's
        top (the ``_TOP_QUANTILE`` of its heights), measured on this scene's
        support plane: a tall box's top face with the upper edge of its
        sides, a cup's rim and the top of its walls. Pixels without depth
        stay out."""
        top = float(np.quantile(self.object_heights, _TOP_QUANTILE))
        rows, cols = np.nonzero(mask)
        z = depth[rows, cols]
        valid = valid_depth(z)
        rows, cols, z = rows[valid], cols[valid], z[valid]
        uv = np.stack([cols, rows], axis=1).astype(float)
        heights = self.plane.height(back_project_pixels(uv, z, self.intrinsics))
        keep = heights >= top - depth_m
        layer = np.zeros_like(mask, dtype=bool)
        layer[rows[keep], cols[keep]] = True
        return layer

    def grasp(self, candidate: Candidate, config: PlannerConfig) -> Grasp:
        """The chosen candidate as a gripper configuration: pose and opening
        (the candidate's, as judged; measured by :meth:`free_opening` for a
        candidate without one)."""
        X_CG = self.pose(candidate.rectangle, candidate.top_height_m,
                         candidate.fingertip_height_m)
        opening = candidate.opening_m
        if math.isnan(opening):
            opening = self.free_opening(candidate, config)
        return Grasp(candidate, X_CG, opening)

    def measure(self, rects: RectangleBatch, config: PlannerConfig) -> Measures:
        """What the grasp search judges rectangles (R,) on, all at once:
        their top and fingertip heights (R,) [m] (:meth:`heights`), their
        widths (R,) [m] (:meth:`widths_m`) and, for those no wider than the
        gripper, the finger test ``config.finger_check`` asks for: the
        object's pixels under the finger strips and the strips' area (R,)
        [px], and (3-D tests) the opening each would command as a
        candidate (R,) [m] (:meth:`fingers_and_openings`); 0, 0 and NaN
        for the wider ones. On the numba path with a 3-D test, the finger
        heights and widths in one compiled call
        (``_compiled.heights_and_widths``), the finger test and the openings
        in another (``_compiled.count_openings``)."""
        compiled = kernels.compiled()
        if compiled is not None and config.finger_check != "pixels":
            gripper, intrinsics, plane = self.gripper, self.intrinsics, self.plane
            top, fingertips, width_m, narrow = compiled.heights_and_widths(
                rects.centers_px, rects.cos, rects.sin, rects.widths_px, rects.heights_px,
                self.object_uv, self.object_heights, plane.normal_C, float(plane.offset_m),
                float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
                float(intrinsics.cy), float(gripper.grasp_depth_m),
                float(gripper.min_clearance_m), float(gripper.max_opening_m))
            return Measures(top, fingertips, width_m,
                            *self._openings_compiled(compiled, rects, top, fingertips, width_m,
                                                     narrow, config))
        top, fingertips = self.heights(rects)
        width_m = self.widths_m(rects, top)
        narrow = np.flatnonzero(width_m <= self.gripper.max_opening_m)
        overlap = np.zeros(len(rects), dtype=np.int64)
        strip_area = np.zeros(len(rects), dtype=np.int64)
        openings = np.full(len(rects), np.nan)
        if narrow.size:
            every = narrow.size == len(rects)
            sub = rects if every else rects.take(narrow)
            narrow_m = width_m if every else width_m[narrow]
            if config.finger_check == "pixels":
                # The image test draws each strip: no wider widths in advance.
                px_per_m = np.where(narrow_m > 0,
                                    sub.widths_px / np.where(narrow_m > 0, narrow_m, 1.0), 0.0)
                overlap[narrow], strip_area[narrow] = self.finger_overlaps(
                    sub, self.gripper.finger_thickness_m * px_per_m, top[narrow],
                    fingertips[narrow], config.finger_check)
            else:
                overlap[narrow], strip_area[narrow], openings[narrow] = (
                    self.fingers_and_openings(sub, narrow_m, top[narrow], fingertips[narrow],
                                              config))
        return Measures(top, fingertips, width_m, overlap, strip_area, openings)

    def _openings_compiled(self, compiled, rects: RectangleBatch, top: np.ndarray,
                           fingertips: np.ndarray, width_m: np.ndarray, narrow: np.ndarray,
                           config: PlannerConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`measure`'s finger test and openings of the rectangles
        ``narrow`` in one compiled call, at the widths
        :func:`~fgm_drake.opening.opening_extras` gives (the finger test's
        points put in their grid when first needed, :meth:`_finger_grid`)."""
        gripper, intrinsics, plane = self.gripper, self.intrinsics, self.plane
        extras = opening_extras(width_m[narrow], gripper.opening_margin_m,
                                gripper.max_opening_m)
        return compiled.count_openings(
            rects.centers_px, rects.cos, rects.sin, rects.widths_px, rects.heights_px,
            top, fingertips, width_m, narrow, extras, plane.normal_C,
            float(plane.offset_m), self.plane_basis, float(intrinsics.fx),
            float(intrinsics.fy), float(intrinsics.cx), float(intrinsics.cy),
            *(self._finger_grid() if narrow.size else _NO_GRID),
            float(self.pixels_per_point), float(gripper.finger_thickness_m),
            _FINGER_HEIGHT_MARGIN_M, float(config.max_finger_overlap))

    def fingers_and_openings(self, rects: RectangleBatch, width_m: np.ndarray,
                             top_m: np.ndarray, fingertips_m: np.ndarray,
                             config: PlannerConfig
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`finger_overlaps` of rectangles (R,) at their widths ``width_m``
        [m] (with the fingers ``config.finger_check`` asks for), and the
        opening each would command as a candidate [m] (:meth:`free_opening`),
        from one finger test of all the widths
        :func:`~fgm_drake.opening.opening_extras` gives. Returns overlap,
        strip area (R,) [px] and openings (R,) [m]."""
        gripper = self.gripper
        px_per_m = np.where(width_m > 0, rects.widths_px / np.where(width_m > 0, width_m, 1.0),
                            0.0)
        finger_px = gripper.finger_thickness_m * px_per_m
        extras_m = opening_extras(width_m, gripper.opening_margin_m, gripper.max_opening_m)
        widths_px = extras_m * px_per_m[:, None]
        widths_px += rects.widths_px[:, None]
        wider = rects.repeated(OPENING_STEPS, widths_px.reshape(-1))
        overlap, area = self.finger_overlaps(
            wider, np.repeat(finger_px, OPENING_STEPS), np.repeat(top_m, OPENING_STEPS),
            np.repeat(fingertips_m, OPENING_STEPS), config.finger_check)
        overlap, area = overlap.reshape(-1, OPENING_STEPS), area.reshape(-1, OPENING_STEPS)
        clear = overlap <= config.max_finger_overlap * area
        widest = np.argmax(clear, axis=1)
        openings = width_m + np.where(clear.any(axis=1),
                                      extras_m[np.arange(len(rects)), widest], 0.0)
        return overlap[:, -1].copy(), area[:, -1].copy(), openings

    def free_opening(self, candidate: Candidate, config: PlannerConfig) -> float:
        """The opening to command [m]: the rectangle's width plus as much of
        the gripper's ``opening_margin_m`` as keeps both widened finger
        strips clear (the rectangle's own width was checked already), within
        the gripper's maximum (:func:`~fgm_drake.opening.opening_extras`).
        Clearance absorbs pose error; a finger inside a tape roll's hole gets
        only what the hole allows. The widths tried are judged together; the
        widest clear one wins. Measured afresh (the judge gives it for the
        candidates it keeps, ``Candidate.opening_m``)."""
        *_, openings = self.fingers_and_openings(
            RectangleBatch.of([candidate.rectangle]), np.array([candidate.width_m]),
            np.array([candidate.top_height_m]), np.array([candidate.fingertip_height_m]),
            config)
        return float(openings[0])

    def qualities(self, rects: RectangleBatch, top_m: np.ndarray,
                  rngs: list[np.random.Generator | tuple[int, ...]],
                  config: PlannerConfig) -> np.ndarray:
        """S(R) (R,) of rectangles whose top surfaces lie ``top_m`` (R,) [m]
        above the support (:func:`~fgm_drake.quality.batch_quality`, with
        ``config.n_pairs`` pairs drawn from ``rngs[i]``, a generator or the
        seed of a fresh one, and ``config.contact_model``)."""
        return batch_quality(rects, self.window, self.plane, top_m, self.intrinsics,
                             config.n_pairs, rngs, config.contact_model)

    def centroid_offsets_m(self, rects: RectangleBatch, heights_m: np.ndarray) -> np.ndarray:
        """Distances (R,) [m], in the support plane, from each rectangle's
        closing line (through its centre along its closing axis, in the plane
        ``heights_m`` (R,) above the support) to the visible surface's
        centroid: the lever arm of gravity about the line the pads hold,
        for an object of even density."""
        p = self._closing_ends(rects, heights_m) @ self.plane_basis
        along = p[:, 1] - p[:, 0]
        along /= np.linalg.norm(along, axis=1, keepdims=True)
        offset = self.centroid_in_plane - p[:, 0]
        return np.abs(offset[:, 0] * along[:, 1] - offset[:, 1] * along[:, 0])

    def widths_m(self, rects: RectangleBatch, heights_m: np.ndarray) -> np.ndarray:
        """The rectangles' widths (R,) [m] in the planes ``heights_m`` (R,)
        above the support."""
        compiled = kernels.compiled()
        if compiled is not None:
            intrinsics = self.intrinsics
            return compiled.closing_widths(
                rects.centers_px, rects.cos, rects.sin, rects.widths_px,
                np.ascontiguousarray(heights_m, dtype=float), self.plane.normal_C,
                float(self.plane.offset_m), float(intrinsics.fx), float(intrinsics.fy),
                float(intrinsics.cx), float(intrinsics.cy))
        p = self._closing_ends(rects, heights_m)
        delta = p[:, 1] - p[:, 0]
        return np.sqrt((delta * delta).sum(axis=1))

    def _closing_ends(self, rects: RectangleBatch, heights_m: np.ndarray) -> np.ndarray:
        """Camera-frame points (R, 2, 3) [m] of both ends of each rectangle's
        width, in the planes ``heights_m`` (R,) above the support."""
        half = (rects.widths_px / 2)[:, None]
        ends = rects.to_image(np.hstack([-half, half]), np.zeros((len(rects), 2)))
        return self.plane.intersect(ends.reshape(-1, 2), np.repeat(heights_m, 2),
                                    self.intrinsics).reshape(-1, 2, 3)

    def pose(self, rect: GraspRectangle, top_m: float, fingertips_m: float) -> np.ndarray:
        """``X_CG`` (4, 4): origin on the support normal through the point of
        the top surface under the rectangle centre, at the fingertip height;
        +z along the support normal into the surface, +y along the
        rectangle's closing axis."""
        compiled = kernels.compiled()
        if compiled is not None:
            intrinsics = self.intrinsics
            return compiled.grasp_pose(
                float(rect.center_px[0]), float(rect.center_px[1]), math.cos(rect.angle_rad),
                math.sin(rect.angle_rad), float(top_m), float(fingertips_m),
                self.plane.normal_C, float(self.plane.offset_m), float(intrinsics.fx),
                float(intrinsics.fy), float(intrinsics.cx), float(intrinsics.cy))
        center = np.asarray(rect.center_px, dtype=float)
        axis = rect.closing_axis
        # The centre and both ends of the closing axis, mapped together.
        uv = np.empty((3, 2))
        uv[0] = center
        uv[1] = center - axis
        uv[2] = center + axis
        p_top, p_minus, p_plus = self.plane.intersect(uv, top_m, self.intrinsics)
        normal = self.plane.normal_C
        p_CG = p_top - (top_m - fingertips_m) * normal
        z = -normal
        y = p_plus - p_minus
        y -= (y @ z) * z
        y /= math.sqrt(float(y @ y))  # np.linalg.norm's sum of squares
        X_CG = np.eye(4)
        X_CG[:3, 0] = _cross(y, z)
        X_CG[:3, 1] = y
        X_CG[:3, 2] = z
        X_CG[:3, 3] = p_CG
        return X_CG


def _line_coordinates(points: np.ndarray, centre: np.ndarray, axis: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates of plane points (N, 2) [m] along a closing line through
    ``centre`` (2,) [m] with unit direction ``axis`` (2,), and across it
    (N,) each [m]."""
    offset = points - centre
    return offset @ axis, offset[:, 0] * -axis[1] + offset[:, 1] * axis[0]


def _parts(s_sorted: np.ndarray, gap_m: float) -> list[tuple[float, float]]:
    """Runs ``(lo, hi)`` [m] of sorted positions (N,) [m] split where
    neighbours lie more than ``gap_m`` apart; runs of fewer than
    ``_MIN_GRIP_POINTS`` positions (depth noise) are dropped."""
    if s_sorted.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(s_sorted) > gap_m)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [s_sorted.size - 1]])
    return [(float(s_sorted[a]), float(s_sorted[b])) for a, b in zip(starts, ends, strict=True)
            if b - a + 1 >= _MIN_GRIP_POINTS]
