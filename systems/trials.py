"""Grasp trials: the paper's experiment (Sect. 5.2) in Drake, one at a time.

A trial places the object at its own random pose, lets it settle, takes the
background view (object parked out of sight) and the object view, plans,
turns the plan into a gripper target through the (possibly mis-calibrated)
camera pose, solves IK, plays the joint trajectory to the PD actuators, closes
the gripper, lifts, holds for 3 s and judges:

- ``success``: lifted at least 10 cm above where it rested and still between
  both fingers 3 s after the lift ended;
- ``no_grasp``: the planner found no feasible rectangle;
- ``unreachable``: IK found no joint configuration;
- ``collision``: the arm or gripper touched the object or the table on the
  way down;
- ``missed``: the gripper rose without the object;
- ``slipped``: the object came up but not 10 cm, or not between the fingers;
- ``dropped``: the object was lifted and then fell during the hold;
- ``error``: the trial raised an exception (recorded, the batch goes on).
"""

from __future__ import annotations

import logging
import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, EventStatus

from fgm_drake.io import write_color
from fgm_drake.overlay import draw_plan
from fgm_drake.systems.motion import (
    TOOL_FRAME,
    Unreachable,
    plan_grasp_motion,
    plan_return_home,
)
from fgm_drake.systems.scenario import Scenario, with_changes
from fgm_drake.systems.show import PlannedView, plan_view
from fgm_drake.systems.station import (
    FINGER_JOINTS,
    GraspStation,
    MakeGraspStation,
    home_positions,
)

logger = logging.getLogger(__name__)

OUTCOMES = ("success", "no_grasp", "unreachable", "collision", "missed", "slipped", "dropped",
            "error")
# The planners a batch can compare on the same trials: the paper's, the
# single Gaussian (K = 1 always) and the exhaustive sliding-window search.
PLANNERS = ("fgm", "single_gaussian", "exhaustive")
# The paper's success rule.
LIFT_SUCCESS_M = 0.10
# Below this rise the object did not come up at all [m].
NOT_LIFTED_M = 0.02
# The object settles on the table before the views are taken: it is still
# when it moves and turns less than these over a check interval [m, rad] ...
_STILL_MOVE_M = 0.0001
_STILL_TURN_RAD = math.radians(0.3)
_SETTLE_CHECK_S = 0.1
# ... for this many intervals in a row (a slowly rolling pen is not still).
_STILL_CHECKS = 2
# ... and the trial goes on regardless after this long [s].
SETTLE_MAX_S = 2.0
# The failed lifts after which a trial with max_attempts > 1 tries again.
RETRY_OUTCOMES = ("missed", "slipped", "dropped")
# What each attempt's record keeps.
_ATTEMPT_KEYS = ("outcome", "reason", "object_pose", "found", "k", "quality", "opening_m",
                 "planning_ms", "X_WG")
# Contacts are checked this often during the approach [s].
_CONTACT_CHECK_S = 0.01


@dataclass(frozen=True)
class TrialSpec:
    """Which trial: the object (its name, ``Scenario.object_labels``), its
    index in the scenario, the trial number and the planner. The random
    draws depend on the scenario seed, the object index and the trial
    number only, so every planner sees the same trial."""

    object: str
    object_index: int
    trial: int
    planner: str = "fgm"

    @property
    def id(self) -> str:
        return f"{self.planner}/{self.object}/{self.trial:03d}"


def trial_specs(scenario: Scenario, planners: tuple[str, ...] = ("fgm",)) -> list[TrialSpec]:
    """Every trial of a scenario, for each planner."""
    for planner in planners:
        if planner not in PLANNERS:
            raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    return [
        TrialSpec(name, index, trial, planner)
        for planner in planners
        for index, name in enumerate(scenario.object_labels())
        for trial in range(scenario.trials_per_object)
    ]


