"""One play of a grasp in the simulation, step by step: the steps a single
trial (:mod:`fgm_drake.systems.trials`) and a clutter scene
(:mod:`fgm_drake.systems.clutter`) share.

- :func:`settle_objects`: advance until every object lies still;
- :func:`go_home`: the robot home from where it is, then settle;
- :func:`play_grasp`: a grasp motion played from now: the approach
  (:func:`approach_from`: the transfer, kinematic where the scenario says
  so, then the descent, stopping at the robot's first contact), the close
  and lift, the hold; what it measured comes back as a :class:`GraspPlay`;
- :func:`play_push`: a push motion played from now: the approach as a
  grasp's (any contact ends it), the push (a contact with anything but the
  objects ends it: the table, the bin), the lift and the return home;
- :func:`judge_lift`: the paper's rule on a lift (success, missed, slipped,
  dropped);
- :class:`ContactWatch`: which robot bodies touch what, and the fingers on
  an object.

Every simulated step advances through :mod:`fgm_drake.systems.physics`
(``advance_to`` / ``watching``), so a simulation that blows up raises
``PhysicsError`` naming the phase ("settling", "return home", "approach",
"lift", "hold", "push").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import ContactModel
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, EventStatus

from fgm_drake.systems.motion import TOOL_FRAME, GraspMotion, PushMotion, plan_return_home
from fgm_drake.systems.physics import advance_to, watching
from fgm_drake.systems.station import FINGER_JOINTS, GraspStation, home_positions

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
# Contacts are checked this often during the approach [s].
_CONTACT_CHECK_S = 0.01


class ContactWatch:
    """Which robot bodies touch other bodies, and how many fingers hold the
    object ``target`` (its index in the station)."""

    def __init__(self, station: GraspStation, target: int = 0) -> None:
        plant = station.plant
        self._plant = plant
        self._inspector = station.scene_graph.model_inspector()
        self.robot_bodies = {int(i) for i in plant.GetBodyIndices(station.robot)}
        # The robot's bodies welded to the world (base and pedestal on the
        # floor, torso, head, the still right arm): an object knocked off
        # the table may come to rest against them, which is no contact of
        # the moving robot (before, every later approach "touched" it).
        self.fixed_robot_bodies = self.robot_bodies & {
            int(body.index()) for body in plant.GetBodiesWeldedTo(plant.world_body())}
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
        """Names of 'robot body - other body' contacts (robot-robot and
        those of the robot's bodies welded to the world excluded), from the
        contact results or (``geometry``) the geometry."""
        touching = []
        for a, b in (self.geometry_pairs(context) if geometry else self.pairs(context)):
            if (a in self.robot_bodies) == (b in self.robot_bodies):
                continue
            robot, other = (a, b) if a in self.robot_bodies else (b, a)
            if robot in self.fixed_robot_bodies:
                continue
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
class GraspPlay:
    """What one play of a grasp measured. ``touched`` is the robot's first
    contact on the approach (at ``touched_at_s`` [s]), which ended the play;
    otherwise the tool frame's distance from its target at the grasp [m],
    the object's rise above where it rested when the lift ended and after
    the hold [m], and the fingers on it after the hold."""

    t0: float                                  # the motion's start [s]
    touched: str | None = None
    touched_at_s: float | None = None
    tool_error_at_grasp_m: float | None = None
    rise_at_lift_end_m: float | None = None
    rise_at_hold_end_m: float | None = None
    fingers_holding: int | None = None

    @property
    def collision_reason(self) -> str:
        """The ``collision`` outcome's reason."""
        return f"{self.touched} at t = {self.touched_at_s:.2f} s on the approach"

    def judged(self, hold_s: float) -> tuple[str, str]:
        """:func:`judge_lift` on this lift, held for ``hold_s`` [s]."""
        return judge_lift(self.rise_at_lift_end_m, self.rise_at_hold_end_m,
                          self.fingers_holding, hold_s)


def play_grasp(station: GraspStation, simulator: Simulator, motion: GraspMotion,
               target: int = 0) -> GraspPlay:
    """Plays ``motion`` (:func:`~fgm_drake.systems.motion.plan_grasp_motion`'s,
    its clock starting at 0) from now on object ``target`` (its index in
    the station): the approach, stopping at the robot's first contact with
    anything (:func:`approach_from`), then the close and lift and the hold
    to the motion's end; returns what it measured."""
    context = simulator.get_context()
    z_rest = station.object_pose(context, target).translation()[2]
    t0 = station.start_robot_trajectory(context, motion.trajectory)
    touched = approach_from(station, simulator, motion, t0, target)
    if touched:
        return GraspPlay(t0, touched=touched, touched_at_s=context.get_time())
    X_WTool = station.plant.GetFrameByName(TOOL_FRAME, station.robot).CalcPoseInWorld(
        station.plant.GetMyContextFromRoot(context))
    tool_error = float(np.linalg.norm(X_WTool.translation() - motion.X_WG_target.translation()))
    advance_to(simulator, station.plant, t0 + motion.lift_end_s, "lift")
    rise_at_lift = station.object_pose(context, target).translation()[2] - z_rest
    advance_to(simulator, station.plant, t0 + motion.hold_end_s, "hold")
    rise = station.object_pose(context, target).translation()[2] - z_rest
    fingers = ContactWatch(station, target).fingers_holding(context)
    return GraspPlay(t0, tool_error_at_grasp_m=tool_error, rise_at_lift_end_m=rise_at_lift,
                     rise_at_hold_end_m=rise, fingers_holding=fingers)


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
            station.ForcedPublish(context)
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
                return EventStatus.ReachedTermination(station, touches[0])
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


def play_push(station: GraspStation, simulator: Simulator, motion: PushMotion) -> str | None:
    """Plays ``motion`` (:func:`~fgm_drake.systems.motion.plan_push`'s, its
    clock starting at 0) from now: the move above the push's start and the
    descent, stopped at the robot's first contact with anything (the
    fingers would come down on an object); the push, stopped at the
    robot's first contact with anything but the station's objects (the
    table or the bin: a push that scrapes the table is no push); then the
    lift and the return home, and the objects settle. Returns the contact
    that stopped it, or None; a stopped push takes the robot home."""
    context = simulator.get_context()
    t0 = station.start_robot_trajectory(context, motion.trajectory)
    touched = approach_from(station, simulator, motion, t0)
    if not touched:
        with watching(station.plant, context, "push"):
            touched = _advance_unless_touching(station, simulator, t0 + motion.push_end_s,
                                               {int(o.body.index()) for o in station.objects})
    if touched:
        go_home(station, simulator)
        return touched
    advance_to(simulator, station.plant, t0 + motion.end_s, "return home")
    settle_objects(station, simulator)
    return None


def _advance_unless_touching(station: GraspStation, simulator: Simulator, end_s: float,
                             allowed: set[int]) -> str | None:
    """Advances to ``end_s`` [s] unless a robot body touches a body whose
    index is not in ``allowed`` (checked every ``_CONTACT_CHECK_S``);
    returns the first such contact's description, or None."""
    watch = ContactWatch(station)
    plant = station.plant
    touched: list[str] = []
    last_check = -math.inf

    def monitor(context: Context):
        nonlocal last_check
        now = context.get_time()
        if now - last_check < _CONTACT_CHECK_S:
            return EventStatus.Succeeded()
        last_check = now
        for a, b in watch.pairs(context):
            if (a in watch.robot_bodies) == (b in watch.robot_bodies):
                continue
            robot, other = (a, b) if a in watch.robot_bodies else (b, a)
            if other not in allowed and robot not in watch.fixed_robot_bodies:
                touched.append(f"{plant.get_body(BodyIndex(robot)).name()} touched "
                               f"{plant.get_body(BodyIndex(other)).name()}")
                return EventStatus.ReachedTermination(station, touched[0])
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    try:
        simulator.AdvanceTo(end_s)
    finally:
        simulator.clear_monitor()
    return touched[0] if touched else None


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
