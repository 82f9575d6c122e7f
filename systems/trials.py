"""Grasp trials: the paper's experiment (Sect. 5.2) in Drake, one at a time.

A trial places the object at its own random pose, lets it settle, takes the
background view (object parked out of sight) and the object view, plans,
turns the plan into a gripper target through the (possibly mis-calibrated)
camera pose, solves IK, plays the joint trajectory to the PD actuators, closes
the gripper, lifts, holds for 3 s and judges:

- ``success``: lifted at least 10 cm above where it rested and still between
  both fingers 3 s after the lift ended;
- ``no_grasp``: the planner found no feasible rectangle (a peer: no grasp);
- ``unreachable``: IK found no joint configuration (a peer: for none of its
  ranked grasps);
- ``collision``: the arm or gripper touched the object or the table on the
  way down;
- ``missed``: the gripper rose without the object;
- ``slipped``: the object came up but not 10 cm, or not between the fingers;
- ``dropped``: the object was lifted and then fell during the hold;
- ``physics_error``: the simulation's state stopped being finite (a contact
  solve diverged); the record's ``physics_error`` names the phase, the
  simulated time and the bodies (:mod:`fgm_drake.systems.physics`);
- ``error``: the trial raised an exception (recorded, the batch goes on).

Our planners (``fgm``, ``single_gaussian``, ``exhaustive``) plan through the
station's own planner ports. A peer (``antipodal``, ``contact_graspnet``)
plans on the same views through the common interface
(:mod:`fgm_drake.systems.grasp_planners`): its ranked grasps are tried in
order until IK reaches one, and that one is played.
"""

from __future__ import annotations

import copy
import logging
import math
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import ContactModel
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, EventStatus

from fgm_drake.io import write_color
from fgm_drake.overlay import draw_plan
from fgm_drake.planner import GraspPlan
from fgm_drake.systems.motion import (
    TOOL_FRAME,
    Unreachable,
    plan_return_home,
)
from fgm_drake.systems.physics import PHYSICS_ERROR, PhysicsError, advance_to, watching
from fgm_drake.systems.planner_names import PEER_PLANNERS, PLANNERS
from fgm_drake.systems.scenario import Scenario, with_changes
from fgm_drake.systems.self_calibration import self_calibrate
from fgm_drake.systems.station import (
    FINGER_JOINTS,
    CapturedView,
    GraspStation,
    MakeGraspStation,
    home_positions,
    sample_calibration_error,
    sample_object_pose,
)

if TYPE_CHECKING:  # drawing code only where something is drawn
    from pydrake.geometry import Meshcat

    from fgm_drake.systems.clutter import SceneRecord
    from fgm_drake.systems.grasp_planners import GraspObservation, GraspPlanner, RankedGrasps

logger = logging.getLogger(__name__)

OUTCOMES = ("success", "no_grasp", "unreachable", "collision", "missed", "slipped", "dropped",
            PHYSICS_ERROR, "error")
# The object name of a clutter scene's spec (scenario.objects_per_scene > 1).
SCENE = "scene"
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
    """Every trial of a scenario, for each planner; with ``objects_per_scene``
    > 1, every scene (object ``scene``, ids ``planner/scene/NNN``)."""
    for planner in planners:
        if planner not in PLANNERS:
            raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    if scenario.objects_per_scene > 1:
        peers = [p for p in planners if p in PEER_PLANNERS]
        if peers:
            raise ValueError(f"scenes of several objects run our planners only; drop {peers}")
        return [TrialSpec(SCENE, 0, scene, planner) for planner in planners
                for scene in range(scenario.scenes)]
    return [
        TrialSpec(name, index, trial, planner)
        for planner in planners
        for index, name in enumerate(scenario.object_labels())
        for trial in range(scenario.trials_per_object)
    ]


def first_trials(scenario: Scenario, count: int) -> Scenario:
    """The scenario cut to its first ``count`` trials per object, or with
    ``objects_per_scene`` > 1 its first ``count`` scenes (``--trials``).
    Raises ValueError for a count under 1."""
    if count < 1:
        raise ValueError(f"--trials must be >= 1, got {count}")
    if scenario.objects_per_scene > 1:
        return with_changes(scenario, scenes=min(count, scenario.scenes))
    return with_changes(scenario, trials_per_object=min(count, scenario.trials_per_object))


