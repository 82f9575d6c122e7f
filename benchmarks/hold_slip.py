"""How far the object slides in the gripper during the 3 s hold, per trial.

The hold is a third of a trial's simulated time and the heaviest part of its
physics (the pads pressing on the object at every step). It could end early
only if the object stood still in the gripper once lifted. This script runs
trials as ``fgm-drake trials`` does and, from the lift's end on, records the
object's position in the tool frame every 0.1 s of simulated time (a monitor
on the trial's simulator, installed once the approach is done); it prints
per trial the slide per 0.1 s at the hold's start and at its end, the
distance still to go from 0.5 s and from 1.0 s into the hold to its end, and
when (if ever) the object stops sliding (every later 0.1 s under
``--still-mm``). Usage::

    python benchmarks/hold_slip.py [--name table2] [--trials 1] [--objects glue tape]

Writes ``results/hold_slip.md``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save  # noqa: E402
from pydrake.systems.framework import EventStatus  # noqa: E402

import fgm_drake.systems.trials as trials  # noqa: E402
from fgm_drake.systems.motion import TOOL_FRAME  # noqa: E402
from fgm_drake.systems.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_S = 0.1


def _recording(samples: dict[str, list[tuple[float, np.ndarray]]], spec_id: list[str]):
    """``trials.approach_from`` that, once the approach is done, records the
    object in the tool frame every ``SAMPLE_S`` from the lift's end on."""
    approach_from = trials.approach_from

    def wrapped(station, simulator, motion, t0, target=0):
        touched = approach_from(station, simulator, motion, t0, target)
        plant = station.plant
        tool = plant.GetFrameByName(TOOL_FRAME, station.robot)
        lift_end = t0 + motion.lift_end_s
        record = samples.setdefault(spec_id[0], [])

        def monitor(context):
            now = context.get_time()
            if now >= lift_end - 1e-9 and now >= lift_end + len(record) * SAMPLE_S - 1e-9:
                X_WT = tool.CalcPoseInWorld(plant.GetMyContextFromRoot(context))
                X_TO = X_WT.inverse() @ station.object_pose(context, target)
                record.append((now - lift_end, X_TO.translation().copy()))
            return EventStatus.Succeeded()

        simulator.set_monitor(monitor)
        return touched

    return wrapped


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--name", default="table2")
    parser.add_argument("--trials", type=int, default=1, help="trials per object")
    parser.add_argument("--objects", nargs="+")
    parser.add_argument("--still-mm", type=float, default=0.02,
                        help="slide per 0.1 s under which the object counts as still [mm]")
    args = parser.parse_args()
    scenario = trials.first_trials(load_scenario(ROOT / "scenarios" / "paper.yaml", args.name),
                                   args.trials)
    specs = [s for s in trials.trial_specs(scenario)
             if not args.objects or s.object in args.objects]
    samples: dict[str, list[tuple[float, np.ndarray]]] = {}
    current = [""]
    trials.approach_from = _recording(samples, current)
    rows = []
    with trials.TrialRunner(scenario) as runner:
        for spec in specs:
            current[0] = spec.id
            record = runner.run(spec)
            points = samples.get(spec.id, [])
            if len(points) < 12:
                rows.append([spec.id, record.outcome, "", "", "", "", "", ""])
                continue
            p = np.array([x for _, x in points])
            slide_mm = np.linalg.norm(np.diff(p, axis=0), axis=1) * 1e3
            to_end_mm = np.linalg.norm(p - p[-1], axis=1) * 1e3
            still = next((i for i in range(len(slide_mm))
                          if slide_mm[i:].max() < args.still_mm), None)
            rows.append([spec.id, record.outcome, record.first.rise_at_hold_end_m * 100,
                         slide_mm[0], slide_mm[-1], to_end_mm[5], to_end_mm[10],
                         "never" if still is None else f"{points[still][0]:.1f}"])
            print(" | ".join(str(x) for x in rows[-1]), flush=True)
    sliding = [r for r in rows if r[7] == "never"]
    text = (
        header(f"The object's slide in the gripper during the hold ({args.name})")
        + f"- {len(rows)} trials ({args.trials} per object), as `fgm-drake trials` runs them; "
        f"the object's position in the tool frame every {SAMPLE_S:g} s of simulated time "
        "from the lift's end.\n\n"
        + markdown_table(["trial", "outcome", "rise at the hold's end cm",
                          "slide in the first 0.1 s mm", "slide in the last 0.1 s mm",
                          "from 0.5 s to the end mm", "from 1.0 s to the end mm",
                          f"still (< {args.still_mm:g} mm per 0.1 s) from s"], rows)
        + f"\n{len(sliding)} of {len(rows)} trials: the object never stops sliding during the hold"
        + (f"; median slide from 1.0 s to the end "
           f"{statistics.median(r[6] for r in sliding):.2f} mm." if sliding else ".")
        + "\n")
    print(text)
    print(f"saved {save('hold_slip.md', text)}")


if __name__ == "__main__":
    main()
