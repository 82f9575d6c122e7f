"""Trial speed by memory allocator: the system's malloc, tcmalloc, jemalloc.

The allocator is a process's, so each runs in child processes
(``LD_PRELOAD``, as ``fgm-drake trials`` preloads it: fgm_drake.allocator),
one after another in rounds: round r runs every allocator once, in turn, so
that the machine's slow and fast phases hit all of them. Each child builds
the stations, runs one warm-up trial per object, then the timed trials.
Prints per allocator the median wall and CPU time per trial (all rounds),
the ratio to the system's, the per-round medians, and how many records equal
the system's (everything but the clocks). Usage::

    python benchmarks/allocator.py [--objects tape glue mouse scissors] [--trials 2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, load_average, markdown_table, save, single_threaded  # noqa: E402

from fgm_drake import allocator  # noqa: E402
from fgm_drake.systems.results import without_clocks  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _child(args) -> None:
    """Runs the trials in this process and prints one JSON line per timed trial."""
    single_threaded()
    from fgm_drake.systems.runner import TrialRunner
    from fgm_drake.systems.scenario import load_scenario
    from fgm_drake.systems.trial_records import TrialSpec

    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", args.name)
    runner = TrialRunner(scenario)
    labels = scenario.object_labels()
    for name in args.objects:
        index = labels.index(name)
        runner.run(TrialSpec(name, index, args.trials))  # warm-up: a trial not timed
        for trial in range(args.trials):
            wall, cpu = time.perf_counter(), time.process_time()
            record = runner.run(TrialSpec(name, index, trial)).to_json()
            print(json.dumps({"wall_s": time.perf_counter() - wall,
                              "cpu_s": time.process_time() - cpu, "record": record}),
                  flush=True)


def _run(args, library: Path | None) -> list[dict]:
    # The child is not the command line, so it preloads what it is given.
    environ = allocator.child_environment("system")
    if library is not None:
        environ["LD_PRELOAD"] = str(library)
    command = [sys.executable, __file__, "--child", "--name", args.name, "--trials",
               str(args.trials), "--objects", *args.objects]
    result = subprocess.run(command, env=environ, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise SystemExit(f"the child with {library or 'system'} failed:\n{result.stderr[-3000:]}")
    return [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]


WRITES = ("Writes benchmarks/results/allocator.md.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=WRITES)
    parser.add_argument("--name", default="table2")
    parser.add_argument("--objects", nargs="+", default=["tape", "glue", "mouse", "scissors"])
    parser.add_argument("--trials", type=int, default=2, help="timed trials per object")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args)
        return
    choices = {"system": None}
    for name in ("tcmalloc", "jemalloc"):
        try:
            choices[name] = allocator.find_allocator({allocator.ENVIRONMENT_VARIABLE: name})
        except ValueError:
            print(f"{name} is not installed: left out")
    runs: dict[str, list[list[dict]]] = {name: [] for name in choices}
    load_before = load_average()
    for round_ in range(args.rounds):
        for name, library in choices.items():
            runs[name].append(_run(args, library))
            print(f"round {round_ + 1}: {name}: median "
                  f"{statistics.median(t['wall_s'] for t in runs[name][-1]):.2f} s per trial",
                  flush=True)
    load_after = load_average()

    def median(name: str, key: str) -> float:
        return statistics.median(t[key] for run in runs[name] for t in run)

    reference = [t["record"] for t in runs["system"][0]]
    system_wall, system_cpu = median("system", "wall_s"), median("system", "cpu_s")
    rows = []
    for name, library in choices.items():
        same = sum(without_clocks(a["record"]) == without_clocks(b)
                   for run in runs[name] for a, b in zip(run, reference, strict=True))
        total = sum(len(run) for run in runs[name])
        rows.append([
            name if library is None else f"{name} (`{library}`)",
            f"{median(name, 'wall_s'):.2f}", f"{system_wall / median(name, 'wall_s'):.2f}",
            f"{median(name, 'cpu_s'):.2f}", f"{system_cpu / median(name, 'cpu_s'):.2f}",
            ", ".join(f"{statistics.median(t['wall_s'] for t in run):.2f}" for run in runs[name]),
            f"{same} of {total}"])
    text = header("Trial speed by memory allocator") + (
        f"- {args.rounds} rounds; in each, one child process per allocator, in turn "
        f"(`LD_PRELOAD`); per child a warm-up trial per object, then {args.trials} timed "
        f"trials of each of {', '.join(args.objects)} (scenario {args.name}); medians over "
        f"all rounds; one core per child, nothing else of ours running\n"
        f"- load average (1 / 5 / 15 min) before {load_before}, after {load_after}\n\n"
        + markdown_table(["allocator", "wall s per trial", "speed-up", "CPU s per trial",
                          "CPU speed-up", "per round (wall s)",
                          "records as the system's (but the clocks)"], rows))
    print(text)
    print(f"saved {save('allocator.md', text)}")


if __name__ == "__main__":
    main()
