"""Self-calibration: the camera's pose error estimated from the robot's own arm."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.self_calibration import (
    estimate_calibration_error,
    register_point_to_plane,
    self_calibrate,
)
from fgm_drake.systems.station import MakeGraspStation, X_W_object
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import setup_trial

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


def _angle_deg(X: RigidTransform) -> float:
    return float(np.degrees(X.rotation().ToAngleAxis().angle()))


@pytest.fixture(scope="module")
def station():
    scenario = load_scenario(PAPER, "table2_calibration_error_corrected")
    return MakeGraspStation(scenario, "glue")


def test_point_to_plane_icp_recovers_a_known_motion():
    # Three faces of a box, seen as sampled points; measured = moved copy.
    rng = np.random.default_rng(3)
    faces = []
    for axis in range(3):
        points = rng.uniform(-0.1, 0.1, (800, 3))
        points[:, axis] = 0.1
        faces.append(points)
    expected = np.vstack(faces) + [0.0, 0.0, 0.8]
    normals = np.repeat(np.eye(3), 800, axis=0)
    X_EM = RigidTransform(RollPitchYaw(0.02, -0.015, 0.03), [0.006, -0.004, 0.005])
    measured = X_EM.inverse().multiply(expected.T).T
    X_EM_found, rms, matched, _ = register_point_to_plane(measured, expected, normals)
    error = X_EM_found.inverse() @ X_EM
    assert np.linalg.norm(error.translation()) < 1e-4
    assert _angle_deg(error) < 0.01
    assert rms < 1e-4 and matched > 2000


def test_estimator_recovers_an_injected_error_from_a_rendered_view(station):
    context = station.create_context()
    station.set_object_pose(context, station.resting_pose(0.68, 0.15, 0.4))
    # About 2 sigma of the scenario's error on every axis.
    X_CCb = RigidTransform(RollPitchYaw(np.radians([1.8, -2.0, 1.5])), [0.009, -0.011, 0.010])
    station.to_gripper_pose.set_calibration_error(
        station.to_gripper_pose.GetMyMutableContextFromRoot(context), X_CCb)
    q_before = station.robot_positions(context).copy()
    calibration = estimate_calibration_error(station, context, noise_seed=11)
    residual = X_CCb @ calibration.X_CCb.inverse()
    # Measured over the 110 trial draws: median 0.6 mm, 0.08 deg.
    assert np.linalg.norm(residual.translation()) < 0.003
    assert _angle_deg(residual) < 0.3
    # A point on the table, 1 m away, seen through the corrected pose.
    p_C = np.array([0.0, 0.0, 1.0])
    assert np.linalg.norm(residual.multiply(p_C) - p_C) < 0.003
    assert calibration.matched > 1000 and calibration.rms_m < 0.003
    np.testing.assert_array_equal(station.robot_positions(context), q_before)


def test_self_calibration_takes_the_error_out_of_the_gripper_target(station):
    context = station.create_context()
    station.set_object_pose(context, X_W_object(0.68, 0.2, 0.0))
    X_CCb = RigidTransform(RollPitchYaw(np.radians([0.5, 1.0, -1.0])), [0.004, 0.006, -0.003])
    to_pose = station.to_gripper_pose
    to_pose.set_calibration_error(to_pose.GetMyMutableContextFromRoot(context), X_CCb)
    calibration = self_calibrate(station, context, noise_seed=5)
    estimate = to_pose.estimated_calibration_error(to_pose.GetMyContextFromRoot(context))
    assert estimate.IsExactlyEqualTo(calibration.X_CCb)


def _unsettled_view(scenario, name, index, trial):
    return setup_trial(MakeGraspStation(scenario, name), TrialSpec(name, index, trial),
                       simulate=False)


def test_a_self_calibrated_trial_view_is_seeded_and_keeps_the_table2_draws():
    corrected = load_scenario(PAPER, "table2_calibration_error_corrected")
    first = _unsettled_view(corrected, "glue", 2, 1)
    again = _unsettled_view(corrected, "glue", 2, 1)
    estimate = [p.station.to_gripper_pose.estimated_calibration_error(
        p.station.to_gripper_pose.GetMyContextFromRoot(p.context)) for p in (first, again)]
    assert estimate[0].IsExactlyEqualTo(estimate[1])
    assert not estimate[0].IsExactlyIdentity()
    # The paper's pipeline estimates nothing, and its views are those it had.
    paper = load_scenario(PAPER, "table2_calibration_error")
    plain = _unsettled_view(paper, "glue", 2, 1)
    assert plain.station.to_gripper_pose.estimated_calibration_error(
        plain.station.to_gripper_pose.GetMyContextFromRoot(plain.context)).IsExactlyIdentity()
    np.testing.assert_array_equal(plain.view.depth, first.view.depth)
