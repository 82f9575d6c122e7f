"""Drake's C++ robot commands (the station's) against our Python systems,
and trials that skip what the judge does not need (label images, render
engines)."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

from fgm_drake.systems.control import GravityCompensation, JointTrajectoryPlayer
from fgm_drake.systems.runner import TrialRunner
from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.station import (
    MakeGraspStation,
    _context_key,
    home_positions,
    make_robot_plant,
)
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import run_trial, setup_trial

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(PAPER, "default")


@pytest.fixture(scope="module")
def station(scenario):
    return MakeGraspStation(scenario, "glue")


def _commands(station, context):
    desired = station.plant.get_desired_state_input_port(station.robot).Eval(
        station.plant.GetMyContextFromRoot(context))
    actuation = station.plant.get_actuation_input_port(station.robot).Eval(
        station.plant.GetMyContextFromRoot(context))
    return np.asarray(desired), np.asarray(actuation)


def _python_commands(player, gravity, contexts, station, context):
    """What our JointTrajectoryPlayer and GravityCompensation (each in its
    own context) command for the station's robot state in ``context``."""
    player_context, gravity_context = contexts
    player_context.SetTime(context.get_time())
    state = station.plant.GetPositionsAndVelocities(
        station.plant.GetMyContextFromRoot(context), station.robot)
    gravity.get_input_port().FixValue(gravity_context, state)
    return (np.asarray(player.get_output_port().Eval(player_context)),
            np.asarray(gravity.get_output_port().Eval(gravity_context)))


def test_drake_and_python_commands_agree_along_a_trajectory(station):
    assert not isinstance(station.player, JointTrajectoryPlayer)
    player = JointTrajectoryPlayer(home_positions())
    gravity = GravityCompensation(station.controller_plant)
    python_contexts = (player.CreateDefaultContext(), gravity.CreateDefaultContext())
    rng = np.random.default_rng(3)
    knots = home_positions()[:, None] + rng.uniform(-0.3, 0.3, (9, 4))
    knots[7:] = np.clip(knots[7:], 0.0, 0.05)
    trajectory = PiecewisePolynomial.CubicShapePreserving([1.0, 1.5, 2.5, 3.0], knots, True)
    context = station.create_context()
    # Evaluated once at t = 0 on the hold, so a stale cache would show.
    _commands(station, context)
    _python_commands(player, gravity, python_contexts, station, context)
    station.set_robot_trajectory(context, trajectory)
    player.set_trajectory(python_contexts[0], trajectory)
    for t in (0.0, 1.0, 1.2, 2.0, 2.9, 3.0, 4.0):
        q = home_positions() + np.r_[rng.uniform(-0.2, 0.2, 7), 0.0, 0.0]
        context.SetTime(t)
        station.plant.SetPositions(station.plant.GetMyMutableContextFromRoot(context),
                                   station.robot, q)
        desired_a, actuation_a = _commands(station, context)
        desired_b, actuation_b = _python_commands(player, gravity, python_contexts, station,
                                                  context)
        np.testing.assert_allclose(desired_a, desired_b, rtol=0, atol=1e-12)
        np.testing.assert_allclose(actuation_a, actuation_b, rtol=0, atol=1e-9)
        # The hold's end points, with zero velocity outside the span.
        expected_q = trajectory.value(min(max(t, 1.0), 3.0))[:, 0]
        np.testing.assert_allclose(desired_a[:9], expected_q, atol=1e-12)
        if not 1.0 < t < 3.0:
            assert not np.any(desired_a[9:])
    # Gravity compensation holds a real load: the shoulder carries the arm.
    assert abs(actuation_a[1]) > 1.0


def test_python_gravity_compensation_cancels_gravity():
    plant = make_robot_plant()
    system = GravityCompensation(plant)
    context = system.CreateDefaultContext()
    q = home_positions()
    system.get_input_port().FixValue(context, np.concatenate([q, np.zeros(9)]))
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    np.testing.assert_allclose(system.get_output_port().Eval(context),
                               -plant.CalcGravityGeneralizedForces(plant_context))


