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
import socket
import statistics
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from tqdm import tqdm

from fgm_drake.report import markdown_table
from fgm_drake.report_page import write_report_page
from fgm_drake.systems.scenario import Scenario
from fgm_drake.systems.trials import (
    OUTCOMES,
    PLANNERS,
    TrialRecord,
    TrialRunner,
    TrialSpec,
    trial_specs,
)

logger = logging.getLogger(__name__)

RESULTS_NAME = "trials.jsonl"
# Held in the results folder while a batch runs there.
LOCK_NAME = "batch.lock"
# A lock file younger than this with no owner written yet is being written [s].
_LOCK_WRITE_GRACE_S = 10.0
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


# --- One batch per folder -----------------------------------------------------


class BatchInUse(ValueError):
    """Another batch is running on the same results folder."""


def _process_start_ticks(pid: int) -> str | None:
    """When a process started (clock ticks since boot, from /proc), or None.
    With the pid it tells a live batch from a new process that reused the
    pid of a killed one."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def _lock_holder(path: Path) -> dict | None:
    """Who holds a lock file, or None when the lock is stale (its batch is
    gone). A lock from another host cannot be checked and counts as held."""
    try:
        holder = json.loads(path.read_text())
        pid = int(holder["pid"])
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        # Unreadable: just created and not yet written, or garbage.
        try:
            young = time.time() - path.stat().st_mtime < _LOCK_WRITE_GRACE_S
        except OSError:
            return None
        return {"pid": "?", "host": "?", "started": "just now"} if young else None
    if holder.get("host") != socket.gethostname():
        return holder
    if not _pid_alive(pid):
        return None
    start = holder.get("start_ticks")
    if start is not None and _process_start_ticks(pid) not in (None, start):
        return None  # the pid now belongs to another process
    return holder


@contextmanager
def batch_lock(folder: Path) -> Iterator[Path]:
    """Holds ``folder/batch.lock`` for the duration of a batch.

    Raises :class:`BatchInUse` at once when a live batch holds it; a lock
    left by a killed batch (its pid gone, or reused) is removed. The lock
    goes on any exit that runs Python's ``finally`` (an exception, Ctrl-C,
    SIGTERM through the command line's handler); SIGKILL leaves a stale
    lock, which the next batch detects.
    """
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    owner = {"pid": os.getpid(), "host": socket.gethostname(),
             "start_ticks": _process_start_ticks(os.getpid()),
             "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
             "command": " ".join(sys.argv)}
    for _ in range(3):  # a stale lock is removed, then taken; another batch may race us
        try:
            descriptor = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _lock_holder(path)
            if holder is not None:
                raise BatchInUse(
                    f"{folder} is in use by another batch (pid {holder.get('pid')} on "
                    f"{holder.get('host')}, started {holder.get('started')}); wait for it to "
                    f"finish or give another --output (if no batch runs, delete {path})"
                ) from None
            logger.warning("removing the stale lock %s of a batch that is gone", path)
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(descriptor, "w") as stream:
            json.dump(owner, stream)
        break
    else:
        raise BatchInUse(f"cannot take the lock {path}: other batches keep taking it")
    try:
        yield path
    finally:
        try:
            if json.loads(path.read_text()).get("pid") == os.getpid():
                path.unlink()
        except (OSError, ValueError):
            pass


# --- Worker side --------------------------------------------------------------
# Each worker process (or Dask worker) keeps one TrialRunner per scenario.
_RUNNERS: dict[str, TrialRunner] = {}


def _runner_for(scenario_yaml: str, overlay_dir: str | None) -> TrialRunner:
    key = f"{scenario_yaml}\n{overlay_dir}"
    if key not in _RUNNERS:
        # The batch process said what preparing the objects' models took
        # when it validated the scenario; the workers need not say it again.
        logging.getLogger("fgm_drake.systems.object_models").setLevel(logging.ERROR)
        scenario = yaml_load_typed(schema=Scenario, data=scenario_yaml)
        _RUNNERS[key] = TrialRunner(
            scenario, overlay_dir=Path(overlay_dir) if overlay_dir else None)
    return _RUNNERS[key]


def _init_worker(parent_pid: int) -> None:
    """Worker initializer. Ctrl-C in a terminal reaches every process of the
    group: the batch process alone handles it (and stops the workers), so a
    worker ignores SIGINT rather than print a traceback. On Linux the worker
    also ends when the batch process dies (even by SIGKILL), so a killed
    batch leaves no orphans computing."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:  # it died while this worker was starting
        os._exit(1)


