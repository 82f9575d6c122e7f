"""The Drake systems: each LeafSystem with fixed inputs, and the station."""

from pathlib import Path

import numpy as np
import pytest
from drake_images import depth_image, fix_segmenter_images, rgba_image
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.sensors import CameraInfo

from fgm_drake import GraspPlan, intersection_over_union, plan_grasp, segment
from fgm_drake.synthetic import render
from fgm_drake.systems.perception import (
    FuzzyGmmGraspPlanner,
    GraspToGripperPose,
    KinectDepthNoise,
    RgbdSegmenter,
)
from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.station import MakeGraspStation, object_catalogue
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import setup_trial

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scene():
    return render("hammer", yaw_rad=0.8, depth_noise=True, seed=31)


def test_segmenter_outputs_the_core_mask(scene):
    system = RgbdSegmenter()
    context = system.CreateDefaultContext()
    fix_segmenter_images(system, context, scene)
    mask = system.GetOutputPort("mask").Eval(context)
    expected = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
    np.testing.assert_array_equal(mask, expected)
    assert intersection_over_union(mask, scene.true_mask) > 0.97


def test_segmenter_without_background_says_what_is_missing(scene):
    system = RgbdSegmenter()
    context = system.CreateDefaultContext()
    system.GetInputPort("color_image").FixValue(context, rgba_image(scene.color))
    system.GetInputPort("depth_image").FixValue(context, depth_image(scene.depth))
    with pytest.raises(RuntimeError, match="background_color_image' has no value; connect it"):
        system.GetOutputPort("mask").Eval(context)


def test_planner_system_outputs_the_core_plan_and_pose(scene):
    system = FuzzyGmmGraspPlanner()
    context = system.CreateDefaultContext()
    k = scene.intrinsics
    system.GetInputPort("mask").FixValue(context, AbstractValue.Make(scene.true_mask))
    system.GetInputPort("depth_image").FixValue(context, depth_image(scene.depth))
    system.GetInputPort("camera_info").FixValue(
        context, AbstractValue.Make(CameraInfo(k.width, k.height, k.fx, k.fy, k.cx, k.cy)))
    plan = system.GetOutputPort("grasp_plan").Eval(context)
    expected = plan_grasp(scene.true_mask, scene.depth, k)
    assert plan.found and plan.k == expected.k
    np.testing.assert_allclose(plan.grasp.X_CG, expected.grasp.X_CG)
    X_CG = system.GetOutputPort("X_CG").Eval(context)
    np.testing.assert_allclose(X_CG.GetAsMatrix4(), expected.grasp.X_CG)
    opening = system.GetOutputPort("opening").Eval(context)
    assert opening[0] == pytest.approx(expected.grasp.opening_m)


def test_planner_system_with_an_empty_mask_reports_no_object(scene):
    system = FuzzyGmmGraspPlanner()
    context = system.CreateDefaultContext()
    system.GetInputPort("mask").FixValue(
        context, AbstractValue.Make(np.zeros(scene.depth.shape, bool)))
    system.GetInputPort("depth_image").FixValue(context, depth_image(scene.depth))
    system.GetInputPort("camera_info").FixValue(
        context, AbstractValue.Make(CameraInfo(640, 480, 525.0, 525.0, 319.5, 239.5)))
    plan = system.GetOutputPort("grasp_plan").Eval(context)
    assert not plan.found and "no object in view" in plan.reason
    assert system.GetOutputPort("opening").Eval(context)[0] == 0.0


def test_grasp_to_gripper_pose_applies_the_calibration_error(scene):
    plan = plan_grasp(scene.true_mask, scene.depth, scene.intrinsics)
    system = GraspToGripperPose()
    context = system.CreateDefaultContext()
    X_WC = RigidTransform(RollPitchYaw(2.5, 0.1, -1.6), [0.1, 0.2, 1.6])
    X_CCb = RigidTransform(RollPitchYaw(0.01, -0.02, 0.015), [0.004, -0.003, 0.002])
    system.GetInputPort("grasp_plan").FixValue(context, AbstractValue.Make(plan))
    system.GetInputPort("X_WC").FixValue(context, AbstractValue.Make(X_WC))
    truth = (X_WC @ RigidTransform(plan.grasp.X_CG)).GetAsMatrix4()
    np.testing.assert_allclose(system.GetOutputPort("X_WG").Eval(context).GetAsMatrix4(), truth)
    system.set_calibration_error(context, X_CCb)
    believed = system.GetOutputPort("X_WG").Eval(context).GetAsMatrix4()
    np.testing.assert_allclose(believed, (X_WC @ X_CCb @ RigidTransform(plan.grasp.X_CG))
                               .GetAsMatrix4(), atol=1e-12)
    assert 0.002 < np.linalg.norm(believed[:3, 3] - truth[:3, 3]) < 0.1
    # An exact estimate of the error takes it out again.
    system.set_estimated_calibration_error(context, X_CCb)
    np.testing.assert_allclose(system.GetOutputPort("X_WG").Eval(context).GetAsMatrix4(), truth,
                               atol=1e-12)
    system.set_estimated_calibration_error(context, RigidTransform())
    assert system.GetOutputPort("found").Eval(context)[0] == 1.0
    assert system.GetOutputPort("opening").Eval(context)[0] == pytest.approx(plan.grasp.opening_m)
    system.GetInputPort("grasp_plan").FixValue(
        context, AbstractValue.Make(GraspPlan.nothing("none")))
    assert system.GetOutputPort("found").Eval(context)[0] == 0.0


