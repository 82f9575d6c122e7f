"""Batches of grasp trials: resumable, parallel, on one machine or a cluster.

Every finished trial is appended to ``DIR/trials.jsonl`` at once (one JSON
object a line), so a batch that is killed loses only the trials in flight;
run again, it skips the trials already in the file. Trials run in this
process (``workers=1``), in worker processes (``workers > 1``), or on a Dask
distributed cluster (``scheduler=ADDRESS``, or a ``dask.distributed.Client``).
At the end it writes ``summary.md``, ``summary.csv`` and plots.
"""

from __future__ import annotations

import concurrent.futures
import csv
import json
import logging
import multiprocessing
import os
import statistics
import sys
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from tqdm import tqdm

from fgm_drake.report import markdown_table
from fgm_drake.systems.scenario import Scenario
from fgm_drake.systems.trials import OUTCOMES, PLANNERS, TrialRunner, TrialSpec, trial_specs

logger = logging.getLogger(__name__)

RESULTS_NAME = "trials.jsonl"
# The paper's Table 2 (success %, 10 trials per object).
PAPER_TABLE2 = {
    "tape": (80, 90), "screwdriver": (90, 90), "glue": (100, 100), "mouse": (100, 90),
    "pliers": (80, 90), "scissors": (70, 80), "stapler": (70, 80), "flashlight": (90, 100),
    "clip": (80, 80), "pen": (100, 100), "wrench": (90, 90),
}


def load_results(path: Path) -> list[dict]:
    """The finished trials in a results file. A last line cut short by a
    kill is dropped (and rewritten away), so the file stays valid JSONL."""
    if not path.exists():
        return []
    records, good_lines, bad = [], [], 0
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            bad += 1
            continue
        if isinstance(record, dict) and "id" in record and "outcome" in record:
            records.append(record)
            good_lines.append(line)
    if bad:
        logger.warning("%s: dropped %d unreadable line(s) from an interrupted run", path, bad)
        path.write_text("".join(f"{line}\n" for line in good_lines))
    return records


def _append(path: Path, record: dict) -> None:
    with path.open("a") as stream:
        stream.write(json.dumps(record) + "\n")
        stream.flush()
        os.fsync(stream.fileno())


# --- Worker side --------------------------------------------------------------
# Each worker process (or Dask worker) keeps one TrialRunner per scenario.
_RUNNERS: dict[str, TrialRunner] = {}


def _runner_for(scenario_yaml: str, overlay_dir: str | None) -> TrialRunner:
    key = f"{scenario_yaml}\n{overlay_dir}"
    if key not in _RUNNERS:
        scenario = yaml_load_typed(schema=Scenario, data=scenario_yaml)
        _RUNNERS[key] = TrialRunner(
            scenario, overlay_dir=Path(overlay_dir) if overlay_dir else None)
    return _RUNNERS[key]


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: on Linux, end this worker when the batch process
    dies (even by SIGKILL), so a killed batch leaves no orphans computing."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:  # it died while this worker was starting
        os._exit(1)


