"""What a trial is and what it leaves: the trial's spec (which object,
trial number and planner) and its record (one JSON line of
``trials.jsonl``), with the outcomes a trial can end in.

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

A scene of several objects (:mod:`fgm_drake.systems.clutter`) has the spec
of object ``SCENE`` and a record of its own (``clutter.SceneRecord``).
"""

from __future__ import annotations

import traceback
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from fgm_drake.planner import GraspPlan
from fgm_drake.systems.physics import PHYSICS_ERROR, PhysicsError
from fgm_drake.systems.planner_names import PEER_PLANNERS, PLANNERS
from fgm_drake.systems.scenario import Scenario, with_changes

if TYPE_CHECKING:
    from fgm_drake.systems.grasp_planners import RankedGrasps

OUTCOMES = ("success", "no_grasp", "unreachable", "collision", "missed", "slipped", "dropped",
            PHYSICS_ERROR, "error")
# The object name of a clutter scene's spec (scenario.objects_per_scene > 1).
SCENE = "scene"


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