def parse_trial_id(scenario: Scenario, trial_id: str) -> TrialSpec:
    """The spec of ``planner/object/NNN``, checked against the scenario."""
    parts = trial_id.split("/")
    if len(parts) != 3 or not parts[2].isdigit():
        raise ValueError(f"a trial id is planner/object/number, e.g. fgm/tape/003; got "
                         f"{trial_id!r}")
    planner, name, number = parts
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    if scenario.objects_per_scene > 1:
        if name != SCENE or int(number) >= scenario.scenes:
            raise ValueError(f"the scenario's trials are scenes {planner}/{SCENE}/000 to "
                             f"{planner}/{SCENE}/{scenario.scenes - 1:03d}; got {trial_id!r}")
        return TrialSpec(SCENE, 0, int(number), planner)
    labels = scenario.object_labels()
    if name not in labels:
        raise ValueError(f"object {name!r} is not in the scenario ({', '.join(labels)})")
    spec = TrialSpec(name, labels.index(name), int(number), planner)
    if spec.trial >= scenario.trials_per_object:
        count = scenario.trials_per_object
        raise ValueError(f"trial {spec.trial} is beyond the scenario's {count} "
                         f"trial{'' if count == 1 else 's'} per object")
    return spec


def planner_scenario(scenario: Scenario, planner: str) -> Scenario:
    """The scenario as a planner runs it: ``single_gaussian`` fixes K = 1,
    ``exhaustive`` slides rectangles over the object instead of fitting."""
    if planner == "single_gaussian":
        return with_changes(scenario, planner=scenario.planner.replace(k_min=1, k_max=1))
    if planner == "exhaustive":
        return with_changes(scenario, planner=scenario.planner.replace(search="exhaustive"))
    return scenario


class ContactWatch:
    """Which robot bodies touch other bodies, and how many fingers hold the
    object ``target`` (its index in the station)."""

    def __init__(self, station: GraspStation, target: int = 0) -> None:
        plant = station.plant
        self._plant = plant
        self._inspector = station.scene_graph.model_inspector()
        self.robot_bodies = {int(i) for i in plant.GetBodyIndices(station.robot)}
        self.fingers = {int(plant.GetBodyByName(j.replace("_joint", ""), station.robot).index())
                        for j in FINGER_JOINTS}
        self.object = int(station.objects[target].body.index())
        self._contacts = station.port("plant.contact_results")
        self._scene_graph = station.scene_graph

    def _body_of_geometry(self, geometry_id) -> int:
        return int(self._plant.GetBodyFromFrameId(self._inspector.GetFrameId(geometry_id))
                   .index())

    def pairs(self, context: Context) -> set[tuple[int, int]]:
        results = self._contacts.Eval(context)
        pairs = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pairs.add((int(info.bodyA_index()), int(info.bodyB_index())))
        for i in range(results.num_hydroelastic_contacts()):
            surface = results.hydroelastic_contact_info(i).contact_surface()
            pairs.add((self._body_of_geometry(surface.id_M()),
                       self._body_of_geometry(surface.id_N())))
        return pairs

    def geometry_pairs(self, context: Context) -> set[tuple[int, int]]:
        """The body pairs whose geometry is in contact in ``context``'s
        state, from SceneGraph's query with the plant's contact model: the
        pairs :meth:`pairs` lists, without the contact solve (for states
        that are not stepped)."""
        query = self._scene_graph.get_query_output_port().Eval(
            self._scene_graph.GetMyContextFromRoot(context))
        model = self._plant.get_contact_model()
        representation = self._plant.get_contact_surface_representation()
        if model == ContactModel.kPoint:
            surfaces, points = [], query.ComputePointPairPenetration()
        elif model == ContactModel.kHydroelastic:
            surfaces, points = query.ComputeContactSurfaces(representation), []
        else:
            surfaces, points = query.ComputeContactSurfacesWithFallback(representation)
        pairs = {(self._body_of_geometry(s.id_M()), self._body_of_geometry(s.id_N()))
                 for s in surfaces}
        pairs.update((self._body_of_geometry(p.id_A), self._body_of_geometry(p.id_B))
                     for p in points)
        return pairs

    def robot_touches(self, context: Context, *, geometry: bool = False) -> list[str]:
        """Names of 'robot body - other body' contacts (robot-robot
        excluded), from the contact results or (``geometry``) the geometry."""
        touching = []
        for a, b in (self.geometry_pairs(context) if geometry else self.pairs(context)):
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


