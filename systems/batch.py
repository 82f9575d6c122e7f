"""Batches of grasp trials: resumable, parallel, on one machine or a cluster.

Every finished trial is appended to ``DIR/trials.jsonl`` at once (one JSON
object a line), so a batch that is killed loses only the trials in flight;
run again, it skips the trials already in the file. Trials run in this
process (``workers=1``), in worker processes (``workers > 1``), or on a Dask
distributed cluster (``scheduler=ADDRESS``, or a ``dask.distributed.Client``).
At the end it writes ``summary.md``, ``summary.csv``, plots and ``index.html``.

:func:`run_batch` ties three modules together, whose names are handed on
here: :mod:`~fgm_drake.systems.results` (the results file and the batch
lock), :mod:`~fgm_drake.systems.executors` (where trials run) and
:mod:`~fgm_drake.systems.batch_report` (tables, plots, the report page).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from fgm_drake.systems.batch_report import (
    PAPER_TABLE2,
    attempts_table,
    outcome_table,
    summarise,
    summarise_or_empty,
    timing_table,
    write_plots,
    write_report,
    write_summary,
)
from fgm_drake.systems.executors import WorkerQueues, run_pending, run_remote_trial
from fgm_drake.systems.results import (
    LOCK_NAME,
    RESULTS_NAME,
    BatchInUse,
    append_result,
    batch_lock,
    load_results,
)
from fgm_drake.systems.runner import TrialRunner
from fgm_drake.systems.scenario import Scenario
from fgm_drake.systems.trial_records import TrialSpec, trial_specs
from fgm_drake.systems.validation import validate_trials

# Handed on for the callers of this module from before its split.
__all__ = [
    "LOCK_NAME", "PAPER_TABLE2", "RESULTS_NAME", "BatchInUse", "BatchResult", "WorkerQueues",
    "attempts_table", "batch_lock", "load_results", "outcome_table", "run_batch",
    "run_remote_trial", "summarise", "summarise_or_empty", "timing_table", "write_plots",
    "write_summary",
]

logger = logging.getLogger(__name__)


@dataclass
class BatchResult:
    """What a batch produced: every record in the results file, and files."""

    records: list[dict]
    results: Path
    summary_md: Path
    summary_csv: Path
    plots: list[Path]
    ran: int
    skipped: int
    # The report page (summary, plots, every trial's picture), DIR/index.html.
    report: Path | None = None


def run_batch(
    scenario: Scenario,
    output: Path,
    *,
    planners: tuple[str, ...] = ("fgm",),
    workers: int = 1,
    scheduler: str | object | None = None,
    runner: TrialRunner | None = None,
    specs: Iterable[TrialSpec] | None = None,
    progress: bool = True,
    on_record: Callable[[dict], None] | None = None,
    overlays: bool = True,
    validate: bool = True,
    name: str | None = None,
) -> BatchResult:
    """Runs every trial of ``scenario`` not yet in ``output/trials.jsonl``.

    ``runner`` (in-process only) may carry a Meshcat for live viewing or
    HTML replays. ``overlays`` writes a plan picture per trial. ``scheduler``
    is a Dask scheduler address or a ``dask.distributed.Client``. Returns
    all records, old and new.

    ``validate`` first checks the scenario and builds every object the
    trials use (:func:`~fgm_drake.systems.validation.validate_trials`), so
    a mistake raises :class:`~fgm_drake.systems.validation.ScenarioError`
    before any trial runs or anything is written, rather than becoming
    every trial's ``error``; trials run here reuse the stations it built.
    ``False`` is for a caller that has just validated (``fgm-drake trials``).
    ``name`` (the scenario's) titles the report page; by default the
    folder's name does.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    specs = list(specs) if specs is not None else trial_specs(scenario, planners)
    made_runner = None
    if validate:
        stations = validate_trials(scenario, specs)
        if workers == 1 and scheduler is None:
            if runner is None:
                runner = made_runner = TrialRunner(
                    scenario, overlay_dir=output / "overlays" if overlays else None)
            runner.adopt_stations(stations)
    try:
        with batch_lock(output):
            return _run_locked(scenario, output, planners=planners, workers=workers,
                               scheduler=scheduler, runner=runner, specs=specs,
                               progress=progress, on_record=on_record, overlays=overlays,
                               name=name)
    finally:
        if made_runner is not None:
            made_runner.close()


def _run_locked(scenario, output, *, planners, workers, scheduler, runner, specs, progress,
                on_record, overlays, name=None) -> BatchResult:
    results_path = output / RESULTS_NAME
    done = {record["id"] for record in load_results(results_path)}
    pending = [spec for spec in specs if spec.id not in done]
    skipped = len(specs) - len(pending)
    if skipped:
        logger.info("%d of %d trials are already in %s", skipped, len(specs), results_path)
    overlay_dir = output / "overlays" if overlays else None

    bar = tqdm(total=len(specs), initial=skipped, desc="trials", unit="trial",
               disable=not progress)
    counts: Counter = Counter()

    def finished(record: dict) -> None:
        append_result(results_path, record)
        counts[record["outcome"]] += 1
        bar.set_postfix(success=f"{counts['success']}/{sum(counts.values())}")
        bar.update()
        if on_record is not None:
            on_record(record)

    try:
        run_pending(scenario, pending, overlay_dir, finished, workers=workers,
                    scheduler=scheduler, runner=runner)
    finally:
        bar.close()

    records = load_results(results_path)
    summary_md, summary_csv, plots, report = write_report(records, output, name=name)
    return BatchResult(records, results_path, summary_md, summary_csv, plots,
                       len(pending), skipped, report)
