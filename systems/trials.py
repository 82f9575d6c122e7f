"""Grasp trials: the paper's experiment (Sect. 5.2) in Drake, one at a time.

A trial places the object at its own random pose, lets it settle, takes the
background view (object parked out of sight) and the object view, plans
(:func:`setup_trial`), turns the plan into a gripper target through the
(possibly mis-calibrated) camera pose, solves IK, plays the joint trajectory
to the PD actuators, closes the gripper, lifts, holds for 3 s and judges
(:func:`run_trial`); with the scenario's ``max_attempts`` > 1 a failed lift
is tried again (:func:`try_again`). The outcomes and the record are
:mod:`fgm_drake.systems.trial_records`'; the simulated steps (settle,
approach, lift, hold, judge) :mod:`fgm_drake.systems.grasp_play`'s, which a
clutter scene plays too; :class:`~fgm_drake.systems.runner.TrialRunner`
runs trials and scenes.

Our planners (``fgm``, ``single_gaussian``, ``exhaustive``) plan through the
station's own planner ports. A peer (``antipodal``, ``contact_graspnet``)
plans on the same views through the common interface
(:mod:`fgm_drake.systems.grasp_planners`): its ranked grasps are tried in
order until IK reaches one, and that one is played.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context

from fgm_drake.planner import GraspPlan
from fgm_drake.systems import grasp_play
from fgm_drake.systems.motion import GraspMotion, Unreachable
from fgm_drake.systems.physics import PhysicsError
from fgm_drake.systems.scenario import Scenario, with_changes
from fgm_drake.systems.self_calibration import self_calibrate
from fgm_drake.systems.station import (
    CapturedView,
    GraspStation,
    sample_calibration_error,
    sample_object_pose,
)
from fgm_drake.systems.trial_records import Attempt, PoseRecord, TrialRecord, TrialSpec

if TYPE_CHECKING:
    from fgm_drake.systems.grasp_planners import GraspObservation, GraspPlanner, RankedGrasps

logger = logging.getLogger(__name__)

# The failed lifts after which a trial with max_attempts > 1 tries again.
RETRY_OUTCOMES = ("missed", "slipped", "dropped")


def planner_scenario(scenario: Scenario, planner: str) -> Scenario:
    """The scenario as a planner runs it: ``single_gaussian`` fixes K = 1,
    ``exhaustive`` slides rectangles over the object instead of fitting."""
    if planner == "single_gaussian":
        return with_changes(scenario, planner=scenario.planner.replace(k_min=1, k_max=1))
    if planner == "exhaustive":
        return with_changes(scenario, planner=scenario.planner.replace(search="exhaustive"))
    return scenario


def trial_rng(scenario: Scenario, object_index: int, trial: int) -> np.random.Generator:
    """The random stream of one trial: the same for the same scenario seed,
    object and trial number, whatever else runs."""
    return np.random.default_rng([scenario.random_seed, object_index, trial])


def trial_planner_seed(scenario: Scenario, object_index: int, trial: int,
                       attempt: int = 0) -> int:
    """The seed of a peer's random draws on one trial's ``attempt`` (0 the
    first): from the scenario seed, the object and the trial number, on a
    stream of its own so that the trial's other draws stay as they were."""
    rng = np.random.default_rng([scenario.random_seed, object_index, trial, 2, attempt])
    return int(rng.integers(0, 2**31))


@dataclass
class TrialSetup:
    """A trial up to its plan: the object placed at its drawn pose (and
    settled, when simulated), the camera's error set, both views taken and
    the plan made. ``simulator`` is None for views taken without physics."""

    spec: TrialSpec
    station: GraspStation
    context: Context
    simulator: Simulator | None
    background: CapturedView
    view: CapturedView
    plan: GraspPlan
    X_WO_rest: RigidTransform       # the object's pose when the view was taken
    X_CCb: RigidTransform           # the calibration error drawn
    settle_s: float | None          # [s], None without physics
    # The robot's own estimate of X_CCb (correction: self_calibration).
    X_CCb_estimate: RigidTransform | None = None

    @property
    def planner_seed(self) -> int:
        """The seed of a peer's random draws on this trial's first look."""
        return trial_planner_seed(self.station.scenario, self.spec.object_index,
                                  self.spec.trial)

    @property
    def mask(self) -> np.ndarray:
        """The segmenter's (H, W) bool object mask of the view."""
        return self.station.mask(self.context)


