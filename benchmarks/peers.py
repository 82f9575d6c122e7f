"""Our planner and its peers: on the same rendered views, and on the same trials.

``peers.py views`` (the default): for each object of the scenario (Table 2's
by default) one view is rendered from the first trial's draw
(``setup_trial``: the trial's pose, the object let settle, depth noise and
calibration error, the view the trial plans on), and every planner plans on
the same observation (:func:`fgm_drake.systems.grasp_planners.make_grasp_planner`):
``fgm``, ``antipodal`` and, where ``make peers`` built its environment,
``contact_graspnet``. Each plans ``--repeats`` times; the time is the median.
``crosses`` says whether the chosen grasp's closing line (5 mm above the
fingertips, or at them) runs through the object's true geometry. Writes
``results/peers.md``.

``peers.py table2`` and ``peers.py third_party``: all five planners (``fgm``,
``antipodal``, ``contact_graspnet``, ``single_gaussian``, ``exhaustive``; needs
``make peers``) on the same trials of Table 2 (``fgm-drake trials --name
table2 --planners ...``) or of the third-party development set
(``third_party.py``'s objects, variant ``all``), in a fresh working folder;
the records and summaries go to ``results/peers_table2/`` or
``results/peers_third_party/``, and the report from them (success and
outcomes per planner, trial by trial against ``fgm``, failures with their
reasons, closing directions; :mod:`_peer_records`) to
``results/peers_table2.md`` or ``results/peers_third_party.md``.
``--records-only`` writes the report from the stored records without running.
Usage::

    python benchmarks/peers.py [views] [--name table2] [--planners fgm antipodal contact_graspnet]
        [--repeats 3] [--objects glue tape ...]
    python benchmarks/peers.py table2 [--workers 2] [--records-only]
    python benchmarks/peers.py third_party [--workers 2] [--records-only]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import (  # noqa: E402
    RESULTS,
    header,
    keep_batch_files,
    markdown_table,
    save,
    single_threaded,
)

single_threaded()

import shutil  # noqa: E402
import subprocess  # noqa: E402

from _peer_records import records_report  # noqa: E402

from fgm_drake.systems.contact_graspnet import peers_environment_missing  # noqa: E402
from fgm_drake.systems.grasp_planners import (  # noqa: E402
    closing_line_depth_m,
    make_grasp_planner,
    observation_from_setup,
)
from fgm_drake.systems.scenario import load_scenario  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation  # noqa: E402
from fgm_drake.systems.trial_records import TrialSpec  # noqa: E402
from fgm_drake.systems.trials import setup_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ALL_PLANNERS = ["fgm", "antipodal", "contact_graspnet", "single_gaussian", "exhaustive"]
KEPT = ("trials.jsonl", "summary.md", "summary.csv")
TITLES = {"table2": "Five planners on Table 2's trials, one run (the same draws and views)",
          "third_party": "Five planners on the third-party development set, one run "
                         "(the same draws and views)"}


def trials_main(args) -> None:
    """``peers.py table2`` / ``third_party``: the batch, then its report."""
    target = RESULTS / f"peers_{args.what}"
    output = args.work / f"peers_{args.what}"
    if args.what == "table2":
        note = ("one run: fgm-drake trials --name table2 --planners "
                f"{' '.join(ALL_PLANNERS)} --workers {args.workers}")
    else:
        note = ("one run: third_party.py's development set (90 pybullet random objects "
                "drawn with seed 0, mesh scale 0.010, variant all), one trial each on the "
                f"table2 setup, planners {' '.join(ALL_PLANNERS)}, {args.workers} workers")
    if not args.records_only:
        if output.exists():
            shutil.rmtree(output)
        if args.what == "table2":
            command = [str(Path(sys.executable).with_name("fgm-drake")), "trials", "--name",
                       "table2", "--planners", *ALL_PLANNERS, "--workers", str(args.workers),
                       "--output", str(output), "--no-progress"]
            done = subprocess.run(command, cwd=ROOT, check=False)
            if done.returncode not in (0, 1):
                raise SystemExit(f"{' '.join(command)} exited {done.returncode}")
            keep_batch_files(output, target, KEPT)
        else:
            import third_party

            from fgm_drake.systems.batch import run_batch
            from fgm_drake.systems.scenario import with_changes

            cache = third_party.default_cache()
            urdfs = third_party.development_set(third_party.fetch_random_objects(cache), cache,
                                                90, 0)
            base = with_changes(load_scenario(args.scenario, "table2"),
                                objects=[str(u) for u in urdfs], trials_per_object=1)
            run_batch(third_party.variant_scenario(base, "all"), output,
                      workers=args.workers, planners=tuple(ALL_PLANNERS), overlays=True)
            keep_batch_files(output, target, KEPT)
    text = records_report(target, TITLES[args.what], note=note,
                          per_object=args.what == "table2",
                          closing_lines_of=("contact_graspnet", 12)
                          if args.what == "table2" else None,
                          scenario_file=args.scenario, name="table2")
    print(text)
    print(f"saved {save(f'peers_{args.what}.md', text)}")


def _crosses(planned, observation, grasp) -> bool:
    X_WG = observation.X_WC @ grasp.X_CG
    return max(closing_line_depth_m(planned.station, planned.context, X_WG, grasp.opening_m,
                                    above) for above in (0.005, 0.0)) > 0.0


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Writes benchmarks/results/peers.md (views), or peers_table2/ and "
               "peers_table2.md (table2), or peers_third_party/ and peers_third_party.md "
               "(third_party).")
    parser.add_argument("what", nargs="?", default="views",
                        choices=["views", "table2", "third_party"],
                        help="the same views (default), or the same trials of Table 2 or "
                             "of the third-party development set")
    parser.add_argument("--workers", type=int, default=2, help="trials: worker processes")
    parser.add_argument("--work", type=Path, default=ROOT / "trials_output",
                        help="trials: where the batch runs (peers_<what>/, made fresh)")
    parser.add_argument("--records-only", action="store_true",
                        help="trials: only the report, from the stored records")
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--planners", nargs="*",
                        default=["fgm", "antipodal", "contact_graspnet"])
    parser.add_argument("--repeats", type=int, default=3, help="plans per view, timed")
    parser.add_argument("--objects", nargs="*", help="default: the scenario's objects")
    args = parser.parse_args()
    if args.what != "views":
        trials_main(args)
        return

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
