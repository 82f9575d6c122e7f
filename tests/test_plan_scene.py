"""plan_scene and ``fgm-drake plan`` on every object in view, without a
background, on real camera frames: a Primesense frame of clutter bundled in
tests/data/gqcnn_clutter, and GraspNet-1Billion's example frame when
FGM_DRAKE_GRASPNET_EXAMPLE names a folder holding it (its licence forbids
copying it here; tests/data/graspnet_example/README.md says how to fetch it).

Each frame's objects were counted by eye on its colour image; a pixel on
each is in the frame's objects.json.
"""

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from fgm_drake import (
    CameraIntrinsics,
    PlannerConfig,
    draw_scene,
    plan_grasp,
    plan_scene,
    read_camera_file,
)
from fgm_drake.cli import main
from fgm_drake.io import read_color, read_depth

DATA = Path(__file__).parent / "data"
CLUTTER = DATA / "gqcnn_clutter"


def _objects(folder):
    """The objects counted in a frame: name -> a pixel (u, v) on it."""
    return {name: tuple(uv) for name, uv in
            json.loads((folder / "objects.json").read_text())["objects"].items()}


# A pixel on each of the five objects of the Primesense frame, and of the
# nine of GraspNet's example frame (1280 x 720).
CLUTTER_OBJECTS = _objects(CLUTTER)
GRASPNET_OBJECTS = _objects(DATA / "graspnet_example")
GRASPNET = os.environ.get("FGM_DRAKE_GRASPNET_EXAMPLE")
needs_graspnet = pytest.mark.skipif(
    not GRASPNET or not (Path(GRASPNET) / "meta.mat").is_file(),
    reason="GraspNet's example frame is not here: set FGM_DRAKE_GRASPNET_EXAMPLE "
    "(tests/data/graspnet_example/README.md)")


def _closing_line_on(label_image, label, plan, samples=41):
    """The share of the line between the two jaws' centres [px] that lies on
    ``label``, and whether either end does."""
    first, last = plan.grasp.candidate.rectangle.jaw_segments().mean(axis=1)
    t = np.linspace(0.0, 1.0, samples)[:, None]
    points = np.rint(first + t * (last - first)).astype(int)
    height, width = label_image.shape
    inside = ((points[:, 0] >= 0) & (points[:, 0] < width) & (points[:, 1] >= 0)
              & (points[:, 1] < height))
    on = np.zeros(samples, bool)
    on[inside] = label_image[points[inside, 1], points[inside, 0]] == label
    return on.mean(), bool(on[0] or on[-1])


def _check_grasps_cross_their_objects(scene):
    # A grasp by a wall crosses the wall alone: GraspNet's cup, one finger
    # inside it, has 15 % of its closing line on the rim's label.
    for obj in scene.objects:
        if obj.found:
            share, end_on_object = _closing_line_on(scene.labels, obj.label, obj.plan)
            assert share >= 0.1 and not end_on_object, (obj.label, share)


@pytest.fixture(scope="module")
def clutter():
    intrinsics, depth_scale = read_camera_file(CLUTTER / "camera.json")
    color = read_color(CLUTTER / "color.png")
    depth = read_depth(CLUTTER / "depth.png", depth_scale)
    return color, depth, intrinsics, plan_scene(color, depth, intrinsics)


def test_plan_scene_finds_and_plans_the_objects_of_a_real_frame(clutter):
    color, depth, intrinsics, scene = clutter
    assert scene.segmentation == "plane" and scene.labels.shape == depth.shape
    assert [obj.label for obj in scene.objects] == list(range(1, scene.labels.max() + 1))
    at = {name: int(scene.labels[v, u]) for name, (u, v) in CLUTTER_OBJECTS.items()}
    # Every object is found; the flashlight, the red-cap bottle and the
    # clamp are one label each, holding no other object, and no label is on
    # nothing. (Known: the shark lying across the green bottle's end shares
    # its label; docs/real_frames.md.)
    assert all(at.values()), at
    for name in ("flashlight", "red-cap bottle", "clamp"):
        assert list(at.values()).count(at[name]) == 1, at
    assert set(at.values()) == set(range(1, len(scene.objects) + 1))
    assert scene.grasps == len(scene.objects) == 4
    _check_grasps_cross_their_objects(scene)
    for obj in scene.objects:
        assert obj.found or obj.reason
        assert obj.area_px == np.count_nonzero(scene.labels == obj.label)
    # JSON-ready, and the same frame plans the same grasps.
    data = json.loads(json.dumps(scene.to_dict()))
    assert data["objects_found"] == len(scene.objects)
    again = plan_scene(color, depth, intrinsics)
    assert np.array_equal(again.labels, scene.labels)
    assert [o.to_dict()["plan"] and o.to_dict()["plan"]["grasp"] for o in again.objects] == [
        o.to_dict()["plan"] and o.to_dict()["plan"]["grasp"] for o in scene.objects]
    overlay = draw_scene(scene, color)
    assert overlay.shape == color.shape and overlay.dtype == np.uint8


