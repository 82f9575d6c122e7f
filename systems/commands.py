"""The simulation's subcommands of ``fgm-drake``: ``show`` and ``trials``.

:func:`register_commands` adds them to the core command line
(:mod:`fgm_drake.cli`); the arguments of each are declared and read here.
Building the parser loads no pydrake (a command imports the simulation when
it runs), so ``fgm-drake plan`` and ``demo`` stay Drake-free, and without
pydrake these two commands say what they need.

``trials`` exits with 0 when every trial ran (whatever its outcome), 1 when
any trial ended in ``error`` (after every record, the summary and the report
page are written), 2 for bad input (nothing is run or written), 130 on
Ctrl-C (the finished trials are saved; the same command resumes).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import signal
import sys
from pathlib import Path

from fgm_drake.scenarios import default_scenario_file
from fgm_drake.systems.planner_names import PLANNERS
from fgm_drake.systems.results import RESULTS_NAME, load_results, refuse_file_as_folder

EXIT_TRIAL_ERRORS = 1
# The outcomes of trials that did not run to a verdict: exit status 1.
_UNFINISHED = ("error", "physics_error")
EXIT_INTERRUPTED = 130


def register_commands(commands: argparse._SubParsersAction) -> None:
    """Adds ``show`` and ``trials`` to ``commands`` (what the core parser's
    ``add_subparsers`` returned); each sets ``handler``, which returns the
    exit status."""
    _add_show_command(commands)
    _add_trials_command(commands)


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, nargs="?",
                        help="scenario YAML file (default: the embedded scenarios/paper.yaml)")
    parser.add_argument("--name", help="scenario name in the file (default: the file's only "
                        "scenario, else 'default')")


def _plural(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _resolve_scenario_name(args: argparse.Namespace) -> None:
    """Sets ``args.name`` when no --name was given: the file's only
    scenario, else ``default``; a file of several without one names them."""
    if args.name is not None:
        return
    from fgm_drake.systems.scenario import DEFAULT_SCENARIO, scenario_names

    names = scenario_names(args.scenario) if args.scenario else [DEFAULT_SCENARIO]
    if len(names) == 1:
        args.name = names[0]
    elif DEFAULT_SCENARIO in names:
        args.name = DEFAULT_SCENARIO
    elif not names:
        raise ValueError(f"{args.scenario} holds no scenario (keys starting with _ only hold "
                         "shared settings)")
    else:
        raise ValueError(f"{args.scenario} holds {len(names)} scenarios: choose one with "
                         f"--name ({', '.join(names)})")


def _add_show_command(commands: argparse._SubParsersAction) -> None:
    show = commands.add_parser(
        "show",
        help="plan one simulated view and show it in Meshcat",
        description="Build the scenario's scene, render one camera view, plan a grasp and "
        "show robot, table, object, camera frustum, point cloud, ellipses, rectangles "
        "and the gripper target in Meshcat (localhost only).",
    )
    _add_scenario_arguments(show)
    show.add_argument("--object", help="object to show (default: the scenario's first)")
    show.add_argument("--trial", type=int, default=0,
                      help="which trial's random pose to show (default 0)")
    show.add_argument("--html", type=Path,
                      help="also save a self-contained HTML file of the scene")
    show.add_argument("--port", type=int, help="Meshcat port (default: 7000 or the next free)")
    show.add_argument("--no-wait", action="store_true",
                      help="exit after drawing instead of waiting for Ctrl-C")
    show.set_defaults(handler=_run_show_command)


def _add_trials_command(commands: argparse._SubParsersAction) -> None:
    trials = commands.add_parser(
        "trials",
        help="run a scenario's grasp trials and write success tables and plots",
        description="Run every trial of a scenario (capture, plan, IK, move, close, lift, "
        "hold 3 s, judge) with a progress bar, appending one JSON line per trial to "
        "DIR/trials.jsonl; trials already there are skipped, so an interrupted batch "
        "resumes. Writes summary.md, summary.csv, plots, per-trial overlays and the report "
        "page index.html. The scenario and every object are checked before the first trial; "
        "one batch at a time may use a results folder.",
        epilog="exit status: 0 every trial ran; 1 some trial ended in error or "
        "physics_error (all results "
        "written); 2 bad input or the folder in use by another batch (nothing run); "
        "130 Ctrl-C (finished trials saved; run again to resume)",
    )
    _add_scenario_arguments(trials)
    trials.add_argument("--output", type=Path,
                        help="results folder (default: trials_output/<name>)")
    trials.add_argument("--workers", type=int, default=1,
                        help="parallel worker processes on this machine (default 1)")
    trials.add_argument("--scheduler",
                        help="address of a Dask distributed scheduler to send trials to")
    trials.add_argument("--baseline", action="store_true",
                        help="also run the single-Gaussian planner (K = 1) on the same trials")
    trials.add_argument("--planners", nargs="+", choices=PLANNERS,
                        help="the planners to run on the same trials (default: fgm, plus "
                        "single_gaussian with --baseline); contact_graspnet needs `make peers`")
    trials.add_argument("--objects", nargs="+", help="only these objects of the scenario")
    trials.add_argument("--trials", type=int, help="only the first N trials per object (in a "
                        "scenario of several objects per scene: the first N scenes)")
    trials.add_argument("--trial-id", help="re-run one trial alone, e.g. fgm/tape/003")
    trials.add_argument("--meshcat", action="store_true",
                        help="show the running trial live in Meshcat (one worker)")
    trials.add_argument("--html", action="store_true",
                        help="save a Meshcat replay of each trial as HTML (one worker)")
    trials.add_argument("--no-progress", action="store_true", help="no progress bar")
    trials.set_defaults(handler=run_trials_command)


def _require_drake(command: str) -> None:
    """Raises ValueError (exit status 2) when pydrake cannot be imported."""
    if importlib.util.find_spec("pydrake") is None:
        raise ValueError(f"fgm-drake {command} simulates in Drake, and pydrake is not "
                         "installed: pip install 'drake==1.58.*' (plan and demo need no Drake)")


def _run_show_command(args: argparse.Namespace) -> int:
    _require_drake("show")
    from fgm_drake.systems.show import run_show

    _resolve_scenario_name(args)
    return run_show(
        scenario_file=args.scenario or default_scenario_file(),
        name=args.name,
        object_spec=args.object,
        trial=args.trial,
        html=args.html,
        port=args.port,
        wait=not args.no_wait,
    )


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is so that the lock and workers are released."""


