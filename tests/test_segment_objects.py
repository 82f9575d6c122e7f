"""segment_objects: several objects, split where they touch, on synthetic
scenes with known label images."""

import numpy as np
import pytest

from fgm_drake import PlannerConfig, segment, segment_objects
from fgm_drake.segmentation import (
    concave_crease_edges,
    depth_jump_edges,
    object_ious,
    object_split_edges,
    split_touching_objects,
)
from fgm_drake.synthetic import Footprint, Placement, box, render_objects

# A 3.5 cm mouse and a glue stick 1.5 cm tall touching its side, both the
# same colour, so only depth can tell them apart. The mouse is nearer the
# tilted camera (which looks towards +y), so its top hides the glue's edge:
# the synthetic renderer draws no side walls, and the other order would
# leave a gap of table between the two tops.
TOUCHING = (
    Placement("mouse", x_m=0.0, y_m=-0.030, color_rgb=(40, 90, 200)),
    Placement("glue", x_m=0.0, y_m=0.013, height_m=0.015, color_rgb=(40, 90, 200)),
)


def _labels(scene, config=None):
    return segment_objects(
        scene.color, scene.depth, scene.background_color, scene.background_depth, config
    )


def test_two_separate_objects_get_two_labels():
    scene = render_objects(
        [Placement("glue", x_m=-0.08, y_m=0.0, yaw_rad=0.4), Placement("ring", x_m=0.08)],
        tilt_rad=0.4,
        seed=1,
    )
    labels = _labels(scene)
    assert labels.dtype == np.int32 and labels.shape == scene.true_labels.shape
    assert labels.max() == 2
    assert set(np.unique(labels)) == {0, 1, 2}
    assert np.all(object_ious(labels, scene.true_labels) > 0.97)


def test_touching_objects_are_one_component_yet_split_along_the_contact():
    scene = render_objects(TOUCHING, tilt_rad=0.5, distance_m=1.0, seed=2)
    # The premise: without the split they are one object.
    unsplit = _labels(scene, PlannerConfig(split_depth_step_m=0))
    assert unsplit.max() == 1
    labels = _labels(scene)
    assert labels.max() == 2
    ious = object_ious(labels, scene.true_labels)
    assert np.all(ious >= 0.9), ious
    # The two objects get different labels (not one label covering both).
    mouse_label = np.bincount(labels[scene.true_labels == 1]).argmax()
    glue_label = np.bincount(labels[scene.true_labels == 2]).argmax()
    assert glue_label != mouse_label and 0 not in (glue_label, mouse_label)


@pytest.mark.parametrize("tilt_rad", [0.0, 0.5])
@pytest.mark.parametrize("seed", [3, 4, 5])
def test_touching_split_survives_kinect_depth_noise(tilt_rad, seed):
    scene = render_objects(TOUCHING, tilt_rad=tilt_rad, distance_m=1.0, depth_noise=True,
                           seed=seed)
    labels = _labels(scene)
    assert labels.max() == 2
    assert np.all(object_ious(labels, scene.true_labels) >= 0.9)


@pytest.mark.parametrize(
    ("shape", "kwargs"),
    [
        ("ring", {"tilt_rad": 0.4, "depth_noise": True, "seed": 6}),  # a hole that stays
        ("scissors", {"yaw_rad": 0.5, "depth_noise": True, "seed": 7}),
        ("glue", {"shadow_offset_m": (0.015, 0.02), "depth_noise": True, "seed": 8}),
    ],
)
def test_one_object_gives_one_label_equal_to_segment(scene_cache, shape, kwargs):
    scene = scene_cache(shape, **kwargs)
    mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    labels = _labels(scene)
    assert labels.max() == 1
    np.testing.assert_array_equal(labels > 0, mask)


def test_specks_below_the_minimum_area_are_dropped():
    # A 9 mm square seen about 0.78 m away covers about 6 x 6 px.
    small = Footprint("small", (box(0, 0, 0.009, 0.009),), 0.02, (200, 40, 40))
    scene = render_objects(
        [Placement("mouse", x_m=-0.05), Placement(small, x_m=0.1, y_m=0.05)], seed=9
    )
    speck_area = int(np.count_nonzero(scene.true_labels == 2))
    assert 20 < speck_area < 80
    dropped = _labels(scene, PlannerConfig(min_object_area_px=speck_area + 10))
    kept = _labels(scene, PlannerConfig(min_object_area_px=speck_area - 10))
    assert dropped.max() == 1 and kept.max() == 2
    assert object_ious(kept, scene.true_labels)[1] > 0.8


def test_labels_are_deterministic_and_numbered_from_the_top():
    scene = render_objects(
        [Placement("glue", y_m=0.07), Placement("mouse", y_m=-0.07)],
        depth_noise=True, seed=10,
    )
    first, second = _labels(scene), _labels(scene)
    np.testing.assert_array_equal(first, second)
    top_rows = [np.flatnonzero((first == k).any(axis=1))[0] for k in (1, 2)]
    assert top_rows[0] < top_rows[1]


def test_colour_only_segmentation_does_not_split():
    scene = render_objects(
        [TOUCHING[0], Placement("glue", y_m=0.013, height_m=0.015, color_rgb=(200, 40, 40))],
        seed=11,
    )
    labels = _labels(scene, PlannerConfig(segmentation="color"))
    assert labels.max() == 1


def test_depth_jump_edges_mark_both_sides_of_a_step_and_ignore_holes():
    depth = np.full((5, 8), 1.0, np.float32)
    depth[:, 4:] = 0.97  # a 3 cm step between columns 3 and 4
    depth[0, 6] = 0.0  # a sensor hole
    depth[4, 1] = np.nan
    edges = depth_jump_edges(depth, step_m=0.01)
    expected = np.zeros_like(edges)
    expected[:, 3:5] = True
    np.testing.assert_array_equal(edges, expected)
    assert not depth_jump_edges(depth, step_m=0.05).any()