def test_an_object_without_depth_is_skipped_with_the_reason(clutter):
    color, depth, intrinsics, _ = clutter
    # Labels from a background pair: the scene's own frame with its objects'
    # depth removed where one object stands (the camera saw nothing there).
    scene = plan_scene(color, depth, intrinsics)
    first = scene.labels == 1
    holed = depth.copy()
    holed[first] = 0
    background = cv2.GaussianBlur(color, (0, 0), 0.1)
    background[scene.labels > 0] = (90, 200, 40)  # the board's green
    empty = np.where(scene.labels > 0, np.float32(0), depth)
    result = plan_scene(color, holed, intrinsics, background_color=background,
                        background_depth=empty,
                        config=PlannerConfig(min_object_area_px=30))
    assert result.segmentation == "rgbd"
    skipped = [obj for obj in result.objects if obj.plan is None]
    assert skipped and all(obj.reason.startswith("skipped: ") for obj in skipped)
    assert any("have a depth reading" in obj.reason for obj in skipped)


def test_bad_inputs_are_clear_errors(clutter):
    color, depth, intrinsics, _ = clutter
    with pytest.raises(ValueError, match="depth"):
        plan_scene(color, depth[:100], intrinsics)
    with pytest.raises(ValueError, match="intrinsics are for"):
        plan_scene(color, depth, CameraIntrinsics(525, 525, 319.5, 239.5, 320, 240))
    with pytest.raises(ValueError, match="without background_color"):
        plan_scene(color, depth, intrinsics, background_depth=depth)


def test_camera_files_give_intrinsics_and_the_depth_unit(tmp_path):
    from scipy import io as scipy_io

    matrix = np.array([[631.5, 0, 638.4], [0, 631.2, 366.5], [0, 0, 1]])
    scipy_io.savemat(tmp_path / "meta.mat", {"intrinsic_matrix": matrix,
                                             "factor_depth": np.array([[1000.0]])})
    intrinsics, scale = read_camera_file(tmp_path / "meta.mat")
    assert (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy) == (
        631.5, 631.2, 638.4, 366.5)
    assert scale == pytest.approx(0.001)
    (tmp_path / "autolab.intr").write_text(json.dumps(
        {"_fx": 525.0, "_fy": 525.0, "_cx": 319.5, "_cy": 239.5, "_width": 640,
         "_height": 480}))
    intrinsics, scale = read_camera_file(tmp_path / "autolab.intr")
    assert intrinsics.width == 640 and scale is None
    scipy_io.savemat(tmp_path / "other.mat", {"poses": np.zeros((3, 4))})
    with pytest.raises(ValueError, match="holds no camera matrix: expected one of "
                                         "intrinsic_matrix"):
        read_camera_file(tmp_path / "other.mat")
    (tmp_path / "half.json").write_text(json.dumps({"fx": 500}))
    with pytest.raises(ValueError, match="gives no fy, cx, cy"):
        read_camera_file(tmp_path / "half.json")
    (tmp_path / "camera.yaml").write_text("fx: 525\n")
    with pytest.raises(ValueError, match="expected a .mat"):
        read_camera_file(tmp_path / "camera.yaml")


def test_plan_without_object_plans_every_object_into_one_json_and_overlay(tmp_path, capsys):
    output, overlay = tmp_path / "scene.json", tmp_path / "scene.png"
    status = main(["plan", "--color", str(CLUTTER / "color.png"),
                   "--depth", str(CLUTTER / "depth.png"),
                   "--intrinsics", str(CLUTTER / "camera.json"),
                   "--output", str(output), "--overlay", str(overlay)])
    assert status == 0
    data = json.loads(output.read_text())
    assert data["segmentation"] == "plane"
    assert data["objects_found"] == len(data["objects"]) == 4
    assert data["grasps_found"] == sum(obj["found"] for obj in data["objects"])
    for obj in data["objects"]:
        assert (obj["plan"] is not None and obj["plan"]["grasp"] is not None) == obj["found"]
        assert obj["found"] or obj["reason"]
    image = cv2.imread(str(overlay))
    assert image.shape == (480, 640, 3)
    printed = capsys.readouterr().out
    assert f"{data['objects_found']} objects (plane segmentation)" in printed
    assert printed.count("  object ") == data["objects_found"]


