"""Piles: a scene's objects dropped one after another over a small region,
so that they land on each other (``placement.arrangement: dropped``).

Nothing is placed by hand: each object in turn is let go above the region
in a random orientation, ``DROP_INTERVAL_S`` after the one before (a stream
of objects, as from a box tipped out, each landing on what came before it),
and the simulation decides where they come to rest. The objects not yet
dropped wait on the floor behind the robot, apart and out of the camera's
sight. An object that ends off the table top (on the floor, or in the bin)
once the pile has settled goes back to its waiting spot and is dropped
again from a new draw; each such redraw is recorded. Objects knocked off later, by the
robot, are the clearing loop's (:mod:`fgm_drake.systems.clutter`): they
count as lost.

Every draw comes from the scene's random stream (the scenario's seed and
the scene number), so the same scene builds the same pile.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.math import RigidTransform, RotationMatrix, UniformlyRandomRotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context

from fgm_drake.models.dimensions import TABLE_TOP_Z_M
from fgm_drake.systems import grasp_play
from fgm_drake.systems.object_models import geometry_bounds
from fgm_drake.systems.physics import PhysicsError, advance_to
from fgm_drake.systems.station import GraspStation

logger = logging.getLogger(__name__)

# An object is dropped again at most this many times before the pile is
# given up (the drop region is too near the table's edge or the bin).
MAX_REDRAWS_PER_OBJECT = 10
# Each object is let go this long after the one before [s]: a fall of
# 25 cm takes 0.23 s.
DROP_INTERVAL_S = 0.3
# Once all are dropped the pile settles for at most this long [s]: a
# rolling pen or glue stick can take seconds to stop (or roll off).
PILE_SETTLE_MAX_S = 6.0
# Two objects whose collision geometries are closer than this touch [m].
TOUCH_DISTANCE_M = 0.001
# Where the objects wait, on the floor behind the robot: x [m] in the
# world and the first spot's y, the next one SPOT_SPACING_M further [m].
_WAITING_X_M = -1.5
_WAITING_Y0_M = -1.6
_SPOT_SPACING_M = 0.35
# They are put this far above the floor and settle onto it [m].
_WAITING_GAP_M = 0.001

# A pose sampler: (station, context, rng, object index, indices of the
# objects already on the table) -> the object's pose to drop it from.
PoseSampler = Callable[[GraspStation, Context, np.random.Generator, int, list[int]],
                       RigidTransform]


@dataclass
class Redraw:
    """An object that ended off the table once the pile had settled, or
    whose fall blew the simulation up, and was dropped again."""

    object: str
    p_WO: list[float]  # where it lay [m, world] (where it was let go, for a blow-up)
    redraw: int        # 1 its first redraw, 2 its second, ...
    # Why: "off the table", or "blew up" (the simulation's state stopped
    # being finite while it fell or the heap settled: the state before its
    # drop is restored and it is drawn again).
    reason: str = "off the table"


@dataclass
class PileDrop:
    """What building a pile left."""

    redraws: list[Redraw] = field(default_factory=list)
    # Pairs of objects touching (collision geometry within TOUCH_DISTANCE_M)
    # once the pile has settled, by name, each pair sorted.
    touching: list[list[str]] = field(default_factory=list)
    # Simulated time from the first drop to the pile at rest [s].
    drop_s: float = 0.0
    # Whether the last settling ended still (not at PILE_SETTLE_MAX_S).
    still: bool = True


def waiting_pose(station: GraspStation, index: int) -> RigidTransform:
    """Object ``index``'s waiting spot: upright on the floor (z = 0) behind
    the robot, its footprint centred on the spot, the spots
    ``_SPOT_SPACING_M`` apart along y."""
    lower, upper = geometry_bounds(station.plant, station.scene_graph.model_inspector(),
                                   station.objects[index].body, RotationMatrix())
    centre = (lower[:2] + upper[:2]) / 2
    spot = np.array([_WAITING_X_M, _WAITING_Y0_M + _SPOT_SPACING_M * index])
    return RigidTransform([*(spot - centre), _WAITING_GAP_M - lower[2]])


def _world_box(station: GraspStation, context: Context, index: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Object ``index``'s world-aligned box (lower, upper corners [m, world])."""
    X_WO = station.object_pose(context, index)
    lower, upper = geometry_bounds(station.plant, station.scene_graph.model_inspector(),
                                   station.objects[index].body, X_WO.rotation())
    return X_WO.translation() + lower, X_WO.translation() + upper


def sample_drop_pose(station: GraspStation, context: Context, rng: np.random.Generator,
                     index: int, below: list[int]) -> RigidTransform:
    """A pose to drop object ``index`` from: the middle of its collision
    geometry's box at (x, y) drawn from ``placement.x_m`` and ``y_m``, a
    uniformly random orientation (Drake's ``UniformlyRandomRotationMatrix``,
    seeded from ``rng``), and its lowest point a fall drawn from
    ``placement.drop_height_m`` above the highest top of the objects
    ``below`` whose boxes its footprint overlaps (the table top if none)."""
    placement = station.scenario.placement
    x_m, y_m = rng.uniform(*placement.x_m), rng.uniform(*placement.y_m)
    R_WO = UniformlyRandomRotationMatrix(RandomGenerator(int(rng.integers(0, 2**31))))
    fall_m = rng.uniform(*placement.drop_height_m)
    lower, upper = geometry_bounds(station.plant, station.scene_graph.model_inspector(),
                                   station.objects[index].body, R_WO)
    p_xy = np.array([x_m, y_m]) - (lower[:2] + upper[:2]) / 2
    foot_lo, foot_hi = p_xy + lower[:2], p_xy + upper[:2]
    beneath_z = TABLE_TOP_Z_M
    for other in below:
        lo, hi = _world_box(station, context, other)
        if np.all(lo[:2] <= foot_hi) and np.all(foot_lo <= hi[:2]):
            beneath_z = max(beneath_z, float(hi[2]))
    return RigidTransform(R_WO, [*p_xy, beneath_z + fall_m - lower[2]])


