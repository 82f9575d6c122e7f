"""Clearing a cluttered table: several objects per scene, picked one by one
into the bin (a scenario with ``objects_per_scene`` > 1).

A scene draws its objects from the scenario's ``objects`` (seeded, without
replacement), places them apart (their collision geometries at least
``PLACEMENT_CLEARANCE_M`` from each other, resampled otherwise), lets them
settle and takes one background view with all of them parked. Then, until
the table is empty, each remaining object has failed twice, or 2N picks
were made: look (a new view), split the mask into objects
(:func:`fgm_drake.segment_objects`), plan on every object in view, skip the
grasps whose fingers or palm would come down on a neighbour (its 3-D
points and the space hidden behind them), take the first reachable one in
the pick order (:func:`heap_position`: objects on top and free of
neighbours first, then by grasp quality), lift, carry to the bin, release,
go home. A look with nothing to pick is followed by a push, at most
``control.max_pushes`` a scene (:func:`push_choices`): the closed fingers
slide a blocked object along its nearest neighbour, out from beside it;
then the robot looks again. Each push is recorded beside the picks
(``pushes``: where it started, which way, how far, what it moved).

With ``placement.arrangement: dropped`` the scene is a pile instead
(:mod:`fgm_drake.systems.pile`): the objects are dropped one after another
over the placement region and the simulation decides the heap; the same
loop clears it. A pile's record also says which objects were knocked off
the table (``objects_lost``), the robot's simulated
time from the first look to the end, the objects redrawn while dropping
and the pairs touching in the settled heap; its summary has a row per pile.

Which object a segment is, and whether it reached the bin, is judged from
the simulator's truth (the label image and the poses); the robot knows
only what its camera saw.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from scipy.spatial import cKDTree

from fgm_drake.camera import back_project_pixels, valid_depth
from fgm_drake.geometry import SupportPlane
from fgm_drake.io import write_color
from fgm_drake.models.dimensions import (
    BIN_OUTER_SIZE_M,
    BIN_WALL_M,
    BIN_WELD_XYZ,
    PAD_SIZE_M,
    PAD_Z0_M,
    PALM_SIZE_M,
    TABLE_TOP_X_M,
    TABLE_TOP_Y_M,
    TABLE_TOP_Z_M,
)
from fgm_drake.overlay import draw_plan
from fgm_drake.planner import GraspPlan
from fgm_drake.report import markdown_table
from fgm_drake.systems import grasp_play
from fgm_drake.systems.grasp_play import NOT_LIFTED_M, judge_lift
from fgm_drake.systems.motion import (
    PUSH_HEIGHT_M,
    PUSH_MAX_LENGTH_M,
    TOOL_FRAME,
    Unreachable,
    plan_carry,
    plan_push,
    push_rotation,
)
from fgm_drake.systems.perception import intrinsics_from_camera_info
from fgm_drake.systems.physics import PHYSICS_ERROR, PhysicsError, advance_to
from fgm_drake.systems.pile import PileDrop, drop_pile
from fgm_drake.systems.scenario import Scenario
from fgm_drake.systems.station import (
    CapturedView,
    GraspStation,
    MakeGraspStation,
    home_positions,
    sample_calibration_error,
    sample_object_pose,
)
from fgm_drake.systems.trial_records import SCENE, TrialSpec

logger = logging.getLogger(__name__)

# Objects are placed at least this far apart (collision geometry) [m].
PLACEMENT_CLEARANCE_M = 0.01
# Placement draws per object before the scene gives up on a free spot.
_PLACEMENT_TRIES = 200
# A remaining object is given up after this many failed picks.
MAX_FAILURES_PER_OBJECT = 2
# The tool carries objects this far above the bin's rim (the longest Table
# 2 object held at one end clears it) and opens this far above it (a short
# fall: a fast object can pass through a wall in one time step) [m].
CARRY_HEIGHT_ABOVE_RIM_M = 0.25
RELEASE_HEIGHT_ABOVE_RIM_M = 0.08
# The neighbour check: the gripper's boxes grow by this much each way [m] ...
NEIGHBOUR_CLEARANCE_M = 0.005
# ... and more than this many occupied points inside them block a grasp
# (a few are depth noise).
NEIGHBOUR_POINTS_ALLOWED = 3
# The hidden space behind a visible point is sampled this finely [m].
_HIDDEN_STEP_M = 0.005
# An object at rest over the bin counts as in it up to this far above the
# rim: a pile's ten objects heap above its 10 cm walls (the first 5 piles
# judged 4 objects on that heap "dropped", 2-4 cm above the rim) [m].
BIN_HEAP_ABOVE_RIM_M = 0.15
# Segments this close to the bin (or in it) are not planned on [m].
BIN_SKIP_MARGIN_M = 0.03
# Segments smaller than this many pixels are not planned on.
_MIN_SEGMENT_PX = 150
# An object covers a segment with at least this share of its pixels (and
# _MIN_SEGMENT_PX of them).
COVER_SHARE = 0.1
# The pick order: a neighbour's point within this horizontal distance of
# one of an object's points is beside it [m] ...
BESIDE_M = 0.015
# ... and over it (the object lies under that neighbour) when it is this
# much higher than that point [m].
UNDER_STEP_M = 0.01
# The heap's shape is read from every this many depth rows and columns.
_HEAP_STRIDE_PX = 2
# A push starts with the tool (between the closed fingertips, whose
# leading face is 7-10 mm ahead of it) this far short of the pushed
# object's nearest point along the push [m] ...
PUSH_STANDOFF_M = 0.02
# ... and goes on until the object's middle is this far past its
# neighbour's far side (a finger closing on the middle then clears the
# neighbour by the pad's half width and a margin) [m].
PUSH_CLEARANCE_M = 0.03
# A push through the heap starts before what lies within this of its
# line behind the object (the closed fingers' half width and a margin) [m].
PUSH_CORRIDOR_M = 0.025
# A push away from a neighbour moves the object this far [m] ...
PUSH_AWAY_M = 0.06
# ... and the bin's walls are the neighbour labelled this.
FIXTURE = -1
# Pushes planned (IK) at most per look before the look gives up pushing.
_PUSH_PLAN_TRIES = 6
# A push starts and ends this far inside the table's edges [m].
PUSH_EDGE_MARGIN_M = 0.05
# An object that moved more than this in a push was moved by it [m].
PUSH_MOVED_M = 0.01


def scene_objects(scenario: Scenario, scene: int) -> tuple[list[int], np.random.Generator]:
    """The indices (into ``scenario.objects``) of a scene's objects and the
    scene's random stream, which goes on to place them. The same for the
    same scenario seed and scene number, whatever else runs."""
    rng = np.random.default_rng([scenario.random_seed, 7, scene])
    chosen = rng.choice(len(scenario.objects), size=scenario.objects_per_scene, replace=False)
    return sorted(int(i) for i in chosen), rng


@dataclass
class Pick:
    """One pick of a scene: which object (by the simulator's truth), what
    happened and the plan it was made on."""

    object: str
    outcome: str           # success (in the bin), no_grasp, blocked, unreachable,
    reason: str            # collision, missed, slipped, dropped, error
    k: int | None = None
    quality: float | None = None   # S(R)
    planning_ms: float | None = None  # this object's plan [ms]
    # The objects the picked segment covered (truth; more than ``object``
    # where a heap's segment held several): a failed pick counts against each.
    covered: list[str] | None = None

    @property
    def executed(self) -> bool:
        """The robot moved for it (a grasp was tried)."""
        return self.outcome not in ("no_grasp", "blocked", "unreachable")


@dataclass
class SceneRecord:
    """What a scene leaves: one JSON line of ``trials.jsonl``."""

    id: str
    trial: int
    planner: str
    seed: int
    objects_placed: list[str] = field(default_factory=list)
    objects_cleared: list[str] = field(default_factory=list)
    picks: list[Pick] = field(default_factory=list)
    # success: the table cleared; not_cleared; physics_error (the simulation
    # blew up: where and when in physics_error); error
    outcome: str = "error"
    reason: str = ""
    sim_time_s: float | None = None
    wall_time_s: float | None = None
    physics_error: dict | None = None  # pick (index, or None), phase, time [s], bodies
    # A pile's alone (placement.arrangement: dropped; None, so left out, for
    # objects placed apart): the objects knocked off the table (neither on
    # it nor in the bin at the end), the pushes made, the simulated time
    # from the first look to the end [s], the simulated time the pile took
    # to drop and settle [s], whether it came to rest within the settling
    # limit (pile.PILE_SETTLE_MAX_S: a rocking or rolling object may not),
    # each object redrawn while dropping (object, where it lay p_WO [m],
    # its redraw's number) and the pairs of objects touching in the pile.
    # The pushes (:meth:`_ClearingRun._push_once`, their dicts), a pile's
    # always, objects placed apart's once one is made (records written
    # before pushes were built hold their count, 0).
    objects_lost: list[str] | None = None
    pushes: list[dict] | None = None
    robot_time_s: float | None = None
    drop_s: float | None = None
    settled: bool | None = None
    redraws: list[dict] | None = None
    touching: list[list[str]] | None = None

    def to_json(self) -> dict:
        record = asdict(self)
        record["object"] = SCENE
        return {key: value for key, value in record.items() if value is not None}


def _distance_ok(station: GraspStation, context, placed: list[int], index: int) -> bool:
    """Object ``index``'s collision geometry keeps the clearance from every
    object in ``placed``."""
    query = station.scene_graph.get_query_output_port().Eval(
        station.scene_graph.GetMyContextFromRoot(context))
    inspector = station.scene_graph.model_inspector()
    frame_of = {station.plant.GetBodyFrameIdOrThrow(station.objects[i].body.index()): i
                for i in [*placed, index]}
    for pair in query.ComputeSignedDistancePairwiseClosestPoints(PLACEMENT_CLEARANCE_M):
        a = frame_of.get(inspector.GetFrameId(pair.id_A))
        b = frame_of.get(inspector.GetFrameId(pair.id_B))
        if a is not None and b is not None and a != b and index in (a, b):
            return False
    return True


def place_apart(station: GraspStation, context, rng: np.random.Generator) -> None:
    """Puts each of the station's objects at a pose drawn from the
    placement distribution, at least ``PLACEMENT_CLEARANCE_M`` from those
    placed before it (drawn again otherwise). Raises ValueError when an
    object finds no free spot: the placement region is too small."""
    placed: list[int] = []
    for index, item in enumerate(station.objects):
        for _ in range(_PLACEMENT_TRIES):
            station.set_object_pose(context, sample_object_pose(station, rng, index), index)
            if _distance_ok(station, context, placed, index):
                break
        else:
            raise ValueError(
                f"no free spot for {item.name} after {_PLACEMENT_TRIES} draws: scenario."
                "placement's x_m and y_m leave too little room for objects_per_scene objects")
        placed.append(index)
    # The objects not yet placed wait where none can touch another.


def _in_bin(p_WO: np.ndarray) -> bool:
    """An object's origin [m, world] over the bin's footprint, below its rim
    or at most ``BIN_HEAP_ABOVE_RIM_M`` above it (at rest there, it lies on
    the objects already in the bin)."""
    half = np.array(BIN_OUTER_SIZE_M[:2]) / 2
    return bool(np.all(np.abs(p_WO[:2] - np.array(BIN_WELD_XYZ[:2])) < half)
                and p_WO[2] < BIN_WELD_XYZ[2] + BIN_OUTER_SIZE_M[2] + BIN_HEAP_ABOVE_RIM_M)


def _over_table(p_W: np.ndarray) -> bool:
    """A point [m, world] the robot would clear: above the table top (not
    below it, on the floor), inside its edges, away from the bin."""
    margin = BIN_SKIP_MARGIN_M
    near_bin = np.all(np.abs(p_W[:2] - np.array(BIN_WELD_XYZ[:2]))
                      < np.array(BIN_OUTER_SIZE_M[:2]) / 2 + margin)
    return bool(TABLE_TOP_X_M[0] <= p_W[0] <= TABLE_TOP_X_M[1]
                and TABLE_TOP_Y_M[0] <= p_W[1] <= TABLE_TOP_Y_M[1]
                and p_W[2] > TABLE_TOP_Z_M - 0.02 and not near_bin)


def _push_room(p_W: np.ndarray) -> bool:
    """A point [m, world] a push may start or end at: over the table top
    at least ``PUSH_EDGE_MARGIN_M`` inside its edges (the pushed object
    stays on it) and off the bin's footprint (the fingers stay out of it;
    beside it is where a push away from its walls starts)."""
    margin = PUSH_EDGE_MARGIN_M
    over_bin = np.all(np.abs(p_W[:2] - np.array(BIN_WELD_XYZ[:2]))
                      < np.array(BIN_OUTER_SIZE_M[:2]) / 2)
    return bool(TABLE_TOP_X_M[0] + margin <= p_W[0] <= TABLE_TOP_X_M[1] - margin
                and TABLE_TOP_Y_M[0] + margin <= p_W[1] <= TABLE_TOP_Y_M[1] - margin
                and not over_bin)


def _on_table(p_WO: np.ndarray) -> bool:
    return bool(TABLE_TOP_X_M[0] <= p_WO[0] <= TABLE_TOP_X_M[1]
                and TABLE_TOP_Y_M[0] <= p_WO[1] <= TABLE_TOP_Y_M[1]
                and p_WO[2] > TABLE_TOP_Z_M - 0.02 and not _in_bin(p_WO))


def occupied_points_C(depth: np.ndarray, mask: np.ndarray, intrinsics,
                      support: SupportPlane | None) -> np.ndarray:
    """(N, 3) points [m, camera frame] that the camera shows as occupied in
    ``mask`` ((H, W) bool over the (H, W) depth [m]): each visible point and
    the space hidden behind it along its camera ray, down to the support
    plane the planner fitted, every ``_HIDDEN_STEP_M`` (the visible points
    alone without a fitted plane)."""
    rows, cols = np.nonzero(mask & valid_depth(depth))
    if rows.size == 0:
        return np.zeros((0, 3))
    p_C = back_project_pixels(np.column_stack([cols, rows]).astype(float), depth[rows, cols],
                              intrinsics)
    if support is None or not support.fitted:
        return p_C
    ray_C = p_C / np.linalg.norm(p_C, axis=1, keepdims=True)
    # Along its ray, each point reaches the plane n.p + offset = 0 after s:
    # n.(p + s r) + offset = 0.
    normal = np.asarray(support.normal_C, dtype=float)
    towards = ray_C @ normal
    height = p_C @ normal + support.offset_m
    along = np.where(towards < -1e-3, height / np.maximum(-towards, 1e-3), 0.0)
    along = np.clip(along, 0.0, 0.5)
    steps = np.arange(0.0, float(along.max()) + _HIDDEN_STEP_M, _HIDDEN_STEP_M)
    samples = p_C[:, None, :] + steps[None, :, None] * ray_C[:, None, :]
    return samples[steps[None, :] <= along[:, None]]


def _bin_wall_points_W() -> np.ndarray:
    """(N, 3) points [m, world] through the bin's four walls (models/
    dimensions.py), every ``_HIDDEN_STEP_M`` along them and up them."""
    half = np.array(BIN_OUTER_SIZE_M[:2]) / 2 - BIN_WALL_M / 2
    x0, y0, z0 = BIN_WELD_XYZ
    heights = np.arange(z0, z0 + BIN_OUTER_SIZE_M[2] + 1e-9, _HIDDEN_STEP_M)
    xs = np.arange(-half[0], half[0] + 1e-9, _HIDDEN_STEP_M)
    ys = np.arange(-half[1], half[1] + 1e-9, _HIDDEN_STEP_M)
    outline = np.vstack([np.column_stack([xs, np.full_like(xs, side * half[1])])
                         for side in (-1, 1)]
                        + [np.column_stack([np.full_like(ys, side * half[0]), ys])
                           for side in (-1, 1)])
    points = np.column_stack([np.repeat(outline, len(heights), axis=0),
                              np.tile(heights, len(outline))])
    return points + [x0, y0, 0.0]


# The bin's walls as points, for the pick check (they never move).
BIN_WALL_POINTS_W = _bin_wall_points_W()


def gripper_boxes_G(opening_m: float, descent_m: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The boxes (lower, upper corners [m] in the tool frame G: +z the
    approach, +y the closing axis, origin between the fingertips) that the
    two pads and the palm sweep on the straight descent of ``descent_m``
    to the grasp, the opening ``opening_m`` wide, with the clearance."""
    pad_x, pad_y, pad_z = PAD_SIZE_M
    margin = NEIGHBOUR_CLEARANCE_M
    half = opening_m / 2
    z_low = -pad_z - descent_m
    boxes = [(np.array([-pad_x / 2, side_low, z_low]) - margin,
              np.array([pad_x / 2, side_high, 0.0]) + margin)
             for side_low, side_high in ((half, half + pad_y), (-half - pad_y, -half))]
    palm_top = -pad_z - PAD_Z0_M
    boxes.append((np.array([-PALM_SIZE_M[0] / 2, -PALM_SIZE_M[1] / 2,
                            palm_top - PALM_SIZE_M[2] - descent_m]) - margin,
                  np.array([PALM_SIZE_M[0] / 2, PALM_SIZE_M[1] / 2, palm_top]) + margin))
    return boxes