def test_a_new_context_holds_home_after_a_trial_trajectory(station):
    context = station.create_context()
    far = PiecewisePolynomial(np.zeros((9, 1)))
    station.set_robot_trajectory(context, far)
    np.testing.assert_array_equal(_commands(station, context)[0][:9], np.zeros(9))
    fresh = station.create_context()
    np.testing.assert_array_equal(_commands(station, fresh)[0][:9], home_positions())
    with pytest.raises(ValueError, match="expected 9"):
        station.set_robot_trajectory(fresh, PiecewisePolynomial(np.zeros((7, 1))))


def test_without_renderers_a_context_cannot_render(station):
    context = station.create_context()
    assert station.capture(context, label=False).label is None
    station.remove_renderers(context)
    # A new object pose makes the camera render again.
    station.set_object_pose(context, station.object_pose(context))
    with pytest.raises(RuntimeError, match="No renderer exists"):
        station.port("color_image").Eval(context)
    # The diagram keeps its renderer: a new context renders.
    assert station.capture(station.create_context()).label is not None


def test_a_simulation_context_renders_segments_and_plans_as_a_full_one(station):
    simulation, full = station.simulation_context(), station.create_context()
    assert not station.has_renderers(simulation) and station.has_renderers(full)
    with pytest.raises(RuntimeError, match="No renderer exists"):
        station.port("color_image").Eval(simulation)
    # Without a background view of its own, a new simulation cannot be
    # segmented, whatever the perception context saw before.
    with pytest.raises(RuntimeError, match="background images are empty"):
        station.plan(simulation)
    X_WO = station.resting_pose(0.68, 0.2, 0.7)
    for context in (simulation, full):
        context.SetTime(1.25)  # the depth noise is drawn from the seed and the time
        station.set_object_pose(context, X_WO)
        station.capture_background(context, 11, label=True)
        station.set_noise_seed(context, 12)
    views = [station.capture(context, label=True) for context in (simulation, full)]
    for image in ("color", "depth", "label"):
        np.testing.assert_array_equal(getattr(views[0], image), getattr(views[1], image))
    plans = [station.plan(context) for context in (simulation, full)]
    assert plans[0].found and plans[0].k == plans[1].k
    assert plans[0].grasp.candidate.quality == plans[1].grasp.candidate.quality
    assert station.X_WG(simulation).IsExactlyEqualTo(station.X_WG(full))
    np.testing.assert_array_equal(station.mask(simulation), station.mask(full))
    # What changes in the simulation is seen: the object moved, another seed.
    moved = station.resting_pose(0.70, 0.25, -0.4)
    for context in (simulation, full):
        station.set_object_pose(context, moved)
        station.set_noise_seed(context, 13)
    np.testing.assert_array_equal(station.capture(simulation, label=False).depth,
                                  station.capture(full, label=False).depth)
    assert not np.array_equal(station.capture(simulation, label=False).depth, views[0].depth)
    assert station.X_WG(simulation).IsExactlyEqualTo(station.X_WG(full))
    # The perception context mirrors every system but SceneGraph, with no
    # list of them: here even the plant's parameters (an object's mass).
    body = station.object.body
    body.SetMass(station.plant.GetMyMutableContextFromRoot(simulation), 0.123)
    perception = station.perception_context(simulation)
    assert body.get_mass(station.plant.GetMyContextFromRoot(perception)) == 0.123
    for system in station.GetSystems():
        if system is not station.scene_graph:
            assert (_context_key(system.GetMyContextFromRoot(perception))
                    == _context_key(system.GetMyContextFromRoot(simulation))), system.get_name()
    assert station.has_renderers(perception) and not station.has_renderers(simulation)


def test_trials_give_the_same_records_with_labels_and_render_engines_kept(scenario):
    # The runner's trial (a simulation context, no label images) against one
    # set up in a context with its render engines, label images rendered.
    spec = TrialSpec("glue", 0, 1)
    fast = TrialRunner(scenario).run(spec).to_json()
    station = MakeGraspStation(scenario, "glue")
    setup = setup_trial(station, spec, labels=True, renderers=True)
    assert setup.view.label is not None and station.has_renderers(setup.context)
    slow = run_trial(setup).to_json()
    assert fast["outcome"] == slow["outcome"] == "success"
    for key in ("rise_at_lift_end_m", "rise_at_hold_end_m", "tool_error_at_grasp_m",
                "sim_time_s", "settle_s", "motion_s", "X_WG", "object_pose", "fingers_holding"):
        assert fast[key] == slow[key], key
