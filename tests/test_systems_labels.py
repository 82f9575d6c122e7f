"""The labels output of RgbdSegmenter and planning on one label, with the
real Drake systems in a Diagram."""

import numpy as np
import pytest
from drake_images import depth_image, fix_segmenter_images
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo
from scipy import ndimage

from fgm_drake import plan_grasp, segment, segment_objects
from fgm_drake.segmentation import object_ious
from fgm_drake.synthetic import Placement, render_objects
from fgm_drake.systems.perception import FuzzyGmmGraspPlanner, RgbdSegmenter

# The scene's objects' true labels.
MOUSE, GLUE, RING = 1, 2, 3


@pytest.fixture(scope="module")
def scene():
    # A mouse with a glue stick touching it, and a tape roll apart.
    return render_objects(
        [
            Placement("mouse", x_m=-0.04, y_m=-0.030),
            Placement("glue", x_m=-0.04, y_m=0.013, height_m=0.015),
            Placement("ring", x_m=0.10, y_m=0.02),
        ],
        tilt_rad=0.5, distance_m=1.0, depth_noise=True, seed=21,
    )


def _diagram(label: int = 0):
    """Segmenter --labels/mask--> planner, the camera inputs exported."""
    builder = DiagramBuilder()
    segmenter = builder.AddSystem(RgbdSegmenter())
    planner = builder.AddSystem(FuzzyGmmGraspPlanner(label=label))
    builder.Connect(segmenter.GetOutputPort("mask"), planner.GetInputPort("mask"))
    builder.Connect(segmenter.GetOutputPort("labels"), planner.GetInputPort("labels"))
    for name in ("color_image", "depth_image", "background_color_image",
                 "background_depth_image"):
        builder.ExportInput(segmenter.GetInputPort(name), name)
    builder.ConnectInput("depth_image", planner.GetInputPort("depth_image"))
    builder.ExportInput(planner.GetInputPort("camera_info"), "camera_info")
    builder.ExportOutput(segmenter.GetOutputPort("labels"), "labels")
    builder.ExportOutput(planner.GetOutputPort("grasp_plan"), "grasp_plan")
    return builder.Build(), planner


def _fix_inputs(diagram, context, scene):
    k = scene.intrinsics
    fix_segmenter_images(diagram, context, scene)
    diagram.GetInputPort("camera_info").FixValue(
        context, AbstractValue.Make(CameraInfo(k.width, k.height, k.fx, k.fy, k.cx, k.cy)))


def test_segmenter_labels_port_gives_the_core_labels(scene):
    diagram, _ = _diagram()
    context = diagram.CreateDefaultContext()
    _fix_inputs(diagram, context, scene)
    labels = diagram.GetOutputPort("labels").Eval(context)
    expected = segment_objects(
        scene.color, scene.depth, scene.background_color, scene.background_depth)
    assert labels.dtype == np.int32
    np.testing.assert_array_equal(labels, expected)
    assert labels.max() == 3
    assert np.all(object_ious(labels, scene.true_labels) >= 0.9)


def test_planner_plans_on_each_label_and_on_the_mask_by_default(scene):
    diagram, planner = _diagram()
    context = diagram.CreateDefaultContext()
    _fix_inputs(diagram, context, scene)
    planner_context = planner.GetMyContextFromRoot(context)
    # Label 0 (the default): today's behaviour, the mask input. segment()'s
    # one mask holds the mouse and the glue together, too wide to grasp.
    mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    default_plan = diagram.GetOutputPort("grasp_plan").Eval(context)
    expected = plan_grasp(mask, scene.depth, scene.intrinsics)
    assert default_plan.to_dict()["candidates"] == expected.to_dict()["candidates"]
    assert not default_plan.found

    _, (rows, cols) = ndimage.distance_transform_edt(scene.true_labels == 0,
                                                     return_indices=True)
    nearest_true_label = scene.true_labels[rows, cols]
    labels = diagram.GetOutputPort("labels").Eval(context)
    for label in range(1, labels.max() + 1):
        planner.set_label(planner_context, label)
        assert planner.label(planner_context) == label
        plan = diagram.GetOutputPort("grasp_plan").Eval(context)
        # The same plan as the core's on that object's mask, the others
        # its obstacles ...
        expected = plan_grasp(labels == label, scene.depth, scene.intrinsics,
                              obstacles=(labels != 0) & (labels != label))
        assert plan.to_dict()["candidates"] == expected.to_dict()["candidates"]
        truth = np.bincount(scene.true_labels[labels == label]).argmax()
        if truth == GLUE:
            # The glue lies against the mouse: across it, one finger would
            # land on the mouse (the support fitted around both, not on the
            # mouse, which tilted it 20 deg and hid that).
            assert not plan.found and "finger lands" in plan.reason
            continue
        assert plan.found, plan.reason
        np.testing.assert_allclose(plan.grasp.X_CG, expected.grasp.X_CG)
        # ... and its centre is nearer that object than any other (on a
        # ring's band or over its hole).
        u, v = np.rint(plan.grasp.candidate.rectangle.center_px).astype(int)
        assert nearest_true_label[v, u] == truth

    planner.set_label(planner_context, 9)  # not in the image
    plan = diagram.GetOutputPort("grasp_plan").Eval(context)
    assert not plan.found and "no object in view" in plan.reason


def test_planner_on_a_label_needs_no_mask_but_the_labels(scene):
    planner = FuzzyGmmGraspPlanner(label=RING)
    context = planner.CreateDefaultContext()
    k = scene.intrinsics
    planner.GetInputPort("depth_image").FixValue(context, depth_image(scene.depth))
    planner.GetInputPort("camera_info").FixValue(
        context, AbstractValue.Make(CameraInfo(k.width, k.height, k.fx, k.fy, k.cx, k.cy)))
    with pytest.raises(RuntimeError, match="'labels' has no value.*label 3"):
        planner.GetOutputPort("grasp_plan").Eval(context)
    planner.GetInputPort("labels").FixValue(
        context, AbstractValue.Make(scene.true_labels.astype(np.int32)))
    plan = planner.GetOutputPort("grasp_plan").Eval(context)
    expected = plan_grasp(scene.true_labels == RING, scene.depth, k,
                          obstacles=(scene.true_labels != 0) & (scene.true_labels != RING))
    assert plan.found
    np.testing.assert_allclose(plan.grasp.X_CG, expected.grasp.X_CG)
    with pytest.raises(ValueError, match="label must be an integer >= 0"):
        FuzzyGmmGraspPlanner(label=-1)
