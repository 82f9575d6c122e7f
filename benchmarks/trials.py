"""Trial speed, before and after: wall time per grasp trial and the real-time factor.

Runs, in this process (one core), each object's trials twice, the way they
ran before the speed-ups (``TrialRunner(reference=True)``: our Python
trajectory player and gravity compensation at every time step, label images
rendered, render engines kept through the simulation, the plant's output
ports sampled at every step) and the way they run now (Drake's C++
``TrajectorySource`` and ``InverseDynamics``, no label images, render engines
removed once the plan is made, output ports computed when read),
alternating trial by trial so both see the same machine load. One warm-up trial per object and
path builds its station first. Prints per object the median wall time of
each, the ratio, the CPU time of this process per trial (what a trial costs
with a core to itself: less sensitive to other jobs on the machine than the
wall time), the simulated time and real-time factor, and whether the two
records agree (outcome, rise, tool error, poses). ``--before`` and
``--after`` compare other paths the same way (``sampled``: today's with
sampled output ports; ``kinematic``: today's with ``control.transfer:
kinematic``; ``one_context``: today's rendering in each trial's own
context, as before the simulation contexts); their table goes to
``results/trials_BEFORE_AFTER.md``. Usage::

    python benchmarks/trials.py [--name table2] [--trials 3] [--objects glue tape]
    python benchmarks/trials.py --before today --after kinematic --trials 2

On a clutter scenario (``--name clutter``) it times the first ``--trials``
scenes instead, each by both paths, to ``results/scenes_BEFORE_AFTER.md``.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, load_average, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

from tqdm import tqdm  # noqa: E402

from fgm_drake.systems.results import without_clocks  # noqa: E402
from fgm_drake.systems.scenario import load_scenario  # noqa: E402
from fgm_drake.systems.trials import SCENE, TrialRunner, TrialSpec  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# What must agree between the two paths' records of one trial.
_SAME_KEYS = ("outcome", "rise_at_lift_end_m", "rise_at_hold_end_m", "tool_error_at_grasp_m",
              "sim_time_s", "object_pose", "X_WG", "fingers_holding")


def _setting_lines(args, scenario, load_start: str) -> str:
    """The report's lines on the plant, the two paths and the load."""
    return (
        f"plant time step {scenario.plant_config.time_step * 1000:.0f} ms, "
        f"{scenario.plant_config.discrete_contact_approximation} contact.\n"
        f"- before (`{args.before}`): {PATHS[args.before]}; after (`{args.after}`): "
        f"{PATHS[args.after]}.\n"
        f"- load average (1 / 5 / 15 min) at the start {load_start}, at the end "
        f"{load_average()} on {os.cpu_count()} cores.\n\n")


# The ways a trial can be run, by name: what each changes from today's.
PATHS = {
    "reference": "`TrialRunner(reference=True)` (Python LeafSystems for the robot's commands, "
                 "label images, render engines kept, sampled output ports)",
    "today": "`TrialRunner(scenario)`",
    "sampled": "`TrialRunner(scenario)` with `plant_config.use_sampled_output_ports: true`",
    "kinematic": "`TrialRunner(scenario)` with `control.transfer: kinematic`",
    "one_context": "`TrialRunner(scenario, simulation_contexts=False)`: each trial renders in "
                   "its own context, made with its render engines and stripped of them after "
                   "the plan (before 2026-12-18)",
}