def test_plan_in_millimetres_with_a_workspace_and_the_largest_object(tmp_path):
    # The camera's own millimetre PNG (the default unit) and numbers as
    # intrinsics; --object largest plans one object, without a background.
    depth = read_depth(CLUTTER / "depth.png", 0.0001)
    millimetres = tmp_path / "depth_mm.png"
    cv2.imwrite(str(millimetres), np.rint(depth * 1000).astype(np.uint16))
    workspace = np.zeros(depth.shape, np.uint8)
    workspace[:, :372] = 255  # the flashlight and the green bottle with the shark
    cv2.imwrite(str(tmp_path / "workspace.png"), workspace)
    common = ["plan", "--color", str(CLUTTER / "color.png"), "--depth", str(millimetres),
              "--intrinsics", "525,525,319.5,239.5", "--workspace",
              str(tmp_path / "workspace.png")]
    assert main([*common, "--output", str(tmp_path / "all.json")]) == 0
    scene = json.loads((tmp_path / "all.json").read_text())
    assert scene["objects"] and all(obj["box_px"][2] <= 372 for obj in scene["objects"])
    assert main([*common, "--object", "largest", "--output", str(tmp_path / "one.json")]) == 0
    one = json.loads((tmp_path / "one.json").read_text())
    assert one["mask_pixels"] == max(obj["area_px"] for obj in scene["objects"])


def test_plan_refuses_half_a_background_pair(tmp_path, capsys):
    status = main(["plan", "--color", str(CLUTTER / "color.png"),
                   "--depth", str(CLUTTER / "depth.png"),
                   "--intrinsics", str(CLUTTER / "camera.json"),
                   "--background-depth", str(CLUTTER / "depth.png")])
    assert status == 2
    assert "--background-depth was given alone" in capsys.readouterr().err


@needs_graspnet
def test_every_object_of_graspnet_s_example_frame_is_its_own_label():
    folder = Path(GRASPNET)
    intrinsics, depth_scale = read_camera_file(folder / "meta.mat")
    assert depth_scale == pytest.approx(0.001)
    color = read_color(folder / "color.png")
    depth = read_depth(folder / "depth.png", depth_scale)
    workspace = cv2.imread(str(folder / "workspace_mask.png"), cv2.IMREAD_UNCHANGED) > 0
    for mask in (None, workspace):
        scene = plan_scene(color, depth, intrinsics, workspace=mask)
        at = {name: int(scene.labels[v, u]) for name, (u, v) in GRASPNET_OBJECTS.items()}
        # One label per object, each holding one: none merged, none split,
        # and no label on the robot's base plate.
        assert sorted(at.values()) == list(range(1, len(GRASPNET_OBJECTS) + 1)), at
        assert len(scene.objects) == len(GRASPNET_OBJECTS)
        # Every object the 10 cm gripper can hold has a grasp across it; the
        # cracker box (16 x 21 cm, standing 6 cm) fits it nowhere. (Without
        # the mask the box's label reaches onto the table beside the red-cap
        # bottle, 5-7 mm above the fitted plane: a few pixels more of it
        # and no finger placement of the bottle is free.)
        without = {name for name, label in at.items() if not scene.objects[label - 1].found}
        assert without == {"cracker box"} if mask is not None else (
            {"cracker box"} <= without <= {"cracker box", "red-cap bottle"}), without
        _check_grasps_cross_their_objects(scene)


def test_each_object_s_measures_are_its_label_s(clutter):
    # plan_scene measures each object inside its box: the figures must be
    # those of the whole label image, and the plan that of the full mask.
    color, depth, intrinsics, scene = clutter
    labels = scene.labels
    assert [obj.label for obj in scene.objects] == list(range(1, int(labels.max()) + 1))
    for obj in scene.objects:
        rows, cols = np.nonzero(labels == obj.label)
        assert obj.area_px == rows.size
        assert obj.depth_px == int(np.count_nonzero(depth[rows, cols] > 0))
        assert obj.box_px == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)
        assert obj.centroid_px == (cols.mean(), rows.mean())
    first = scene.objects[0]
    mask = labels == first.label
    alone = plan_grasp(mask, depth, intrinsics, obstacles=(labels > 0) & ~mask)
    assert alone.found and first.found
    np.testing.assert_array_equal(alone.grasp.X_CG, first.plan.grasp.X_CG)
