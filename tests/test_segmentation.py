import numpy as np
import pytest

from fgm_drake import PlannerConfig, intersection_over_union, segment
from fgm_drake.segmentation import clean_mask

COLOR_ONLY = PlannerConfig(segmentation="color")


def _iou(scene, config=None):
    mask = segment(
        scene.color, scene.depth, scene.background_color, scene.background_depth, config
    )
    return intersection_over_union(mask, scene.true_mask)


def test_shadow_is_kept_out_by_depth_but_not_by_colour(scene_cache):
    # A cast shadow changes colour and not depth (paper Fig. 4, stapler).
    scene = scene_cache(
        "glue", shadow_offset_m=(0.015, 0.02), shadow_darkening=0.6, depth_noise=True, seed=3
    )
    rgbd, color_only = _iou(scene), _iou(scene, COLOR_ONLY)
    assert rgbd > 0.9
    assert color_only < 0.8
    assert rgbd > color_only + 0.15


def test_low_contrast_object_is_found_by_depth_but_not_by_colour(scene_cache):
    # An object nearly the table's colour (paper Fig. 4, tape).
    scene = scene_cache(
        "mouse", table_rgb=(150, 150, 150), color_rgb=(158, 154, 150), depth_noise=True, seed=4
    )
    rgbd, color_only = _iou(scene), _iou(scene, COLOR_ONLY)
    assert rgbd > 0.9
    assert color_only < 0.5


def test_plain_scene_is_segmented_by_both(scene_cache):
    scene = scene_cache("stick", yaw_rad=0.7, depth_noise=True, seed=5)
    assert _iou(scene) > 0.93
    assert _iou(scene, COLOR_ONLY) > 0.93


def test_tape_hole_stays_open_while_speckle_holes_are_filled():
    raw = np.zeros((100, 100), bool)
    yy, xx = np.mgrid[:100, :100]
    r = np.hypot(xx - 50, yy - 50)
    raw[(r < 30) & (r > 18)] = True  # ring, hole area ~1000 px
    raw[50, 72] = raw[51, 72] = False  # a 2-px speckle hole in the wall
    cleaned = clean_mask(raw, PlannerConfig())
    assert cleaned[50, 72] and cleaned[51, 72]
    assert not cleaned[50, 50]


def test_the_largest_component_is_kept():
    raw = np.zeros((60, 60), bool)
    raw[5:25, 5:25] = True  # 400 px
    raw[40:50, 40:50] = True  # 100 px
    config = PlannerConfig()
    assert clean_mask(raw, config)[10, 10] and not clean_mask(raw, config)[45, 45]


def test_empty_scene_gives_an_empty_mask(scene_cache):
    scene = scene_cache("glue", seed=6)
    mask = segment(
        scene.background_color, scene.background_depth, scene.background_color,
        scene.background_depth,
    )
    assert mask.dtype == bool and not mask.any()


def test_bad_inputs_say_what_is_wrong(scene_cache):
    s = scene_cache("glue", seed=6)
    with pytest.raises(ValueError, match="same size"):
        segment(s.color[:-1], s.depth, s.background_color, s.background_depth)
    with pytest.raises(ValueError, match="dtype uint8"):
        segment(s.color.astype(float), s.depth, s.background_color, s.background_depth)
    with pytest.raises(ValueError, match=r"shape \(H, W, 3\)"):
        segment(s.color[..., :2], s.depth, s.background_color, s.background_depth)
    with pytest.raises(ValueError, match="float metres"):
        segment(s.color, (s.depth * 1000).astype(np.uint16), s.background_color,
                s.background_depth)
    with pytest.raises(ValueError, match="no valid pixel"):
        segment(s.color, np.zeros_like(s.depth), s.background_color, s.background_depth)
    with pytest.raises(ValueError, match="needs depth"):
        segment(s.color, None, s.background_color, None)
    # Colour-only needs no depth at all.
    assert segment(s.color, None, s.background_color, None, COLOR_ONLY).any()
