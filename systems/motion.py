"""Inverse kinematics and joint trajectories for a top-down grasp and a push.

``plan_grasp_motion`` solves IK (Drake's ``InverseKinematics`` with joint
limits, each solve seeded from the previous one) for the pre-grasp pose above
the object, a straight descent to the grasp pose, and a straight lift, then
times a smooth joint trajectory (``PiecewisePolynomial``) within the joint
velocity limits: approach, descend, close, lift, hold.

``plan_push`` does the same for a push with the closed fingers: above the
push's start, straight down to just above the table, straight along the
table at ``PUSH_SPEED_M_PER_S``, straight up, home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve
from pydrake.trajectories import PiecewisePolynomial

from fgm_drake.systems.scenario import RobotControl

TOOL_FRAME = "left_gripper_tool"
# IK tolerances: tool position [m] and orientation [rad].
_POSITION_TOLERANCE_M = 0.0005
_ORIENTATION_TOLERANCE_RAD = math.radians(0.5)
# Waypoints of the straight descent and lift.
_STRAIGHT_STEPS = 4
# Shortest time of any trajectory segment [s] ...
_MIN_SEGMENT_S = 0.3
# ... and of the moves to the pre-grasp pose, down to the grasp, up in the
# lift and back home (slow enough for the PD actuators to track) [s].
_MIN_TRANSFER_S = 1.0
_MIN_DESCENT_S = 0.8
_MIN_LIFT_S = 1.0
_MIN_RETURN_S = 1.0
# A cubic between rest points peaks at 1.5x its mean speed; keep headroom.
_SPEED_PEAK = 1.6


@dataclass
class GraspMotion:
    """The timed joint trajectory of one grasp (9 rows: 7 arm [rad], 2
    fingers [m]) and its phase boundaries [s] after the trajectory start."""

    trajectory: PiecewisePolynomial
    approach_end_s: float
    close_end_s: float
    lift_end_s: float
    hold_end_s: float
    X_WG_target: RigidTransform
    # End of the first move, home to the pre-grasp pose [s].
    transfer_end_s: float = 0.0


class Unreachable(Exception):
    """IK found no joint configuration for a pose of the motion."""


def _solve_ik(plant: MultibodyPlant, X_WG: RigidTransform, q_seed: np.ndarray,
              fingers_m: float, guess: np.ndarray | None = None) -> np.ndarray | None:
    """Joint positions (9,) that put the tool at ``X_WG``, the arm as near
    ``q_seed`` (9,) as may be, the fingers at ``fingers_m`` [m] each; the
    solver starts from ``guess`` (9,), default ``q_seed``. None if it fails."""
    context = plant.CreateDefaultContext()
    ik = InverseKinematics(plant, context, with_joint_limits=True)
    tool = plant.GetFrameByName(TOOL_FRAME)
    p = X_WG.translation()
    tolerance = np.full(3, _POSITION_TOLERANCE_M)
    ik.AddPositionConstraint(tool, np.zeros(3), plant.world_frame(), p - tolerance,
                             p + tolerance)
    ik.AddOrientationConstraint(plant.world_frame(), X_WG.rotation(), tool,
                                RollPitchYaw(0, 0, 0).ToRotationMatrix(),
                                _ORIENTATION_TOLERANCE_RAD)
    q = ik.q()
    prog = ik.get_mutable_prog()
    # The fingers hold their commanded opening.
    prog.AddBoundingBoxConstraint(fingers_m, fingers_m, q[7:9])
    prog.AddQuadraticErrorCost(np.eye(7), q_seed[:7], q[:7])
    start = (q_seed if guess is None else guess).copy()
    start[7:9] = fingers_m
    prog.SetInitialGuess(q, start)
    result = Solve(prog)
    if not result.is_success():
        return None
    return result.GetSolution(q)


def _straight_line(plant: MultibodyPlant, start: RigidTransform, end: RigidTransform,
                   q_start: np.ndarray, fingers_m: float,
                   go_on=None, steps: int = _STRAIGHT_STEPS) -> list[np.ndarray] | None:
    """IK at ``steps`` evenly spaced poses from ``start`` to ``end`` (same
    rotation). ``go_on(solutions)``, when given, is asked after each solve
    whether to go on; the solutions so far are returned where it says no."""
    solutions = []
    q = q_start
    for step in range(1, steps + 1):
        s = step / steps
        p = (1 - s) * start.translation() + s * end.translation()
        q = _solve_ik(plant, RigidTransform(end.rotation(), p), q, fingers_m)
        if q is None:
            return None
        solutions.append(q)
        if go_on is not None and not go_on(solutions):
            break
    return solutions


def _joint_motion(path: list[np.ndarray]) -> float:
    """The arm's joint motion along a path of configurations (each (9,)):
    the sum of every arm joint's absolute change [rad]."""
    return float(np.abs(np.diff(np.array(path)[:, :7], axis=0)).sum())