def settle_objects(station: GraspStation, simulator: Simulator) -> float:
    """Advances until every object lies still (a pen may roll onto its
    clip); returns the time it took [s]. Still means each moved less than
    ``_STILL_MOVE_M`` and turned less than ``_STILL_TURN_RAD`` over a check
    interval: the contact solver's chatter makes instantaneous velocities
    useless for this."""
    context = simulator.get_context()
    start = context.get_time()
    indices = range(len(station.objects))
    before = [station.object_pose(context, i) for i in indices]
    still = 0
    while context.get_time() - start < SETTLE_MAX_S and still < _STILL_CHECKS:
        advance_to(simulator, station.plant, context.get_time() + _SETTLE_CHECK_S, "settling")
        after = [station.object_pose(context, i) for i in indices]
        moved = max(np.linalg.norm(a.translation() - b.translation())
                    for a, b in zip(after, before, strict=True))
        turned = max(b.rotation().inverse().multiply(a.rotation()).ToAngleAxis().angle()
                     for a, b in zip(after, before, strict=True))
        still = still + 1 if moved < _STILL_MOVE_M and turned < _STILL_TURN_RAD else 0
        before = after
    return context.get_time() - start


def go_home(station: GraspStation, simulator: Simulator) -> None:
    """Takes the robot home from where it is (the gripper open) and lets
    the objects settle."""
    context = simulator.get_context()
    trajectory, duration = plan_return_home(
        station.controller_plant, station.robot_positions(context), home_positions(),
        station.scenario.control)
    station.start_robot_trajectory(context, trajectory)
    advance_to(simulator, station.plant, context.get_time() + duration, "return home")
    settle_objects(station, simulator)


@dataclass(frozen=True)
class PoseRecord:
    """A pose as records keep it: position [m] and roll, pitch, yaw [deg]."""

    xyz: list[float]
    rpy_deg: list[float]

    @classmethod
    def of(cls, X: RigidTransform) -> PoseRecord:
        return cls(X.translation().tolist(),
                   np.degrees(RollPitchYaw(X.rotation()).vector()).tolist())


@dataclass
class Attempt:
    """One grasp attempt: the plan it was made on and what happened. Fields
    stay None where the attempt did not get that far."""

    outcome: str | None = None      # one of OUTCOMES
    reason: str | None = None       # why, in words
    object_pose: PoseRecord | None = None  # the object's pose when it was planned on
    found: bool | None = None       # the planner found a feasible rectangle (a peer: a grasp)
    k: int | None = None            # components of the chosen mixture
    quality: float | None = None    # S(R) of the chosen rectangle; a peer's own score
    candidates: int | None = None   # a peer's ranked grasps
    candidates_tried: int | None = None  # ... tried by IK, the last one played if reachable
    opening_m: float | None = None  # commanded opening [m]
    planning_ms: float | None = None  # mask in, grasp out [ms]
    X_WG: PoseRecord | None = None  # the gripper target, through the believed camera
    motion_s: float | None = None   # the grasp trajectory's length [s]
    tool_error_at_grasp_m: float | None = None  # tool frame from its target at the grasp [m]
    rise_at_lift_end_m: float | None = None     # object's rise when the lift ended [m]
    rise_at_hold_end_m: float | None = None     # ... and after the hold [m]
    fingers_holding: int | None = None          # fingers touching it after the hold

    @classmethod
    def planned(cls, plan: GraspPlan, X_WO: RigidTransform) -> Attempt:
        """An attempt on ``plan``, made with the object at ``X_WO``."""
        return cls(object_pose=PoseRecord.of(X_WO), found=plan.found, k=plan.k,
                   quality=plan.grasp.candidate.quality if plan.grasp else None,
                   opening_m=plan.grasp.opening_m if plan.grasp else None,
                   planning_ms=plan.timing_ms.get("total"))

    @classmethod
    def ranked(cls, grasps: RankedGrasps, X_WO: RigidTransform) -> Attempt:
        """An attempt on a peer's ``grasps``, made with the object at
        ``X_WO``; the best grasp's score and opening until another is played."""
        best = grasps.best
        return cls(object_pose=PoseRecord.of(X_WO), found=grasps.found,
                   quality=best.score if best else None,
                   opening_m=best.opening_m if best else None,
                   planning_ms=grasps.planning_ms, candidates=len(grasps))

    def judged(self, outcome: str, reason: str) -> Attempt:
        self.outcome, self.reason = outcome, reason
        return self

    def to_json(self) -> dict:
        return _without_none(asdict(self))