def touching_pairs(station: GraspStation, context: Context,
                   distance_m: float = TOUCH_DISTANCE_M) -> list[list[str]]:
    """The pairs of the station's objects whose collision geometries are
    within ``distance_m`` [m] of each other (or penetrate), by name, each
    pair and the list sorted."""
    query = station.scene_graph.get_query_output_port().Eval(
        station.scene_graph.GetMyContextFromRoot(context))
    inspector = station.scene_graph.model_inspector()
    name_of = {station.plant.GetBodyFrameIdOrThrow(item.body.index()): item.name
               for item in station.objects}
    pairs = set()
    for pair in query.ComputeSignedDistancePairwiseClosestPoints(distance_m):
        a = name_of.get(inspector.GetFrameId(pair.id_A))
        b = name_of.get(inspector.GetFrameId(pair.id_B))
        if a is not None and b is not None and a != b:
            pairs.add(tuple(sorted((a, b))))
    return [list(pair) for pair in sorted(pairs)]


def settle_heap(station: GraspStation, simulator: Simulator,
                max_s: float | None = None) -> bool:
    """Advances until every object lies still
    (:func:`~fgm_drake.systems.grasp_play.settle_objects`, again while it
    ends at its own limit) or ``max_s`` [s] (default ``PILE_SETTLE_MAX_S``)
    have passed; returns whether they came to rest."""
    max_s = PILE_SETTLE_MAX_S if max_s is None else max_s
    spent = 0.0
    while spent < max_s:
        taken = grasp_play.settle_objects(station, simulator)
        spent += taken
        if taken < grasp_play.SETTLE_MAX_S - 1e-9:
            return True
    return False


def drop_pile(station: GraspStation, simulator: Simulator, rng: np.random.Generator,
              lies_on_table: Callable[[np.ndarray], bool], *,
              sample_pose: PoseSampler = sample_drop_pose) -> PileDrop:
    """Makes a pile of the station's objects in ``simulator`` (its context
    the station's root context, the robot at home): every object first
    waits at its :func:`waiting_pose`; then, in index order, each is put at
    ``sample_pose``'s pose (:func:`sample_drop_pose`, drawn when it is let
    go, over the objects dropped before it) and the simulation advanced
    ``DROP_INTERVAL_S``; then until the objects are still
    (:func:`settle_heap`). Every object whose position [m, world]
    ``lies_on_table`` refuses (fallen to the floor, or into the bin) goes
    back to waiting and is dropped again in the same way, until none has
    fallen. Returns what happened.

    A fall that blows the simulation up (:class:`PhysicsError`: a thin pen
    landing edge-on at speed) is undone: the state before that object was
    let go is restored and the object drawn again (a redraw, ``reason``
    "blew up"); a blow-up while the heap settles undoes the last object's
    drop the same way.

    Raises RuntimeError when an object has been redrawn more than
    ``MAX_REDRAWS_PER_OBJECT`` times: the drop region (``placement.x_m``,
    ``y_m``) is too near the table's edge or the bin for a pile, or its
    falls blow the simulation up each time."""
    context = simulator.get_context()
    count = len(station.objects)
    for index in range(count):
        station.set_object_pose(context, waiting_pose(station, index), index)
    result = PileDrop()
    start_s = context.get_time()
    pending = list(range(count))
    dropped: list[int] = []
    redraws = [0] * count

    def redrawn(index: int, p_WO: np.ndarray, reason: str) -> None:
        name = station.objects[index].name
        redraws[index] += 1
        if redraws[index] > MAX_REDRAWS_PER_OBJECT:
            where = f"last at ({p_WO[0]:.2f}, {p_WO[1]:.2f}, {p_WO[2]:.2f}) m"
            raise RuntimeError(
                f"the pile cannot be made: {name} was dropped again {redraws[index]} times "
                f"({reason}, {where}); move scenario.placement's x_m and y_m away from the "
                "table's edges and the bin, or lower drop_height_m")
        logger.debug("%s %s at %s: dropped again", name, reason, p_WO)
        result.redraws.append(Redraw(name, p_WO.tolist(), redraws[index], reason))

    while pending:
        queue = list(pending)
        while queue:
            index = queue[0]
            # The state before this drop: restored if the fall blows up.
            before = context.Clone()
            X_WO = sample_pose(station, context, rng, index, dropped)
            station.set_object_pose(context, X_WO, index)
            try:
                advance_to(simulator, station.plant, context.get_time() + DROP_INTERVAL_S,
                           "dropping")
                if len(queue) == 1:
                    # The last drop of the round: the heap settles as part of it.
                    result.still = settle_heap(station, simulator)
            except PhysicsError as error:
                context.SetTimeStateAndParametersFrom(before)
                simulator.Initialize()
                redrawn(index, X_WO.translation(), f"blew up ({error})")
                continue
            dropped.append(index)
            queue.pop(0)
        pending = [i for i in sorted(dropped)
                   if not lies_on_table(station.object_pose(context, i).translation())]
        for i in pending:
            redrawn(i, station.object_pose(context, i).translation(), "off the table")
            station.set_object_pose(context, waiting_pose(station, i), i)
            dropped.remove(i)
    result.drop_s = context.get_time() - start_s
    result.touching = touching_pairs(station, context)
    return result
