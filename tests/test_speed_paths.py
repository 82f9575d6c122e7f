"""The planner's fast paths give the numbers of the plain ones they replace
(issue 10): seeded pair draws, kept generators, batched rectangles, the
finger test's two sorted axes and the openings found in the judge's finger
test."""

import numpy as np
import pytest
from reference_cases import sim_views, synthetic_views

from fgm_drake import ObjectScene, plan_grasp
from fgm_drake._seeded import fresh_rng
from fgm_drake.quality import (
    _batch_pair_coordinates,
    _pair_coordinates,
    count_points_in_quads,
    points_in_convex_polygon,
)
from fgm_drake.rectangle import (
    GraspRectangle,
    RectangleBatch,
    rectangle_from_gaussian,
    rectangles_from_gaussians,
)


def test_seeded_pair_draws_equal_a_fresh_generators():
    rects = [GraspRectangle((100.0 + i, 80.0), 0.3 * i, 30.0 + 7 * i, 15.0 + 3 * i)
             for i in range(4)]
    batch = RectangleBatch.of(rects)
    for n_pairs in (1, 100):
        s, t = _batch_pair_coordinates(batch, n_pairs, [(0, 3, i) for i in range(4)])
        for i, rect in enumerate(rects):
            expected = _pair_coordinates(rect, n_pairs, np.random.default_rng([0, 3, i]))
            assert np.array_equal(s[i], expected[:, 0]) and np.array_equal(t[i], expected[:, 1])


def test_fresh_rng_draws_as_a_new_generator():
    for seed in (0, (0, 2), 7, (0, 2)):
        fresh_rng(seed).random(3)  # used, then asked for again
        expected = np.random.default_rng(list(seed) if isinstance(seed, tuple) else seed)
        assert np.array_equal(fresh_rng(seed).random(5), expected.random(5))


def test_rectangles_from_gaussians_equal_one_by_one():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5, 2, 2)) * 10
    covariances = a @ a.transpose(0, 2, 1) + 1e-3 * np.eye(2)
    means = rng.uniform(0, 600, (5, 2))
    batched = rectangles_from_gaussians(means, covariances)
    assert batched == [rectangle_from_gaussian(m, c) for m, c in zip(means, covariances,
                                                                       strict=True)]


def test_count_points_in_quads_equals_the_edge_test_on_both_axes():
    rng = np.random.default_rng(5)
    points = rng.uniform(-1, 1, (3000, 2))
    points = points[np.argsort(points[:, 0])]
    centre = rng.uniform(-1, 1, (40, 1, 2))
    angle = rng.uniform(0, np.pi, (40, 1))
    along = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    across = np.stack([-np.sin(angle), np.cos(angle)], axis=-1)
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    corners = centre + 0.5 * signs[None, :, :1] * along + 0.05 * signs[None, :, 1:] * across
    expected = [int(points_in_convex_polygon(points, quad).sum()) for quad in corners]
    y_order = np.argsort(points[:, 1])

    def everyone(quad, point):
        return np.ones(quad.shape, bool)

    for by_y in (None, (y_order, points[y_order, 1])):
        assert count_points_in_quads(points, corners, everyone, by_y=by_y).tolist() == expected


@pytest.mark.parametrize("selection", ["paper", "hold"])
@pytest.mark.parametrize("finger_check", ["points", "hidden"])
def test_openings_from_the_judge_equal_free_opening(finger_check, selection):
    checked = 0
    for view in [*synthetic_views(), *sim_views()]:
        config = view.config.replace(finger_check=finger_check, selection=selection)
        plan = plan_grasp(view.mask, view.depth, view.intrinsics, view.gripper, config)
        if plan.found:
            # A new scene measures the opening afresh, with no judge before it.
            scene = ObjectScene.from_mask(view.mask, view.depth, view.intrinsics,
                                          view.gripper, config)
            assert plan.grasp.opening_m == scene.free_opening(plan.grasp.candidate, config)
            checked += 1
    assert checked > 10


@pytest.mark.parametrize("method", ["em", "fuzzy"])
def test_two_component_e_step_equals_the_general_one(method):
    from fgm_drake.mixture import _e_step

    rng = np.random.default_rng(11)
    for _ in range(200):
        points_h = np.ones((3, 500))
        points_h[:2] = rng.normal(size=(2, 500)) * rng.uniform(1, 50)
        maps = rng.normal(size=(4, 3)) * rng.uniform(0.01, 2)
        constants = rng.normal(size=2) * 5
        # A third component of weight 0 adds nothing, and takes the general path.
        maps3 = np.vstack([maps, np.zeros((2, 3))])
        constants3 = np.append(constants, -np.inf)
        likelihood, weights = _e_step(points_h, maps, constants, method, 1.2)
        likelihood3, weights3 = _e_step(points_h, maps3, constants3, method, 1.2)
        assert likelihood == likelihood3
        assert np.array_equal(weights, weights3[:2])