def _with_fingers(q: np.ndarray, fingers_m: float) -> np.ndarray:
    q = q.copy()
    q[7:9] = fingers_m
    return q


def plan_grasp_motion(
    plant: MultibodyPlant,
    q_start: np.ndarray,
    X_WG: RigidTransform,
    opening_m: float,
    control: RobotControl,
    max_opening_m: float,
) -> GraspMotion:
    """The whole grasp motion from ``q_start`` (9,) to a target ``X_WG``.

    The target may be turned half a turn about its approach axis (a parallel
    grasp is symmetric); the turn whose IK succeeds with the smaller joint
    motion is used.

    Raises
    ------
    Unreachable
        Naming the pose IK could not reach.
    """
    open_each = min(opening_m, max_opening_m) / 2.0
    turns = [X_WG @ RigidTransform(RollPitchYaw(0, 0, turn), np.zeros(3))
             for turn in (0.0, math.pi)]
    X_WPres = [_pregrasp_pose(X_WG_turned, control) for X_WG_turned in turns]
    pregrasps = [_solve_ik(plant, X_WPre, q_start, open_each) for X_WPre in X_WPres]
    candidates, failures = _candidates(plant, q_start, pregrasps, X_WPres, turns, open_each,
                                       control)
    if not candidates and control.ik_restarts > 0:
        # The solver, started from home, can miss a pre-grasp pose the arm
        # reaches (a local method); started elsewhere it finds it. Only
        # then: a motion found from home stays the one planned.
        pregrasps = [_restarted_ik(plant, X_WPre, q_start, open_each, control)
                     for X_WPre in X_WPres]
        candidates, failures = _candidates(plant, q_start, pregrasps, X_WPres, turns,
                                           open_each, control)
        failures = {i: f"{reason} (IK started from home and from {control.ik_restarts} "
                       "other arm positions)" for i, reason in failures.items()}
    if not candidates:
        raise Unreachable(failures[min(failures)])
    # The least motion; of equal ones the first turn, as min over the turns in order.
    i, _, (pregrasp, descent, lift) = min(candidates, key=lambda c: (c[1], c[0]))
    return _time_motion(q_start, pregrasp, descent, lift, open_each, plant, control,
                        turns[i])


def _restarted_ik(plant: MultibodyPlant, X_WPre: RigidTransform, q_start: np.ndarray,
                  fingers_m: float, control: RobotControl) -> np.ndarray | None:
    """IK for ``X_WPre`` started from ``control.ik_restarts`` arm positions
    drawn uniformly within the joint limits (seeded by
    ``control.ik_restart_seed``), still as near ``q_start`` (9,) as may be:
    the first solution, or None."""
    rng = np.random.default_rng(control.ik_restart_seed)
    low = plant.GetPositionLowerLimits()[:7]
    high = plant.GetPositionUpperLimits()[:7]
    for _ in range(control.ik_restarts):
        guess = q_start.copy()
        guess[:7] = rng.uniform(low, high)
        solution = _solve_ik(plant, X_WPre, q_start, fingers_m, guess)
        if solution is not None:
            return solution
    return None