@dataclass
class TrialRecord:
    """What a trial leaves: one JSON line of ``trials.jsonl``. The outcome
    and plan fields are the first attempt's (the paper's metric)."""

    id: str                          # planner/object/NNN
    object: str
    trial: int
    planner: str
    seed: int                        # the scenario's random_seed
    first: Attempt = field(default_factory=Attempt)
    settle_s: float | None = None    # time the object took to come to rest [s]
    calibration_error: PoseRecord | None = None  # X_CCb, the camera's error
    calibration_estimate: PoseRecord | None = None  # the robot's estimate of it
    attempts: list[Attempt] | None = None  # every attempt, with max_attempts > 1
    success_within_attempts: bool | None = None
    sim_time_s: float | None = None  # simulated time at the end [s]
    wall_time_s: float | None = None  # the trial's wall time [s]
    traceback: str | None = None     # for outcome error
    # For outcome physics_error: the attempt (0 the first), phase, time [s], bodies.
    physics_error: dict | None = None

    @classmethod
    def of(cls, spec: TrialSpec, seed: int) -> TrialRecord:
        return cls(id=spec.id, object=spec.object, trial=spec.trial, planner=spec.planner,
                   seed=seed)

    @property
    def outcome(self) -> str | None:
        return self.first.outcome

    @property
    def reason(self) -> str | None:
        return self.first.reason

    def failed(self, error: BaseException) -> TrialRecord:
        """The record of a trial that raised ``error``: outcome
        ``physics_error`` for a :class:`PhysicsError`, else ``error`` with
        the traceback."""
        if isinstance(error, PhysicsError):
            return self.blew_up(self.first, 0, error)
        self.first.judged("error", f"{type(error).__name__}: {error}")
        self.traceback = "".join(traceback.format_exception(error))
        return self

    def blew_up(self, attempt: Attempt, index: int, error: PhysicsError) -> TrialRecord:
        """Judges ``attempt`` (number ``index``, 0 the first) ``physics_error``
        and keeps where and when the simulation blew up."""
        attempt.judged(PHYSICS_ERROR, str(error))
        self.physics_error = {"attempt": index, **error.to_json()}
        return self

    def to_json(self) -> dict:
        """The record as a JSON-ready dict: header, the first attempt's
        fields, then the rest; fields that are None are left out."""
        record = {"id": self.id, "object": self.object, "trial": self.trial,
                  "planner": self.planner, "seed": self.seed}
        rest = {"settle_s": self.settle_s,
                "calibration_error": (asdict(self.calibration_error)
                                      if self.calibration_error else None),
                "calibration_estimate": (asdict(self.calibration_estimate)
                                         if self.calibration_estimate else None)}
        record.update(_without_none(rest))
        record.update(self.first.to_json())
        if self.attempts is not None:
            record["attempts"] = [asdict(attempt) for attempt in self.attempts]
        record.update(_without_none({
            "success_within_attempts": self.success_within_attempts,
            "sim_time_s": self.sim_time_s, "wall_time_s": self.wall_time_s,
            "traceback": self.traceback, "physics_error": self.physics_error}))
        return record


def _without_none(values: dict) -> dict:
    return {key: value for key, value in values.items() if value is not None}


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
        simulator = Simulator(station.diagram, context)
        ApplySimulatorConfig(scenario.simulator_config, simulator)
        simulator.Initialize()
        settle_s = settle_objects(station, simulator)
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
    play_grasp(setup, motion, attempt)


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
        play_grasp(setup, motion, attempt)
        return
    attempt.candidates_tried = len(grasps)
    attempt.judged("unreachable", f"none of the {len(grasps)} grasps is reachable; the "
                   f"last: {unreachable}")