def test_split_regrows_edge_pixels_into_the_nearest_object():
    mask = np.zeros((10, 20), bool)
    mask[2:8, 2:18] = True
    edges = np.zeros_like(mask)
    edges[:, 9:11] = True
    labels = split_touching_objects(mask, edges, min_area_px=10)
    assert labels.max() == 2
    np.testing.assert_array_equal(labels > 0, mask)  # every mask pixel labelled
    assert np.all(labels[2:8, 2:10] == 1) and np.all(labels[2:8, 10:18] == 2)
    # A region too small to be an object joins its neighbour instead.
    assert split_touching_objects(mask, edges, min_area_px=100).max() == 1


def test_object_ious_against_a_direct_count():
    truth = np.zeros((4, 6), np.int32)
    truth[:, :3] = 1
    truth[:, 3:] = 2
    labels = np.zeros_like(truth)
    labels[:, :4] = 5  # covers object 1 and a column of object 2
    # Object 1: 12 px shared of 16; object 2: 4 px shared of 12 + 16 - 4.
    np.testing.assert_allclose(object_ious(labels, truth), [12 / 16, 4 / 24])
    np.testing.assert_allclose(object_ious(np.zeros_like(truth), truth), [0.0, 0.0])
    with pytest.raises(ValueError, match="differ in shape"):
        object_ious(labels[:, :5], truth)


def test_negative_split_step_is_rejected():
    with pytest.raises(ValueError, match="split_depth_step_m"):
        PlannerConfig(split_depth_step_m=-0.01)


def test_split_edges_continue_along_weaker_jumps_and_drop_isolated_ones():
    step = 0.014
    depth = np.full((12, 12), 1.0, np.float32)
    depth[:, 6:] = 0.98  # a 2 cm jump between columns 5 and 6 ...
    depth[4:7, 6:] = 0.99  # ... only 1 cm (above 0.6 * step, below step) in rows 4-6
    depth[10, 1] = 1.01  # an isolated 1 cm noise spike
    jumps = depth_jump_edges(depth, step)
    assert not jumps[4:7].any()  # the plain jumps leave a gap in the line
    edges = object_split_edges(depth, step)
    assert edges[:, 5:7].all()  # the line is closed
    assert not edges[8:, :3].any()  # the spike is gone
    mask = np.ones_like(edges)
    assert split_touching_objects(mask, edges, min_area_px=10).max() == 2
    assert split_touching_objects(mask, jumps, min_area_px=10).max() == 1


def test_jumps_method_is_selectable():
    scene = render_objects(TOUCHING, tilt_rad=0.5, distance_m=1.0, depth_noise=True, seed=12)
    labels = _labels(scene, PlannerConfig(split_edges="jumps", split_depth_step_m=0.008))
    assert labels.max() == 2
    with pytest.raises(ValueError, match="split_edges"):
        PlannerConfig(split_edges="canny")


def _fold(slopes_m_per_px, rows=20, columns=40, start_m=1.0):
    """A depth image whose columns follow piecewise-linear slopes [m/px]:
    (left slope, right slope) either side of the middle column."""
    left, right = slopes_m_per_px
    u = np.arange(columns) - columns // 2
    profile = start_m + np.where(u < 0, left * u, right * u)
    return np.tile(profile.astype(np.float32), (rows, 1))


def test_concave_creases_are_found_where_the_depth_folds_and_nowhere_else():
    within = np.ones((20, 40), bool)
    # Depth rising 3 mm/px then falling 6 mm/px: one object's side rising
    # from another's top (a fold of 9 mm/px; with 1 px smoothing its
    # curvature peaks at 9 / sqrt(2 pi) = 3.6 mm/px^2).
    valley = concave_crease_edges(_fold((0.003, -0.006)), 0.002, within)
    assert valley[:, 19:22].all()
    assert not valley[:, :15].any() and not valley[:, 25:].any()
    # A convex edge (falling then rising) and a plane make no crease.
    assert not concave_crease_edges(_fold((-0.003, 0.002)), 0.002, within).any()
    assert not concave_crease_edges(_fold((0.002, 0.002)), 0.002, within).any()
    # Nor does the outline of the region: depth outside it is ignored.
    plane = _fold((0.002, 0.002))
    plane[:, 30:] = 0.5
    assert not concave_crease_edges(plane, 0.002, within & (plane > 0.6)).any()


def test_a_fold_with_no_jump_is_split_only_with_creases():
    depth = _fold((0.003, -0.006))
    mask = np.ones(depth.shape, bool)
    jumps = object_split_edges(depth, 0.014, mask)
    assert split_touching_objects(mask, jumps, min_area_px=30).max() == 1
    creases = concave_crease_edges(depth, 0.002, mask)
    labels = split_touching_objects(mask, jumps | creases, min_area_px=30)
    assert labels.max() == 2
    assert np.all(labels[:, :18] == 1) and np.all(labels[:, 22:] == 2)


def test_creases_do_not_fire_on_kinect_noise_over_a_tilted_top():
    rng = np.random.default_rng(13)
    depth = _fold((0.002, 0.002), rows=60, columns=80)
    depth += rng.normal(0.0, 0.0025, depth.shape).astype(np.float32)  # Kinect at 1 m
    edges = concave_crease_edges(depth, 0.002, np.ones(depth.shape, bool))
    assert np.count_nonzero(edges) < 0.01 * edges.size
