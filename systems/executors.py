"""Where a batch's trials run: in this process, in worker processes, or on Dask.

Each executor takes the trials still to run and calls ``finished(record)``
in the batch process once per trial, as trials end, in whatever order they
end. A worker that dies (a crash below Python, a lost Dask worker) fails
only the trial it was running: its record is :func:`crash_record`. Worker
processes that die as they start fail no trial: the batch stops with
:class:`WorkersDoNotStart`.
Workers get the scenario as YAML text and keep one
:class:`~fgm_drake.systems.runner.TrialRunner` per scenario.
"""

from __future__ import annotations

import concurrent.futures
import logging
import multiprocessing
import multiprocessing.util
import os
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from fgm_drake import compile_kernels
from fgm_drake.systems.runner import TrialRunner
from fgm_drake.systems.scenario import Scenario
from fgm_drake.systems.trial_records import TrialRecord, TrialSpec

# Called in the batch process with each finished trial's record.
Finished = Callable[[dict], None]


def run_one(runner: TrialRunner, spec: TrialSpec) -> dict:
    """One trial's (or scene's) JSON record: the one place a runner's trial
    is run, in this process or in a worker."""
    return runner.run(spec).to_json()


def crash_record(scenario: Scenario, spec: TrialSpec, error: BaseException) -> dict:
    """The record of a trial whose worker died while running it (outcome ``error``)."""
    record = TrialRecord.of(spec, scenario.random_seed)
    record.first.judged("error", f"the worker running it died: {type(error).__name__}: {error}")
    return record.to_json()


def run_pending(
    scenario: Scenario,
    pending: Iterable[TrialSpec],
    overlay_dir: Path | None,
    finished: Finished,
    *,
    workers: int = 1,
    scheduler: str | object | None = None,
    runner: TrialRunner | None = None,
) -> None:
    """Runs ``pending`` on Dask (``scheduler``: an address or a
    ``dask.distributed.Client``), else on ``workers`` processes when more
    than one, else here with ``runner`` (made when None)."""
    if scheduler is not None:
        run_on_dask(scenario, pending, overlay_dir, scheduler, finished)
    elif workers > 1:
        run_in_processes(scenario, pending, overlay_dir, workers, finished)
    else:
        run_in_this_process(scenario, pending, overlay_dir, runner, finished)


def run_in_this_process(scenario: Scenario, pending: Iterable[TrialSpec],
                        overlay_dir: Path | None, runner: TrialRunner | None,
                        finished: Finished) -> None:
    """Runs the trials one after another here; ``runner`` may carry a Meshcat."""
    made = runner is None  # a runner given is the caller's to close
    runner = runner or TrialRunner(scenario, overlay_dir=overlay_dir)
    try:
        for spec in pending:
            finished(run_one(runner, spec))
    finally:
        if made:
            runner.close()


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
        runner = TrialRunner(scenario, overlay_dir=Path(overlay_dir) if overlay_dir else None)
        # The runner's peers (Contact-GraspNet's worker process) live as long
        # as this worker and close when it exits.
        multiprocessing.util.Finalize(runner, runner.close, exitpriority=10)
        _RUNNERS[key] = runner
    return _RUNNERS[key]


class WorkersDoNotStart(ValueError):
    """Worker processes die as they start, before any trial: nothing about
    the trials, so none is recorded (they run on the next try)."""


def _started(pools: list[concurrent.futures.ProcessPoolExecutor]) -> None:
    """Waits until every pool's worker process has started, or raises
    :class:`WorkersDoNotStart`. A process that dies before its first task
    (a script calling :func:`~fgm_drake.systems.batch.run_batch` at its top
    level, which every spawned worker imports and runs again; a broken
    environment) would otherwise fail every trial in turn."""
    hellos = [pool.submit(os.getpid) for pool in pools]
    try:
        for hello in hellos:
            hello.result()
    except concurrent.futures.process.BrokenProcessPool:
        raise WorkersDoNotStart(
            "worker processes die as they start, before any trial, so none was run or "
            "recorded. Each worker imports the main script: a script calling run_batch "
            "with workers > 1 must do so under `if __name__ == \"__main__\":`. The "
            "worker's own error is printed above; workers=1 runs the batch in this "
            "process") from None