def setup_trial(station: GraspStation, spec: TrialSpec, *, simulate: bool = True,
                labels: bool = False, renderers: bool = True) -> TrialSetup:
    """Places the object at the trial's random pose, sets the camera's
    calibration error, lets the object settle (``simulate``), takes the
    background and the object views (each with its own noise seed), and
    plans. ``labels=True`` also renders the label images (for measuring
    the segmentation; the planner never sees them). ``renderers=False``
    simulates in a context without render engines
    (:meth:`GraspStation.simulation_context`; the same records, faster):
    its views and plans are then made through the station's methods, not
    by evaluating its ports."""
    scenario = station.scenario
    rng = trial_rng(scenario, spec.object_index, spec.trial)
    context = station.create_context() if renderers else station.simulation_context()
    station.set_object_pose(context, sample_object_pose(station, rng))
    X_CCb = sample_calibration_error(scenario, rng)
    station.to_gripper_pose.set_calibration_error(
        station.to_gripper_pose.GetMyMutableContextFromRoot(context), X_CCb)
    noise_seeds = rng.integers(0, 2**31, size=2)
    simulator, settle_s = None, None
    if simulate:
        simulator = Simulator(station, context)
        ApplySimulatorConfig(scenario.simulator_config, simulator)
        simulator.Initialize()
        settle_s = grasp_play.settle_objects(station, simulator)
    X_CCb_estimate = None
    if scenario.calibration_error.correction == "self_calibration":
        # After every other draw of the trial, so those stay as they were.
        X_CCb_estimate = self_calibrate(station, context,
                                        noise_seed=int(rng.integers(0, 2**31))).X_CCb
    background = station.capture_background(context, int(noise_seeds[0]), label=labels)
    station.set_noise_seed(context, int(noise_seeds[1]))
    view = station.capture(context, label=labels)
    return TrialSetup(spec, station, context, simulator, background, view, station.plan(context),
                      station.object_pose(context), X_CCb, settle_s, X_CCb_estimate)


def execute_grasp(setup: TrialSetup, plan: GraspPlan, attempt: Attempt, *,
                  remove_renderers: bool = False) -> None:
    """Plays the grasp of ``plan`` (planned with the object at
    ``attempt.object_pose``) in the setup's simulation: IK, approach
    (stopping at the first contact of the robot with anything), close,
    lift, hold, and judges it into ``attempt``. ``remove_renderers`` drops
    the render engines first when nothing more will be rendered (about a
    quarter of each time step's cost)."""
    station, context = setup.station, setup.context
    if not plan.found:
        attempt.judged("no_grasp", plan.reason)
        return
    X_WG = station.X_WG(context)
    attempt.X_WG = PoseRecord.of(X_WG)
    if remove_renderers:
        station.remove_renderers(context)
    q_now = station.robot_positions(context)
    try:
        motion = station.grasp_motion(q_now, X_WG, plan.grasp.opening_m)
    except Unreachable as error:
        attempt.judged("unreachable", str(error))
        return
    play_attempt(setup, motion, attempt)


def execute_ranked_grasps(setup: TrialSetup, grasps: RankedGrasps, X_WC: RigidTransform,
                          attempt: Attempt, *, remove_renderers: bool = False) -> None:
    """Plays a peer's grasp as :func:`execute_grasp` plays ours: its ranked
    ``grasps`` (``X_CG`` through the believed camera pose ``X_WC``) are tried
    in order until IK reaches one, which is played; ``attempt`` records how
    many were tried and the played grasp's target, opening and score (the
    best's when none is reachable)."""
    station, context = setup.station, setup.context
    if not grasps.found:
        attempt.judged("no_grasp", grasps.reason)
        return
    attempt.X_WG = PoseRecord.of(X_WC @ grasps.best.X_CG)
    q_now = station.robot_positions(context)
    for tried, candidate in enumerate(grasps, start=1):
        X_WG = X_WC @ candidate.X_CG
        try:
            motion = station.grasp_motion(q_now, X_WG, candidate.opening_m)
        except Unreachable as error:
            unreachable = error
            continue
        attempt.candidates_tried = tried
        attempt.X_WG = PoseRecord.of(X_WG)
        attempt.opening_m, attempt.quality = candidate.opening_m, candidate.score
        if remove_renderers:
            station.remove_renderers(context)
        play_attempt(setup, motion, attempt)
        return
    attempt.candidates_tried = len(grasps)
    attempt.judged("unreachable", f"none of the {len(grasps)} grasps is reachable; the "
                   f"last: {unreachable}")


def play_attempt(setup: TrialSetup, motion: GraspMotion, attempt: Attempt) -> None:
    """Plays a grasp motion (:func:`~fgm_drake.systems.grasp_play.play_grasp`)
    from now: approach (stopping at the first contact of the robot with
    anything), close, lift, hold, and judges it into ``attempt``."""
    attempt.motion_s = motion.hold_end_s
    played = grasp_play.play_grasp(setup.station, setup.simulator, motion)
    if played.touched:
        attempt.judged("collision", played.collision_reason)
        return
    attempt.tool_error_at_grasp_m = played.tool_error_at_grasp_m
    attempt.rise_at_lift_end_m = played.rise_at_lift_end_m
    attempt.rise_at_hold_end_m = played.rise_at_hold_end_m
    attempt.fingers_holding = played.fingers_holding
    attempt.judged(*played.judged(setup.station.scenario.control.hold_duration_s))


