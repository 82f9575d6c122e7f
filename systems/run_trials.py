"""``fgm-drake trials``: the command line over :mod:`fgm_drake.systems.batch`.

Exit status: 0 when every trial ran (whatever its outcome), 1 when any trial
ended in ``error`` (after every record, the summary and the report page are
written), 2 for bad input (nothing is run or written), 130 on Ctrl-C (the
finished trials are saved; the same command resumes).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from fgm_drake.systems.batch import RESULTS_NAME, load_results, run_batch
from fgm_drake.systems.meshcat_view import make_meshcat
from fgm_drake.systems.scenario import load_scenario, with_changes
from fgm_drake.systems.trials import TrialRunner, parse_trial_id, trial_specs
from fgm_drake.systems.validation import validate_scenario

EXIT_TRIAL_ERRORS = 1
EXIT_INTERRUPTED = 130


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is so that the lock and workers are released."""


def _raise_terminated(signum, frame) -> None:
    raise _Terminated()


def run_trials_command(args: argparse.Namespace) -> int:
    from fgm_drake.cli import default_scenario_file

    scenario_file = args.scenario or default_scenario_file()
    scenario = load_scenario(scenario_file, args.name)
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
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    viewing = args.meshcat or args.html
    if viewing and (args.workers > 1 or args.scheduler):
        raise ValueError("--meshcat and --html run in this process: drop --workers/--scheduler")
    output = args.output or Path("trials_output") / args.name
    planners = tuple(args.planners) if args.planners else (
        ("fgm", "single_gaussian") if args.baseline else ("fgm",))
    spec_one = parse_trial_id(scenario, args.trial_id) if args.trial_id else None
    specs = [spec_one] if spec_one else trial_specs(scenario, planners)
    if args.objects:
        specs = [s for s in specs if s.object in args.objects]
    # Every object this command will run is built once before the first
    # trial, so a mistake ends the command now, with nothing written.
    validate_scenario(scenario, source=f"{scenario_file}, scenario {args.name!r}",
                      objects=[scenario.objects[i]
                               for i in dict.fromkeys(s.object_index for s in specs)])

    meshcat = make_meshcat() if viewing else None
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}")
        if args.meshcat:
            scenario.simulator_config.target_realtime_rate = 1.0
    runner = TrialRunner(scenario, meshcat=meshcat, overlay_dir=output / "overlays",
                         html_dir=output / "replays" if args.html else None)

    if spec_one is not None:
        record = runner.run(spec_one)
        print(json.dumps(record.to_json(), indent=2))
        return 0 if record.outcome != "error" else EXIT_TRIAL_ERRORS

    previous_sigterm = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        result = run_batch(scenario, output, planners=planners, workers=args.workers,
                           scheduler=args.scheduler,
                           runner=runner if args.workers == 1 else None,
                           specs=specs, progress=not args.no_progress)
    except KeyboardInterrupt as interruption:
        saved = len(load_results(output / RESULTS_NAME))
        print(f"\ninterrupted: {saved} trials saved in {output}; "
              "run the same command again to resume", file=sys.stderr)
        return 128 + signal.SIGTERM if isinstance(interruption, _Terminated) else (
            EXIT_INTERRUPTED)
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
    print(result.summary_md.read_text())
    print(f"ran {result.ran} trials, skipped {result.skipped} already in {result.results}")
    print(f"summary: {result.summary_md}, {result.summary_csv}")
    print(f"plots: {', '.join(str(p) for p in result.plots)}")
    print(f"overlays: {output / 'overlays'}")
    if args.html:
        print(f"replays: {output / 'replays'}")
    print(f"report page: {result.report}")
    wanted = {s.id for s in specs}
    errors = [r["id"] for r in result.records if r["id"] in wanted and r["outcome"] == "error"]
    if errors:
        print(f"{len(errors)} of {len(wanted)} trials ended in error ({', '.join(errors[:5])}"
              f"{', ...' if len(errors) > 5 else ''}); see the Failures in "
              f"{result.summary_md}", file=sys.stderr)
        return EXIT_TRIAL_ERRORS
    return 0