# Environment variables that set the worker's library threads (OpenCV's
# pool, Mesa's llvmpipe rasteriser); a value the user set stands.
THREAD_VARIABLES = ("OPENCV_FOR_THREADS_NUM", "LP_NUM_THREADS")


def threads_per_worker(workers: int) -> int:
    """The library threads each of ``workers`` worker processes may use: its
    share of this machine's cores (at least 1)."""
    return max(1, (os.cpu_count() or 1) // workers)


def _init_worker(parent_pid: int, threads: int | None = None) -> None:
    """Worker initializer. Ctrl-C in a terminal reaches every process of the
    group: the batch process alone handles it (and stops the workers), so a
    worker ignores SIGINT rather than print a traceback. On Linux the worker
    also ends when the batch process dies (even by SIGKILL), so a killed
    batch leaves no orphans computing.

    ``threads`` caps OpenCV's thread pool and Mesa's rendering threads (see
    THREAD_VARIABLES) before anything renders: each library would otherwise
    start a thread per core in every worker, and the workers already share
    the cores (a 2-worker batch on 2 cores: 2.5 % faster, the same records)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if threads is not None:
        import cv2

        for name in THREAD_VARIABLES:
            os.environ.setdefault(name, str(threads))
        opencv = os.environ["OPENCV_FOR_THREADS_NUM"]
        cv2.setNumThreads(int(opencv) if opencv.isdigit() else threads)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:  # it died while this worker was starting
        os._exit(1)


def run_remote_trial(scenario_yaml: str, spec: TrialSpec, overlay_dir: str | None) -> dict:
    """Runs one trial in a worker; the scenario travels as YAML text."""
    return run_one(_runner_for(scenario_yaml, overlay_dir), spec)


# --- Worker processes on this machine ----------------------------------------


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


def run_in_processes(scenario: Scenario, pending: Iterable[TrialSpec],
                     overlay_dir: Path | None, workers: int, finished: Finished) -> None:
    """Runs the trials on ``workers`` fresh worker processes of this machine."""
    scenario_yaml = yaml_dump_typed(scenario)
    overlay = str(overlay_dir) if overlay_dir else None
    queues = WorkerQueues(list(pending), workers)
    if workers > 1:
        # The planner's compiled kernels, into numba's cache once here: from a
        # cold cache every worker would otherwise compile them all at once.
        compile_kernels.ready()
    # Fresh interpreters (spawn): pydrake must not be forked mid-flight.
    context = multiprocessing.get_context("spawn")
    others = set(multiprocessing.active_children())

    threads = threads_per_worker(workers)

    def new_pool():
        # One process per pool, so each worker runs the trials dealt to it.
        return concurrent.futures.ProcessPoolExecutor(
            1, mp_context=context, initializer=_init_worker,
            initargs=(os.getpid(), threads))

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
        if len(queues):
            _started(pools)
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
                    finished(crash_record(scenario, futures.pop(mine[0])[1], error))
                    for other in reversed(mine[1:]):
                        queues.give_back(worker, futures.pop(other)[1])
                    pools[worker].shutdown(wait=False, cancel_futures=True)
                    pools[worker] = new_pool()
                    _started([pools[worker]])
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


# --- A Dask cluster ----------------------------------------------------------


def run_on_dask(scenario: Scenario, pending: Iterable[TrialSpec], overlay_dir: Path | None,
                scheduler: str | object, finished: Finished) -> None:
    """Runs the trials on a Dask cluster: ``scheduler`` is its address or a
    ``dask.distributed.Client`` (left open)."""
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
                finished(crash_record(scenario, spec, error))
    except BaseException:
        # Ctrl-C: the cluster must not go on computing trials nobody collects.
        client.cancel(list(futures), force=True)
        raise
    finally:
        if client is not scheduler:
            client.close()
