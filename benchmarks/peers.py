"""Our planner and its peers on the same rendered views: found, score, planning time.

For each object of the scenario (Table 2's by default) one view is rendered
from the first trial's draw (``setup_trial``: the trial's pose, the object
let settle, depth noise and calibration error, the view the trial plans
on), and every planner plans on the same observation
(:func:`fgm_drake.systems.grasp_planners.make_grasp_planner`): ``fgm``,
``antipodal`` and, where ``make peers`` built its environment,
``contact_graspnet``. Each plans ``--repeats`` times; the time is the median.
``crosses`` says whether the chosen grasp's closing line (5 mm above the
fingertips, or at them) runs through the object's true geometry. Usage::

    python benchmarks/peers.py [--scenario scenarios/paper.yaml] [--name table2]
        [--planners fgm antipodal contact_graspnet] [--repeats 3] [--objects glue tape ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

from fgm_drake.systems.contact_graspnet import peers_environment_missing  # noqa: E402
from fgm_drake.systems.grasp_planners import (  # noqa: E402
    closing_line_depth_m,
    make_grasp_planner,
    observation_from_setup,
)
from fgm_drake.systems.scenario import load_scenario  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation  # noqa: E402
from fgm_drake.systems.trials import TrialSpec, setup_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _crosses(planned, observation, grasp) -> bool:
    X_WG = observation.X_WC @ grasp.X_CG
    return max(closing_line_depth_m(planned.station, planned.context, X_WG, grasp.opening_m,
                                    above) for above in (0.005, 0.0)) > 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--planners", nargs="*",
                        default=["fgm", "antipodal", "contact_graspnet"])
    parser.add_argument("--repeats", type=int, default=3, help="plans per view, timed")
    parser.add_argument("--objects", nargs="*", help="default: the scenario's objects")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario, args.name)
    planners = list(args.planners)
    skipped = peers_environment_missing()
    if "contact_graspnet" in planners and skipped is not None:
        planners.remove("contact_graspnet")
        print(f"contact_graspnet skipped: {skipped}", file=sys.stderr)
    labels = scenario.object_labels()
    objects = args.objects or labels
    made = {name: make_grasp_planner(name, scenario) for name in planners}
    rows = []
    totals = {name: {"found": 0, "crosses": 0, "scores": [], "ms": []} for name in planners}
    try:
        for name in objects:
            index = labels.index(name)
            planned = setup_trial(MakeGraspStation(scenario, scenario.objects[index]),
                                  TrialSpec(name, index, 0))
            observation = observation_from_setup(planned)
            row = [name]
            for planner_name, planner in made.items():
                answers = [planner.plan(observation) for _ in range(args.repeats)]
                grasps = answers[0]
                ms = statistics.median(a.planning_ms for a in answers)
                total = totals[planner_name]
                total["ms"].append(ms)
                if grasps.found:
                    crosses = _crosses(planned, observation, grasps.best)
                    total["found"] += 1
                    total["crosses"] += crosses
                    total["scores"].append(grasps.best.score)
                    row += ["yes" if crosses else "yes (misses)", grasps.best.score, ms]
                else:
                    row += ["no", "-", ms]
                print(f"{name} {planner_name}: {grasps.reason} ({ms:.1f} ms)", file=sys.stderr)
            rows.append(row)
    finally:
        for planner in made.values():
            planner.close()
    summary = ["all"]
    for planner_name in planners:
        total = totals[planner_name]
        summary += [f"{total['found']}/{len(objects)} ({total['crosses']} cross)",
                    statistics.median(total["scores"]) if total["scores"] else "-",
                    statistics.median(total["ms"])]
    rows.append(summary)
    columns = ["object"]
    for planner_name in planners:
        columns += [f"{planner_name} found", f"{planner_name} score", f"{planner_name} ms"]
    text = header(f"Peers on the same views ({args.name}, first trial's draw)") + (
        "- one rendered view per object, the first trial's (settled, Kinect depth noise on); "
        "every planner on the same "
        "observation (our segmenter's mask, the believed camera pose); planning ms the median "
        f"of {args.repeats} plans (Contact-GraspNet: the worker's round trip, model loaded "
        "beforehand; torch on 1 thread).\n"
        "- found: a grasp came back; '(misses)' when its closing line (5 mm above the "
        "fingertips or at them) does not run through the object's true geometry. Scores are "
        "each planner's own (fgm S(R); antipodal the contacts' normal alignment; "
        "Contact-GraspNet its confidence) and compare within a column only.\n\n"
    ) + markdown_table(columns, rows)
    if skipped is not None and "contact_graspnet" in args.planners:
        text += f"\ncontact_graspnet not run: {skipped}\n"
    print(text)
    print(f"saved {save('peers.md', text)}")


if __name__ == "__main__":
    main()
