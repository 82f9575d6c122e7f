"""The numba kernels (``fgm_drake/_compiled.py``) give the numbers of their
numpy twins within stated tolerances, and the planner gives the same plans
on both paths (``fgm_drake.kernels``).

Neither path's last bits are the same on every CPU: numba compiles for the
host, and numpy's matrix products (BLAS), vector ``exp``/``log`` and sums
round in the host's order (the k-means++ start, asked for within 1e-12,
differed from numpy's by 2.9e-12 relative on an AMD EPYC, where these
tests had been written on Intel Xeons). So floating results are compared
within tolerances that hold across CPUs, each test saying which and why:
orders of magnitude above the rounding its stage can accumulate, and never
looser than the plans' contract (fits and S(R) 1e-9 relative, widths,
heights and the plane 1e-9 m, poses 1e-6 m, rectangles 1e-6 px).

Exact: integers, booleans and counts decided by integer and comparison
logic (hits, pixel indices, finger counts, labels, masks, EM iterations),
copies (pixels, depths, a median selected from its values), numpy's own
draws, and two elementwise float32 images, the simulated Kinect's noise and
the RGB-D foreground: each pixel's few correctly rounded IEEE operations in
numpy's order, with no sum, ``exp``/``log`` or BLAS, give the same bits on
any x86-64 (numba compiles without fast-math: it neither fuses nor
reorders), and a rounding apart would move a quantised depth by a step or
flip a pixel, so no smaller tolerance would mean anything. The tests pass
with ``NUMBA_CPU_NAME=generic`` too (x86-64 without FMA or AVX).
"""

import dataclasses
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from reference_cases import all_views, sim_views

from fgm_drake import FuzzyGaussianMixture, ObjectScene, kernels, plan_grasp
from fgm_drake import _compiled as compiled
from fgm_drake.geometry import SupportPlane
from fgm_drake.mixture import _EPS
from fgm_drake.quality import (
    MaskWindow,
    _walk_contacts,
    batch_pair_scores,
    count_points_above_in_quads,
    count_points_in_quads,
)
from fgm_drake.rectangle import GraspRectangle, RectangleBatch

SCENARIO_PLANNER = {"finger_check": "hidden", "selection": "hold", "round_turns": 12}
# The plans' contract (fgm_drake.kernels): fits (weights, means,
# covariances) and S(R) within FIT_RTOL relative, widths, heights, openings
# and the plane within METRES_ATOL, poses within POSE_ATOL, rectangles
# within PIXEL_ATOL (px, and rad for their angles).
FIT_RTOL = 1e-9
METRES_ATOL = 1e-9
POSE_ATOL = 1e-6
PIXEL_ATOL = 1e-6
# The scene's plane and everything measured in it (heights, plane
# coordinates, openings) [m]: rounding of the scatter sums (~1e-16 relative;
# numpy's A.T @ A goes to BLAS) through each side's LAPACK eigh, magnified
# by the eigenvalue gap of a table seen 0.2 m across: about 1e-14 apart on
# these views; 1e-10 holds for any summation order, a tenth of the plans'
# 1e-9.
SCENE_ATOL = 1e-10
# Sample points along lines, fraction * delta + start [px]: elementwise, so
# in practice the same bits; far below the plans' 1e-6 px.
CONTACT_ATOL = 1e-9


def _assert_fit_close(got, expected, rtol=FIT_RTOL, err_msg=""):
    """Fitted numbers within ``rtol`` of numpy's, relative to the array's
    largest entry (a covariance's off-diagonal near 0 is compared on its
    matrix's scale, where its rounding is)."""
    expected = np.asarray(expected, dtype=float)
    np.testing.assert_allclose(got, expected, rtol=rtol,
                               atol=rtol * float(np.abs(expected).max(initial=0.0)),
                               err_msg=err_msg)


def _window(rng: np.random.Generator) -> MaskWindow:
    """A blob mask (two overlapping ellipses and a hole) in a crop off the
    image origin, smoothed as the planner smooths it."""
    height, width = 90, 120
    v, u = np.mgrid[:height, :width].astype(float)
    mask = ((u - 50) / 30) ** 2 + ((v - 45) / 18) ** 2 <= 1
    mask |= ((u - 75) / 15) ** 2 + ((v - 40) / 30) ** 2 <= 1
    mask &= ((u - 50) / 6) ** 2 + ((v - 45) / 5) ** 2 > 1
    mask &= rng.random(mask.shape) > 0.02  # speckle: holes one pixel wide
    return MaskWindow.from_crop(mask, (int(rng.integers(0, 40)), int(rng.integers(0, 40))),
                                2.0)


def _rectangles(rng: np.random.Generator, window: MaskWindow, n: int) -> RectangleBatch:
    u0, v0 = window.origin_px
    rects = [GraspRectangle((u0 + rng.uniform(-10, 130), v0 + rng.uniform(-10, 100)),
                            rng.uniform(-np.pi, np.pi), rng.uniform(3, 90), rng.uniform(1, 40))
             for _ in range(n)]
    # Some with half-pixel centres and axis-aligned angles: np.rint's ties.
    rects += [GraspRectangle((u0 + 40.5, v0 + 45.0), 0.0, 51.0, 10.0),
              GraspRectangle((u0 + 60.0, v0 + 30.5), np.pi / 2, 33.0, 7.0)]
    return RectangleBatch.of(rects)


def _pairs(rng: np.random.Generator, rects: RectangleBatch, n_pairs: int):
    third = rects.widths_px / 3
    half_w, half_h = rects.widths_px / 2, rects.heights_px / 2
    s1 = rng.uniform(-half_w[:, None], (-half_w + third)[:, None], (len(rects), n_pairs))
    s3 = rng.uniform((half_w - third)[:, None], half_w[:, None], (len(rects), n_pairs))
    t1 = rng.uniform(-half_h[:, None], half_h[:, None], (len(rects), n_pairs))
    t3 = rng.uniform(-half_h[:, None], half_h[:, None], (len(rects), n_pairs))
    return rects.to_image(s1, t1), rects.to_image(s3, t3)


@pytest.mark.parametrize("seed", range(6))
def test_walk_contacts_equals_numpy(seed):
    rng = np.random.default_rng(seed)
    window = _window(rng)
    rects = _rectangles(rng, window, 20)
    p1, p2 = _pairs(rng, rects, 37)
    start = p1 + rng.normal(size=p1.shape) * 3
    delta = p2 - start
    n_steps = rng.integers(2, 150, len(rects))
    expected = _walk_contacts(start, delta, n_steps, window)
    height, width = window.mask.shape
    got = compiled.walk_contacts(start.reshape(-1, 2), delta.reshape(-1, 2), n_steps, 37,
                                 window.padded_mask, window.origin_px[0], window.origin_px[1],
                                 height, width)
    hit = expected[2]
    assert 0 < hit.sum() < hit.size  # both hits and misses
    # The contacts' padded-mask indices and the hits (np.rint and the mask):
    # exact. The contacts: within CONTACT_ATOL px.
    np.testing.assert_allclose(got[0], expected[0], rtol=0, atol=CONTACT_ATOL)
    assert np.array_equal(got[1], expected[1]) and np.array_equal(got[2], expected[2])