def _candidates(plant, q_start, pregrasps, X_WPres, turns, open_each, control):
    """The whole motions ``(turn, joint motion, waypoints)`` of the turns
    whose pre-grasp IK solved (``pregrasps``, None where it failed), and
    each failed turn's reason."""
    # The turn whose pre-grasp is nearer is planned first; the other stops
    # once its joints move more than that one's whole path (it cannot be
    # the shorter): the same choice for fewer IK solves.
    order = sorted((i for i in range(len(turns)) if pregrasps[i] is not None),
                   key=lambda i: (_joint_motion([q_start, pregrasps[i]]), i))
    failures = {i: f"no IK solution for the pre-grasp pose at {X_WPres[i].translation()}"
                for i in range(len(turns)) if pregrasps[i] is None}
    candidates = []
    for i in order:
        bound = min((motion for _, motion, _ in candidates), default=math.inf)
        try:
            waypoints = _waypoints(plant, q_start, pregrasps[i], X_WPres[i], turns[i],
                                   open_each, control, bound)
        except Unreachable as error:
            failures[i] = str(error)
            continue
        if waypoints is not None:
            pregrasp, descent, lift = waypoints
            candidates.append((i, _joint_motion([q_start, pregrasp, *descent, *lift]),
                               waypoints))
    return candidates, failures


def plan_return_home(plant: MultibodyPlant, q_start: np.ndarray, q_home: np.ndarray,
                     control: RobotControl) -> tuple[PiecewisePolynomial, float]:
    """The joint trajectory (9 rows) that opens the gripper where it is and
    then takes the arm from ``q_start`` (9,) to ``q_home`` (9,), within the
    motion's speed limits, and its duration [s]."""
    _, limits = _speed_limits(plant, control)
    opened = q_start.copy()
    opened[7:9] = q_home[7:9]
    times = [0.0, _segment_time(q_start, opened, limits, _MIN_SEGMENT_S)]
    times.append(times[-1] + _segment_time(opened, q_home, limits, _MIN_RETURN_S))
    trajectory = PiecewisePolynomial.CubicShapePreserving(
        times, np.column_stack([q_start, opened, q_home]), True)
    return trajectory, times[-1]


def _pregrasp_pose(X_WG: RigidTransform, control: RobotControl) -> RigidTransform:
    return X_WG @ RigidTransform([0.0, 0.0, -control.pregrasp_height_m])


# A path whose partial joint motion exceeds the bound by this share is
# longer than the bound's path (kept clear of rounding in the sums).
_LONGER_RTOL = 1e-9


def _waypoints(plant, q_start, pregrasp, X_WPre, X_WG, open_each, control, bound=math.inf):
    """The descent from the pre-grasp pose ``X_WPre`` (its IK solution
    ``pregrasp``) to ``X_WG`` and the lift: ``(pregrasp, descent, lift)``,
    or None once the path from ``q_start`` moves the joints more than
    ``bound`` [rad] (not finished: it cannot be the shorter one; one that
    passes it only at its last solve is returned whole). Raises Unreachable
    where IK fails."""
    def within(path) -> bool:
        return _joint_motion(path) <= bound * (1 + _LONGER_RTOL)

    if not within([q_start, pregrasp]):
        return None
    descent = _straight_line(plant, X_WPre, X_WG, pregrasp, open_each,
                             lambda done: within([q_start, pregrasp, *done]))
    if descent is None:
        raise Unreachable(f"no IK solution on the descent to {X_WG.translation()}")
    if len(descent) < _STRAIGHT_STEPS:
        return None
    X_WLift = RigidTransform(X_WG.rotation(),
                             X_WG.translation() + [0.0, 0.0, control.lift_height_m])
    lift = _straight_line(plant, X_WG, X_WLift, descent[-1], 0.0,
                          lambda done: within([q_start, pregrasp, *descent, *done]))
    if lift is None:
        raise Unreachable(f"no IK solution on the lift to {X_WLift.translation()}")
    if len(lift) < _STRAIGHT_STEPS:
        return None
    return pregrasp, descent, lift