def parse_trial_id(scenario: Scenario, trial_id: str) -> TrialSpec:
    """The spec of ``planner/object/NNN``, checked against the scenario."""
    parts = trial_id.split("/")
    if len(parts) != 3 or not parts[2].isdigit():
        raise ValueError(f"a trial id is planner/object/number, e.g. fgm/tape/003; got "
                         f"{trial_id!r}")
    planner, name, number = parts
    labels = scenario.object_labels()
    if name not in labels:
        raise ValueError(f"object {name!r} is not in the scenario ({', '.join(labels)})")
    spec = TrialSpec(name, labels.index(name), int(number), planner)
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    if spec.trial >= scenario.trials_per_object:
        raise ValueError(f"trial {spec.trial} is beyond the scenario's "
                         f"{scenario.trials_per_object} trials per object")
    return spec


def planner_scenario(scenario: Scenario, planner: str) -> Scenario:
    """The scenario as a planner runs it: ``single_gaussian`` fixes K = 1,
    ``exhaustive`` slides rectangles over the object instead of fitting."""
    if planner == "single_gaussian":
        return with_changes(scenario, planner=scenario.planner.replace(k_min=1, k_max=1))
    if planner == "exhaustive":
        return with_changes(scenario, planner=scenario.planner.replace(search="exhaustive"))
    return scenario


class _ContactWatch:
    """Which robot bodies touch the object or the table."""

    def __init__(self, station: GraspStation) -> None:
        plant = station.plant
        self._plant = plant
        self._inspector = station.scene_graph.model_inspector()
        self.robot_bodies = {int(i) for i in plant.GetBodyIndices(station.robot)}
        self.fingers = {int(plant.GetBodyByName(j.replace("_joint", ""), station.robot).index())
                        for j in FINGER_JOINTS}
        self.object = int(station.object_body.index())
        self._station = station

    def _body_of_geometry(self, geometry_id) -> int:
        return int(self._plant.GetBodyFromFrameId(self._inspector.GetFrameId(geometry_id))
                   .index())

    def pairs(self, context: Context) -> set[tuple[int, int]]:
        results = self._station.diagram.GetOutputPort("contact_results").Eval(context)
        pairs = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pairs.add((int(info.bodyA_index()), int(info.bodyB_index())))
        for i in range(results.num_hydroelastic_contacts()):
            surface = results.hydroelastic_contact_info(i).contact_surface()
            pairs.add((self._body_of_geometry(surface.id_M()),
                       self._body_of_geometry(surface.id_N())))
        return pairs

    def robot_touches(self, context: Context) -> list[str]:
        """Names of 'robot body - other body' contacts (robot-robot excluded)."""
        touching = []
        for a, b in self.pairs(context):
            if (a in self.robot_bodies) == (b in self.robot_bodies):
                continue
            robot, other = (a, b) if a in self.robot_bodies else (b, a)
            touching.append(f"{self._plant.get_body(BodyIndex(robot)).name()} touched "
                            f"{self._plant.get_body(BodyIndex(other)).name()}")
        return sorted(touching)

    def fingers_holding(self, context: Context) -> int:
        """How many fingers touch the object."""
        return len({f for pair in self.pairs(context) for f in self.fingers
                    if f in pair and self.object in pair})


def settle_object(station: GraspStation, simulator: Simulator) -> float:
    """Advances until the object lies still on the table (a pen may roll onto
    its clip); returns the time it took [s]. Still means it moved less than
    ``_STILL_MOVE_M`` and turned less than ``_STILL_TURN_RAD`` over a check
    interval: the contact solver's chatter makes instantaneous velocities
    useless for this."""
    context = simulator.get_context()
    start = context.get_time()
    before = station.object_pose(context)
    still = 0
    while context.get_time() - start < SETTLE_MAX_S and still < _STILL_CHECKS:
        simulator.AdvanceTo(context.get_time() + _SETTLE_CHECK_S)
        after = station.object_pose(context)
        moved = np.linalg.norm(after.translation() - before.translation())
        turned = before.rotation().inverse().multiply(after.rotation()).ToAngleAxis().angle()
        still = still + 1 if moved < _STILL_MOVE_M and turned < _STILL_TURN_RAD else 0
        before = after
    return context.get_time() - start