def play_grasp(setup: TrialSetup, motion, attempt: Attempt) -> None:
    """Plays a grasp motion (:func:`~fgm_drake.systems.motion.plan_grasp_motion`'s)
    from now: approach (stopping at the first contact of the robot with
    anything), close, lift, hold, and judges it into ``attempt``."""
    station, context, simulator = setup.station, setup.context, setup.simulator
    scenario = station.scenario
    t0 = station.start_robot_trajectory(context, motion.trajectory)
    attempt.motion_s = motion.hold_end_s

    touched = approach_from(station, simulator, motion, t0)
    if touched:
        attempt.judged("collision", f"{touched} at t = {context.get_time():.2f} s on the approach")
        return

    X_WTool = station.plant.GetFrameByName(TOOL_FRAME, station.robot).CalcPoseInWorld(
        station.plant.GetMyContextFromRoot(context))
    attempt.tool_error_at_grasp_m = float(np.linalg.norm(
        X_WTool.translation() - motion.X_WG_target.translation()))
    z_rest = attempt.object_pose.xyz[2]
    advance_to(simulator, station.plant, t0 + motion.lift_end_s, "lift")
    rise_at_lift = station.object_pose(context).translation()[2] - z_rest
    advance_to(simulator, station.plant, t0 + motion.hold_end_s, "hold")
    rise = station.object_pose(context).translation()[2] - z_rest
    fingers = ContactWatch(station).fingers_holding(context)
    attempt.rise_at_lift_end_m, attempt.rise_at_hold_end_m = rise_at_lift, rise
    attempt.fingers_holding = fingers
    attempt.judged(*judge_lift(rise_at_lift, rise, fingers, scenario.control.hold_duration_s))


def approach_from(station: GraspStation, simulator: Simulator, motion, t0: float,
                  target: int = 0) -> str | None:
    """Plays ``motion`` (a :class:`~fgm_drake.systems.motion.GraspMotion`
    whose trajectory starts at ``t0`` [s]) to the end of its approach, the
    first move as the scenario's ``control.transfer`` says; returns the
    first robot contact's description, or None."""
    if station.scenario.control.transfer == "kinematic" and motion.transfer_end_s > 0:
        touched = transfer_kinematically(station, simulator, motion.trajectory,
                                         t0 + motion.transfer_end_s, target)
        if touched:
            return touched
    return approach(station, simulator, t0 + motion.approach_end_s, target)


def transfer_kinematically(station: GraspStation, simulator: Simulator,
                           trajectory, end_s: float, target: int = 0) -> str | None:
    """Moves the robot along ``trajectory`` (its 9 rows against time [s])
    from now to ``end_s`` without stepping the simulation: every
    ``_CONTACT_CHECK_S`` its positions and velocities are set from the
    trajectory and its geometry checked for contact (and Meshcat, when the
    station has one, shown the pose). Nothing else moves. Returns the first
    contact's description, the context left at that instant, or None with
    the context at ``end_s``; either way the simulator is initialised
    there, so the simulation goes on from the trajectory's state (the PD
    actuators' tracking error zero)."""
    context = simulator.get_context()
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    watch = ContactWatch(station, target)
    start_s = context.get_time()
    samples = max(1, math.ceil((end_s - start_s) / _CONTACT_CHECK_S - 1e-9))
    touched = None
    for time_s in np.linspace(start_s, end_s, samples + 1)[1:]:
        context.SetTime(time_s)
        plant.SetPositionsAndVelocities(plant_context, station.robot, np.concatenate(
            [trajectory.value(time_s).ravel(), trajectory.EvalDerivative(time_s, 1).ravel()]))
        if station.meshcat is not None:
            station.diagram.ForcedPublish(context)
        touches = watch.robot_touches(context, geometry=True)
        if touches:
            touched = touches[0]
            break
    simulator.Initialize()
    return touched


def approach(station: GraspStation, simulator: Simulator, end_s: float,
             target: int = 0) -> str | None:
    """Advances to ``end_s`` [s] unless a robot body touches anything
    first; returns the first contact's description, or None.

    Contacts are checked every ``_CONTACT_CHECK_S``, each check on the
    state at the start of the step just taken: what a plant's sampled
    contact results report. With live output ports (the scenarios'
    default, for speed) those contacts are read one monitor call earlier,
    so a trial's outcome does not depend on the setting."""
    with watching(station.plant, simulator.get_context(), "approach"):
        return _approach(station, simulator, end_s, target)