def _segment_time(a: np.ndarray, b: np.ndarray, limits: np.ndarray, minimum: float) -> float:
    return max(minimum, float(np.max(np.abs(b - a) / limits)) * _SPEED_PEAK)


def _speed_limits(plant: MultibodyPlant, control: RobotControl) -> tuple[np.ndarray, np.ndarray]:
    """The joint speed limits of the first move (home to pre-grasp) and of
    the rest [rad/s, m/s]."""
    limits = plant.GetVelocityUpperLimits() * control.velocity_fraction
    limits[7:9] = control.finger_speed_m_per_s
    if control.transfer_velocity_fraction is None:
        return limits, limits
    transfer = plant.GetVelocityUpperLimits() * control.transfer_velocity_fraction
    transfer[7:9] = control.finger_speed_m_per_s
    return transfer, limits


def _timed_approach(q_start: np.ndarray, pre: np.ndarray, descent: list[np.ndarray],
                    transfer_limits: np.ndarray, limits: np.ndarray):
    """The start of a timed trajectory: from ``q_start`` (9,) to ``pre``
    (9,) above the target within ``transfer_limits`` (the first move's
    [rad/s, m/s]), then down the ``descent`` waypoints (each (9,)) within
    ``limits``. Returns the knot times [s] and knots so far, ``add(q,
    minimum=, duration=, limits=)`` that appends a knot (its duration
    ``duration`` [s], or the time the joint limits allow, at least
    ``minimum``), and the times the transfer and the descent end [s]."""
    times, knots = [0.0], [q_start]

    def add(q, minimum=_MIN_SEGMENT_S, duration=None, limits=limits):
        dt = duration if duration is not None else _segment_time(knots[-1], q, limits, minimum)
        times.append(times[-1] + dt)
        knots.append(q)

    add(pre, minimum=_MIN_TRANSFER_S, limits=transfer_limits)
    transfer_end = times[-1]
    descend_s = _segment_time(pre, descent[-1], limits, _MIN_DESCENT_S)
    for q in descent:
        add(q, duration=descend_s / len(descent))
    return times, knots, add, transfer_end, times[-1]


def _time_motion(q_start, pregrasp, descent, lift, open_each, plant, control, X_WG):
    transfer_limits, limits = _speed_limits(plant, control)
    times, knots, add, transfer_end, approach_end = _timed_approach(
        _with_fingers(q_start, open_each), pregrasp, descent, transfer_limits, limits)
    # Close: the arm holds while the finger targets go to zero.
    add(_with_fingers(descent[-1], 0.0), duration=control.close_duration_s)
    close_end = times[-1]
    lift_s = _segment_time(descent[-1], lift[-1], limits, _MIN_LIFT_S)
    for q in lift:
        add(_with_fingers(q, 0.0), duration=lift_s / len(lift))
    lift_end = times[-1]
    add(_with_fingers(lift[-1], 0.0), duration=control.hold_duration_s)
    hold_end = times[-1]

    q = np.column_stack(knots)
    # Shape-preserving cubics neither overshoot a knot (no dip below the
    # grasp pose) nor move between two equal knots (the hold stays put).
    trajectory = PiecewisePolynomial.CubicShapePreserving(times, q, True)
    # Check the speed limit on the sampled trajectory; slow down if needed.
    samples = np.linspace(0.0, hold_end, 400)
    ratio = _speed_ratio(trajectory, samples, samples <= transfer_end, transfer_limits, limits)
    if ratio > 1.0:
        scaled = [t * ratio for t in times]
        trajectory = PiecewisePolynomial.CubicShapePreserving(scaled, q, True)
        approach_end, close_end, lift_end, hold_end, transfer_end = (
            x * ratio for x in (approach_end, close_end, lift_end, hold_end, transfer_end))
    return GraspMotion(trajectory, approach_end, close_end, lift_end, hold_end, X_WG,
                       transfer_end)


