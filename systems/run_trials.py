"""``fgm-drake trials``: the command line over :mod:`fgm_drake.systems.batch`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fgm_drake.systems.batch import run_batch
from fgm_drake.systems.meshcat_view import make_meshcat
from fgm_drake.systems.scenario import load_scenario, with_changes
from fgm_drake.systems.trials import TrialRunner, parse_trial_id, trial_specs


def run_trials_command(args: argparse.Namespace) -> int:
    from fgm_drake.cli import default_scenario_file

    scenario = load_scenario(args.scenario or default_scenario_file(), args.name)
    if args.objects:
        unknown = [o for o in args.objects if o not in scenario.object_labels()]
        if unknown:
            raise ValueError(f"objects {unknown} are not in scenario {args.name!r} "
                             f"({', '.join(scenario.object_labels())})")
    if args.trials is not None:
        if args.trials < 1:
            raise ValueError(f"--trials must be >= 1, got {args.trials}")
        scenario = with_changes(
            scenario, trials_per_object=min(args.trials, scenario.trials_per_object))
    viewing = args.meshcat or args.html
    if viewing and (args.workers > 1 or args.scheduler):
        raise ValueError("--meshcat and --html run in this process: drop --workers/--scheduler")
    output = args.output or Path("trials_output") / args.name
    planners = tuple(args.planners) if args.planners else (
        ("fgm", "single_gaussian") if args.baseline else ("fgm",))
    meshcat = make_meshcat() if viewing else None
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}")
        if args.meshcat:
            scenario.simulator_config.target_realtime_rate = 1.0
    runner = TrialRunner(scenario, meshcat=meshcat, overlay_dir=output / "overlays",
                         html_dir=output / "replays" if args.html else None)

    if args.trial_id:
        spec = parse_trial_id(scenario, args.trial_id)
        record = runner.run(spec)
        print(json.dumps(record, indent=2))
        return 0 if record["outcome"] != "error" else 1

    specs = trial_specs(scenario, planners)
    if args.objects:
        specs = [s for s in specs if s.object in args.objects]
    result = run_batch(scenario, output, planners=planners, workers=args.workers,
                       scheduler=args.scheduler, runner=runner if args.workers == 1 else None,
                       specs=specs, progress=not args.no_progress)
    print(result.summary_md.read_text())
    print(f"ran {result.ran} trials, skipped {result.skipped} already in {result.results}")
    print(f"summary: {result.summary_md}, {result.summary_csv}")
    print(f"plots: {', '.join(str(p) for p in result.plots)}")
    print(f"overlays: {output / 'overlays'}")
    if args.html:
        print(f"replays: {output / 'replays'}")
    return 0
