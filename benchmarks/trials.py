"""Trial speed: median wall time per grasp trial and the simulation's real-time factor.

Runs a few trials per object in this process (one core), after one warm-up
trial per object builds its station, and prints per object the median wall
time, simulated time and real-time factor (simulated / wall), with the
median planning time. Usage::

    python benchmarks/trials.py [--name table2] [--trials 3] [--objects glue tape]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

from tqdm import tqdm  # noqa: E402

from fgm_drake.systems.scenario import load_scenario  # noqa: E402
from fgm_drake.systems.trials import TrialRunner, TrialSpec  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--trials", type=int, default=3, help="timed trials per object")
    parser.add_argument("--objects", nargs="*")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario, args.name)
    objects = args.objects or scenario.objects
    runner = TrialRunner(scenario)
    rows, walls, rtfs = [], [], []
    bar = tqdm(total=len(objects) * (args.trials + 1), desc="trials", unit="trial")
    for name in objects:
        index = scenario.objects.index(name)
        runner.run(TrialSpec(name, index, args.trials))  # warm-up: builds the station
        bar.update()
        records = []
        for trial in range(args.trials):
            records.append(runner.run(TrialSpec(name, index, trial)))
            bar.update()
        wall = [r["wall_time_s"] for r in records]
        sim = [r["sim_time_s"] for r in records]
        rtf = [s / w for s, w in zip(sim, wall, strict=True)]
        walls += wall
        rtfs += rtf
        rows.append([name, statistics.median(wall), statistics.median(sim),
                     statistics.median(rtf),
                     statistics.median(r["planning_ms"] for r in records if r["planning_ms"]),
                     " ".join(r["outcome"] for r in records)])
    bar.close()
    columns = ["object", "wall s (median)", "simulated s", "real-time factor",
               "planning ms", "outcomes"]
    batch_min = statistics.median(walls) * len(scenario.objects) * scenario.trials_per_object
    batch_min /= 2 * 60  # two workers, minutes
    text = header(f"Trial speed ({args.name})") + (
        f"- {args.trials} timed trials per object after a warm-up trial, one process; "
        f"plant time step {scenario.plant_config.time_step * 1000:.0f} ms, "
        f"{scenario.plant_config.discrete_contact_approximation} contact.\n\n"
    ) + markdown_table(columns, rows) + (
        f"\nMedian over all trials: {statistics.median(walls):.2f} s wall per trial, "
        f"real-time factor {statistics.median(rtfs):.2f}; {len(scenario.objects)} objects x "
        f"{scenario.trials_per_object} trials would take about {batch_min:.1f} min with 2 "
        "workers if they scale.\n"
    )
    print(text)
    print(f"saved {save('trials.md', text)}")


if __name__ == "__main__":
    main()