@pytest.mark.parametrize("contact_model", ["line", "segment"])
@pytest.mark.parametrize("seed", range(4))
def test_pair_scores_equal_numpy(seed, contact_model):
    rng = np.random.default_rng(100 + seed)
    window = _window(rng)
    rects = _rectangles(rng, window, 12)
    p1, p2 = _pairs(rng, rects, 100)
    normal = np.array([0.1, -0.2, -1.0])
    normal /= np.linalg.norm(normal)
    plane = SupportPlane(normal, 0.8, True)
    from fgm_drake.camera import CameraIntrinsics

    intrinsics = CameraIntrinsics(520.0, 515.0, 160.0, 120.0)
    heights = rng.uniform(0.0, 0.05, len(rects))
    with kernels.kernels("numpy"):
        expected = batch_pair_scores(rects, p1, p2, window, plane, heights, intrinsics,
                                     contact_model)
    with kernels.kernels("numba"):
        got = batch_pair_scores(rects, p1, p2, window, plane, heights, intrinsics,
                                contact_model)
    # Contacts within CONTACT_ATOL px; misses and which pairs scored: exact.
    # The scores (products of two cosines, in [0, 1]) come from 3-term dot
    # products that numpy's matrix-vector product sums (and may fuse)
    # otherwise, ~1e-16 each: within 1e-10, a tenth of S(R)'s 1e-9.
    np.testing.assert_allclose(got[1], expected[1], rtol=0, atol=CONTACT_ATOL)
    assert np.array_equal(np.isnan(got[1]), np.isnan(expected[1]))
    assert np.array_equal(got[2], expected[2])  # missed
    assert np.array_equal(got[0] > 0, expected[0] > 0)  # scored pairs
    np.testing.assert_allclose(got[0], expected[0], rtol=0, atol=1e-10)
    assert (expected[0] > 0).sum() > 100


