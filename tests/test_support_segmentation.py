"""Segmentation without a background (fgm_drake.support_segmentation): the
support plane fitted to the depth image, objects as what stands above it,
on synthetic frames with the artefacts of a real depth camera (holes,
flying pixels, noise growing with distance) and known label images."""

import cv2
import numpy as np
import pytest

from fgm_drake import PlannerConfig, segment, segment_objects
from fgm_drake.segmentation import _segment_objects, object_ious
from fgm_drake.support_segmentation import (
    _block_minimum,
    _mean_by_key,
    components_with_boxes,
    connected_components,
    fit_support_plane,
    flying_pixels,
    plane_foreground,
    split_by_height,
)
from fgm_drake.synthetic import Placement, render_objects

PLANE = PlannerConfig(segmentation="plane")

# Four objects apart, and a 3.5 cm mouse with a 1.5 cm glue stick touching
# its side (the pair of tests/test_segment_objects.py, told apart by depth).
OBJECTS = (
    Placement("glue", x_m=-0.12, y_m=0.08, yaw_rad=0.4),
    Placement("ring", x_m=0.12, y_m=0.09),
    Placement("stick", x_m=-0.10, y_m=-0.10, yaw_rad=-0.3),
    Placement("pliers", x_m=0.13, y_m=-0.10, yaw_rad=1.0),
    Placement("mouse", x_m=0.0, y_m=-0.030, color_rgb=(40, 90, 200)),
    Placement("glue", x_m=0.0, y_m=0.013, height_m=0.015, color_rgb=(40, 90, 200)),
)


def _camera_artefacts(scene, seed=0):
    """The scene's depth [m] with what a real camera adds: a hole in the
    mouse's top (a black patch), a shadow strip of no depth beside the
    first glue stick, flying pixels (readings between the two surfaces) on
    half the table pixels next to an object, and 0.5 % of pixels dropped.
    Returns the depth, the hole's and the shadow's (H, W) bool masks."""
    rng = np.random.default_rng(seed)
    depth = scene.depth.copy()
    truth = scene.true_labels
    rows, cols = np.nonzero(truth == 5)
    r0, c0 = int(np.median(rows)), int(np.median(cols))
    hole = np.zeros(truth.shape, bool)
    hole[r0 - 4:r0 + 4, c0 - 4:c0 + 4] = True
    depth[hole] = 0
    # The shadow: table pixels within 4 px to the right of the first glue stick.
    glue = truth == 1
    shifted = np.zeros_like(glue)
    for shift in range(1, 5):
        shifted[:, shift:] |= glue[:, :-shift]
    shadow = shifted & (truth == 0)
    depth[shadow] = 0
    # Flying pixels: a table pixel beside an object reads between the two.
    objects = truth > 0
    near = np.zeros_like(objects)
    near[1:] |= objects[:-1]
    near[:-1] |= objects[1:]
    near[:, 1:] |= objects[:, :-1]
    near[:, :-1] |= objects[:, 1:]
    beside = near & ~objects & ~shadow & (rng.random(truth.shape) < 0.5)
    object_depth = np.where(objects, scene.depth, 0)
    nearest_object = np.maximum.reduce([np.roll(object_depth, s, axis=a)
                                        for a in (0, 1) for s in (1, -1)])
    depth[beside] = 0.5 * (depth[beside] + nearest_object[beside])
    depth[rng.random(truth.shape) < 0.005] = 0
    return depth.astype(np.float32), hole, shadow


@pytest.fixture(scope="module")
def camera_frame():
    scene = render_objects(OBJECTS, tilt_rad=0.4, distance_m=0.8, depth_noise=True, seed=3)
    depth, hole, shadow = _camera_artefacts(scene)
    return scene, depth, hole, shadow


def test_every_object_is_one_label_without_a_background(camera_frame):
    scene, depth, hole, shadow = camera_frame
    labels = segment_objects(scene.color, depth, config=PLANE)
    assert labels.max() == len(OBJECTS)
    ious = object_ious(labels, scene.true_labels)
    assert np.all(ious > 0.85), ious
    # Each true object's pixels are mostly one label, and no two objects share one.
    owners = [np.bincount(labels[scene.true_labels == k]).argmax()
              for k in range(1, len(OBJECTS) + 1)]
    assert 0 not in owners and len(set(owners)) == len(OBJECTS)
    # The hole in the mouse's top is the mouse's; the shadow is nobody's.
    assert np.all(labels[hole] == owners[4])
    assert np.count_nonzero(labels[shadow]) < 0.05 * np.count_nonzero(shadow)