def _approach(station: GraspStation, simulator: Simulator, end_s: float,
              target: int) -> str | None:
    watch = ContactWatch(station, target)
    sampled = station.plant.has_sampled_output_ports()
    step_s = station.plant.time_step()
    touched: list[str] = []
    last_check = -math.inf
    # Live ports: the contacts of the current state, kept for the check at
    # the next call (read only when that call may check).
    before_step: list[str] | None = (
        None if sampled else watch.robot_touches(simulator.get_context()))

    def due(time_s: float) -> bool:
        return time_s - last_check >= _CONTACT_CHECK_S

    def monitor(context: Context):
        nonlocal last_check, before_step
        now = context.get_time()
        if due(now):
            last_check = now
            touches = (watch.robot_touches(context) if sampled or before_step is None
                       else before_step)
            if touches:
                touched.extend(touches)
                return EventStatus.ReachedTermination(station.diagram, touches[0])
        if not sampled:
            # The next call comes at most a step later.
            before_step = watch.robot_touches(context) if due(now + 1.25 * step_s) else None
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    try:
        status = simulator.AdvanceTo(end_s)
    finally:
        simulator.clear_monitor()
    if touched:
        return touched[0]
    if status.reason() == status.ReturnReason.kReachedTerminationCondition:
        return "a contact"
    return None


def judge_lift(rise_at_lift_m: float, rise_m: float, fingers: int,
               hold_s: float) -> tuple[str, str]:
    """The outcome and its reason from the object's rise at the lift's end
    and after the hold [m], and the fingers on it after the hold."""
    if rise_m >= LIFT_SUCCESS_M and fingers == 2:
        return "success", f"lifted {rise_m * 100:.1f} cm and held for {hold_s:.0f} s"
    if rise_at_lift_m < NOT_LIFTED_M:
        return "missed", (f"the gripper rose without the object (it rose "
                          f"{rise_at_lift_m * 100:.1f} cm)")
    if rise_m < NOT_LIFTED_M:
        return "dropped", (f"lifted {rise_at_lift_m * 100:.1f} cm, then fell during the "
                           f"{hold_s:.0f} s hold")
    return "slipped", (f"the object rose only {rise_m * 100:.1f} cm (of "
                       f"{LIFT_SUCCESS_M * 100:.0f}) with {fingers} finger(s) on it")


def run_trial(setup: TrialSetup, *, keep_renderers: bool = False,
              peer: GraspPlanner | None = None) -> TrialRecord:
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
    remove_renderers = not keep_renderers and scenario.max_attempts == 1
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
            go_home(station, simulator)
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