def test_depth_noise_matches_the_kinect_model_and_is_seeded():
    system = KinectDepthNoise(quantization_per_m=0.0)
    context = system.CreateDefaultContext()
    depth = np.full((200, 300), 1.0, np.float32)
    depth[:10] = 0.0  # too near: invalid
    depth[10:20] = np.inf  # too far: invalid
    system.get_input_port().FixValue(context, depth_image(depth))
    noisy = system.get_output_port().Eval(context).data[..., 0].copy()
    assert (noisy[:10] == 0).all() and np.isinf(noisy[10:20]).all()
    expected_sigma = 0.0012 + 0.0019 * (1.0 - 0.4) ** 2
    assert np.std(noisy[20:] - 1.0) == pytest.approx(expected_sigma, rel=0.05)
    assert abs(np.mean(noisy[20:] - 1.0)) < 1e-4
    again = system.get_output_port().Eval(context)
    np.testing.assert_array_equal(again.data[..., 0], noisy)
    system.set_seed(context, 99)
    assert not np.array_equal(system.get_output_port().Eval(context).data[..., 0], noisy)


def test_depth_noise_quantises_in_disparity_steps():
    system = KinectDepthNoise(sigma_base_m=0.0, sigma_quadratic_per_m=0.0)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, depth_image(np.full((4, 4), 1.2345, np.float32)))
    out = float(system.get_output_port().Eval(context).data[0, 0, 0])
    step = 0.00307 * 1.2345**2
    assert out == pytest.approx(round(1.2345 / step) * step, abs=1e-6)


SCENARIO = load_scenario(ROOT / "scenarios" / "paper.yaml", "table2")


@pytest.mark.parametrize("name", sorted(object_catalogue()))
def test_every_object_is_segmented_and_grasped_on_the_simulated_camera(name):
    index = sorted(object_catalogue()).index(name)
    planned = setup_trial(MakeGraspStation(SCENARIO, name), TrialSpec(name, index, 3),
                          simulate=False, labels=True)
    station = planned.station
    truth = station.object_mask(planned.view)
    mask = station.port("segmenter.mask").Eval(planned.context)
    assert truth.sum() > 200
    # The clip's wire handles (2.5 mm silver wire on the table) are below
    # the Kinect's resolution in colour and depth alike.
    assert intersection_over_union(mask, truth) > (0.85 if name == "clip" else 0.9)
    plan = planned.plan
    assert plan.found, plan.reason
    # The target lies on the object, approaching from above.
    X_WG = station.X_WG(planned.context)
    X_WO = station.object_pose(planned.context)
    offset = X_WG.translation() - X_WO.translation()
    assert np.linalg.norm(offset[:2]) < 0.15
    assert 0.0 < X_WG.translation()[2] - 0.76 < 0.06
    assert X_WG.rotation().matrix()[2, 2] < -0.9


def test_support_plane_correction_removes_tilt_and_height_error_only():
    from fgm_drake.systems.perception import correct_with_support_plane

    # A camera 1 m above a table at z = 0.76, looking 57 degrees down.
    R_WC = RollPitchYaw(np.radians([-146.93, 0.0, -90.0])).ToRotationMatrix()
    X_WC = RigidTransform(R_WC, [0.12, 0.2, 1.62])
    n_C = R_WC.inverse() @ np.array([0.0, 0.0, 1.0])
    p_W_on_table = np.array([0.7, 0.2, 0.76])
    offset = -float(n_C @ (X_WC.inverse() @ p_W_on_table))
    p_C = X_WC.inverse() @ np.array([0.68, 0.25, 0.78])  # a point the camera sees
    # Tilt and height errors are removed entirely ...
    tilt = RigidTransform(RollPitchYaw(0.02, -0.015, 0.0), [0.0, 0.0, 0.0])
    lift = RigidTransform([0.0, 0.004, 0.008])
    for X_CCb in (tilt, lift):
        X_WCb = X_WC @ X_CCb
        fixed = correct_with_support_plane(X_WCb, n_C, offset, 0.76)
        np.testing.assert_allclose(fixed.rotation().matrix() @ n_C, [0, 0, 1], atol=1e-12)
        assert (fixed @ p_C)[2] == pytest.approx(0.78, abs=1e-3)
    # ... while a turn about the vertical moves nothing the table can show.
    X_VV = RigidTransform(RollPitchYaw(0.0, 0.0, 0.02), [0.0, 0.0, 0.0])
    turned = RigidTransform(X_VV.rotation() @ X_WC.rotation(), X_WC.translation())
    fixed = correct_with_support_plane(turned, n_C, offset, 0.76)
    np.testing.assert_allclose(fixed.GetAsMatrix4(), turned.GetAsMatrix4(), atol=1e-9)