def _speed_ratio(trajectory: PiecewisePolynomial, samples: np.ndarray, in_transfer: np.ndarray,
                 transfer_limits: np.ndarray, limits: np.ndarray) -> float:
    """The largest joint speed at ``samples`` [s] over its limit there."""
    speed = np.abs(np.column_stack([trajectory.EvalDerivative(t, 1) for t in samples]))
    allowed = np.where(in_transfer[None, :], transfer_limits[:, None], limits[:, None])
    return float(np.max(speed / allowed))


def max_joint_speed_ratio(motion: GraspMotion, plant: MultibodyPlant,
                          control: RobotControl) -> float:
    """The trajectory's largest joint speed over its allowed speed (<= 1 is within)."""
    transfer_limits, limits = _speed_limits(plant, control)
    t = np.linspace(motion.trajectory.start_time(), motion.trajectory.end_time(), 2000)
    in_transfer = t <= motion.trajectory.start_time() + motion.transfer_end_s
    return _speed_ratio(motion.trajectory, t, in_transfer, transfer_limits, limits)


def plan_carry(plant: MultibodyPlant, q_start: np.ndarray, X_WOver: RigidTransform,
               X_WRelease: RigidTransform, q_home: np.ndarray,
               control: RobotControl) -> tuple[PiecewisePolynomial, float]:
    """Carries what the closed gripper holds from ``q_start`` (9,) straight
    up to the height of the tool pose ``X_WOver``, across to it, straight
    down to ``X_WRelease``, opens the fingers to ``q_home``'s there and goes
    to ``q_home`` (9,); returns the trajectory (9 rows) and its duration
    [s], as :func:`plan_return_home` does. The fingers are commanded closed
    (0) until the release: the squeeze on the object is the PD actuators' pull towards a
    closed gripper the object keeps open.

    Raises
    ------
    Unreachable
        Naming the pose IK could not reach.
    """
    fingers = float(np.mean(q_start[7:9]))
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q_start)
    X_WStart = plant.GetFrameByName(TOOL_FRAME).CalcPoseInWorld(context)
    p_up = X_WStart.translation().copy()
    p_up[2] = max(p_up[2], X_WOver.translation()[2])
    up = _straight_line(plant, X_WStart, RigidTransform(X_WStart.rotation(), p_up), q_start,
                        fingers)
    if up is None:
        raise Unreachable(f"no IK solution on the way up to {p_up}")
    q_over = _solve_ik(plant, X_WOver, up[-1], fingers)
    if q_over is None:
        raise Unreachable(f"no IK solution for the pose over the bin at {X_WOver.translation()}")
    down = _straight_line(plant, X_WOver, X_WRelease, q_over, fingers)
    if down is None:
        raise Unreachable(f"no IK solution on the way down to {X_WRelease.translation()}")
    q_start, q_up, q_over, q_release = (_with_fingers(q, 0.0)
                                        for q in (q_start, up[-1], q_over, down[-1]))
    limits = plant.GetVelocityUpperLimits() * (control.carry_velocity_fraction
                                                or control.velocity_fraction)
    limits[7:9] = control.finger_speed_m_per_s
    opened = _with_fingers(q_release, float(q_home[7]))
    knots = [q_start, q_up, q_over, q_release, opened, q_home]
    minimums = [_MIN_LIFT_S, _MIN_TRANSFER_S, _MIN_DESCENT_S, _MIN_SEGMENT_S, _MIN_RETURN_S]
    times = [0.0]
    for a, b, minimum in zip(knots[:-1], knots[1:], minimums, strict=True):
        times.append(times[-1] + _segment_time(a, b, limits, minimum))
    trajectory = PiecewisePolynomial.CubicShapePreserving(times, np.column_stack(knots), True)
    return trajectory, times[-1]