def run_trial(setup: TrialSetup, *, peer: GraspPlanner | None = None) -> TrialRecord:
    """Runs a set-up trial to its end: the grasp of its plan (with ``peer``,
    the peer's grasps on the same views instead of the station's plan) and,
    with the scenario's ``max_attempts`` > 1, the retries after a failed
    lift. A simulation that blows up ends the trial as ``physics_error``
    (the attempt it happened in judged so). Raises what else the
    simulation raises (``TrialRunner.run`` records it)."""
    station, context = setup.station, setup.context
    scenario = station.scenario
    record = TrialRecord.of(setup.spec, scenario.random_seed)
    record.settle_s = setup.settle_s
    record.calibration_error = PoseRecord.of(setup.X_CCb)
    if setup.X_CCb_estimate is not None:
        record.calibration_estimate = PoseRecord.of(setup.X_CCb_estimate)
    # A single attempt renders nothing more after its views.
    remove_renderers = scenario.max_attempts == 1
    try:
        try:
            if peer is None:
                record.first = Attempt.planned(setup.plan, setup.X_WO_rest)
                execute_grasp(setup, setup.plan, record.first,
                              remove_renderers=remove_renderers)
            else:
                from fgm_drake.systems.grasp_planners import observation_from_setup

                record.first = peer_attempt(setup, peer, observation_from_setup(setup),
                                            setup.X_WO_rest, remove_renderers=remove_renderers)
        except PhysicsError as error:
            record.blew_up(record.first, 0, error)
        if scenario.max_attempts > 1:
            record.attempts = try_again(setup, record, peer)
            record.success_within_attempts = record.attempts[-1].outcome == "success"
    finally:
        record.sim_time_s = context.get_time()
    return record


def peer_attempt(setup: TrialSetup, peer: GraspPlanner, observation: GraspObservation,
                 X_WO: RigidTransform, *, remove_renderers: bool = False) -> Attempt:
    """A peer's attempt: its plan on ``observation`` (made with the object
    at ``X_WO``) and its ranked grasps played (:func:`execute_ranked_grasps`)."""
    grasps = peer.plan(observation)
    attempt = Attempt.ranked(grasps, X_WO)
    execute_ranked_grasps(setup, grasps, observation.X_WC, attempt,
                          remove_renderers=remove_renderers)
    return attempt


def try_again(setup: TrialSetup, record: TrialRecord,
              peer: GraspPlanner | None = None) -> list[Attempt]:
    """After a failed lift of ``record``'s first attempt: home, settle,
    look again, re-plan (with ``peer`` when the trial is a peer's), try
    again, up to ``max_attempts`` in all; returns every attempt, the first
    included. A retry that raises is that attempt's ``error``, one whose
    simulation blows up its ``physics_error`` (kept in ``record``); either
    ends the retries, and the first attempt stands."""
    station, context, simulator = setup.station, setup.context, setup.simulator
    scenario = station.scenario
    spec = setup.spec
    # The retries' noise seeds: a stream of their own, so the first
    # attempt's draws are those of a single-attempt trial.
    rng = np.random.default_rng([scenario.random_seed, spec.object_index, spec.trial, 1])
    attempts = [record.first]
    while attempts[-1].outcome in RETRY_OUTCOMES and len(attempts) < scenario.max_attempts:
        attempt = Attempt()
        try:
            grasp_play.go_home(station, simulator)
            station.set_noise_seed(context, int(rng.integers(0, 2**31)))
            view = station.capture(context, label=False)
            if peer is None:
                plan = station.plan(context)
                attempt = Attempt.planned(plan, station.object_pose(context))
                execute_grasp(setup, plan, attempt)
            else:
                from fgm_drake.systems.grasp_planners import observation_from_view

                seed = trial_planner_seed(scenario, spec.object_index, spec.trial, len(attempts))
                observation = observation_from_view(station, context, setup.background, view,
                                                    seed=seed)
                attempt = peer_attempt(setup, peer, observation, station.object_pose(context))
        except PhysicsError as error:
            record.blew_up(attempt, len(attempts), error)
        except Exception as error:  # noqa: BLE001 - a retry's crash leaves attempt 1 standing
            logger.exception("trial %s: attempt %d failed", spec.id, len(attempts) + 1)
            attempt.judged("error", f"{type(error).__name__}: {error}")
        attempts.append(attempt)
    return attempts