def test_pairs_from_draws_equal_numpys_pairs():
    from fgm_drake.camera import CameraIntrinsics
    from fgm_drake.quality import _batch_draws, _batch_pair_coordinates

    rng = np.random.default_rng(300)
    window = _window(rng)
    rects = _rectangles(rng, window, 10)
    seeds = [(0, 2, i) for i in range(len(rects))]
    s, t = _batch_pair_coordinates(rects, 100, seeds)
    pairs = rects.to_image(s, t)
    plane = SupportPlane(np.array([0.0, 0.0, -1.0]), 0.8, True)
    intrinsics = CameraIntrinsics(520.0, 515.0, 160.0, 120.0)
    common = (window.padded_mask, window.smooth, window.origin_px[0], window.origin_px[1],
              plane.normal_C, plane.offset_m, np.full(len(rects), 0.02), intrinsics.fx,
              intrinsics.fy, intrinsics.cx, intrinsics.cy)
    rect_arrays = (rects.centers_px, rects.cos, rects.sin, rects.widths_px)
    expected = compiled.pair_scores(*rect_arrays, pairs[:, 0].copy(), pairs[:, 1].copy(), True,
                                    *common)
    got = compiled.pair_scores_from_draws(*rect_arrays, rects.heights_px,
                                          _batch_draws(100, seeds), True, *common)
    # The same kernel after the pairs, which are elementwise on both sides:
    # scores within 1e-10 and contacts within CONTACT_ATOL px (as
    # test_pair_scores_equal_numpy), the hits exact.
    np.testing.assert_allclose(got[0], expected[0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(got[1], expected[1], rtol=0, atol=CONTACT_ATOL)
    assert np.array_equal(got[2], expected[2])


def test_batch_draws_are_fresh_generators_draws():
    # numpy's draws on both sides (the same generator, the same calls):
    # exact on any CPU.
    from fgm_drake.quality import _batch_draws

    seeds = [(0, 2, 0), (0, 2, 1), (0, 2, 1, 3)]
    expected = np.stack([np.random.default_rng(list(seed)).random(400).reshape(4, 100)
                         for seed in seeds])
    for _ in range(2):  # the second time from the kept stack
        draws = _batch_draws(100, seeds)
        assert np.array_equal(draws, expected) and not draws.flags.writeable
    # Generators draw on; a seed beside them still starts afresh.
    mixed = _batch_draws(100, [np.random.default_rng([0, 2, 0]), (0, 2, 1)])
    assert np.array_equal(mixed, expected[:2]) and not mixed.flags.writeable


def test_closing_widths_equal_numpy_to_rounding():
    for view in list(sim_views())[:4]:
        scene = ObjectScene.from_mask(view.mask, view.depth, view.intrinsics, view.gripper,
                                      view.config)
        rng = np.random.default_rng(10)
        u, v = scene.object_uv.mean(axis=0)
        rects = RectangleBatch.of([GraspRectangle((u + rng.normal() * 20, v), rng.uniform(-3, 3),
                                                  rng.uniform(1, 80), 10.0) for _ in range(30)])
        heights = rng.uniform(0, 0.1, len(rects))
        with kernels.kernels("numpy"):
            expected = scene.widths_m(rects, heights)
        with kernels.kernels("numba"):
            got = scene.widths_m(rects, heights)
        # The ends' rays meet the plane through 3-term dot products numpy
        # sums (and may fuse) otherwise, ~1e-16 relative; the width, their
        # difference, is up to ~100 times shorter than their distance from
        # the camera: rtol 1e-12 holds on any CPU.
        np.testing.assert_allclose(got, expected, rtol=1e-12)


def _quads(rng: np.random.Generator, n: int) -> np.ndarray:
    centre = rng.uniform(-1, 1, (n, 1, 2))
    angle = rng.uniform(0, np.pi, (n, 1))
    along = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    across = np.stack([-np.sin(angle), np.cos(angle)], axis=-1)
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    length = rng.uniform(0.05, 0.6, (n, 1, 1))
    thickness = rng.uniform(0.005, 0.1, (n, 1, 1))
    return centre + length * signs[None, :, :1] * along + thickness * signs[None, :, 1:] * across


def _y_order(points, mode):
    """``count_points_in_quads``' ``by_y`` for ``mode``: none, given, or lazy."""
    order = np.argsort(points[:, 1])
    return {"none": None, "given": (order, points[order, 1]),
            "lazy": lambda: (order, points[order, 1])}[mode]


def _above(heights, floor):
    """The eligibility of a point for a quadrilateral: above its floor."""
    return lambda quad, point: heights[point] > floor[quad]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("y_order", ["none", "given", "lazy"])
def test_count_above_in_quads_equals_numpy(seed, y_order):
    rng = np.random.default_rng(200 + seed)
    points = rng.uniform(-1, 1, (5000, 2))
    # Points on a grid too: on the quadrilaterals' axis-aligned edges.
    points[:500] = np.round(points[:500] * 20) / 20
    points = points[np.argsort(points[:, 0], kind="stable")]
    heights = rng.uniform(0, 0.1, points.shape[0])
    corners = _quads(rng, 80)
    corners[:10] = np.round(corners[:10] * 20) / 20
    floor = rng.uniform(0, 0.08, corners.shape[0])
    by_y = _y_order(points, y_order)
    expected = count_points_in_quads(points, corners, _above(heights, floor), by_y=by_y)
    with kernels.kernels("numba"):
        got = count_points_above_in_quads(points, corners, heights, floor, by_y=by_y)
        # The numba path takes the points in any order.
        shuffle = rng.permutation(points.shape[0])
        shuffled = count_points_above_in_quads(points[shuffle], corners, heights[shuffle],
                                               floor, by_y=by_y)
    assert got.tolist() == shuffled.tolist() == expected.tolist()
    assert expected.sum() > 100


@pytest.mark.parametrize("y_order", ["none", "given", "lazy"])
def test_count_above_in_quads_keeps_the_box(y_order):
    # A quadrilateral flat along y (a segment): the edge test passes every
    # point on its line, and both paths count those in its box alone,
    # whichever range numpy scans.
    rng = np.random.default_rng(12)
    points = rng.uniform(-1, 1, (3000, 2))
    points[:60, 1] = 0.3  # on the segment's line, most beyond its ends
    points = points[np.argsort(points[:, 0], kind="stable")]
    heights = np.ones(points.shape[0])
    corners = np.array([[[-0.1, 0.3], [0.1, 0.3], [0.1, 0.3], [-0.1, 0.3]]] * 20)
    corners[10:, :, 1] = 0.7  # and some with no points on their line
    floor = np.zeros(corners.shape[0])
    by_y = _y_order(points, y_order)
    expected = count_points_in_quads(points, corners, _above(heights, floor), by_y=by_y)
    with kernels.kernels("numba"):
        got = count_points_above_in_quads(points, corners, heights, floor, by_y=by_y)
    on_segment = np.count_nonzero((points[:, 1] == 0.3) & (np.abs(points[:, 0]) <= 0.1))
    assert 0 < on_segment < 60
    assert got.tolist() == expected.tolist() == [on_segment] * 10 + [0] * 10


def test_grid_points_keeps_every_point_in_its_cell():
    # The grid holds the points reordered (copies: exact) and its cells by
    # comparisons, exact.
    rng = np.random.default_rng(8)
    for n, spread in ((1, (1.0, 1.0)), (7, (0.0, 1.0)), (500, (0.3, 0.01)), (5000, (1.0, 1.0))):
        points = rng.normal(size=(n, 2)) * spread
        heights = rng.uniform(size=n)
        starts, grid_xy, grid_heights, low_x, scale_x, n_x, low_y, scale_y, n_y = (
            compiled.grid_points(points, heights))
        assert starts[0] == 0 and starts[-1] == n and np.all(np.diff(starts) >= 0)
        assert starts.shape[0] == n_x * n_y + 1 and n_x * n_y <= max(n // 4, 1)
        # The same points and heights, reordered.
        assert np.array_equal(np.sort(grid_xy, axis=0), np.sort(points, axis=0))
        order = np.lexsort((grid_xy[:, 1], grid_xy[:, 0]))
        expected = np.lexsort((points[:, 1], points[:, 0]))
        assert np.array_equal(grid_heights[order], heights[expected])
        for cell in range(n_x * n_y):
            row, column = divmod(cell, n_x)
            for x, y in grid_xy[starts[cell]:starts[cell + 1]]:
                assert compiled._bucket(x, low_x, scale_x, n_x) == column
                assert compiled._bucket(y, low_y, scale_y, n_y) == row


def test_median_heights_equal_numpy():
    for view in list(sim_views())[:6]:
        scene = ObjectScene.from_mask(view.mask, view.depth, view.intrinsics, view.gripper,
                                      view.config)
        rng = np.random.default_rng(7)
        u, v = scene.object_uv.mean(axis=0)
        rects = RectangleBatch.of([
            GraspRectangle((u + rng.normal() * 15, v + rng.normal() * 15),
                           rng.uniform(-np.pi, np.pi), rng.uniform(2, 60), rng.uniform(1, 30))
            for _ in range(40)] + [GraspRectangle((u + 5000, v), 0.0, 10, 5)])  # none inside
        expected = scene._median_heights(rects)
        # The compiled medians are selected, from the points in any order:
        # one of the heights, or the mean of two (one rounded operation),
        # exact on any CPU.
        shuffle = rng.permutation(scene.object_heights.shape[0])
        for order in (slice(None), shuffle):
            got = compiled.median_heights(np.ascontiguousarray(scene.object_uv[order]),
                                          np.ascontiguousarray(scene.object_heights[order]),
                                          rects.centers_px, rects.cos, rects.sin,
                                          rects.widths_px, rects.heights_px)
            assert np.array_equal(got, expected)


def test_geometry_median_is_numpys():
    # A selection (and the mean of two for an even count): exact.
    from fgm_drake.geometry import median

    rng = np.random.default_rng(11)
    for n in [*range(1, 40), 800, 1552, 3268, 3269]:
        for draw in range(6):
            # Ties (small integers) and distinct values, odd and even counts.
            values = (rng.integers(0, 4, n).astype(float) if draw % 2
                      else rng.normal(0.02, 0.01, n))
            assert median(values) == np.median(values), n
            assert isinstance(median(values), float)
            # The compiled set-up's selection, on a copy.
            before = values.copy()
            assert compiled.median(values) == np.median(values), n
            assert np.array_equal(values, before)


def test_compiled_plane_fit_equals_numpy_to_rounding():
    from fgm_drake.geometry import fit_plane

    rng = np.random.default_rng(4)
    fitted = 0
    for n in (10, 29, 30, 31, 200, 800):
        for _ in range(5):
            # A tilted table 0.6-1 m away, with noise and a few outliers.
            xy = rng.uniform(-0.2, 0.2, (n, 2))
            z = 0.8 + xy @ rng.normal(size=2) * 0.2 + rng.normal(size=n) * 0.002
            z[: n // 10] -= rng.uniform(0.01, 0.05, n // 10)
            points = np.column_stack([xy * z[:, None], z])
            with kernels.kernels("numpy"):
                expected = fit_plane(points)
            with kernels.kernels("numba"):
                got = fit_plane(points)
            assert (got is None) == (expected is None)
            if expected is not None:
                # The unit normal and the offset [m] within SCENE_ATOL (the
                # scatter matrix summed in point order, numpy's by BLAS).
                np.testing.assert_allclose(got[0], expected[0], rtol=0, atol=SCENE_ATOL)
                assert abs(got[1] - expected[1]) <= SCENE_ATOL
                fitted += 1
    assert 10 <= fitted < 30  # some too few to fit, at first or after the rejection


def test_finger_strip_corners_equal_numpy_to_rounding():
    from fgm_drake.quality import batch_finger_strips

    for view in list(sim_views())[:4]:
        scene = ObjectScene.from_mask(view.mask, view.depth, view.intrinsics, view.gripper,
                                      view.config)
        rng = np.random.default_rng(8)
        rects = _rectangles(rng, MaskWindow.from_crop(view.mask[:90, :120], (200, 150), 2.0),
                            30)
        thickness = rng.uniform(0.2, 6.0, len(rects))  # some under the 1 px floor
        top = rng.uniform(0.0, 0.08, len(rects))
        strips, _ = batch_finger_strips(rects, thickness)
        expected = (scene.plane.intersect(strips.reshape(-1, 2), np.repeat(top, 8),
                                          scene.intrinsics) @ scene.plane_basis)
        intrinsics = scene.intrinsics
        got = compiled.finger_strip_corners(
            rects.centers_px, rects.cos, rects.sin, rects.widths_px, rects.heights_px,
            thickness, top, scene.plane.normal_C, scene.plane.offset_m, scene.plane_basis,
            intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
        # Plane coordinates [m] about 1 m from the camera, from 3-term dot
        # products numpy sums by BLAS: ~1e-16 m apart; within 1e-13 m.
        np.testing.assert_allclose(got.reshape(-1, 2), expected, rtol=0, atol=1e-13)


def test_hidden_points_equal_numpy():
    from fgm_drake.camera import back_project_pixels

    for view in list(sim_views())[:5]:
        scene = ObjectScene.from_mask(view.mask, view.depth, view.intrinsics, view.gripper,
                                      view.config)
        points = back_project_pixels(scene.object_uv, scene.object_depths_m, view.intrinsics)
        with kernels.kernels("numpy"):
            expected = scene.hidden_points(points)
        with kernels.kernels("numba"):
            got = scene.hidden_points(points)
        # How many samples (a floor): exact. Their heights, one subtraction
        # each, and plane coordinates [m] from 3-term dot products numpy sums
        # by BLAS (~1e-16 m): within 1e-13 m.
        assert expected[1].size > 100
        assert got[1].shape == expected[1].shape
        np.testing.assert_allclose(got[1], expected[1], rtol=0, atol=1e-13)
        np.testing.assert_allclose(got[0], expected[0], rtol=0, atol=1e-13)


def _blob_crop(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """A mask crop (height, width) bool: ellipses, a hole and speckle, some
    of it on the crop's edge."""
    v, u = np.mgrid[:height, :width].astype(float)
    mask = np.zeros((height, width), bool)
    for _ in range(rng.integers(1, 4)):
        cu, cv = rng.uniform(0, width), rng.uniform(0, height)
        mask |= ((u - cu) / rng.uniform(3, 30)) ** 2 + ((v - cv) / rng.uniform(3, 30)) ** 2 <= 1
    mask &= ((u - width / 2) / 4) ** 2 + ((v - height / 2) / 3) ** 2 > 1
    mask &= rng.random(mask.shape) > 0.03
    mask[rng.integers(0, height), rng.integers(0, width)] = True  # never empty
    return mask


@pytest.mark.parametrize("seed", range(8))
def test_scene_pixels_equal_numpy_and_opencv(seed):
    import cv2

    from fgm_drake.camera import valid_depth
    from fgm_drake.scene import _RING_INNER_PX, _RING_OUTER_PX, _mask_pixels

    rng = np.random.default_rng(seed)
    height, width = int(rng.integers(20, 120)), int(rng.integers(20, 120))
    mask = _blob_crop(rng, height, width)
    depth = rng.uniform(0.5, 1.2, (height, width))
    holes = rng.random(depth.shape)
    depth[holes < 0.05] = 0.0
    depth[(holes >= 0.05) & (holes < 0.08)] = np.nan
    depth[(holes >= 0.08) & (holes < 0.1)] = np.inf
    exclude = (rng.random(depth.shape) < 0.2).astype(np.uint8) if seed % 2 else \
        np.zeros((0, 0), np.uint8)
    origin = int(rng.integers(0, 300)), int(rng.integers(0, 200))
    mask_uv, mask_depth, with_depth, ring_uv, ring_depth = compiled.scene_pixels(
        mask, depth, exclude, *origin, _RING_INNER_PX, _RING_OUTER_PX)
    # numpy and OpenCV, as ObjectScene's numpy path takes them. Pixels and
    # depths are copies, and which are kept comparisons: exact.
    rows, cols = np.nonzero(mask)
    assert np.array_equal(mask_uv, np.column_stack([cols + origin[0], rows + origin[1]]))
    assert np.array_equal(mask_depth, depth[rows, cols], equal_nan=True)
    assert np.array_equal(with_depth, np.flatnonzero(valid_depth(depth[rows, cols])))
    distance = cv2.distanceTransform(np.logical_not(mask).view(np.uint8), cv2.DIST_C, 3)
    ring = (distance > _RING_INNER_PX) & (distance <= _RING_OUTER_PX) & valid_depth(depth)
    if exclude.size:
        ring &= exclude == 0
    px = _mask_pixels(ring).astype(np.int64)
    assert px.shape[0] > 0
    assert np.array_equal(ring_uv, px + origin)
    assert np.array_equal(ring_depth, depth[px[:, 1], px[:, 0]])


def _scene_views():
    """Every reference view with the paper's finger test and with the
    scenarios', and a view whose ring gives no plane (the fallback)."""
    views = all_views()
    for view in views:
        for finger_check in ("points", "hidden"):
            yield view, view.config.replace(finger_check=finger_check), None
    flat = views[0]
    ring_less = np.where(flat.mask, flat.depth, 0.0)  # no valid depth around the mask
    yield dataclasses.replace(flat, depth=ring_less), flat.config, None


def _scene_pair(view, config, obstacles=None):
    scenes = []
    for path in ("numpy", "numba"):
        with kernels.kernels(path):
            scenes.append(ObjectScene.from_mask(view.mask, view.depth, view.intrinsics,
                                                view.gripper, config, obstacles))
    return scenes


def _assert_same_scene(expected, got):
    # The subsamples are numpy's draws on both paths, so the pixels and
    # depths kept (copies) are exact, and so is the ratio of the counts.
    for name in ("points_px", "object_uv", "object_depths_m"):
        assert np.array_equal(getattr(got, name), getattr(expected, name)), name
    assert got.pixels_per_point == expected.pixels_per_point
    assert got.plane.fitted == expected.plane.fitted
    # The plane and what is measured in it [m, unit vectors]: SCENE_ATOL.
    np.testing.assert_allclose(got.plane.normal_C, expected.plane.normal_C, rtol=0,
                               atol=SCENE_ATOL)
    assert abs(got.plane.offset_m - expected.plane.offset_m) <= SCENE_ATOL
    for name in ("object_heights", "_heights_sorted", "plane_basis", "object_in_plane",
                 "centroid_in_plane", "_finger_points", "_finger_heights"):
        np.testing.assert_allclose(getattr(got, name), getattr(expected, name), rtol=0,
                                   atol=SCENE_ATOL, err_msg=name)
    # Ties in height may sort in another order; the heights read at a rank may not.
    assert np.array_equal(np.sort(got._uv_by_height, axis=0),
                          np.sort(expected._uv_by_height, axis=0))


def test_scenes_equal_on_both_paths():
    from fgm_drake.scene import _MAX_OBJECT_POINTS

    fallbacks = 0
    subsampled = {"shape": 0, "object": 0}
    for view, config, obstacles in _scene_views():
        expected, got = _scene_pair(view, config, obstacles)
        _assert_same_scene(expected, got)
        fallbacks += not got.plane.fitted
        subsampled["shape"] += int(np.count_nonzero(view.mask) > config.max_points)
        subsampled["object"] += got.pixels_per_point > 1.0
    assert fallbacks >= 1
    # numpy drew the shape points' subsamples on both paths, and the object
    # points' (more than _MAX_OBJECT_POINTS with depth) on some views.
    assert subsampled["shape"] > 10 and subsampled["object"] >= 1, (
        subsampled, _MAX_OBJECT_POINTS)


def _view_with_neighbours(slab_height_m: float = 0.012, slab_y_m: float = 0.045):
    """A block 3 cm tall with two slabs beside it, one ``slab_y_m`` across
    from it (the block's view and the slabs' pixels)."""
    from fgm_drake.synthetic import Footprint, Placement, box, render_objects

    block = Footprint("block", (box(0.0, 0.0, 0.08, 0.03),), 0.03, (200, 60, 60))
    slab = Footprint("slab", (box(0.0, 0.0, 0.08, 0.04),), slab_height_m, (60, 60, 200))
    scene = render_objects([Placement(block), Placement(slab, y_m=slab_y_m),
                            Placement(slab, x_m=0.10)], distance_m=0.9, tilt_rad=0.2)
    labels = scene.true_labels
    view = dataclasses.replace(all_views()[0], name="obstacles", mask=labels == 1,
                               depth=scene.depth, intrinsics=scene.intrinsics)
    return view, labels > 1


def test_scenes_with_obstacles_equal_on_both_paths():
    view, obstacles = _view_with_neighbours()
    for finger_check in ("points", "hidden"):
        expected, got = _scene_pair(view, view.config.replace(finger_check=finger_check),
                                    obstacles)
        _assert_same_scene(expected, got)


@pytest.mark.parametrize("finger_check", ["points", "hidden"])
def test_measure_equals_numpy(finger_check):
    grids = 0
    for view in list(sim_views())[::3] + [all_views()[-1]]:
        config = view.config.replace(finger_check=finger_check)
        expected_scene, got_scene = _scene_pair(view, config)
        rng = np.random.default_rng(9)
        u, v = expected_scene.object_uv.mean(axis=0)
        # Rectangles over the object, some wider than the gripper opens.
        rects = RectangleBatch.of([
            GraspRectangle((u + rng.normal() * 10, v + rng.normal() * 10),
                           rng.uniform(-np.pi, np.pi), rng.uniform(5, 150), rng.uniform(2, 40))
            for _ in range(25)])
        with kernels.kernels("numpy"):
            expected = expected_scene.measure(rects, config)
        with kernels.kernels("numba"):
            got = got_scene.measure(rects, config)
        grids += got_scene._grid is not None
        top, fingertips, width_m, overlap, area, openings = expected
        assert 0 < np.count_nonzero(width_m <= view.gripper.max_opening_m) < len(rects)
        # Heights, widths and openings [m] within SCENE_ATOL (each path's
        # own scene: their planes agree within it); the finger counts and
        # strips' areas exact.
        for name, a, b in zip(("top", "fingertips", "width", "openings"),
                              (got[0], got[1], got[2], got[5]),
                              (top, fingertips, width_m, openings), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=SCENE_ATOL, err_msg=name)
        assert np.array_equal(got[3], overlap) and np.array_equal(got[4], area)
        assert overlap.any()
    # Every finger test put the points in their grid, once, kept.
    assert grids == len(list(sim_views())[::3]) + 1


@pytest.mark.parametrize("finger_check", ["points", "hidden"])
def test_openings_beside_a_neighbour_equal_numpy(finger_check):
    # The widest opening lands on a slab as tall as the block, 2 cm beside
    # it, a narrower one clears: the compiled test counts those widths in
    # its second batch.
    view, obstacles = _view_with_neighbours(slab_height_m=0.03, slab_y_m=0.055)
    config = view.config.replace(finger_check=finger_check)
    expected_scene, got_scene = _scene_pair(view, config, obstacles)
    u, v = expected_scene.object_uv.mean(axis=0)
    rects = RectangleBatch.of([GraspRectangle((u + du, v + dv), angle, width, 12.0)
                               for du in (-20.0, 0.0, 20.0) for dv in (-2.0, 2.0)
                               for angle in np.radians(np.arange(-90.0, 90.0, 15.0))
                               for width in np.arange(16.0, 40.0, 3.0)])
    with kernels.kernels("numpy"):
        expected = expected_scene.measure(rects, config)
    with kernels.kernels("numba"):
        got = got_scene.measure(rects, config)
    # Openings [m] within SCENE_ATOL (as test_measure_equals_numpy); counts exact.
    np.testing.assert_allclose(got[5], expected[5], rtol=0, atol=SCENE_ATOL)
    assert np.array_equal(got[3], expected[3]) and np.array_equal(got[4], expected[4])
    width_m, openings = expected[2], expected[5]
    widest = np.minimum(view.gripper.opening_margin_m, view.gripper.max_opening_m - width_m)
    extra = openings - width_m
    between = (width_m <= view.gripper.max_opening_m) & (extra > 1e-9) & (extra < widest - 1e-9)
    assert np.count_nonzero(between) > 0


def _point_sets():
    rng = np.random.default_rng(9)
    for k in (2, 3, 4):
        centres = rng.uniform(0, 300, (k, 2))
        yield np.vstack([c + rng.normal(size=(rng.integers(80, 300), 2)) * rng.uniform(5, 30)
                         for c in centres])


@pytest.mark.parametrize("method", ["em", "fuzzy"])
def test_compiled_em_equals_numpy(method):
    fits = 0
    for points in _point_sets():
        for k in (2, 3, 4):
            models = {}
            for path in kernels.CHOICES:
                with kernels.kernels(path), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    models[path] = FuzzyGaussianMixture(
                        k, method=method, tol=1e-6, max_iter=300,
                        random_state=np.random.default_rng([0, k])).fit(points)
            a, b = models["numba"], models["numpy"]
            # The same iterations (the plans' contract); the fits and the
            # mean log-likelihood within FIT_RTOL: up to 300 iterations of
            # rounding apart (sums in another order, exp and log within an
            # ulp), at most 2.2e-13 of each array's scale on an AMD EPYC.
            assert (a.n_iter_, a.converged_) == (b.n_iter_, b.converged_)
            assert abs(a.lower_bound_ - b.lower_bound_) <= FIT_RTOL * abs(b.lower_bound_)
            _assert_fit_close(a.weights_, b.weights_, err_msg="weights")
            _assert_fit_close(a.means_, b.means_, err_msg="means")
            _assert_fit_close(a.covariances_, b.covariances_, err_msg="covariances")
            fits += 1
    assert fits == 9


def _ulps(got: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """|got - expected| in units of the last place of ``expected``."""
    return np.abs(got - expected) / np.spacing(np.abs(expected))


def test_vector_exp_within_one_ulp_of_numpy():
    rng = np.random.default_rng(3)
    # The E-step's range (<= 0, down to underflow), positive values, and
    # the edges: zeros, the subnormals, total underflow, -inf, NaN.
    values = np.concatenate([-rng.exponential(5.0, 200_000), -rng.uniform(0, 760, 50_000),
                             rng.uniform(0, 709, 10_000),
                             [0.0, -0.0, -1e-300, -708.4, -708.5, -740.0, -745.1, -745.2,
                              -746.0, -1e10, -np.inf, np.nan, 709.0]])
    out = np.empty_like(values)
    compiled.exp_into(values, out, np.empty(2 * values.size, np.int64))
    expected = np.exp(values)
    normal = np.isfinite(expected) & (expected >= np.finfo(float).tiny)
    assert _ulps(out[normal], expected[normal]).max() <= 1.0
    # Subnormal results: within one of their (coarser) last places.
    small = np.isfinite(expected) & ~normal
    assert np.abs(out[small] - expected[small]).max() <= np.spacing(0.0)
    assert out[-4] == 0.0 and out[-3] == 0.0 and np.isnan(out[-2])
    # In place, as the E-step calls it.
    again = values.copy()
    compiled.exp_into(again, again, np.empty(2 * values.size, np.int64))
    np.testing.assert_array_equal(again, out)


def test_vector_log_within_one_ulp_of_numpy():
    rng = np.random.default_rng(4)
    values = np.concatenate([1.0 + rng.random(200_000), 1.0 + rng.uniform(0, 12, 50_000),
                             np.exp(rng.uniform(-700, 700, 50_000)),
                             [1.0, 2.0, np.sqrt(2.0), np.nextafter(1.0, 2.0), 1e300, 1e-300,
                              np.inf, np.nan]])
    out = np.empty_like(values)
    compiled.log_into(values, out, np.empty(values.size, np.int64))
    expected = np.log(values)
    finite = np.isfinite(expected) & (expected != 0.0)
    assert _ulps(out[finite], expected[finite]).max() <= 1.0
    assert out[-8] == 0.0 and out[-2] == np.inf and np.isnan(out[-1])


def test_compiled_e_steps_agree_for_two_components():
    # K = 2 has its own E-step (one exponential per point): it gives the
    # general one's numbers to rounding. Both compiled, in plain loops (no
    # BLAS, no numpy SIMD), so the tolerances (1e-14 log-likelihoods, 1e-12
    # moment sums, rounding of their operations) are the same on any CPU.
    points = next(_point_sets())
    centre = points.mean(axis=0)
    model = FuzzyGaussianMixture(2, random_state=np.random.default_rng([0, 2]))
    weights, means, covariances = model._initial_parameters(points, centre)
    maps, constants = np.empty((2, 6)), np.empty(2)
    for i in range(2):
        lower = np.linalg.cholesky(covariances[i])
        inverse = np.linalg.inv(lower)
        maps[i, [0, 1, 3, 4]] = inverse.ravel()
        maps[i, [2, 5]] = -inverse @ means[i]
        constants[i] = np.log(weights[i] / np.prod(np.diag(lower))) - np.log(2.0 * np.pi)
    n = points.shape[0]
    centred = np.ascontiguousarray(points - centre)
    for fuzzy in (False, True):
        results = []
        for e_step in (compiled._e_step_two, compiled._e_step_any):
            log_likelihood, sums = np.empty(n), np.empty((2, 6))
            e_step(centred, maps, constants, fuzzy, 5.0, 1.2, log_likelihood, sums,
                   np.empty((6, n)), np.empty(4 * n, np.int64))
            results.append((log_likelihood, sums))
        (ll_two, sums_two), (ll_any, sums_any) = results
        np.testing.assert_allclose(ll_two, ll_any, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(sums_two, sums_any, rtol=1e-12)
        assert np.all(np.isfinite(ll_two)) and np.all(sums_two[:, 0] > 0)


def test_compiled_em_matches_one_iteration_closely():
    # One iteration from the same start: only rounding apart (n-term sums
    # in another order than numpy's BLAS products, exp and log within an
    # ulp): the fits and the mean log-likelihood within FIT_RTOL.
    points = next(_point_sets())
    centre = points.mean(axis=0)
    model = FuzzyGaussianMixture(2, random_state=np.random.default_rng([0, 2]))
    weights, means, covariances = model._initial_parameters(points, centre)
    for fuzzy in (False, True):
        got = compiled.fit_mixture(points - centre, weights, means, covariances, fuzzy, 1.2,
                                   0.0, 1, 1e-3, _EPS)
        with kernels.kernels("numpy"):
            reference = FuzzyGaussianMixture(
                2, method="fuzzy" if fuzzy else "em", max_iter=1, tol=0.0,
                weights_init=weights, means_init=means + centre,
                covariances_init=covariances)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                reference.fit(points)
        _assert_fit_close(got[0], reference.weights_, err_msg="weights")
        _assert_fit_close(got[1] + centre, reference.means_, err_msg="means")
        _assert_fit_close(got[2], reference.covariances_, err_msg="covariances")
        assert abs(got[5] - reference.lower_bound_) <= FIT_RTOL * abs(reference.lower_bound_)


def test_kmeans_plus_plus_start_equals_numpy():
    from fgm_drake.mixture import _kmeans_plus_plus_labels

    for points in _point_sets():
        centre = np.add.reduce(points, axis=0) / points.shape[0]
        for k in (2, 3, 4, 6):
            model = FuzzyGaussianMixture(k, random_state=np.random.default_rng([0, k]))
            expected = model._initial_parameters(points, centre)
            rng = np.random.default_rng([0, k])
            first = int(rng.integers(points.shape[0]))
            uniforms = np.array([rng.uniform() for _ in range(k - 1)])
            got = compiled.kmeans_plus_plus_start(points, points - centre, first, uniforms,
                                                  model.reg_covar, _EPS)
            # The same labels: the same counts, so the same weights to two
            # roundings of (count + eps) / n * n, within rtol 1e-15 anywhere.
            labels = _kmeans_plus_plus_labels(points, k, np.random.default_rng([0, k]))
            np.testing.assert_allclose(got[0] * points.shape[0],
                                       np.bincount(labels, minlength=k) + _EPS, rtol=1e-15)
            # The moments: numpy sums them in a BLAS product, in each CPU's
            # order, and the covariances cancel the squared means out of the
            # second moments (2.9e-12 relative on an AMD EPYC against a
            # 1e-12 once asked for): within FIT_RTOL of each array's scale.
            for name, a, b in zip(("weights", "means", "covariances"), got, expected,
                                  strict=True):
                _assert_fit_close(a, b, err_msg=name)


def test_compiled_em_reports_a_collapsed_component():
    points = np.vstack([np.zeros((50, 2)), np.ones((50, 2)) * 3])
    model = FuzzyGaussianMixture(2, reg_covar=0.0, random_state=0)
    with kernels.kernels("numba"), pytest.raises(ValueError, match="not positive definite"):
        model.fit(points)


def _candidates_equal(a, b) -> list[str]:
    """The plans' contract on one candidate: K, component, finger count and
    verdict exact; the rectangle within PIXEL_ATOL; S(R) within FIT_RTOL
    relative; the width and heights within METRES_ATOL."""
    problems = []
    for key in ("k", "component", "finger_overlap_px", "rejected"):
        if getattr(a, key) != getattr(b, key):
            problems.append(f"{key}: {getattr(a, key)!r} != {getattr(b, key)!r}")
    ra, rb = a.rectangle, b.rectangle
    if not np.allclose([*ra.center_px, ra.angle_rad, ra.width_px, ra.height_px],
                       [*rb.center_px, rb.angle_rad, rb.width_px, rb.height_px],
                       rtol=0, atol=PIXEL_ATOL):
        problems.append("rectangle")
    if (a.quality is None) != (b.quality is None) or (
            a.quality is not None and abs(a.quality - b.quality) > FIT_RTOL * abs(b.quality)):
        problems.append(f"quality {a.quality} != {b.quality}")
    if not np.allclose([a.width_m, a.top_height_m, a.fingertip_height_m],
                       [b.width_m, b.top_height_m, b.fingertip_height_m], rtol=0,
                       atol=METRES_ATOL):
        problems.append("width or heights")
    return problems


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["default", "scenarios"])
def test_plans_equal_on_both_paths(planner):
    compared = 0
    for view in all_views():
        config = view.config if planner == "default" else view.config.replace(
            **SCENARIO_PLANNER)
        plans = {}
        for path in kernels.CHOICES:
            with kernels.kernels(path):
                plans[path] = plan_grasp(view.mask, view.depth, view.intrinsics, view.gripper,
                                         config)
        # The plans' contract: the same K, verdicts, iterations and
        # candidates (_candidates_equal), the fits within FIT_RTOL, the
        # opening within METRES_ATOL and the pose within POSE_ATOL.
        a, b = plans["numba"], plans["numpy"]
        assert (a.found, a.k, a.iterations, a.reason) == (b.found, b.k, b.iterations, b.reason)
        assert len(a.candidates) == len(b.candidates), view.name
        for ca, cb in zip(a.candidates, b.candidates, strict=True):
            assert not _candidates_equal(ca, cb), (view.name, _candidates_equal(ca, cb))
        assert [f.k for f in a.fits] == [f.k for f in b.fits], view.name
        for fa, fb in zip(a.fits, b.fits, strict=True):
            for name in ("weights", "means", "covariances"):
                _assert_fit_close(getattr(fa, name), getattr(fb, name),
                                  err_msg=f"{view.name} K={fa.k} {name}")
        if a.found:
            assert abs(a.grasp.opening_m - b.grasp.opening_m) <= METRES_ATOL
            np.testing.assert_allclose(a.grasp.X_CG, b.grasp.X_CG, rtol=0, atol=POSE_ATOL)
        compared += 1
    assert compared == len(all_views()) >= 20


def test_kernel_switch():
    assert kernels.active_kernels() in kernels.CHOICES
    with kernels.kernels("numpy"):
        assert kernels.compiled() is None
        with kernels.kernels("numba"):
            assert kernels.compiled() is compiled
        assert kernels.active_kernels() == "numpy"
    with pytest.raises(ValueError, match="kernels must be one of"):
        kernels.use_kernels("fortran")


@pytest.mark.parametrize("choice, expected, loads_numba", [
    ("numpy", "numpy", False), ("numba", "numba", True), ("", "numba", True)])
def test_environment_picks_the_path(choice, expected, loads_numba):
    code = ("import sys; from fgm_drake import kernels; loaded = 'numba' in sys.modules; "
            "print(kernels.active_kernels(), 'numba' in sys.modules, loaded)")
    env = {**os.environ, kernels.ENVIRONMENT_VARIABLE: choice}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    # numba is imported when the path is first used, not with fgm_drake.
    assert out == [expected, str(loads_numba), "False"]


def test_environment_rejects_another_path():
    env = {**os.environ, kernels.ENVIRONMENT_VARIABLE: "cuda"}
    result = subprocess.run([sys.executable, "-c", "import fgm_drake"], env=env,
                            capture_output=True, text=True)
    assert result.returncode != 0 and "FGM_DRAKE_KERNELS must be one of" in result.stderr



def test_the_first_plan_in_a_process_loads_the_kernels_before_its_clock(monkeypatch):
    # plan_grasp calls compile_kernels.ready(), which runs the warm-up once per
    # process on the numba path (so no plan's timing_ms holds the loading),
    # never on the numpy path.
    from fgm_drake import compile_kernels

    view = next(iter(sim_views()))
    calls = []
    monkeypatch.setattr(compile_kernels, "_ready", False)
    monkeypatch.setattr(compile_kernels, "warm_up", lambda: calls.append(1) or 0.0)
    with kernels.kernels("numpy"):
        plan_grasp(view.mask, view.depth, view.intrinsics, view.gripper, view.config)
    assert calls == []
    with kernels.kernels("numba"):
        for _ in range(2):
            plan_grasp(view.mask, view.depth, view.intrinsics, view.gripper, view.config)
    assert calls == [1]


@pytest.mark.parametrize("seed", range(5))
def test_mask_extent_equals_opencv(seed):
    import cv2

    from fgm_drake.scene import _as_words

    rng = np.random.default_rng(seed)
    mask = np.zeros((int(rng.integers(1, 90)), 8 * int(rng.integers(1, 12))), bool)
    if seed:  # the first stays empty
        mask |= _blob_crop(rng, *mask.shape)
        mask[0, 0] = mask[-1, -1] = seed % 2 == 1  # the first and last byte of a word
    expected = ((0, 0, 0, 0, 0) if not mask.any() else
                (cv2.countNonZero(mask.view(np.uint8)),
                 *cv2.boundingRect(cv2.findNonZero(mask.view(np.uint8)))))
    assert compiled.mask_extent(_as_words(mask)) == expected
    # A bool array may hold other non-zero bytes than 1 (a view of uint8): still one pixel each.
    loud = mask.view(np.uint8) * np.uint8(rng.integers(2, 256))
    assert compiled.mask_extent(_as_words(loud.view(bool))) == expected
    assert _as_words(mask[:, :-1]) is None and _as_words(np.asfortranarray(mask[:3, :8].T)) is None


def test_single_gaussian_and_pose_equal_numpy_to_rounding():
    from fgm_drake.mixture import single_gaussian

    for view in list(sim_views())[:4]:
        scene = ObjectScene.from_mask(view.mask, view.depth, view.intrinsics, view.gripper,
                                      view.config)
        with kernels.kernels("numpy"):
            expected = single_gaussian(scene.points_px, 1e-3)
        with kernels.kernels("numba"):
            got = single_gaussian(scene.points_px, 1e-3)
        # The fit within FIT_RTOL (numpy's covariance is a BLAS product).
        _assert_fit_close(got[0], expected[0], err_msg="mean")
        _assert_fit_close(got[1], expected[1], err_msg="covariance")
        rect = GraspRectangle(tuple(got[0]), 0.7, 30.0, 15.0)
        with kernels.kernels("numpy"):
            expected_pose = scene.pose(rect, 0.03, 0.01)
        with kernels.kernels("numba"):
            got_pose = scene.pose(rect, 0.03, 0.01)
        # X_CG's unit axes and position [m] (about 1) from 3-term dot and
        # cross products, numpy's by BLAS: ~1e-16 apart; within 1e-12 here
        # (the plans' contract is 1e-6 m).
        np.testing.assert_allclose(got_pose, expected_pose, rtol=0, atol=1e-12)


def test_minor_axes_equal_numpy():
    from fgm_drake.rectangle import rectangles_from_gaussians

    rng = np.random.default_rng(11)
    a = rng.normal(size=(40, 2, 2)) * rng.uniform(0.1, 30, (40, 1, 1))
    covariances = a @ a.transpose(0, 2, 1) + np.eye(2) * 1e-3
    covariances[0] = np.diag([4.0, 4.0])  # round: any axis is an eigenvector
    covariances[1] = np.diag([9.0, 1.0])
    means = rng.uniform(0, 640, (40, 2))
    with kernels.kernels("numpy"):
        expected = rectangles_from_gaussians(means, covariances)
    with kernels.kernels("numba"):
        got = rectangles_from_gaussians(means, covariances)
    # Each side's LAPACK syevd (numpy's and the one numba calls may be other
    # builds, dispatched per CPU): the rectangles (centres copied, angles
    # and widths from the eigenpairs of well-separated 2 x 2 eigenvalues or
    # of exactly diagonal matrices) within 1e-9 px and rad, far below the
    # plans' 1e-6.
    assert len(got) == len(expected)
    for a, b in zip(got, expected, strict=True):
        assert a.center_px == b.center_px
        np.testing.assert_allclose([a.angle_rad, a.width_px, a.height_px],
                                   [b.angle_rad, b.width_px, b.height_px], rtol=0, atol=1e-9)


def test_row_means_equal_numpy_to_rounding():
    # S(R) is its pairs' scores' mean: summed in order where numpy sums
    # pairwise. Both within the sequential sum's error bound, n eps sum|x|
    # (pairwise is tighter), of the exact mean: compared within twice that,
    # which holds on any CPU and for any order.
    rng = np.random.default_rng(12)
    eps = np.finfo(float).eps
    for shape in ((1, 1), (3, 7), (5, 100), (2, 129), (4, 1000)):
        values = rng.normal(size=shape) * 10.0 ** rng.integers(-3, 4, shape)
        n = shape[1]
        bound = 2 * n * eps * np.abs(values).sum(axis=1) / n
        got = compiled.row_means(values)
        assert np.all(np.abs(got - values.mean(axis=1)) <= bound)
    # Scores in [0, 1], as S(R) averages them: well within S(R)'s 1e-9.
    scores = rng.uniform(size=(40, 100))
    np.testing.assert_allclose(compiled.row_means(scores), scores.mean(axis=1), rtol=1e-13)


def test_kinect_noise_equals_numpy_to_the_last_bit():
    # Exact: elementwise float64 operations in numpy's order, then rounded
    # to float32 (see the module docstring); a rounding apart could move a
    # quantised depth by a whole step.
    from fgm_drake.kinect import KINECT_V1_NOISE, KinectDepthNoiseModel

    rng = np.random.default_rng(4)
    depth = rng.uniform(0.4, 4.5, (48, 64)).astype(np.float32)
    depth[0, :8] = [0.0, np.inf, -np.inf, np.nan, -1.0, 0.0, 1e-30, 0.5]
    normal = rng.standard_normal(depth.shape)
    for model in (KINECT_V1_NOISE, KinectDepthNoiseModel(quantization_per_m=0.0)):
        with kernels.kernels("numpy"):
            expected = model.apply(depth, normal)
        with kernels.kernels("numba"):
            got = model.apply(depth, normal)
        assert got.dtype == expected.dtype == np.float32
        np.testing.assert_array_equal(got, expected)
        assert not np.array_equal(got[1:], depth[1:])  # the noise is there
        np.testing.assert_array_equal(got[0, 1:4], depth[0, 1:4])  # invalid depths kept


def test_rgbd_foreground_equals_numpy_to_the_last_bit():
    # Exact: each pixel's float32 operations are elementwise and in numpy's
    # order (see the module docstring), and the mask is a comparison of them.
    from fgm_drake.config import PlannerConfig
    from fgm_drake.segmentation import _foreground, segment
    from fgm_drake.synthetic import render

    rng = np.random.default_rng(8)
    cases = []
    for shape in ("mouse", "scissors", "ring"):
        scene = render(shape, yaw_rad=rng.uniform(-3, 3), depth_noise=True, seed=5)
        cases.append((scene.color, scene.depth, scene.background_color, scene.background_depth))
    color, background = (rng.integers(0, 256, (60, 80, 3), dtype=np.uint8) for _ in range(2))
    depth = rng.uniform(0.5, 1.5, (60, 80)).astype(np.float32)
    background_depth = (depth + rng.normal(0.0, 0.02, depth.shape)).astype(np.float32)
    depth[0, :5] = [0.0, np.nan, np.inf, -1.0, 0.7]
    background_depth[1, :5] = [0.0, np.nan, np.inf, -1.0, 0.7]
    cases.append((color, depth, background, background_depth))
    configs = (PlannerConfig(), PlannerConfig().replace(depth_scale_m=0.003, rgbd_threshold=0.1,
                                                        color_weight=0.3))
    for config in configs:
        for images in cases:
            with kernels.kernels("numpy"):
                expected, expected_mask = _foreground(*images, config), segment(*images, config)
            with kernels.kernels("numba"):
                got, got_mask = _foreground(*images, config), segment(*images, config)
            np.testing.assert_array_equal(got, expected)
            np.testing.assert_array_equal(got_mask, expected_mask)
            assert 0 < expected.sum() < expected.size


def test_rgbd_foreground_reports_missing_depth_as_numpy_does():
    from fgm_drake.config import PlannerConfig
    from fgm_drake.segmentation import segment

    color = np.zeros((20, 30, 3), np.uint8)
    depth = np.full((20, 30), 0.8, np.float32)
    for path in ("numpy", "numba"):
        with kernels.kernels(path), pytest.raises(ValueError, match="background_depth has no "
                                                                     "valid pixel"):
            segment(color, depth, color, np.zeros_like(depth), PlannerConfig())