# A push: the closed fingertips move this far above the table top (low
# enough for a 2 cm box, high enough to clear the table under the PD
# actuators' sag) [m] ...
PUSH_HEIGHT_M = 0.015
# ... at this tool speed along the table, slow enough that a pushed object
# slides instead of tumbling [m/s] ...
PUSH_SPEED_M_PER_S = 0.05
# ... with one IK solve every this far along it, so the joint-space
# interpolation between solves stays close to the straight line [m].
_PUSH_STEP_M = 0.02
# The longest push planned [m].
PUSH_MAX_LENGTH_M = 0.20


@dataclass
class PushMotion:
    """The timed joint trajectory of one push (9 rows: 7 arm [rad], 2
    fingers [m], the fingers closed) and its phase boundaries [s] after the
    trajectory start: the transfer from the start configuration to the
    pose above the push's start, the descent to the start (together the
    approach, named as :class:`GraspMotion`'s, so the grasp's approach
    play plays it), the push, the lift, the return home."""

    trajectory: PiecewisePolynomial
    transfer_end_s: float
    approach_end_s: float
    push_end_s: float
    lift_end_s: float
    end_s: float
    X_WStart: RigidTransform   # the tool at the push's start and end (world)
    X_WEnd: RigidTransform


def push_rotation(direction_W: np.ndarray, turn_rad: float = 0.0) -> RotationMatrix:
    """The tool's orientation R_WG for a push along the horizontal
    ``direction_W`` (3,): the approach +z_G straight down, +x_G along the
    push (the closed fingers' 2 cm wide face leads), turned ``turn_rad``
    about z_G (half a turn gives the same closed fingers; a quarter turn
    leads with their 1.35 cm wide side)."""
    x = np.array([direction_W[0], direction_W[1], 0.0])
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    R_WG = RotationMatrix(np.column_stack([x, y, z]))
    return R_WG.multiply(RotationMatrix.MakeZRotation(turn_rad))