def run_remote_trial(scenario_yaml: str, spec: TrialSpec, overlay_dir: str | None) -> dict:
    """Runs one trial in a worker; the scenario travels as YAML text."""
    return _runner_for(scenario_yaml, overlay_dir).run(spec).to_json()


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
) -> BatchResult:
    """Runs every trial of ``scenario`` not yet in ``output/trials.jsonl``.

    ``runner`` (in-process only) may carry a Meshcat for live viewing or
    HTML replays. ``overlays`` writes a plan picture per trial. ``scheduler``
    is a Dask scheduler address or a ``dask.distributed.Client``. Returns
    all records, old and new.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    with batch_lock(output):
        return _run_locked(scenario, output, planners=planners, workers=workers,
                           scheduler=scheduler, runner=runner, specs=specs,
                           progress=progress, on_record=on_record, overlays=overlays)


def _run_locked(scenario, output, *, planners, workers, scheduler, runner, specs, progress,
                on_record, overlays) -> BatchResult:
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
                finished(runner.run(spec).to_json())
    finally:
        bar.close()

    records = load_results(results_path)
    summary_md, summary_csv = write_summary(records, output)
    plots = write_plots(records, output)
    report = write_report_page(
        output, records, title=f"Grasp trials: {output.name}",
        tables=[("Success (Table 2 layout)", *summarise_or_empty(records)),
                ("Outcomes", *outcome_table(records)),
                ("Timing (medians)", *timing_table(records))],
        plots=plots)
    return BatchResult(records, results_path, summary_md, summary_csv, plots,
                       len(pending), skipped, report)


def _crash_record(scenario: Scenario, spec: TrialSpec, error: BaseException) -> dict:
    record = TrialRecord.of(spec, scenario.random_seed)
    record.first.judged("error", f"the worker running it died: {type(error).__name__}: {error}")
    return record.to_json()


class WorkerQueues:
    """Trials dealt to ``workers`` workers so that each runs few objects.

    A worker builds a station for every object it runs (and renders its
    first frames), so the trials, in their order (object by object), are
    cut into one contiguous share per worker; a worker takes its share from
    the front, and once it is empty takes from the back of the largest
    share left, so no worker idles while trials wait.
    """

    def __init__(self, specs: list[TrialSpec], workers: int) -> None:
        n = len(specs)
        bounds = [round(i * n / workers) for i in range(workers + 1)]
        self._shares = [list(specs[a:b]) for a, b in zip(bounds, bounds[1:], strict=False)]

    def __len__(self) -> int:
        return sum(len(share) for share in self._shares)

    def take(self, worker: int) -> TrialSpec | None:
        """The next trial for ``worker``, or None when none are left."""
        if self._shares[worker]:
            return self._shares[worker].pop(0)
        largest = max(self._shares, key=len)
        return largest.pop() if largest else None

    def give_back(self, worker: int, spec: TrialSpec) -> None:
        """Puts a trial that did not run back at the front of a share."""
        self._shares[worker].insert(0, spec)


# Trials each worker has queued at once: one running, one waiting, so a
# worker never waits for the batch process between trials.
_IN_FLIGHT_PER_WORKER = 2


def _run_in_processes(scenario, pending, overlay_dir, workers, finished) -> None:
    scenario_yaml = yaml_dump_typed(scenario)
    overlay = str(overlay_dir) if overlay_dir else None
    queues = WorkerQueues(list(pending), workers)
    # Fresh interpreters (spawn): pydrake must not be forked mid-flight.
    context = multiprocessing.get_context("spawn")
    others = set(multiprocessing.active_children())

    def new_pool():
        # One process per pool, so each worker runs the trials dealt to it.
        return concurrent.futures.ProcessPoolExecutor(
            1, mp_context=context, initializer=_init_worker, initargs=(os.getpid(),))

    pools = [new_pool() for _ in range(workers)]
    futures: dict[concurrent.futures.Future, tuple[int, TrialSpec]] = {}

    def feed(worker: int) -> None:
        while sum(1 for w, _ in futures.values() if w == worker) < _IN_FLIGHT_PER_WORKER:
            spec = queues.take(worker)
            if spec is None:
                return
            futures[pools[worker].submit(run_remote_trial, scenario_yaml, spec, overlay)] = (
                worker, spec)

    try:
        for worker in range(workers):
            feed(worker)
        while futures:
            done, _ = concurrent.futures.wait(
                futures, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in done:
                if future not in futures:  # given back with its broken pool below
                    continue
                worker, spec = futures[future]
                try:
                    record = future.result()
                except concurrent.futures.process.BrokenProcessPool as error:
                    # The worker died (a crash below Python): the trial it was
                    # running (its first in flight) is recorded as failed, the
                    # one waiting runs again in a new worker.
                    mine = [f for f, (w, _) in futures.items() if w == worker]
                    finished(_crash_record(scenario, futures.pop(mine[0])[1], error))
                    for other in reversed(mine[1:]):
                        queues.give_back(worker, futures.pop(other)[1])
                    pools[worker].shutdown(wait=False, cancel_futures=True)
                    pools[worker] = new_pool()
                else:
                    del futures[future]
                    finished(record)
                feed(worker)
                # A worker whose share ran out may now take from another's.
                for other in range(workers):
                    feed(other)
    except BaseException:
        # Ctrl-C (or any error here): stop the workers now rather than
        # wait for the trials in flight; their trials run on resume.
        for pool in pools:
            pool.shutdown(wait=False, cancel_futures=True)
        for child in set(multiprocessing.active_children()) - others:
            child.terminate()
        raise
    for pool in pools:
        pool.shutdown()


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
    futures: dict = {}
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
                finished(_crash_record(scenario, spec, error))
    except BaseException:
        # Ctrl-C: the cluster must not go on computing trials nobody collects.
        client.cancel(list(futures), force=True)
        raise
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


def summarise_or_empty(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """:func:`summarise`, or an empty table when no trial ran."""
    return summarise(records) if records else (["object"], [])


def outcome_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """How many trials of each planner ended in each outcome."""
    rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        counts = Counter(r["outcome"] for r in records if r["planner"] == planner)
        rows.append([planner, *(counts.get(o, 0) for o in OUTCOMES)])
    return ["planner", *OUTCOMES], rows


def timing_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """Median planning time [ms], wall time [s] and simulated time [s] per trial."""
    rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        chosen = [r for r in records if r["planner"] == planner]

        def median_of(key, values=chosen):
            found = [r[key] for r in values if r.get(key) is not None]
            return statistics.median(found) if found else "-"

        rows.append([planner, median_of("planning_ms"), median_of("wall_time_s"),
                     median_of("sim_time_s")])
    return ["planner", "planning ms", "wall s per trial", "simulated s per trial"], rows


def attempts_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """First-attempt success (the paper's metric) beside success within the
    trials' attempts, per planner; no rows when no trial tried again."""
    rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        chosen = [r for r in records if r["planner"] == planner]
        if not any("attempts" in r for r in chosen):
            continue
        within = [r.get("success_within_attempts", r["outcome"] == "success") for r in chosen]
        attempts = [len(r.get("attempts", [None])) for r in chosen]
        rows.append([planner, round(_rate(chosen), 1), round(100.0 * sum(within) / len(chosen), 1),
                     round(statistics.mean(attempts), 2), max(attempts)])
    return ["planner", "first attempt success %", "success within the attempts %",
            "attempts per trial (mean)", "most attempts"], rows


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
    outcome_columns, outcome_rows = outcome_table(records)
    timing_columns, timing_rows = timing_table(records)
    failures = [r for r in records if r["outcome"] != "success"]
    text = (
        "# Grasp trials\n\n"
        "Success: the object lifted at least 10 cm and still between both fingers 3 s "
        "after the lift (the paper's rule).\n\n"
        + markdown_table(columns, rows)
        + "\n## Outcomes\n\n"
        + markdown_table(outcome_columns, outcome_rows)
        + _attempts_section(records)
        + "\n## Timing (medians)\n\n"
        + markdown_table(timing_columns, timing_rows)
        + "\n## Failures\n\n"
        + ("".join(f"- `{r['id']}`: {r['outcome']}: {r.get('reason', '')}\n" for r in failures)
           or "None.\n")
    )
    summary_md.write_text(text)
    return summary_md, summary_csv


def _attempts_section(records: list[dict]) -> str:
    columns, rows = attempts_table(records)
    if not rows:
        return ""
    return ("\n## Trying again (scenario max_attempts)\n\n"
            "After a failed lift the robot looks again, re-plans and tries again; the tables "
            "above count the first attempt.\n\n" + markdown_table(columns, rows))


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
