"""Simulation that never blows up unseen.

A contact solve that diverges leaves non-finite positions or velocities in
the plant's state; Drake then refuses the next step ("SceneGraph
encountered a non-finite value ... on a pose input port"). Every simulated
phase of a trial advances through :func:`advance_to` (or runs inside
:func:`watching`), which turns either sign of it into :class:`PhysicsError`,
naming the phase, the simulated time and the bodies whose state is not
finite. Trials record it as outcome
``physics_error``, apart from ``error`` (a bug or bad input).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np
from pydrake.multibody.tree import JointIndex

if TYPE_CHECKING:
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator, SimulatorStatus
    from pydrake.systems.framework import Context

PHYSICS_ERROR = "physics_error"
# What Drake says when a step meets NaN: SceneGraph's "non-finite value" on
# a pose input, SAP's "... is NaN" when its solve diverges.
_DRAKE_BLOW_UP = re.compile(r"non-finite|\bNaN\b")


class PhysicsError(RuntimeError):
    """The simulation's state stopped being finite during ``phase``.

    ``time_s`` is the simulated time the simulator stopped at [s];
    ``bodies`` the scoped names of the bodies whose positions or
    velocities are not finite (empty when Drake refused a step before the
    state could be read)."""

    def __init__(self, phase: str, time_s: float, bodies: list[str]) -> None:
        self.phase, self.time_s, self.bodies = phase, float(time_s), list(bodies)
        who = ", ".join(bodies) if bodies else "unknown bodies"
        super().__init__(f"the simulation blew up during the {phase} at t = {time_s:.3f} s: "
                         f"non-finite state of {who}")

    def to_json(self) -> dict:
        return {"phase": self.phase, "time_s": self.time_s, "bodies": self.bodies}


def nonfinite_bodies(plant: MultibodyPlant, plant_context: Context) -> list[str]:
    """The scoped names of the plant's bodies whose own positions or
    velocities (floating bodies' and their joints') hold NaN or infinity;
    empty when the whole state is finite."""
    state = plant.GetPositionsAndVelocities(plant_context)
    if np.isfinite(state).all():
        return []
    q_bad = ~np.isfinite(state[:plant.num_positions()])
    v_bad = ~np.isfinite(state[plant.num_positions():])
    names = []
    for index in range(plant.num_joints()):
        joint = plant.get_joint(JointIndex(index))
        q = slice(joint.position_start(), joint.position_start() + joint.num_positions())
        v = slice(joint.velocity_start(), joint.velocity_start() + joint.num_velocities())
        if q_bad[q].any() or v_bad[v].any():
            names.append(joint.child_body().scoped_name().to_string())
    return names or ["the plant"]


@contextmanager
def watching(plant: MultibodyPlant, context: Context, phase: str) -> Iterator[None]:
    """Runs the block (simulating, or evaluating what depends on the
    state) as part of ``phase``: a RuntimeError raised with the plant's
    state not finite, or Drake's report of a NaN or non-finite value, and
    a state left not finite at the end, raise :class:`PhysicsError`.
    Other errors pass through unchanged. ``context`` is the root context."""
    plant_context = plant.GetMyContextFromRoot(context)
    try:
        yield
    except RuntimeError as error:
        bodies = nonfinite_bodies(plant, plant_context)
        if bodies or _DRAKE_BLOW_UP.search(str(error)):
            raise PhysicsError(phase, context.get_time(), bodies) from error
        raise
    bodies = nonfinite_bodies(plant, plant_context)
    if bodies:
        raise PhysicsError(phase, context.get_time(), bodies)


def advance_to(simulator: Simulator, plant: MultibodyPlant, end_s: float,
               phase: str) -> SimulatorStatus:
    """``simulator.AdvanceTo(end_s)`` :func:`watching` the plant for
    ``phase`` (e.g. "settling", "hold"); returns the simulator's status."""
    with watching(plant, simulator.get_context(), phase):
        return simulator.AdvanceTo(end_s)