def _raise_terminated(signum, frame) -> None:
    raise _Terminated()


def run_trials_command(args: argparse.Namespace) -> int:
    """``fgm-drake trials``: checks the arguments against the scenario, then
    runs one trial (``--trial-id``) or the batch; returns the exit status."""
    _require_drake("trials")
    # Drake loads here, when trials run, not when the parser is built.
    from fgm_drake.systems.executors import run_one
    from fgm_drake.systems.meshcat_view import make_meshcat
    from fgm_drake.systems.runner import TrialRunner
    from fgm_drake.systems.scenario import load_scenario
    from fgm_drake.systems.trial_records import first_trials, parse_trial_id, trial_specs
    from fgm_drake.systems.validation import validate_trials

    _resolve_scenario_name(args)
    scenario_file = args.scenario or default_scenario_file()
    scenario = load_scenario(scenario_file, args.name)
    if args.objects and scenario.objects_per_scene > 1:
        raise ValueError(f"--objects picks the objects of one-object trials; scenario "
                         f"{args.name!r} draws {scenario.objects_per_scene} objects per scene "
                         "from its own list (edit its objects, or take fewer scenes with "
                         "--trials N)")
    if args.objects:
        unknown = [o for o in args.objects if o not in scenario.object_labels()]
        if unknown:
            raise ValueError(f"objects {unknown} are not in scenario {args.name!r} "
                             f"({', '.join(scenario.object_labels())})")
    if args.trials is not None:
        scenario = first_trials(scenario, args.trials)
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    viewing = args.meshcat or args.html
    if viewing and (args.workers > 1 or args.scheduler):
        raise ValueError("--meshcat and --html run in this process: drop --workers/--scheduler")
    output = args.output or Path("trials_output") / args.name
    if not args.trial_id:
        refuse_file_as_folder(output, "--output")
    planners = tuple(args.planners) if args.planners else (
        ("fgm", "single_gaussian") if args.baseline else ("fgm",))
    spec_one = parse_trial_id(scenario, args.trial_id) if args.trial_id else None
    specs = [spec_one] if spec_one else trial_specs(scenario, planners)
    if args.objects:
        specs = [s for s in specs if s.object in args.objects]
    # Every object this command will run is built once before the first
    # trial, so a mistake ends the command now, with nothing written. A
    # scene draws from all of the scenario's objects.
    stations = validate_trials(scenario, specs,
                               source=f"{scenario_file}, scenario {args.name!r}")
    if any(s.planner == "contact_graspnet" for s in specs):
        from fgm_drake.systems.contact_graspnet import peers_environment_missing

        if (missing := peers_environment_missing()) is not None:
            raise ValueError(missing)

    meshcat = make_meshcat(announce=args.meshcat) if viewing else None
    if args.meshcat:
        # Live while the trials run; with --html alone the server is gone
        # when the command ends, so its address is not worth printing.
        print(f"Meshcat: {meshcat.web_url()}")
        scenario.simulator_config.target_realtime_rate = 1.0
    if args.html:
        print(f"HTML replays: {output / 'replays'}/<trial>.html, one self-contained page "
              "per trial as it ends (open it in a browser; no server needed)")
    runner = TrialRunner(scenario, meshcat=meshcat, overlay_dir=output / "overlays",
                         html_dir=output / "replays" if args.html else None)
    if args.workers == 1 and not args.scheduler:
        # The trials run in this process: the stations just checked serve them.
        runner.adopt_stations(stations)

    with runner:
        if spec_one is not None:
            record = run_one(runner, spec_one)
            print(json.dumps(record, indent=2))
            return EXIT_TRIAL_ERRORS if record["outcome"] in _UNFINISHED else 0
        return _run_batch_command(args, scenario, output, planners, specs, runner)