def _pose_record(X: RigidTransform) -> dict:
    return {"xyz": X.translation().tolist(),
            "rpy_deg": np.degrees(RollPitchYaw(X.rotation()).vector()).tolist()}


def _plan_record(plan, X_WO_rest: RigidTransform) -> dict:
    """What a record keeps of one plan and the pose it was made on."""
    return {"object_pose": _pose_record(X_WO_rest), "found": plan.found, "k": plan.k,
            "quality": plan.grasp.candidate.quality if plan.grasp else None,
            "opening_m": plan.grasp.opening_m if plan.grasp else None,
            "planning_ms": plan.timing_ms.get("total")}


class TrialRunner:
    """Runs trials of one scenario, building one station per object and
    planner on first use and reusing it.

    ``overlay_dir`` receives a picture of each trial's plan; ``html_dir`` a
    Meshcat replay of each trial (needs ``meshcat``). ``reference=True`` runs
    trials the slower way they ran before (our Python trajectory player and
    gravity compensation, label images rendered, render engines kept through
    the simulation): the same physics and records, kept to measure against
    (``benchmarks/trials.py``).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        meshcat: Meshcat | None = None,
        overlay_dir: Path | None = None,
        html_dir: Path | None = None,
        reference: bool = False,
    ) -> None:
        scenario.validate()
        self.scenario = scenario
        self.meshcat = meshcat
        self.overlay_dir = overlay_dir
        self.html_dir = html_dir
        if html_dir is not None and meshcat is None:
            raise ValueError("HTML replays need a Meshcat instance")
        self.reference = reference
        self._stations: dict[tuple[str, str], GraspStation] = {}

    def station(self, spec: TrialSpec) -> GraspStation:
        key = (spec.object, spec.planner)
        if key not in self._stations:
            scenario = planner_scenario(self.scenario, spec.planner)
            self._stations[key] = MakeGraspStation(
                scenario, scenario.objects[spec.object_index], meshcat=self.meshcat,
                python_controllers=self.reference)
        return self._stations[key]

    def run(self, spec: TrialSpec) -> dict:
        """Runs one trial; never raises for the trial's own failures: an
        exception becomes outcome ``error`` with its traceback."""
        wall_start = time.perf_counter()
        record: dict = {"id": spec.id, "object": spec.object, "trial": spec.trial,
                        "planner": spec.planner, "seed": self.scenario.random_seed}
        try:
            self._run(spec, record)
        except Exception as error:  # noqa: BLE001 - a trial's crash must not end the batch
            logger.exception("trial %s failed", spec.id)
            record.update(outcome="error", reason=f"{type(error).__name__}: {error}",
                          traceback=traceback.format_exc())
        record["wall_time_s"] = time.perf_counter() - wall_start
        return record

    def _run(self, spec: TrialSpec, record: dict) -> None:
        station = self.station(spec)
        scenario = station.scenario
        simulator_box: list[Simulator] = []

        def settle(context: Context) -> None:
            simulator = Simulator(station.diagram, context)
            ApplySimulatorConfig(scenario.simulator_config, simulator)
            simulator.Initialize()
            record["settle_s"] = settle_object(station, simulator)
            simulator_box.append(simulator)

        recording = self.meshcat is not None and self.html_dir is not None
        if recording:
            self.meshcat.Delete("/fgm")
            self.meshcat.StartRecording(frames_per_second=30.0)
        try:
            self._plan_and_execute(spec, station, settle, simulator_box, record)
        finally:
            if recording:
                self.meshcat.StopRecording()
                self.meshcat.PublishRecording()
                self.html_dir.mkdir(parents=True, exist_ok=True)
                (self.html_dir / f"{spec.id.replace('/', '_')}.html").write_text(
                    self.meshcat.StaticHtml())
                self.meshcat.DeleteRecording()

    def _plan_and_execute(self, spec, station, settle, simulator_box, record) -> None:
        scenario = station.scenario
        planned = plan_view(scenario, scenario.objects[spec.object_index],
                            object_index=spec.object_index,
                            trial=spec.trial, station=station, before_capture=settle,
                            labels=self.reference)
        simulator = simulator_box[0]
        context = planned.context
        X_WO_rest = station.object_pose(context)
        if self.meshcat is not None:
            target = X_WO_rest.translation()
            self.meshcat.SetCameraPose(target + np.array([0.6, 0.5, 0.45]), target)
        plan = planned.plan
        to_pose_context = station.to_gripper_pose.GetMyContextFromRoot(context)
        record.update(
            calibration_error=_pose_record(
                station.to_gripper_pose.calibration_error(to_pose_context)),
            **_plan_record(plan, X_WO_rest))
        if scenario.calibration_error.correction == "self_calibration":
            record["calibration_estimate"] = _pose_record(
                station.to_gripper_pose.estimated_calibration_error(to_pose_context))
        self._write_overlay(spec, station, planned)
        try:
            self._execute(spec, station, planned, simulator, X_WO_rest, record)
            if scenario.max_attempts > 1:
                self._try_again(spec, station, planned, simulator, record)
        finally:
            record["sim_time_s"] = context.get_time()

    def _try_again(self, spec, station, planned, simulator, record) -> None:
        """After a failed lift: home, settle, look again, re-plan, try again,
        up to ``max_attempts`` in all. ``record`` keeps the first attempt's
        outcome and gains ``attempts`` (every attempt's outcome, reason,
        plan and pose) and ``success_within_attempts``."""
        scenario = station.scenario
        # The retries' noise seeds: a stream of their own, so the first
        # attempt's draws are those of a single-attempt trial.
        rng = np.random.default_rng([scenario.random_seed, spec.object_index, spec.trial, 1])
        attempts = [{key: record.get(key) for key in _ATTEMPT_KEYS}]
        while attempts[-1]["outcome"] in RETRY_OUTCOMES and len(attempts) < scenario.max_attempts:
            attempt: dict = {}
            try:
                self._attempt(spec, station, planned, simulator, rng, attempt)
            except Exception as error:  # noqa: BLE001 - a retry's crash leaves attempt 1 standing
                logger.exception("trial %s: attempt %d failed", spec.id, len(attempts) + 1)
                attempt.update(outcome="error", reason=f"{type(error).__name__}: {error}")
            attempts.append({key: attempt.get(key) for key in _ATTEMPT_KEYS})
        record["attempts"] = attempts
        record["success_within_attempts"] = attempts[-1]["outcome"] == "success"

    def _attempt(self, spec, station, planned, simulator, rng, attempt) -> None:
        """One more attempt into ``attempt``: home, settle, look, plan, grasp."""
        scenario = station.scenario
        context = planned.context
        trajectory, duration = plan_return_home(
            station.controller_plant, station.robot_positions(context), home_positions(),
            scenario.control)
        trajectory.shiftRight(context.get_time())
        station.set_robot_trajectory(context, trajectory)
        simulator.AdvanceTo(context.get_time() + duration)
        settle_object(station, simulator)
        station.set_noise_seed(context, int(rng.integers(0, 2**31)))
        view = station.capture(context, label=False)
        plan = station.plan(context)
        X_WO_rest = station.object_pose(context)
        attempt.update(_plan_record(plan, X_WO_rest))
        again = PlannedView(station, context, planned.background, view, plan)
        self._execute(spec, station, again, simulator, X_WO_rest, attempt)

    def _write_overlay(self, spec: TrialSpec, station: GraspStation,
                       planned: PlannedView) -> None:
        if self.overlay_dir is None:
            return
        self.overlay_dir.mkdir(parents=True, exist_ok=True)
        mask = station.diagram.GetOutputPort("mask").Eval(planned.context)
        write_color(self.overlay_dir / f"{spec.id.replace('/', '_')}.png",
                    draw_plan(planned.plan, mask, planned.view.color))

    def _execute(self, spec, station, planned, simulator, X_WO_rest, record) -> None:
        scenario = station.scenario
        context = planned.context
        plan = planned.plan
        if not plan.found:
            record.update(outcome="no_grasp", reason=plan.reason)
            return
        X_WG = station.diagram.GetOutputPort("X_WG").Eval(context)
        record["X_WG"] = _pose_record(X_WG)
        if not self.reference and scenario.max_attempts == 1:
            # The trial renders nothing more: without render engines each time
            # step skips moving their geometry (about a quarter of its cost).
            station.remove_renderers(context)
        q_now = station.robot_positions(context)
        try:
            motion = plan_grasp_motion(station.controller_plant, q_now, X_WG,
                                       plan.grasp.opening_m, scenario.control,
                                       scenario.gripper.max_opening_m)
        except Unreachable as error:
            record.update(outcome="unreachable", reason=str(error))
            return
        t0 = context.get_time()
        trajectory = motion.trajectory
        trajectory.shiftRight(t0)
        station.set_robot_trajectory(context, trajectory)
        record["motion_s"] = motion.hold_end_s

        watch = _ContactWatch(station)
        touched: list[str] = []
        last_check = [-math.inf]

        def monitor(ctx: Context):
            if ctx.get_time() - last_check[0] >= _CONTACT_CHECK_S:
                last_check[0] = ctx.get_time()
                touches = watch.robot_touches(ctx)
                if touches:
                    touched.extend(touches)
                    return EventStatus.ReachedTermination(station.diagram, touches[0])
            return EventStatus.Succeeded()

        simulator.set_monitor(monitor)
        status = simulator.AdvanceTo(t0 + motion.approach_end_s)
        simulator.clear_monitor()
        if touched or status.reason() == status.ReturnReason.kReachedTerminationCondition:
            record.update(outcome="collision",
                          reason=f"{touched[0]} at t = {context.get_time():.2f} s on the approach")
            return

        X_WTool = station.plant.GetFrameByName(TOOL_FRAME, station.robot).CalcPoseInWorld(
            station.plant.GetMyContextFromRoot(context))
        record["tool_error_at_grasp_m"] = float(np.linalg.norm(
            X_WTool.translation() - motion.X_WG_target.translation()))
        simulator.AdvanceTo(t0 + motion.lift_end_s)
        rise_at_lift = station.object_pose(context).translation()[2] - X_WO_rest.translation()[2]
        simulator.AdvanceTo(t0 + motion.hold_end_s)
        rise = station.object_pose(context).translation()[2] - X_WO_rest.translation()[2]
        fingers = watch.fingers_holding(context)
        record.update(rise_at_lift_end_m=rise_at_lift, rise_at_hold_end_m=rise,
                      fingers_holding=fingers)
        held = fingers == 2
        hold = scenario.control.hold_duration_s
        if rise >= LIFT_SUCCESS_M and held:
            record.update(outcome="success",
                          reason=f"lifted {rise * 100:.1f} cm and held for {hold:.0f} s")
        elif rise_at_lift < NOT_LIFTED_M:
            record.update(outcome="missed", reason=(
                f"the gripper rose without the object (it rose {rise_at_lift * 100:.1f} cm)"))
        elif rise < NOT_LIFTED_M:
            record.update(outcome="dropped", reason=(
                f"lifted {rise_at_lift * 100:.1f} cm, then fell during the {hold:.0f} s hold"))
        else:
            record.update(outcome="slipped", reason=(
                f"the object rose only {rise * 100:.1f} cm (of {LIFT_SUCCESS_M * 100:.0f}) with "
                f"{fingers} finger(s) on it"))
