"""segment_objects with PlannerConfig.split_color_edges: objects lying on
each other in a heap split where a colour boundary is also a depth step
smaller than split_depth_step_m; two-coloured objects and one object's
own steps stay whole."""

import math

import numpy as np
import pytest

from fgm_drake import PlannerConfig, segment_objects
from fgm_drake.segmentation import boundary_depth_steps, color_edges, materials_differ
from fgm_drake.synthetic import Footprint, Placement, box, render_objects

COLOR_SPLIT = PlannerConfig(split_color_edges=True)


def _labels(scene, config):
    return segment_objects(scene.color, scene.depth, scene.background_color,
                           scene.background_depth, config)


def _iou(mask, truth):
    return np.count_nonzero(mask & truth) / np.count_nonzero(mask | truth)


def _best_label(labels, truth):
    counts = np.bincount(labels[truth], minlength=labels.max() + 1)
    counts[0] = 0
    return int(np.argmax(counts))


def _plate_on_block(plate_rgb, block_rgb=(60, 60, 200), plate_thickness_m=0.006, seed=3):
    """A 4 cm block and a plate ``plate_thickness_m`` thick lying on it,
    within its top (the plate's outline is a step far under the 14 mm
    split step), noisy Kinect depth."""
    block = Footprint("block", (box(0.0, 0.0, 0.12, 0.07),), 0.04, block_rgb)
    plate = Footprint("plate", (box(0.0, 0.0, 0.07, 0.03),), 0.04 + plate_thickness_m,
                      plate_rgb)
    return render_objects([Placement(block), Placement(plate, x_m=0.01, y_m=0.005, yaw_rad=0.3)],
                          tilt_rad=0.5, distance_m=1.0, depth_noise=True, seed=seed)


def test_thin_object_of_another_colour_lying_on_another_splits_with_the_option():
    scene = _plate_on_block(plate_rgb=(200, 160, 30))
    block, plate = scene.true_labels == 1, scene.true_labels == 2
    # The premise: the depth split alone keeps them one object.
    assert _labels(scene, PlannerConfig()).max() == 1
    labels = _labels(scene, COLOR_SPLIT)
    assert labels.max() == 2
    assert _best_label(labels, block) != _best_label(labels, plate)
    assert _iou(labels == _best_label(labels, block), block) >= 0.9
    assert _iou(labels == _best_label(labels, plate), plate) >= 0.9


def test_same_colour_step_stays_one_label():
    """A raised part in the block's own material under other light (a
    stapler's arm over its base): a depth step, yet no change of material."""
    scene = _plate_on_block(plate_rgb=(80, 80, 255), plate_thickness_m=0.008)
    assert not materials_differ((60, 60, 200), (80, 80, 255))
    assert _labels(scene, COLOR_SPLIT).max() == 1


def test_two_coloured_object_stays_one_label():
    """A handle and a shaft of different colours on one continuous surface
    (a screwdriver): a colour edge with no depth step."""
    handle = Footprint("handle", (box(0.0, 0.0, 0.08, 0.03),), 0.03, (220, 180, 30))
    shaft = Footprint("shaft", (box(0.0, 0.0, 0.08, 0.03),), 0.03, (40, 40, 45))
    scene = render_objects([Placement(handle, x_m=-0.04), Placement(shaft, x_m=0.04)],
                           tilt_rad=0.5, distance_m=1.0, depth_noise=True, seed=4)
    labels = _labels(scene, COLOR_SPLIT)
    assert labels.max() == 1
    assert _iou(labels > 0, scene.true_labels > 0) >= 0.95


def test_one_colour_changes_nothing():
    scene = _plate_on_block(plate_rgb=(60, 60, 200), plate_thickness_m=0.006, seed=5)
    np.testing.assert_array_equal(_labels(scene, COLOR_SPLIT), _labels(scene, PlannerConfig()))


def test_the_option_never_joins_labels_the_depth_split_made():
    # Two blocks of different colours, one 3 cm taller: the depth jump splits them.
    low = Footprint("low", (box(0.0, 0.0, 0.08, 0.04),), 0.02, (200, 40, 40))
    high = Footprint("high", (box(0.0, 0.0, 0.08, 0.04),), 0.05, (40, 40, 200))
    scene = render_objects([Placement(low, y_m=0.02), Placement(high, y_m=-0.02)],
                           tilt_rad=0.5, distance_m=1.0, depth_noise=True, seed=6)
    without = _labels(scene, PlannerConfig())
    assert without.max() == 2
    with_option = _labels(scene, COLOR_SPLIT)
    for label in range(1, 3):
        # Every label with the option lies inside one label without it.
        assert np.unique(without[with_option == label]).size == 1


def test_boundary_depth_steps_follow_the_surface_across_the_boundary():
    """A plane sloping 3 mm a pixel, cut in two along a column: no step;
    raised by 5 mm on one side: a 5 mm step, both despite noise."""
    rng = np.random.default_rng(0)
    rows, cols = np.mgrid[0:40, 0:40]
    depth = (1.0 + 0.003 * cols + 0.001 * rows).astype(np.float32)
    depth += rng.normal(0.0, 0.0015, depth.shape).astype(np.float32)
    fragments = np.where(cols < 20, 1, 2).astype(np.int32)
    (pair, (step, count)), = boundary_depth_steps(depth, fragments, 3).items()
    assert pair == (1, 2) and count == 40
    assert step < 0.001
    raised = np.where(cols < 20, depth - 0.005, depth).astype(np.float32)
    (_, (step, _)), = boundary_depth_steps(raised, fragments, 3).items()
    assert step == pytest.approx(0.005, abs=0.001)


def test_materials_differ_by_direction_or_brightness_not_shading():
    assert not materials_differ((100, 100, 100), (200, 200, 200))  # one grey, lit twice as bright
    assert materials_differ((20, 30, 90), (22, 22, 24))  # a blue body, a black cap
    assert materials_differ((10, 10, 10), (120, 120, 120))  # black on grey


def test_color_edges_mark_both_sides_within_the_mask():
    color = np.zeros((6, 6, 3), np.uint8)
    color[:, 3:] = (0, 0, 20)  # 20 / 255 = 0.078 in one channel
    edges = color_edges(color, 0.035)
    assert edges[:, 2:4].all() and not edges[:, :2].any() and not edges[:, 4:].any()
    assert not color_edges(color, 0.1).any()
    within = np.zeros((6, 6), bool)
    within[:, 3:] = True
    assert not color_edges(color, 0.035, within=within).any()


@pytest.mark.parametrize(("field", "value"), [
    ("split_color_edges", 1),
    ("split_color_edges", "yes"),
    ("split_color_edge_step", 0.0),
    ("split_color_edge_step", 1.0),
    ("split_color_edge_step", math.nan),
    ("split_color_edge_step", "0.03"),
    ("split_color_depth_step_m", 0.0),
    ("split_color_depth_step_m", -0.004),
    ("split_color_depth_step_m", math.inf),
])
def test_bad_color_split_settings_are_clear_errors(field, value):
    with pytest.raises(ValueError, match=f"PlannerConfig.{field}"):
        PlannerConfig(**{field: value})


def test_option_is_off_by_default():
    assert PlannerConfig().split_color_edges is False