def _run_batch_command(args: argparse.Namespace, scenario, output: Path,
                       planners: tuple[str, ...], specs: list, runner) -> int:
    """The batch of ``trials``: runs it, prints where everything went, and
    returns the exit status."""
    from fgm_drake.systems.batch import run_batch

    previous_sigterm = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        result = run_batch(scenario, output, planners=planners, workers=args.workers,
                           scheduler=args.scheduler,
                           runner=runner if args.workers == 1 else None,
                           specs=specs, progress=not args.no_progress,
                           validate=False,  # checked before the output was touched
                           name=args.name)
    except KeyboardInterrupt as interruption:
        saved = len(load_results(output / RESULTS_NAME))
        print(f"\ninterrupted: {_plural(saved, 'trial')} saved in {output}; "
              "run the same command again to resume", file=sys.stderr)
        return 128 + signal.SIGTERM if isinstance(interruption, _Terminated) else (
            EXIT_INTERRUPTED)
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
    print(result.summary_md.read_text())
    print(f"ran {_plural(result.ran, 'trial')}, skipped {result.skipped} already in "
          f"{result.results}")
    print(f"summary: {result.summary_md}, {result.summary_csv}")
    print(f"plots: {', '.join(str(p) for p in result.plots)}")
    print(f"overlays: {output / 'overlays'}")
    if args.html:
        print(f"replays: {output / 'replays'}")
    print(f"report page: {result.report}")
    wanted = {s.id for s in specs}
    errors = [r["id"] for r in result.records
              if r["id"] in wanted and r["outcome"] in _UNFINISHED]
    if errors:
        print(f"{len(errors)} of {_plural(len(wanted), 'trial')} ended in error or "
              "physics_error "
              f"({', '.join(errors[:5])}"
              f"{', ...' if len(errors) > 5 else ''}); see the Failures in "
              f"{result.summary_md}", file=sys.stderr)
        return EXIT_TRIAL_ERRORS
    return 0