def test_the_plane_found_is_the_table_despite_the_artefacts(camera_frame):
    scene, depth, _, _ = camera_frame
    plane = fit_support_plane(depth, seed=0)
    clean = render_objects(OBJECTS, tilt_rad=0.4, distance_m=0.8, seed=3)
    table = scene.true_labels == 0
    error = np.abs(plane.depth(depth.shape) - clean.background_depth)[table]
    # Kinect noise at 0.8 m is about 1.6 mm a pixel; the fit averages it out.
    assert np.median(error) < 0.0005 and error.max() < 0.002
    # The same frame and seed give the same plane.
    assert fit_support_plane(depth, seed=0) == plane


def test_flying_pixels_are_found_between_the_surfaces_not_on_them(camera_frame):
    scene, depth, _, _ = camera_frame
    flying = flying_pixels(depth)
    objects = scene.true_labels > 0
    changed = (depth != scene.depth) & (depth > 0) & ~objects
    # Most mixed readings are caught; an object's own pixels almost never.
    assert np.count_nonzero(flying & changed) > 0.5 * np.count_nonzero(changed)
    assert np.count_nonzero(flying & objects) < 0.01 * np.count_nonzero(objects)


def test_a_workspace_mask_keeps_objects_inside_it(camera_frame):
    scene, depth, _, _ = camera_frame
    workspace = np.zeros(depth.shape, bool)
    workspace[:, : depth.shape[1] // 2] = True
    truth = scene.true_labels
    inside = [k for k in range(1, len(OBJECTS) + 1) if workspace[truth == k].all()]
    assert 0 < len(inside) < len(OBJECTS)  # the premise: some in, some out
    labels = segment_objects(scene.color, depth, config=PLANE, workspace=workspace)
    assert not labels[~workspace].any()
    # The objects wholly inside are found; one the mask's edge cuts is not.
    assert labels.max() == len(inside)
    assert np.all(object_ious(labels, np.where(np.isin(truth, inside), truth, 0))[
        np.array(inside) - 1] > 0.85)


@pytest.mark.parametrize("scale", [1, 2])
def test_a_frame_segmented_on_its_workspace_s_box_is_the_whole_frame_segmented(
        camera_frame, scale):
    # segment_objects works on the workspace's bounding box; the labels must
    # be those of the whole frame segmented with the same mask, to the pixel.
    # Scale 2 (1280 x 960) samples the plane fit on every other pixel.
    scene, depth, _, _ = camera_frame
    color = cv2.resize(scene.color, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    depth = cv2.resize(depth, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    height, width = depth.shape
    workspace = np.zeros(depth.shape, np.uint8)
    # An ellipse at odd offsets, not touching the frame's edge.
    cv2.ellipse(workspace, (width // 2 + 7, height // 2 - 3), (width * 6 // 25 + 1, height // 3),
                10, 0, 360, 1, -1)
    workspace = workspace.astype(bool)
    cropped = segment_objects(color, depth, config=PLANE, workspace=workspace)
    whole = _segment_objects(color, depth, None, None, PLANE, workspace)
    assert cropped.max() >= 3
    np.testing.assert_array_equal(cropped, whole)


def test_structure_at_the_edge_of_the_view_is_not_an_object():
    # A 4 cm plate cut by the frame (a robot's base), in pieces, and an
    # object on the table beside it.
    plate = (Placement("wide_disc", x_m=0.42, y_m=0.0, height_m=0.04),
             Placement("mouse", x_m=-0.05, y_m=0.0))
    scene = render_objects(plate, distance_m=0.8, depth_noise=True, seed=4)
    depth = scene.depth.copy()
    on_plate = scene.true_labels == 1
    # A line of no depth cuts a piece off the plate, away from the edge.
    cols = np.flatnonzero(on_plate.any(axis=0))
    depth[:, cols[0] + 12:cols[0] + 15][on_plate[:, cols[0] + 12:cols[0] + 15]] = 0
    assert on_plate[:, -1].any()  # the premise: the frame cuts it
    labels = segment_objects(scene.color, depth, config=PLANE)
    assert labels.max() == 1
    assert object_ious(labels, scene.true_labels == 2)[0] > 0.9


def test_two_peaks_of_one_object_stay_one_seed_and_two_objects_two():
    heights = np.zeros((80, 120), np.float32)
    heights[20:60, 10:50] = 0.05   # an object 5 cm high with a 7 cm bump
    heights[35:45, 25:35] = 0.07
    heights[20:60, 50:110] = 0.004  # touching, through a saddle of 4 mm...
    heights[20:60, 60:110] = 0.06   # ...a second 6 cm object
    seeds = split_by_height(heights, min_area_px=30)
    assert len(np.unique(seeds[seeds > 0])) == 2
    assert np.unique(seeds[20:60, 10:50][seeds[20:60, 10:50] > 0]).size == 1


def test_no_plane_no_objects_and_bad_input_is_a_clear_error():
    depth = np.zeros((48, 64), np.float32)
    assert not segment_objects(None, depth, config=PLANE).any()
    assert plane_foreground(depth, PLANE).plane is None
    color = np.zeros((48, 64, 3), np.uint8)
    with pytest.raises(ValueError, match="needs the depth image"):
        segment_objects(color, None, config=PLANE)
    with pytest.raises(ValueError, match="without background_color"):
        segment(color, depth, None, depth)
    with pytest.raises(ValueError, match="workspace"):
        segment_objects(color, depth + 0.8, config=PLANE, workspace=np.ones((4, 4), bool))


def _random_masks():
    """Seeded (H, W) uint8 masks from sparse specks to one large blob, odd
    sizes included."""
    rng = np.random.default_rng(3)
    masks = [(rng.random((97, 131)) > p).astype(np.uint8) for p in (0.2, 0.5, 0.8, 0.97)]
    blobs = cv2.GaussianBlur(rng.random((240, 321)).astype(np.float32), (0, 0), 4)
    masks.append((blobs > np.median(blobs)).astype(np.uint8))
    return masks


def test_components_and_their_statistics_are_opencv_s():
    # The fast labelling must give what cv2.connectedComponentsWithStats
    # gives (its labels number the objects, its areas and boxes decide).
    for mask in _random_masks():
        for connectivity in (4, 8):
            count, labels, stats, _ = cv2.connectedComponentsWithStats(
                mask, connectivity=connectivity)
            got_count, got_labels, areas = connected_components(mask, connectivity)
            assert got_count == count
            np.testing.assert_array_equal(got_labels, labels)
            np.testing.assert_array_equal(areas, stats[:, cv2.CC_STAT_AREA])
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        got_count, got_labels, got_stats = components_with_boxes(mask)
        assert got_count == count
        np.testing.assert_array_equal(got_labels, labels)
        np.testing.assert_array_equal(got_stats, stats)


def test_block_minimum_is_the_erosion_of_each_block():
    rng = np.random.default_rng(4)
    for shape in ((10, 14), (11, 15), (7, 9)):
        image = rng.random(shape).astype(np.float32)
        for step in (2, 3):
            eroded = cv2.erode(image, np.ones((step, step), np.uint8), anchor=(0, 0))
            np.testing.assert_array_equal(_block_minimum(image, step),
                                          eroded[::step, ::step])


def test_means_by_key_are_those_of_np_unique_to_the_bit():
    rng = np.random.default_rng(5)
    values = rng.random(5000).astype(np.float32)
    for high in (50, 1 << 23):  # counted in a table, and sorted
        key = rng.integers(0, high, 5000)
        expected_keys, inverse = np.unique(key, return_inverse=True)
        expected = (np.bincount(inverse, weights=values.astype(np.float64))
                    / np.bincount(inverse))
        keys, means = _mean_by_key(key, values)
        np.testing.assert_array_equal(keys, expected_keys)
        np.testing.assert_array_equal(means, expected)