def make_runner(scenario, path: str) -> TrialRunner:
    """A runner of ``scenario`` the way ``path`` (a key of PATHS) runs trials."""
    if path == "reference":
        return TrialRunner(scenario, reference=True)
    if path == "one_context":
        return TrialRunner(scenario, simulation_contexts=False)
    scenario = copy.deepcopy(scenario)
    if path == "sampled":
        scenario.plant_config.use_sampled_output_ports = True
    elif path == "kinematic":
        scenario.control.transfer = "kinematic"
    return TrialRunner(scenario)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--trials", type=int, default=3, help="timed trials per object")
    parser.add_argument("--objects", nargs="*")
    parser.add_argument("--before", choices=sorted(PATHS), default="reference")
    parser.add_argument("--after", choices=sorted(PATHS), default="today")
    args = parser.parse_args()
    if args.before == args.after:
        parser.error(f"--before and --after are both {args.before!r}; compare two paths")
    scenario = load_scenario(args.scenario, args.name)
    runners = {"before": make_runner(scenario, args.before),
               "after": make_runner(scenario, args.after)}
    if scenario.objects_per_scene > 1:
        if args.objects:
            parser.error("--objects: a clutter scenario's scenes draw their own objects")
        return scenes(args, scenario, runners)
    objects = args.objects or scenario.object_labels()
    load_start = load_average()
    rows = []
    walls: dict[str, list[float]] = {"before": [], "after": []}
    rtfs: dict[str, list[float]] = {"before": [], "after": []}
    cpus: dict[str, list[float]] = {"before": [], "after": []}
    same_total = 0
    same_outcomes_total = 0
    bar = tqdm(total=len(objects) * (args.trials + 1) * 2, desc="trials", unit="trial")
    for name in objects:
        index = scenario.object_labels().index(name)
        for runner in runners.values():  # warm-up: builds the station
            runner.run(TrialSpec(name, index, args.trials))
            bar.update()
        records: dict[str, list[dict]] = {"before": [], "after": []}
        cpu: dict[str, list[float]] = {"before": [], "after": []}
        for trial in range(args.trials):
            # Alternate which path goes first, so neither always follows the other.
            order = ("before", "after") if trial % 2 == 0 else ("after", "before")
            for path in order:
                cpu_start = time.process_time()
                records[path].append(runners[path].run(TrialSpec(name, index, trial)).to_json())
                cpu[path].append(time.process_time() - cpu_start)
                bar.update()
        wall = {p: [r["wall_time_s"] for r in records[p]] for p in records}
        rtf = {p: [r["sim_time_s"] / r["wall_time_s"] for r in records[p]] for p in records}
        for path in records:
            walls[path] += wall[path]
            rtfs[path] += rtf[path]
            cpus[path] += cpu[path]
        same = sum(all(a.get(k) == b.get(k) for k in _SAME_KEYS)
                   for a, b in zip(records["before"], records["after"], strict=True))
        same_outcomes = sum(a["outcome"] == b["outcome"]
                            for a, b in zip(records["before"], records["after"], strict=True))
        same_total += same
        same_outcomes_total += same_outcomes
        before, after = statistics.median(wall["before"]), statistics.median(wall["after"])
        rows.append([name, before, after, before / after, statistics.median(cpu["before"]),
                     statistics.median(cpu["after"]),
                     statistics.median(r["sim_time_s"] for r in records["after"]),
                     statistics.median(rtf["before"]), statistics.median(rtf["after"]),
                     f"{same}/{args.trials}", f"{same_outcomes}/{args.trials}",
                     " ".join(r["outcome"] for r in records["after"])])
    bar.close()
    columns = ["object", "before: wall s", "after: wall s", "before / after",
               "before: CPU s", "after: CPU s", "simulated s",
               "RTF before", "RTF after", "same records", "same outcomes", "outcomes after"]
    before, after = statistics.median(walls["before"]), statistics.median(walls["after"])
    n = len(walls["after"])
    text = header(f"Trial speed ({args.name}), before and after") + (
        f"- {args.trials} timed trials per object after a warm-up trial per path, one "
        "process, the two paths alternating trial by trial; "
        + _setting_lines(args, scenario, load_start)
    ) + markdown_table(columns, rows) + (
        f"\nMedian over all {n} trials: before {before:.2f} s, after {after:.2f} s wall per "
        f"trial ({before / after:.2f}x), CPU {statistics.median(cpus['before']):.2f} s before, "
        f"{statistics.median(cpus['after']):.2f} s after; real-time factor "
        f"{statistics.median(rtfs['before']):.2f} before, "
        f"{statistics.median(rtfs['after']):.2f} after. The two paths gave the same "
        f"records on {same_total} of {n} trials and the same outcomes on "
        f"{same_outcomes_total}.\n"
    )
    print(text)
    default = (args.before, args.after) == ("reference", "today")
    name = "trials.md" if default else f"trials_{args.before}_{args.after}.md"
    print(f"saved {save(name, text)}")


def scenes(args, scenario, runners: dict[str, TrialRunner]) -> None:
    """The first ``--trials`` scenes of a clutter scenario, each run by
    both paths in turn (which goes first alternating; each scene builds its
    own station, so nothing needs warming up), with their wall and CPU
    times, picks, and whether the two records agree in every field but the
    clocks."""
    load_start = load_average()
    rows = []
    times: dict[str, list[float]] = {"before": [], "after": []}
    same_total = 0
    bar = tqdm(total=2 * args.trials, desc="scenes", unit="scene")
    for scene in range(args.trials):
        spec = TrialSpec(SCENE, 0, scene)
        records, cpu = {}, {}
        for path in ("before", "after") if scene % 2 == 0 else ("after", "before"):
            cpu_start = time.process_time()
            records[path] = runners[path].run(spec).to_json()
            cpu[path] = time.process_time() - cpu_start
            bar.update()
        for path in times:
            times[path].append(records[path]["wall_time_s"])
        same = without_clocks(records["before"]) == without_clocks(records["after"])
        same_total += same
        before, after = records["before"]["wall_time_s"], records["after"]["wall_time_s"]
        rows.append([spec.id, before, after, before / after, cpu["before"], cpu["after"],
                     records["after"]["sim_time_s"], len(records["after"]["picks"]),
                     records["after"]["reason"], "yes" if same else "NO"])
    bar.close()
    before, after = statistics.median(times["before"]), statistics.median(times["after"])
    text = header(f"Scene speed ({args.name}), before and after") + (
        f"- the first {args.trials} scenes, each run by both paths in turn in one process "
        "(which goes first alternating); " + _setting_lines(args, scenario, load_start)
    ) + markdown_table(["scene", "before: wall s", "after: wall s", "before / after",
                        "before: CPU s", "after: CPU s", "simulated s", "picks",
                        "after", "same record"], rows) + (
        f"\nMedian over {args.trials} scenes: before {before:.1f} s, after {after:.1f} s wall "
        f"per scene ({before / after:.2f}x). The two paths gave the same records (every "
        f"field but the clocks) on {same_total} of {args.trials} scenes.\n"
    )
    print(text)
    print(f"saved {save(f'scenes_{args.before}_{args.after}.md', text)}")


if __name__ == "__main__":
    main()