def points_in_gripper(p_C: np.ndarray, X_CG: np.ndarray, opening_m: float,
                      descent_m: float) -> int:
    """How many of the (N, 3) camera-frame points [m] the gripper's descent
    to the (4, 4) tool pose ``X_CG`` would sweep through."""
    if len(p_C) == 0:
        return 0
    R_CG, p_CG = X_CG[:3, :3], X_CG[:3, 3]
    p_G = (p_C - p_CG) @ R_CG
    inside = np.zeros(len(p_G), bool)
    for lower, upper in gripper_boxes_G(opening_m, descent_m):
        inside |= np.all((p_G >= lower) & (p_G <= upper), axis=1)
    return int(inside.sum())


def heap_points_W(depth: np.ndarray, labels: np.ndarray, intrinsics,
                  X_WC: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    """The visible points of every segment of ``labels`` ((H, W) int, 0:
    none) in the (H, W) depth [m], every ``_HEAP_STRIDE_PX`` rows and
    columns, in the world through the camera pose ``X_WC`` (the one the
    robot believes): (N, 3) points [m] and (N,) their labels."""
    sampled = np.zeros(labels.shape, bool)
    sampled[::_HEAP_STRIDE_PX, ::_HEAP_STRIDE_PX] = True
    rows, cols = np.nonzero(sampled & (labels > 0) & valid_depth(depth))
    if rows.size == 0:
        return np.zeros((0, 3)), np.zeros(0, int)
    p_C = back_project_pixels(np.column_stack([cols, rows]).astype(float), depth[rows, cols],
                              intrinsics)
    return X_WC.multiply(p_C.T).T, labels[rows, cols]


def heap_position(points_W: np.ndarray, point_labels: np.ndarray,
                  label: int) -> tuple[bool, bool]:
    """Where segment ``label`` lies in the heap seen as ``points_W`` (N, 3)
    [m, world] with their (N,) labels (:func:`heap_points_W`): ``(under,
    beside)``. Under: more than ``NEIGHBOUR_POINTS_ALLOWED`` points of
    other segments lie within ``BESIDE_M`` horizontally of one of its
    points and more than ``UNDER_STEP_M`` above it (a neighbour lies on it
    or leans over its edge). Beside: that many lie within ``BESIDE_M`` at
    all (it touches a neighbour).

    The pick order sorts by (under, beside, -quality): lifting an object
    from under another drags that one along or drops it off the heap, and
    a grasp beside a neighbour may push it; an object on top and free is
    picked without disturbing the rest, and picking it may free the
    others. The view alone decides (the depth and the segments), not the
    simulator's truth."""
    own = points_W[point_labels == label]
    others = points_W[point_labels != label]
    if len(own) == 0 or len(others) == 0:
        return False, False
    distance, nearest = cKDTree(own[:, :2]).query(others[:, :2], distance_upper_bound=BESIDE_M)
    near = np.isfinite(distance)
    over = others[near, 2] > own[nearest[near], 2] + UNDER_STEP_M
    return (int(over.sum()) > NEIGHBOUR_POINTS_ALLOWED,
            int(near.sum()) > NEIGHBOUR_POINTS_ALLOWED)


@dataclass
class PushChoice:
    """A push planned from a view: slide segment ``label`` along
    ``direction_W`` (unit, horizontal, (3,)) for ``length_m`` [m], the tool
    (between the closed fingertips) starting at ``p_WStart`` (3,) [m,
    world], ``PUSH_HEIGHT_M`` above the table; ``neighbour`` is the segment
    it is pushed out from beside."""

    label: int
    neighbour: int
    p_WStart: np.ndarray
    direction_W: np.ndarray
    length_m: float


def _push_along(own_W: np.ndarray, label: int, neighbour: int, direction: np.ndarray,
                travel_m: float, max_length_m: float,
                behind_W: np.ndarray | None = None) -> PushChoice:
    """The push of segment ``label`` (its points ``own_W`` (N, 3) [m,
    world]) along the horizontal unit ``direction`` (2,) that moves it
    ``travel_m`` [m]: along the line through its centroid, starting
    ``PUSH_STANDOFF_M`` before its nearest point (before the nearest of
    ``behind_W`` (M, 3) [m, world] when given: what the push sweeps ahead
    of it), at most ``max_length_m``."""
    c_own = own_W[:, :2].mean(axis=0)
    own_start = float((own_W[:, :2] @ direction).min())
    first = own_start if behind_W is None else float((behind_W[:, :2] @ direction).min())
    start_along = min(own_start, first) - PUSH_STANDOFF_M
    p_start = c_own + (start_along - c_own @ direction) * direction
    # The fingers' face meets the object after about the distance to it.
    return PushChoice(label, neighbour, np.array([*p_start, TABLE_TOP_Z_M + PUSH_HEIGHT_M]),
                      np.array([*direction, 0.0]),
                      min(max_length_m, own_start - start_along + travel_m))


def push_choices(points_W: np.ndarray, point_labels: np.ndarray, targets: list[int],
                 max_length_m: float,
                 fixture_W: np.ndarray | None = None) -> list[PushChoice]:
    """The pushes worth trying on the heap seen as ``points_W`` (N, 3) [m,
    world] with their (N,) labels (:func:`heap_points_W`; segments on the
    table only), beside the fixture ``fixture_W`` (M, 3) [m, world] (the
    bin's walls: label ``FIXTURE``), for the segments ``targets`` in order
    (those with no free grasp).

    The rule: a target is pushed clear of its nearest neighbour (the
    segment or fixture with the point nearest to one of its points). From
    a segment it is first slid across the horizontal line between their
    centroids (a push straight away from the neighbour needs the fingers
    in a gap that is seldom there), either way, the shorter first, along
    the line through its centroid (it slides rather than turns), starting
    ``PUSH_STANDOFF_M`` before its nearest point, long enough for its
    centroid to pass the neighbour's far side by ``PUSH_CLEARANCE_M`` (a
    grasp on its middle then clears the neighbour); then, and from a
    fixture only, it is pushed straight away from where they meet (the
    middle of the neighbour's points within ``BESIDE_M`` of its nearest
    distance to the target) by ``PUSH_AWAY_M`` (the fingers come down in
    the gap, if the view shows one); last, the pushes across again, each
    started before whatever lies behind the target within
    ``PUSH_CORRIDOR_M`` of its line (through the heap: the fingers come
    down on free table and sweep those along, spreading the heap). Pushes
    longer than ``max_length_m`` [m] are cut to it."""
    if fixture_W is not None and len(fixture_W):
        points_W = np.vstack([points_W, fixture_W])
        point_labels = np.r_[point_labels, np.full(len(fixture_W), FIXTURE)]
    choices = []
    for label in targets:
        own = points_W[point_labels == label]
        others = point_labels != label
        if len(own) == 0 or not others.any():
            continue
        distance, _ = cKDTree(own[:, :2]).query(points_W[others, :2])
        nearest = int(np.argmin(distance))
        neighbour = int(point_labels[others][nearest])
        theirs_mask = point_labels[others] == neighbour
        theirs = points_W[others][theirs_mask]
        # Where they meet: the neighbour's points within BESIDE_M of the nearest.
        meeting = distance[theirs_mask] <= distance[nearest] + BESIDE_M
        p_near = theirs[meeting, :2].mean(axis=0)
        c_own = own[:, :2].mean(axis=0)

        def push(direction, travel, own=own, label=label, neighbour=neighbour):
            return _push_along(own, label, neighbour, direction, travel, max_length_m)

        options, through = [], []
        between = theirs[:, :2].mean(axis=0) - c_own
        if neighbour != FIXTURE and np.linalg.norm(between) > 1e-6:
            between /= np.linalg.norm(between)
            across = np.array([-between[1], between[0]])
            for direction in (across, -across):
                travel = float((theirs[:, :2] @ direction).max() - c_own @ direction
                               + PUSH_CLEARANCE_M)
                if travel <= 0:
                    continue
                options.append(push(direction, travel))
                # The same line from outside the heap: the fingers come
                # down on free table and sweep what lies behind the
                # object along with it (the heap spreads).
                heap = (point_labels != label) & (point_labels != FIXTURE)
                offset = points_W[heap, :2] - c_own
                behind = heap.copy()
                behind[heap] = ((np.abs(offset @ between) < PUSH_CORRIDOR_M)
                                & (offset @ direction < 0))
                if behind.any():
                    through.append(_push_along(own, label, neighbour, direction, travel,
                                               max_length_m, points_W[behind]))
            options.sort(key=lambda c: c.length_m)
            through.sort(key=lambda c: c.length_m)
        away = c_own - p_near
        if np.linalg.norm(away) > 1e-6:
            options.append(push(away / np.linalg.norm(away), PUSH_AWAY_M))
        choices.extend(options + through)
    return choices


class _SimulationFailed(RuntimeError):
    """The simulation blew up (``error``) during ``pick``."""

    def __init__(self, pick: Pick, error: PhysicsError) -> None:
        super().__init__(pick.reason)
        self.pick, self.error = pick, error


@dataclass
class _Candidate:
    label: int
    object_index: int | None  # which object the segment is (truth), None: none
    plan: GraspPlan
    X_WG: RigidTransform | None
    # Every object the segment covers (truth): a merged segment is still
    # to be cleared while one of them is.
    covers: tuple[int, ...] = ()


def still_to_clear(candidates: list[_Candidate], active: list[int]) -> list[_Candidate]:
    """The candidates whose segments hold an object still to be tried (of
    ``active``, by index), or no known object: a segment stays while any
    object it covers does (pliers that failed twice must not hide the
    screwdriver merged with them in one segment)."""
    return [c for c in candidates if c.object_index is None
            or any(i in active for i in (c.covers or (c.object_index,)))]


@dataclass
class _Look:
    """What a look with nothing to pick saw, for the push after it: the
    (H, W) depth [m] and segments, the heap's points (:func:`heap_points_W`),
    the candidates and, per label, why it was not picked."""

    depth: np.ndarray
    labels: np.ndarray
    intrinsics: object
    points_W: np.ndarray
    point_labels: np.ndarray
    candidates: list[_Candidate]
    outcomes: dict[int, str]


def run_scene(scenario: Scenario, spec: TrialSpec, *, meshcat: Meshcat | None = None,
              overlay_dir: Path | None = None) -> SceneRecord:
    """Runs one scene of a clutter scenario (``objects_per_scene`` > 1) and
    returns its record; never raises for the scene's own failures (an
    exception is outcome ``error``, the picks so far kept). ``overlay_dir``
    receives a picture of the first look with each object's plan (a pile's
    also one of the table at the end, ``<id>_end.png``). The
    scene is simulated in a context without render engines, its views and
    plans made in the station's perception context."""
    record = SceneRecord(id=spec.id, trial=spec.trial, planner=spec.planner,
                         seed=scenario.random_seed)
    try:
        _ClearingRun(scenario, spec, meshcat, overlay_dir).clear(record)
    except PhysicsError as error:
        # The simulation cannot go on: the scene ends with what it cleared.
        record.outcome, record.reason = PHYSICS_ERROR, str(error)
        failed_pick = next((i for i, p in enumerate(record.picks) if p.outcome == PHYSICS_ERROR),
                           None)
        record.physics_error = {"pick": failed_pick, **error.to_json()}
    except Exception as error:  # noqa: BLE001 - a scene's crash must not end the batch
        logger.exception("scene %s failed", spec.id)
        record.outcome, record.reason = "error", f"{type(error).__name__}: {error}"
    return record


def begin_scene(station: GraspStation, rng: np.random.Generator
                ) -> tuple[Simulator, PileDrop | None]:
    """A scene's objects in place as its trial puts them, from the scene's
    random stream ``rng`` (:func:`scene_objects`): placed apart and
    settled, or (``placement.arrangement: dropped``) dropped into a pile;
    the camera's calibration error drawn between the two (a pile's before
    its drops, whatever number of redraws they take). Returns the
    simulator, initialised, on the station's simulation context, and the
    pile's :class:`~fgm_drake.systems.pile.PileDrop` (None for objects
    placed apart)."""
    scenario = station.scenario
    context = station.simulation_context()
    pile = scenario.placement.arrangement == "dropped"
    if not pile:
        place_apart(station, context, rng)
    X_CCb = sample_calibration_error(scenario, rng)
    station.to_gripper_pose.set_calibration_error(
        station.to_gripper_pose.GetMyMutableContextFromRoot(context), X_CCb)
    simulator = Simulator(station, context)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    simulator.Initialize()
    if not pile:
        grasp_play.settle_objects(station, simulator)
        return simulator, None
    return simulator, drop_pile(station, simulator, rng, _on_table)


class _ClearingRun:
    """One scene's station, simulation and clearing loop."""

    def __init__(self, scenario: Scenario, spec: TrialSpec, meshcat: Meshcat | None,
                 overlay_dir: Path | None) -> None:
        if scenario.objects_per_scene < 2:
            raise ValueError("a clutter scene needs scenario.objects_per_scene >= 2")
        self.spec = spec
        self.overlay_dir = overlay_dir
        indices, self.rng = scene_objects(scenario, spec.trial)
        self.station = MakeGraspStation(scenario, [scenario.objects[i] for i in indices],
                                        meshcat=meshcat)
        self.names = [item.name for item in self.station.objects]
        # The last look with nothing to pick (for the push after it).
        self._look: _Look | None = None

    def clear(self, record: SceneRecord) -> None:
        station, rng, names = self.station, self.rng, self.names
        scenario = station.scenario
        record.objects_placed = names
        pile = scenario.placement.arrangement == "dropped"
        simulator, dropped = begin_scene(station, rng)
        context = simulator.get_context()
        if pile:
            record.drop_s, record.settled = dropped.drop_s, dropped.still
            record.redraws = [asdict(r) for r in dropped.redraws]
            record.touching = dropped.touching
            record.objects_lost, record.pushes = [], []
        station.capture_background(context, int(rng.integers(0, 2**31)), label=False)
        clearing_start_s = context.get_time()

        failures: Counter[int] = Counter()
        picks_made = 0
        try:
            while picks_made < 2 * len(names):
                remaining = [i for i in range(len(names))
                             if _on_table(station.object_pose(context, i).translation())]
                active = [i for i in remaining if failures[i] < MAX_FAILURES_PER_OBJECT]
                if not active:
                    break
                station.set_noise_seed(context, int(rng.integers(0, 2**31)))
                try:
                    pick, executed = self._pick_once(simulator, active, first=not record.picks)
                except _SimulationFailed as failure:
                    record.picks.append(failure.pick)
                    raise failure.error from None
                record.picks.append(pick)
                picks_made += executed
                record.objects_cleared = self._in_bin_now(context)
                if (not executed and self._look is not None
                        and len(record.pushes or []) < scenario.control.max_pushes):
                    push = self._push_once(simulator, len(record.picks) - 1)
                    if push is not None:
                        # Pushed: the objects left get a fresh look, not a failure.
                        record.pushes = [*(record.pushes or []), push]
                        continue
                if pick.outcome != "success":
                    failed = [names.index(name) for name in (pick.covered or [pick.object])
                              if name in names]
                    # A round with nothing to pick counts against every object left.
                    for i in (failed or active):
                        failures[i] += 1
        finally:
            record.sim_time_s = context.get_time()
            if pile:
                record.robot_time_s = context.get_time() - clearing_start_s
                record.objects_lost = self._lost_now(context)
        record.objects_cleared = self._in_bin_now(context)
        if pile:
            self._write_overlay(station.capture(context, label=False), None, [], suffix="_end")
        left = len(names) - len(record.objects_cleared)
        record.outcome = "success" if left == 0 else "not_cleared"
        record.reason = (f"cleared {len(record.objects_cleared)} of {len(names)} objects in "
                         f"{sum(p.executed for p in record.picks)} picks")

    def _in_bin_now(self, context) -> list[str]:
        """The objects lying in the bin (by the simulator's truth)."""
        return [item.name for i, item in enumerate(self.station.objects)
                if _in_bin(self.station.object_pose(context, i).translation())]

    def _lost_now(self, context) -> list[str]:
        """The objects neither on the table nor in the bin (knocked off, by
        the simulator's truth); an object whose pose is not finite (the
        simulation blew up) is not judged."""
        lost = []
        for i, item in enumerate(self.station.objects):
            p_WO = self.station.object_pose(context, i).translation()
            if np.all(np.isfinite(p_WO)) and not _on_table(p_WO) and not _in_bin(p_WO):
                lost.append(item.name)
        return lost

    def _candidates(self, context, view: CapturedView, labels: np.ndarray,
                    intrinsics) -> list[_Candidate]:
        """A plan on every object segment of ``view`` ((H, W) int ``labels``)
        that lies over the table."""
        station = self.station
        X_WCb = station.X_WC_believed(context)
        candidates = []
        planner_context = station.planner.GetMyMutableContextFromRoot(context)
        for label in range(1, int(labels.max(initial=0)) + 1):
            segment = labels == label
            if segment.sum() < _MIN_SEGMENT_PX:
                continue
            # Segments in the bin are objects already cleared.
            rows, cols = np.nonzero(segment & valid_depth(view.depth))
            if rows.size == 0:
                continue
            p_C = back_project_pixels(np.column_stack([cols, rows]).astype(float),
                                      view.depth[rows, cols], intrinsics)
            # Only what lies on the table top, off the bin, is to be cleared
            # (the floor's depth noise and the bin's contents are not).
            if not _over_table(X_WCb.multiply(np.median(p_C, axis=0))):
                continue
            truth = Counter(view.label[segment].tolist()).most_common()
            index_of = {item.render_label: i for i, item in enumerate(station.objects)}
            object_index = next((index_of[value] for value, _ in truth if value in index_of),
                                None)
            # The objects with a share of the segment (a heap's merged segment).
            share = max(_MIN_SEGMENT_PX, COVER_SHARE * int(segment.sum()))
            covers = tuple(index_of[value] for value, count in truth
                           if value in index_of and count >= share)
            station.planner.set_label(planner_context, label)
            plan = station.plan(context)
            # A copy: Eval returns the cache entry, which the next label's plan overwrites.
            X_WG = RigidTransform(station.X_WG(context)) if plan.found else None
            candidates.append(_Candidate(label, object_index, plan, X_WG, covers))
        station.planner.set_label(planner_context, 0)
        return candidates

    def _pick_once(self, simulator: Simulator, active: list[int],
                   first: bool) -> tuple[Pick, bool]:
        """Looks, chooses and tries one pick; returns it and whether the
        robot moved for it. The ``first`` look's plans go to the overlay."""
        station, names = self.station, self.names
        context = simulator.get_context()
        scenario = station.scenario
        # One look: the view, its segments and every plan on them.
        self._look = None
        view = station.capture(context, label=True)
        labels = station.labels(context)
        intrinsics = intrinsics_from_camera_info(station.camera_info)
        candidates = self._candidates(context, view, labels, intrinsics)
        if first:
            self._write_overlay(view, labels, candidates)
        # The heap's segments: those over the table (not the bin's contents).
        on_table = np.where(np.isin(labels, [c.label for c in candidates]), labels, 0)
        candidates = still_to_clear(candidates, active)
        if not candidates:
            return Pick("-", "no_grasp", "no object segment in view"), False
        depth = view.depth
        descent = scenario.control.pregrasp_height_m
        # The bin is a fixture the robot knows: its walls, where it believes them.
        bin_C = station.X_WC_believed(context).inverse().multiply(BIN_WALL_POINTS_W.T).T
        blocked: list[Pick] = []
        choices = []
        for c in candidates:
            name = names[c.object_index] if c.object_index is not None else "-"
            if not c.plan.found:
                blocked.append(Pick(name, "no_grasp", c.plan.reason))
                continue
            # The planner kept its fingers off the other objects' points;
            # this checks the palm too, and the bin.
            neighbours = np.isin(labels, [o.label for o in candidates if o.label != c.label])
            occupied = np.vstack([
                occupied_points_C(depth, neighbours, intrinsics, c.plan.support_plane), bin_C])
            hits = points_in_gripper(occupied, c.plan.grasp.X_CG, c.plan.grasp.opening_m,
                                     descent)
            if hits > NEIGHBOUR_POINTS_ALLOWED:
                blocked.append(Pick(name, "blocked", f"the fingers or palm would land on a "
                                    f"neighbour ({hits} occupied points in their way)",
                                    c.plan.k, c.plan.grasp.candidate.quality,
                                    c.plan.timing_ms.get("total")))
                continue
            choices.append(c)
        # Objects on top and free of neighbours first (heap_position says why).
        points_W, point_labels = heap_points_W(depth, on_table, intrinsics,
                                               station.X_WC_believed(context))
        choices.sort(key=lambda c: (*heap_position(points_W, point_labels, c.label),
                                    -c.plan.grasp.candidate.quality))
        q_now = station.robot_positions(context)
        for c in choices:
            name = names[c.object_index] if c.object_index is not None else "-"
            plan = c.plan
            pick = Pick(name, "", "", plan.k, plan.grasp.candidate.quality,
                        plan.timing_ms.get("total"))
            try:
                motion = station.grasp_motion(q_now, c.X_WG, plan.grasp.opening_m)
            except Unreachable as error:
                blocked.append(Pick(name, "unreachable", str(error), plan.k,
                                    plan.grasp.candidate.quality, plan.timing_ms.get("total")))
                continue
            target = c.object_index if c.object_index is not None else 0
            if len(c.covers) > 1:
                pick.covered = [names[i] for i in c.covers]
            self._execute(simulator, motion, target, pick)
            return pick, True
        outcomes = {}
        for c in candidates:
            name = names[c.object_index] if c.object_index is not None else "-"
            outcomes[c.label] = next((p.outcome for p in blocked if p.object == name), "no_grasp")
        self._look = _Look(depth, labels, intrinsics, points_W, point_labels, candidates,
                           outcomes)
        if blocked:
            # Nothing pickable: the first reason stands for the round.
            first = blocked[0]
            if len({p.object for p in blocked}) > 1:
                first = Pick("-", first.outcome, "; ".join(
                    f"{p.object}: {p.outcome}" for p in blocked))
            return first, False
        return Pick("-", "no_grasp", "no feasible grasp on any object"), False

    def _push_once(self, simulator: Simulator, after_pick: int) -> dict | None:
        """Pushes one object of the last look (:meth:`_pick_once`'s with
        nothing to pick) out from beside its neighbour and returns the
        push's record, or None when no push could be planned (nothing was
        moved). The targets: the segments whose grasps a neighbour blocks,
        then those without a grasp, then the unreachable ones, in a seeded
        random order within each kind (the scene's rng); of their
        :func:`push_choices` the first whose start is free in the view
        (the closed fingers' descent lands on nothing, its hidden space
        included), whose start and end lie over the table and off the bin
        (:func:`_push_room`), and that IK
        reaches is played (:func:`~fgm_drake.systems.grasp_play.play_push`).
        The bin's walls, a fixture the robot knows, are a neighbour too.

        The record: the pick it followed (``after_pick``, an index into
        the scene's picks), the object pushed and its neighbour (by the
        simulator's truth, "-" for none), the tool's start [m, world], the
        unit direction, the length [m], the outcome (``pushed``, or
        ``collision`` when the robot touched something other than the
        objects: the push was stopped), its reason, the push's planned
        duration [s], and the objects that moved more than
        ``PUSH_MOVED_M`` (by the simulator's truth)."""
        look, station = self._look, self.station
        context = simulator.get_context()
        control = station.scenario.control
        kinds = ("blocked", "no_grasp", "unreachable")
        order = self.rng.permutation(len(look.candidates))
        ranked = sorted((look.candidates[i] for i in order),
                        key=lambda c: kinds.index(look.outcomes.get(c.label, "no_grasp")))
        choices = push_choices(look.points_W, look.point_labels, [c.label for c in ranked],
                               PUSH_MAX_LENGTH_M, BIN_WALL_POINTS_W)
        support = next((c.plan.support_plane for c in look.candidates
                        if c.plan.support_plane is not None), None)
        X_CW = station.X_WC_believed(context).inverse()
        occupied_C = np.vstack([
            occupied_points_C(look.depth, look.labels > 0, look.intrinsics, support),
            X_CW.multiply(BIN_WALL_POINTS_W.T).T])
        q_now = station.robot_positions(context)
        tries = 0
        for choice in choices:
            end = choice.p_WStart + choice.length_m * choice.direction_W
            if not (_push_room(choice.p_WStart) and _push_room(end)):
                continue
            X_CStart = X_CW.multiply(RigidTransform(push_rotation(choice.direction_W),
                                                    choice.p_WStart)).GetAsMatrix4()
            if points_in_gripper(occupied_C, X_CStart, 0.0,
                                 control.pregrasp_height_m) > NEIGHBOUR_POINTS_ALLOWED:
                continue
            tries += 1
            if tries > _PUSH_PLAN_TRIES:
                break
            try:
                motion = plan_push(station.controller_plant, q_now, choice.p_WStart,
                                   choice.direction_W, choice.length_m, control,
                                   home_positions())
            except Unreachable as error:
                logger.debug("push %s unreachable: %s", choice, error)
                continue
            before = [station.object_pose(context, i).translation()
                      for i in range(len(self.names))]
            touched = grasp_play.play_push(station, simulator, motion)
            moved = [name for i, name in enumerate(self.names)
                     if np.linalg.norm(station.object_pose(context, i).translation()
                                       - before[i]) > PUSH_MOVED_M]
            return {"after_pick": after_pick,
                    "object": self._segment_name(look, choice.label),
                    "neighbour": self._segment_name(look, choice.neighbour),
                    "start_W": [round(float(x), 4) for x in choice.p_WStart],
                    "direction_W": [round(float(x), 4) for x in choice.direction_W],
                    "length_m": round(float(choice.length_m), 4),
                    "outcome": "collision" if touched else "pushed",
                    "reason": (f"{touched} during the push" if touched
                               else "pushed along the table"),
                    "duration_s": round(float(motion.end_s), 2),
                    "moved": moved}
        return None

    def _segment_name(self, look: _Look, label: int) -> str:
        """The object segment ``label`` of ``look`` mostly shows (the
        simulator's truth, for the record), "bin" for the fixture, "-" for
        none."""
        if label == FIXTURE:
            return "bin"
        index = next((c.object_index for c in look.candidates if c.label == label), None)
        return self.names[index] if index is not None else "-"

    def _execute(self, simulator: Simulator, motion, target: int, pick: Pick) -> None:
        """Plays the pick into ``pick``; a simulation that blows up on the
        way is the pick's ``physics_error``, raised as _SimulationFailed."""
        try:
            self._play(simulator, motion, target, pick)
        except PhysicsError as error:
            pick.outcome, pick.reason = PHYSICS_ERROR, str(error)
            raise _SimulationFailed(pick, error) from error

    def _play(self, simulator: Simulator, motion, target: int, pick: Pick) -> None:
        """One play of the grasp (:func:`~fgm_drake.systems.grasp_play.play_grasp`)
        on object ``target``; a lift with both fingers on it is carried to
        the bin and released, any other ends with the robot going home."""
        station = self.station
        context = simulator.get_context()
        scenario = station.scenario
        played = grasp_play.play_grasp(station, simulator, motion, target)
        if played.touched:
            pick.outcome, pick.reason = "collision", played.collision_reason
            grasp_play.go_home(station, simulator)
            return
        rise, fingers = played.rise_at_hold_end_m, played.fingers_holding
        logger.debug("lifted %s by %.3f m with %d fingers", station.objects[target].name, rise,
                     fingers)
        if rise < NOT_LIFTED_M or fingers < 2:
            # Judged by the rise after the hold alone: a scene's lift is not
            # the paper's 10 cm; reaching the bin is its success.
            pick.outcome, pick.reason = judge_lift(rise, rise, fingers,
                                                   scenario.control.hold_duration_s)
            grasp_play.go_home(station, simulator)
            return
        X_WTool = station.plant.GetFrameByName(TOOL_FRAME, station.robot).CalcPoseInWorld(
            station.plant.GetMyContextFromRoot(context))
        rim = np.array([*BIN_WELD_XYZ[:2], BIN_WELD_XYZ[2] + BIN_OUTER_SIZE_M[2]])
        X_WOver = RigidTransform(X_WTool.rotation(), rim + [0, 0, CARRY_HEIGHT_ABOVE_RIM_M])
        X_WRelease = RigidTransform(X_WTool.rotation(), rim + [0, 0, RELEASE_HEIGHT_ABOVE_RIM_M])
        try:
            carry, carry_s = plan_carry(station.controller_plant, station.robot_positions(context),
                                        X_WOver, X_WRelease, home_positions(), scenario.control)
        except Unreachable as error:
            pick.outcome, pick.reason = "unreachable", f"cannot carry to the bin: {error}"
            grasp_play.go_home(station, simulator)
            return
        t1 = station.start_robot_trajectory(context, carry)
        advance_to(simulator, station.plant, t1 + carry_s, "carry to the bin")
        grasp_play.settle_objects(station, simulator)
        p_WO = station.object_pose(context, target).translation()
        if _in_bin(p_WO):
            pick.outcome, pick.reason = "success", "lifted, carried and dropped into the bin"
        else:
            pick.outcome = "dropped"
            pick.reason = (f"lifted, then lost on the way to the bin (it lies at "
                           f"({p_WO[0]:.2f}, {p_WO[1]:.2f}, {p_WO[2]:.2f}) m)")

    def _write_overlay(self, view: CapturedView, labels: np.ndarray | None,
                       candidates: list[_Candidate], suffix: str = "") -> None:
        """Writes ``view``'s colour image with each candidate's plan on its
        segment of ``labels`` ((H, W) int) as ``<scene id><suffix>.png``."""
        if self.overlay_dir is None:
            return
        image = view.color
        for c in candidates:
            image = draw_plan(c.plan, labels == c.label, image, zoom=False)
        self.overlay_dir.mkdir(parents=True, exist_ok=True)
        write_color(self.overlay_dir / f"{self.spec.id.replace('/', '_')}{suffix}.png", image)


def is_scene_record(record: dict) -> bool:
    return record.get("object") == SCENE


def push_count(record: dict) -> int:
    """How many pushes a scene record holds: its list's length (an older
    record's ``pushes`` is the count itself; none: 0)."""
    pushes = record.get("pushes")
    if isinstance(pushes, list):
        return len(pushes)
    return int(pushes or 0)


def clearing_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """Per planner: scenes, objects placed and cleared (%), picks (the
    grasps the robot moved for) per object cleared, and the share of
    objects cleared at the first pick the robot made on them."""
    columns = ["planner", "scenes", "objects placed", "objects cleared", "cleared %",
               "picks per object cleared", "first-pick success %", "tables cleared"]
    rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        chosen = [r for r in records if r["planner"] == planner]
        placed = sum(len(r.get("objects_placed", [])) for r in chosen)
        cleared = sum(len(r.get("objects_cleared", [])) for r in chosen)
        executed = [p for r in chosen for p in r.get("picks", [])
                    if Pick(**p).executed]
        first_picks: dict[tuple[str, str], str] = {}
        for r in chosen:
            for p in r.get("picks", []):
                if Pick(**p).executed:
                    first_picks.setdefault((r["id"], p["object"]), p["outcome"])
        first_success = sum(o == "success" for o in first_picks.values())
        rows.append([planner, len(chosen), placed, cleared,
                     round(100.0 * cleared / placed, 1) if placed else "-",
                     round(len(executed) / cleared, 2) if cleared else "-",
                     round(100.0 * first_success / len(first_picks), 1) if first_picks else "-",
                     sum(r["outcome"] == "success" for r in chosen)])
    return columns, rows


def pick_outcome_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """Per planner, how many picks (and rounds with nothing to pick) ended each way."""
    kinds = ("success", "no_grasp", "blocked", "unreachable", "collision", "missed", "slipped",
             "dropped", PHYSICS_ERROR, "error")
    rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        counts = Counter(p["outcome"] for r in records if r["planner"] == planner
                         for p in r.get("picks", []))
        counts["error"] += sum(r["outcome"] == "error" for r in records
                               if r["planner"] == planner)
        rows.append([planner, *(counts.get(kind, 0) for kind in kinds)])
    return ["planner", *kinds], rows


def is_pile_record(record: dict) -> bool:
    """A pile's scene record (placement.arrangement: dropped)."""
    return is_scene_record(record) and "objects_lost" in record


def _executed(record: dict) -> list[dict]:
    return [p for p in record.get("picks", []) if Pick(**p).executed]


def pile_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """Per planner, over its piles: objects placed, cleared, lost (knocked
    off the table), cleared %, picks (the grasps the robot moved for), pick
    success % (picks that put an object in the bin, over all picks), pushes,
    the robot's simulated time [h] and picks per hour (objects into the bin
    per hour of it)."""
    columns = ["planner", "piles", "objects placed", "objects cleared", "objects lost",
               "cleared %", "picks", "pick success %", "pushes", "robot time h",
               "picks per hour"]
    rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        chosen = [r for r in records if r["planner"] == planner and is_pile_record(r)]
        if not chosen:
            continue
        placed = sum(len(r.get("objects_placed", [])) for r in chosen)
        cleared = sum(len(r.get("objects_cleared", [])) for r in chosen)
        lost = sum(len(r.get("objects_lost", [])) for r in chosen)
        picks = [p for r in chosen for p in _executed(r)]
        into_bin = sum(p["outcome"] == "success" for p in picks)
        hours = sum(r.get("robot_time_s") or 0.0 for r in chosen) / 3600.0
        rows.append([planner, len(chosen), placed, cleared, lost,
                     round(100.0 * cleared / placed, 1) if placed else "-", len(picks),
                     round(100.0 * into_bin / len(picks), 1) if picks else "-",
                     sum(push_count(r) for r in chosen), round(hours, 3),
                     round(into_bin / hours) if hours > 0 else "-"])
    return columns, rows


def per_pile_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """One row per pile: objects placed, cleared, lost, the picks the robot
    moved for and those that put an object in the bin, the looks with
    nothing to pick, pushes, objects redrawn while dropping, pairs touching
    in the settled pile, the robot's simulated time [s], the outcome."""
    columns = ["pile", "placed", "cleared", "lost", "picks", "into the bin",
               "nothing to pick", "pushes", "redrawn", "touching pairs", "robot time s",
               "outcome"]
    rows = []
    for r in sorted((r for r in records if is_pile_record(r)), key=lambda r: r["id"]):
        picks = _executed(r)
        robot_s = r.get("robot_time_s")
        rows.append([r["id"], len(r.get("objects_placed", [])),
                     len(r.get("objects_cleared", [])), len(r.get("objects_lost", [])),
                     len(picks), sum(p["outcome"] == "success" for p in picks),
                     len(r.get("picks", [])) - len(picks), push_count(r),
                     len(r.get("redraws") or []), len(r.get("touching") or []),
                     round(robot_s, 1) if robot_s is not None else "-", r["outcome"]])
    return columns, rows


_CLUTTER_INTRO = (
    "# Clearing a cluttered table\n\n"
    "Each scene places its objects apart on the table; the robot picks them one by one "
    "into the bin until the table is empty, each remaining object has failed twice, or "
    "2 N picks were made. Cleared: the object lies in the bin at the end. A pick is a "
    "grasp the robot moved for; no_grasp and blocked (every grasp's fingers or palm "
    "would land on a neighbour) are looks with nothing to pick.\n\n")
_PILE_INTRO = (
    "# Clearing a pile\n\n"
    "Each pile's objects are dropped one after another over a small region, so that they "
    "fall on each other, and settle (an object that ends off the table while the pile is "
    "made is dropped again); then the robot picks them one by one into the bin until the "
    "table is empty, each remaining object has failed twice, or 2 N picks were made. "
    "Cleared: the object lies in the bin at the end; lost: knocked off the table (not "
    "cleared). A pick is a grasp the robot moved for; no_grasp and blocked (every grasp's "
    "fingers or palm would land on a neighbour) are looks with nothing to pick. Pick "
    "success: picks that put an object in the bin, over all picks. Robot time: simulated, "
    "from the first look to the end; picks per hour: objects into the bin per hour of "
    "it.\n\n")


def clearing_summary(records: list[dict]) -> str:
    """The markdown of a clutter batch's summary.md; a batch of piles
    (:func:`is_pile_record`) starts with their table and a row per pile."""
    columns, rows = clearing_table(records)
    pick_columns, pick_rows = pick_outcome_table(records)
    failures = [(r["id"], p) for r in records for p in r.get("picks", [])
                if p["outcome"] != "success"]
    errors = [r for r in records if r["outcome"] in ("error", PHYSICS_ERROR)]
    pushes = [(r["id"], push) for r in records if isinstance(r.get("pushes"), list)
              for push in r["pushes"]]
    if any(is_pile_record(r) for r in records):
        lost = [(r["id"], name) for r in records for name in r.get("objects_lost") or []]
        head = (_PILE_INTRO + markdown_table(*pile_table(records))
                + "\n## Each pile\n\n" + markdown_table(*per_pile_table(records))
                + "\n## Objects knocked off the table\n\n"
                + ("".join(f"- `{scene}`: {name}\n" for scene, name in lost) or "None.\n")
                + "\n## Clearing\n\n")
    else:
        head = _CLUTTER_INTRO
    return (
        head
        + markdown_table(columns, rows)
        + "\n## Picks by outcome\n\n" + markdown_table(pick_columns, pick_rows)
        + "\n## Picks that failed\n\n"
        + ("".join(f"- `{scene}`: {p['object']}: {p['outcome']}: {p['reason']}\n"
                   for scene, p in failures) or "None.\n")
        + ("\n## Pushes\n\n" + "".join(
            f"- `{scene}`: {push['object']} from beside {push['neighbour']}, "
            f"{push['length_m'] * 100:.0f} cm: {push['outcome']}; moved "
            f"{', '.join(push['moved']) or 'nothing'}\n" for scene, push in pushes)
           if pushes else "")
        + ("\n## Scenes that raised\n\n"
           + "".join(f"- `{r['id']}`: {r.get('reason', '')}\n" for r in errors)
           if errors else "")
    )