def run_remote_trial(scenario_yaml: str, spec: TrialSpec, overlay_dir: str | None) -> dict:
    """Runs one trial in a worker; the scenario travels as YAML text."""
    return _runner_for(scenario_yaml, overlay_dir).run(spec)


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
) -> BatchResult:
    """Runs every trial of ``scenario`` not yet in ``output/trials.jsonl``.

    ``runner`` (in-process only) may carry a Meshcat for live viewing or
    HTML replays. ``overlays`` writes a plan picture per trial. ``scheduler``
    is a Dask scheduler address or a ``dask.distributed.Client``. Returns
    all records, old and new.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    output.mkdir(parents=True, exist_ok=True)
    results_path = output / RESULTS_NAME
    done = {record["id"] for record in load_results(results_path)}
    specs = list(specs) if specs is not None else trial_specs(scenario, planners)
    pending = [spec for spec in specs if spec.id not in done]
    skipped = len(specs) - len(pending)
    if skipped:
        logger.info("%d of %d trials are already in %s", skipped, len(specs), results_path)
    overlay_dir = output / "overlays" if overlays else None

    bar = tqdm(total=len(specs), initial=skipped, desc="trials", unit="trial",
               disable=not progress)
    counts: Counter = Counter()

    def finished(record: dict) -> None:
        _append(results_path, record)
        counts[record["outcome"]] += 1
        bar.set_postfix(success=f"{counts['success']}/{sum(counts.values())}")
        bar.update()
        if on_record is not None:
            on_record(record)

    try:
        if scheduler is not None:
            _run_on_dask(scenario, pending, overlay_dir, scheduler, finished)
        elif workers > 1:
            _run_in_processes(scenario, pending, overlay_dir, workers, finished)
        else:
            runner = runner or TrialRunner(scenario, overlay_dir=overlay_dir)
            for spec in pending:
                finished(runner.run(spec))
    finally:
        bar.close()

    records = load_results(results_path)
    summary_md, summary_csv = write_summary(records, output)
    plots = write_plots(records, output)
    return BatchResult(records, results_path, summary_md, summary_csv, plots,
                       len(pending), skipped)


def _crash_record(spec: TrialSpec, error: BaseException) -> dict:
    return {"id": spec.id, "object": spec.object, "trial": spec.trial,
            "planner": spec.planner, "outcome": "error",
            "reason": f"the worker running it died: {type(error).__name__}: {error}"}


def _run_in_processes(scenario, pending, overlay_dir, workers, finished) -> None:
    scenario_yaml = yaml_dump_typed(scenario)
    queue = list(pending)
    # Fresh interpreters (spawn): pydrake must not be forked mid-flight.
    context = multiprocessing.get_context("spawn")
    while queue:
        with concurrent.futures.ProcessPoolExecutor(
                workers, mp_context=context, initializer=_die_with_parent,
                initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(run_remote_trial, scenario_yaml, spec,
                                   str(overlay_dir) if overlay_dir else None): spec
                       for spec in queue}
            queue = []
            broken = False
            for future in concurrent.futures.as_completed(futures):
                spec = futures[future]
                try:
                    finished(future.result())
                except concurrent.futures.process.BrokenProcessPool as error:
                    # A worker died (a crash below Python): that trial is
                    # recorded as failed, the others in flight run again.
                    if not broken:
                        finished(_crash_record(spec, error))
                        broken = True
                    else:
                        queue.append(spec)


def _run_on_dask(scenario, pending, overlay_dir, scheduler, finished) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ValueError("--scheduler needs Dask: pip install 'fgm-drake[cluster]'") from None

    if isinstance(scheduler, Client):
        client = scheduler
    else:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as error:
            raise ValueError(f"cannot reach the Dask scheduler at {scheduler!r}: {error}; "
                             "start one with `dask scheduler` or drop --scheduler") from None
    scenario_yaml = yaml_dump_typed(scenario)
    try:
        futures = {client.submit(run_remote_trial, scenario_yaml, spec,
                                 str(overlay_dir) if overlay_dir else None,
                                 pure=False, key=f"trial-{spec.id}-{os.getpid()}"): spec
                   for spec in pending}
        for future in as_completed(futures):
            spec = futures[future]
            try:
                finished(future.result())
            except Exception as error:  # noqa: BLE001 - a lost worker fails one trial only
                finished(_crash_record(spec, error))
    finally:
        if client is not scheduler:
            client.close()


# --- Summary ----------------------------------------------------------------


def _rate(records: list[dict]) -> float:
    return 100.0 * sum(r["outcome"] == "success" for r in records) / len(records)


def summarise(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """Table 2 layout: one row per object, success % per planner, then the
    paper's figures; a last row with the averages."""
    planners = [p for p in PLANNERS if any(r["planner"] == p for r in records)]
    planners += sorted({r["planner"] for r in records} - set(planners))
    objects = list(dict.fromkeys(r["object"] for r in records))
    columns = ["object", *(f"{p} success %" for p in planners), "trials",
               "paper (ours) %", "paper (Lenz et al.) %"]
    rows = []
    for name in objects:
        row: list[object] = [name]
        for planner in planners:
            chosen = [r for r in records if r["object"] == name and r["planner"] == planner]
            row.append(round(_rate(chosen), 1) if chosen else "-")
        row.append(max(sum(r["object"] == name and r["planner"] == p for r in records)
                       for p in planners))
        lenz, ours = PAPER_TABLE2.get(name, ("-", "-"))
        row += [ours, lenz]
        rows.append(row)
    average: list[object] = ["average"]
    for planner in planners:
        chosen = [r for r in records if r["planner"] == planner]
        average.append(round(_rate(chosen), 2))
    average.append(len(records) // max(len(planners), 1))
    paper_objects = [o for o in objects if o in PAPER_TABLE2]
    if paper_objects:
        average += [round(statistics.mean(PAPER_TABLE2[o][1] for o in paper_objects), 2),
                    round(statistics.mean(PAPER_TABLE2[o][0] for o in paper_objects), 2)]
    else:
        average += ["-", "-"]
    rows.append(average)
    return columns, rows


def write_summary(records: list[dict], output: Path) -> tuple[Path, Path]:
    summary_md, summary_csv = output / "summary.md", output / "summary.csv"
    if not records:
        summary_md.write_text("# Grasp trials\n\nNo trials ran.\n")
        summary_csv.write_text("")
        return summary_md, summary_csv
    columns, rows = summarise(records)
    with summary_csv.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        writer.writerows(rows)
    outcome_rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        chosen = [r for r in records if r["planner"] == planner]
        counts = Counter(r["outcome"] for r in chosen)
        outcome_rows.append([planner, *(counts.get(o, 0) for o in OUTCOMES)])
    timing_rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        chosen = [r for r in records if r["planner"] == planner]

        def median_of(key, values=chosen):
            found = [r[key] for r in values if r.get(key) is not None]
            return statistics.median(found) if found else "-"

        timing_rows.append([planner, median_of("planning_ms"), median_of("wall_time_s"),
                            median_of("sim_time_s")])
    failures = [r for r in records if r["outcome"] != "success"]
    text = (
        "# Grasp trials\n\n"
        "Success: the object lifted at least 10 cm and still between both fingers 3 s "
        "after the lift (the paper's rule).\n\n"
        + markdown_table(columns, rows)
        + "\n## Outcomes\n\n"
        + markdown_table(["planner", *OUTCOMES], outcome_rows)
        + "\n## Timing (medians)\n\n"
        + markdown_table(["planner", "planning ms", "wall s per trial", "simulated s per trial"],
                         timing_rows)
        + "\n## Failures\n\n"
        + ("".join(f"- `{r['id']}`: {r['outcome']}: {r.get('reason', '')}\n" for r in failures)
           or "None.\n")
    )
    summary_md.write_text(text)
    return summary_md, summary_csv


def write_plots(records: list[dict], output: Path) -> list[Path]:
    """Success per object and planning time per object, as PNG."""
    if not records:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    objects = list(dict.fromkeys(r["object"] for r in records))
    planners = list(dict.fromkeys(r["planner"] for r in records))
    x = np.arange(len(objects))
    width = 0.8 / len(planners)
    fig, ax = plt.subplots(figsize=(max(6, len(objects) * 0.8) + 2, 4))
    for i, planner in enumerate(planners):
        rates = [_rate([r for r in records if r["object"] == o and r["planner"] == planner]
                       or [{"outcome": "-"}]) for o in objects]
        ax.bar(x + i * width, rates, width, label=planner)
    paper = [PAPER_TABLE2.get(o, (np.nan, np.nan))[1] for o in objects]
    ax.plot(x + 0.4 - width / 2, paper, "k_", markersize=18, label="paper (ours)")
    ax.set_xticks(x + 0.4 - width / 2, objects, rotation=30, ha="right")
    ax.set_ylabel("success %")
    ax.set_ylim(0, 105)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title("Grasp success per object")
    fig.tight_layout()
    success_png = output / "success_per_object.png"
    fig.savefig(success_png, dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(max(6, len(objects) * 0.8), 4))
    data = [[r["planning_ms"] for r in records
             if r["object"] == o and r.get("planning_ms") is not None] or [np.nan]
            for o in objects]
    ax.boxplot(data, tick_labels=objects)
    ax.set_ylabel("planning time [ms]")
    ax.set_title("Planning time per object (mask in, grasp out)")
    plt.setp(ax.get_xticklabels(), rotation=30, ha="right")
    fig.tight_layout()
    timing_png = output / "planning_time_per_object.png"
    fig.savefig(timing_png, dpi=120)
    plt.close(fig)
    return [success_png, timing_png]