def plan_push(plant: MultibodyPlant, q_start: np.ndarray, p_WStart: np.ndarray,
              direction_W: np.ndarray, length_m: float, control: RobotControl,
              q_home: np.ndarray) -> PushMotion:
    """The push motion from ``q_start`` (9,): the fingers close on the way
    to the pose ``control.pregrasp_height_m`` above ``p_WStart`` (3,) [m,
    world: where the tool frame, between the fingertips, starts the push],
    the tool comes straight down to it, moves straight along the unit
    horizontal ``direction_W`` (3,) for ``length_m`` [m] at
    ``PUSH_SPEED_M_PER_S`` (slower where a joint's speed limit says so),
    straight up by the same height, and the arm returns to ``q_home`` (9,),
    the fingers opening to its opening. Of the four quarter turns of the
    tool about the vertical (the closed fingers' 2 cm or 1.35 cm wide face
    leading, either way round: a far pose may be reachable in one only)
    the one with the smallest joint motion is used.

    Raises
    ------
    ValueError
        A direction that is not horizontal and unit, a length not in (0,
        ``PUSH_MAX_LENGTH_M``].
    Unreachable
        Naming the pose IK could not reach.
    """
    direction_W = np.asarray(direction_W, dtype=float)
    p_WStart = np.asarray(p_WStart, dtype=float)
    if (direction_W.shape != (3,) or abs(direction_W[2]) > 1e-9
            or abs(np.linalg.norm(direction_W) - 1.0) > 1e-6):
        raise ValueError(f"a push's direction must be a horizontal unit vector, got {direction_W}")
    if not 0 < length_m <= PUSH_MAX_LENGTH_M:
        raise ValueError(f"a push's length must be in (0, {PUSH_MAX_LENGTH_M}] m, got {length_m}")
    above = np.array([0.0, 0.0, control.pregrasp_height_m])
    p_WEnd = p_WStart + length_m * direction_W
    steps = max(2, math.ceil(length_m / _PUSH_STEP_M))
    failures = []
    paths = []
    for turn in (0.0, math.pi, math.pi / 2, -math.pi / 2):
        R_WG = push_rotation(direction_W, turn)
        X_WStart, X_WEnd = RigidTransform(R_WG, p_WStart), RigidTransform(R_WG, p_WEnd)
        X_WAbove = RigidTransform(R_WG, p_WStart + above)
        pre = _solve_ik(plant, X_WAbove, q_start, 0.0)
        if pre is None and control.ik_restarts > 0:
            pre = _restarted_ik(plant, X_WAbove, q_start, 0.0, control)
        if pre is None:
            failures.append(f"no IK solution for the pose above the push at {p_WStart + above}")
            continue
        descent = _straight_line(plant, X_WAbove, X_WStart, pre, 0.0)
        if descent is None:
            failures.append(f"no IK solution on the descent to the push's start at {p_WStart}")
            continue
        push = _straight_line(plant, X_WStart, X_WEnd, descent[-1], 0.0, steps=steps)
        if push is None:
            failures.append(f"no IK solution along the push from {p_WStart} to {p_WEnd}")
            continue
        lift = _straight_line(plant, X_WEnd, RigidTransform(R_WG, p_WEnd + above), push[-1],
                              0.0)
        if lift is None:
            failures.append(f"no IK solution on the lift from the push's end at {p_WEnd}")
            continue
        path = (pre, descent, push, lift)
        paths.append((_joint_motion([q_start, pre, *descent, *push, *lift]), turn, path,
                      X_WStart, X_WEnd))
    if not paths:
        raise Unreachable(failures[0])
    _, _, (pre, descent, push, lift), X_WStart, X_WEnd = min(paths, key=lambda p: p[:2])
    return _time_push(plant, control, q_start, pre, descent, push, lift, q_home, length_m,
                      X_WStart, X_WEnd)


def _time_push(plant, control, q_start, pre, descent, push, lift, q_home, length_m,
               X_WStart, X_WEnd) -> PushMotion:
    """Times the push's waypoints (each (9,), the fingers closed) within the
    speed limits, as :func:`_time_motion` times a grasp."""
    transfer_limits, limits = _speed_limits(plant, control)
    times, knots, add, transfer_end, approach_end = _timed_approach(
        q_start, pre, descent, transfer_limits, limits)
    push_s = max(length_m / PUSH_SPEED_M_PER_S, _segment_time(descent[-1], push[-1], limits,
                                                              _MIN_SEGMENT_S))
    for q in push:
        add(q, duration=push_s / len(push))
    push_end = times[-1]
    lift_s = _segment_time(push[-1], lift[-1], limits, _MIN_LIFT_S)
    for q in lift:
        add(q, duration=lift_s / len(lift))
    lift_end = times[-1]
    add(q_home, minimum=_MIN_RETURN_S)
    q = np.column_stack(knots)
    trajectory = PiecewisePolynomial.CubicShapePreserving(times, q, True)
    samples = np.linspace(0.0, times[-1], 600)
    ratio = _speed_ratio(trajectory, samples, samples <= transfer_end, transfer_limits, limits)
    marks = [transfer_end, approach_end, push_end, lift_end, times[-1]]
    if ratio > 1.0:
        trajectory = PiecewisePolynomial.CubicShapePreserving([t * ratio for t in times], q,
                                                              True)
        marks = [t * ratio for t in marks]
    return PushMotion(trajectory, *marks, X_WStart, X_WEnd)