class TrialRunner:
    """Runs trials of one scenario, building one station per object and
    planner on first use and reusing it.

    A peer planner (``antipodal``, ``contact_graspnet``) is made on its first
    trial and kept (Contact-GraspNet's worker process starts once) until
    :meth:`close`; its trials share the ``fgm`` stations, whose scenario is
    the peers' too.

    ``overlay_dir`` receives a picture of each trial's plan; ``html_dir`` a
    Meshcat replay of each trial (needs ``meshcat``). ``reference=True`` runs
    trials the slower way they ran before (our Python trajectory player and
    gravity compensation, label images rendered, render engines kept through
    the simulation, the plant's output ports sampled at every step): the
    same physics and records, kept to measure against
    (``benchmarks/trials.py``). Trials simulate in contexts without render
    engines (:meth:`GraspStation.simulation_context`, views and plans in
    the station's perception context); ``simulation_contexts=False``
    renders in each trial's own context instead, made with its engines
    and stripped of them after the plan (the way before 2026-12-18, the
    same records; for the same comparison).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        meshcat: Meshcat | None = None,
        overlay_dir: Path | None = None,
        html_dir: Path | None = None,
        reference: bool = False,
        simulation_contexts: bool = True,
    ) -> None:
        scenario.validate()
        self.scenario = scenario
        self.meshcat = meshcat
        self.overlay_dir = overlay_dir
        self.html_dir = html_dir
        if html_dir is not None and meshcat is None:
            raise ValueError("HTML replays need a Meshcat instance")
        self.reference = reference
        self.simulation_contexts = simulation_contexts and not reference
        self._stations: dict[tuple[str, str], GraspStation] = {}
        self._peers: dict[str, GraspPlanner] = {}

    def station(self, spec: TrialSpec) -> GraspStation:
        key = (spec.object, "fgm" if spec.planner in PEER_PLANNERS else spec.planner)
        if key not in self._stations:
            scenario = planner_scenario(self.scenario, spec.planner)
            if self.reference:
                scenario = copy.deepcopy(scenario)
                scenario.plant_config.use_sampled_output_ports = True
            self._stations[key] = MakeGraspStation(
                scenario, scenario.objects[spec.object_index], meshcat=self.meshcat,
                python_controllers=self.reference)
        return self._stations[key]

    def adopt_stations(self, stations: dict[int, GraspStation]) -> None:
        """Takes stations already built from this scenario for its objects
        (keyed by their index in ``scenario.objects``; what
        :func:`~fgm_drake.systems.validation.validate_trials` returns), so
        that the trials of our planner do not build them again. Ignored where
        the runner builds stations of its own kind: with a Meshcat, on the
        reference path, for scenes of several objects."""
        if self.meshcat is not None or self.reference or self.scenario.objects_per_scene > 1:
            return
        labels = self.scenario.object_labels()
        for index, station in stations.items():
            self._stations.setdefault((labels[index], "fgm"), station)

    def peer(self, planner: str) -> GraspPlanner | None:
        """The peer planner called ``planner``, made on first use; None for ours."""
        if planner not in PEER_PLANNERS:
            return None
        if planner not in self._peers:
            from fgm_drake.systems.grasp_planners import make_grasp_planner

            self._peers[planner] = make_grasp_planner(planner, self.scenario)
        return self._peers[planner]

    def close(self) -> None:
        """Closes the peers made (Contact-GraspNet's worker process); idempotent."""
        for peer in self._peers.values():
            peer.close()
        self._peers.clear()

    def __enter__(self) -> TrialRunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self, spec: TrialSpec) -> TrialRecord | SceneRecord:
        """Runs one trial (or scene); never raises for the trial's own
        failures: an exception becomes outcome ``error`` with its traceback."""
        wall_start = time.perf_counter()
        try:
            with self._replay(spec):
                if self.scenario.objects_per_scene > 1:
                    # A scene of several objects (systems/clutter.py, built on this module).
                    from fgm_drake.systems.clutter import run_scene
                    record = run_scene(planner_scenario(self.scenario, spec.planner), spec,
                                       meshcat=self.meshcat, overlay_dir=self.overlay_dir,
                                       simulation_context=self.simulation_contexts)
                    record.wall_time_s = time.perf_counter() - wall_start
                    return record
                setup = setup_trial(self.station(spec), spec, labels=self.reference,
                                    renderers=not self.simulation_contexts)
                self._write_overlay(setup)
                if self.meshcat is not None:
                    target = setup.X_WO_rest.translation()
                    self.meshcat.SetCameraPose(target + np.array([0.6, 0.5, 0.45]), target)
                record = run_trial(setup, keep_renderers=self.reference,
                                   peer=self.peer(spec.planner))
        except PhysicsError as error:  # while settling, before the first attempt
            logger.warning("trial %s: %s", spec.id, error)
            record = TrialRecord.of(spec, self.scenario.random_seed).failed(error)
        except Exception as error:  # noqa: BLE001 - a trial's crash must not end the batch
            logger.exception("trial %s failed", spec.id)
            record = TrialRecord.of(spec, self.scenario.random_seed).failed(error)
        record.wall_time_s = time.perf_counter() - wall_start
        return record

    @contextmanager
    def _replay(self, spec: TrialSpec) -> Iterator[None]:
        """Records the trial in Meshcat and writes its replay (with ``html_dir``)."""
        if self.meshcat is None or self.html_dir is None:
            yield
            return
        self.meshcat.Delete("/fgm")
        self.meshcat.StartRecording(frames_per_second=30.0)
        try:
            yield
        finally:
            self.meshcat.StopRecording()
            self.meshcat.PublishRecording()
            self.html_dir.mkdir(parents=True, exist_ok=True)
            (self.html_dir / f"{spec.id.replace('/', '_')}.html").write_text(
                self.meshcat.StaticHtml())
            self.meshcat.DeleteRecording()

    def _write_overlay(self, setup: TrialSetup) -> None:
        if self.overlay_dir is None:
            return
        self.overlay_dir.mkdir(parents=True, exist_ok=True)
        # A peer's grasp is a 6-DoF pose, not one of our rectangles: its
        # picture shows the view and the mask it planned on.
        plan = (GraspPlan.nothing(f"{setup.spec.planner} plans in 3-D")
                if setup.spec.planner in PEER_PLANNERS else setup.plan)
        write_color(self.overlay_dir / f"{setup.spec.id.replace('/', '_')}.png",
                    draw_plan(plan, setup.mask, setup.view.color))
