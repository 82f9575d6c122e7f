"""How much of a trial is physics, and whether the object rests while the arm approaches.

Issue 10 asks for trials at 1.0 s by cutting what is not physics the judge
needs. This script measures what is left to cut, and one way of cutting the
physics itself that keeps the judge's answers:

1. **Physics share.** Trials as ``fgm-drake trials`` runs them (one
   ``TrialRunner``, each object's first trial, which builds its station, left
   out); per trial the wall time and the part of it inside Drake's
   ``Simulator.AdvanceTo`` (the plant's steps and, on the approach, the
   contact checks that read them; settling included).
2. **Does the object rest?** From each trial's set-up (object settled and
   seen, the plan made) the simulation goes on with the arm held at home for
   ``--approach-s`` of simulated time (about a first move and a descent):
   the object's largest change from one 4 ms step to the next at the start,
   how far it is from a two-step cycle (``q(t + 2 h) - q(t)``), and how far
   it has gone from where the camera saw it by the end (mm, degrees). Only
   an object that does not move could be locked (``RigidBody.Lock``) while
   the arm approaches without changing what the fingers close on.
3. **What locking would save.** The same 2 s of simulated time stepped with
   the object free and locked, in turn: wall time and the largest difference
   in the arm's joint positions at the end.

Usage::

    python benchmarks/trial_physics.py [--name table2] [--trials 3] [--objects glue tape]

Writes ``results/trial_physics.md``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, load_average, markdown_table, save  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402

import fgm_drake.systems.trials as trials  # noqa: E402
from fgm_drake.systems.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LOCK_COMPARISON_S = 2.0


class _AdvanceClock:
    """Adds up the wall time spent inside every ``Simulator.AdvanceTo``."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._original = Simulator.AdvanceTo

    def __enter__(self) -> _AdvanceClock:
        original, clock = self._original, self

        def timed(simulator, boundary_time):
            start = time.perf_counter()
            try:
                return original(simulator, boundary_time)
            finally:
                clock.seconds += time.perf_counter() - start

        Simulator.AdvanceTo = timed
        return self

    def __exit__(self, *_) -> None:
        Simulator.AdvanceTo = self._original


def _object_state(station, context) -> np.ndarray:
    """The object's positions (a unit quaternion, then metres)."""
    plant = station.plant
    return plant.GetPositions(plant.GetMyContextFromRoot(context),
                              station.objects[0].body.model_instance()).copy()


def _rest(station, setup, approach_s: float) -> list:
    """Section 2 for one set-up: step change at the start, distance from a
    two-step cycle, and the object's travel over ``approach_s`` [mm, deg]."""
    context = setup.context.Clone()
    simulator = Simulator(station.diagram, context)
    simulator.Initialize()
    step_s = station.plant.time_step()
    seen = station.object_pose(context)
    start_s = context.get_time()
    states = [_object_state(station, context)]
    for k in range(1, 6):
        simulator.AdvanceTo(start_s + k * step_s)
        states.append(_object_state(station, context))
    step_change = float(np.abs(states[1] - states[0]).max())
    cycle = max(float(np.abs(states[k + 2] - states[k]).max()) for k in range(4))
    simulator.AdvanceTo(start_s + approach_s)
    end = station.object_pose(context)
    travel_mm = float(np.linalg.norm(end.translation() - seen.translation())) * 1e3
    turn_deg = float(np.degrees(seen.rotation().inverse().multiply(
        end.rotation()).ToAngleAxis().angle()))
    return [step_change, cycle, travel_mm, turn_deg]


def _lock_saving(station, setup) -> list:
    """Section 3 for one set-up: wall time of ``LOCK_COMPARISON_S`` stepped
    with the object free and locked (free, locked, free, locked), and the
    largest difference of the arm's joint positions at the end."""
    plant = station.plant
    body = station.objects[0].body
    walls: dict[bool, list[float]] = {False: [], True: []}
    arm: dict[bool, np.ndarray] = {}
    for locked in (False, True, False, True):
        context = setup.context.Clone()
        plant_context = plant.GetMyMutableContextFromRoot(context)
        if locked:
            body.Lock(plant_context)
        simulator = Simulator(station.diagram, context)
        simulator.Initialize()
        start = time.perf_counter()
        simulator.AdvanceTo(context.get_time() + LOCK_COMPARISON_S)
        walls[locked].append(time.perf_counter() - start)
        arm[locked] = plant.GetPositions(plant_context, station.robot).copy()
    free, locked = min(walls[False]), min(walls[True])
    return [free, locked, locked / free, float(np.abs(arm[True] - arm[False]).max())]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--name", default="table2")
    parser.add_argument("--trials", type=int, default=3,
                        help="trials per object; each object's first is left out of section 1")
    parser.add_argument("--objects", nargs="+")
    parser.add_argument("--approach-s", type=float, default=5.0,
                        help="simulated time of section 2 [s] (a first move and a descent)")
    args = parser.parse_args()
    scenario = trials.first_trials(load_scenario(ROOT / "scenarios" / "paper.yaml", args.name),
                                   args.trials)
    specs = [s for s in trials.trial_specs(scenario)
             if not args.objects or s.object in args.objects]
    share_rows, rest_rows, lock_rows = [], [], []
    loads = [load_average()]
    with trials.TrialRunner(scenario) as runner:
        for spec in specs:
            with _AdvanceClock() as clock:
                start = time.perf_counter()
                record = runner.run(spec)
                wall_s = time.perf_counter() - start
            station = runner.station(spec)
            if spec.trial > 0:
                share_rows.append([spec.id, record.outcome, wall_s, clock.seconds,
                                   100.0 * clock.seconds / wall_s, wall_s - clock.seconds])
                print(" | ".join(f"{x:.3g}" if isinstance(x, float) else str(x)
                                 for x in share_rows[-1]), flush=True)
            setup = trials.setup_trial(station, spec, renderers=False)
            rest_rows.append([spec.id, *_rest(station, setup, args.approach_s)])
            if spec.trial == 0:
                lock_rows.append([spec.object, *_lock_saving(station, setup)])
    loads.append(load_average())

    wall = statistics.median(r[2] for r in share_rows)
    physics = statistics.median(r[3] for r in share_rows)
    share = 100.0 * sum(r[3] for r in share_rows) / sum(r[2] for r in share_rows)
    still = [r for r in rest_rows if r[1] == 0.0]
    cycling = [r for r in rest_rows if r[1] > 0.0 and r[2] == 0.0]
    text = (
        header(f"Physics in a trial, and whether the object rests ({args.name})")
        + f"- load average at the start / end: {loads[0]} and {loads[1]}\n"
        + f"- {len(specs)} trials ({args.trials} per object), as `fgm-drake trials` runs them; "
        f"plant time step {scenario.plant_config.time_step * 1e3:g} ms.\n\n"
        + "## 1. Physics share (each object's first trial left out)\n\n"
        + markdown_table(["trial", "outcome", "wall s", "in AdvanceTo s", "share %",
                          "the rest s"], share_rows)
        + f"\nMedian **{wall:.2f} s** per trial, of which **{physics:.2f} s** inside "
        f"`Simulator.AdvanceTo` ({share:.0f} % of all the trials' time); the rest (views, "
        f"plan, IK, records) a median {statistics.median(r[5] for r in share_rows):.2f} s.\n\n"
        + f"## 2. The object after its set-up, the arm at home, {args.approach_s:g} s\n\n"
        + markdown_table(["trial", "largest change in one step", "off a two-step cycle",
                          "travel from the view mm", "turn from the view deg"], rest_rows)
        + f"\n{len(still)} of {len(rest_rows)} set-ups leave the object exactly still; "
        f"{len(cycling)} more in an exact two-step cycle. Positions are the free body's "
        "(a unit quaternion, then metres).\n\n"
        + f"## 3. {LOCK_COMPARISON_S:g} s stepped with the object free and locked "
        "(the better of two each)\n\n"
        + markdown_table(["object", "free s", "locked s", "locked / free",
                          "arm joints' largest difference rad"], lock_rows)
        + "\n")
    print(text)
    print(f"saved {save('trial_physics.md', text)}")


if __name__ == "__main__":
    main()
