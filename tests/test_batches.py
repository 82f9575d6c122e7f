"""Batches never collide, stop cleanly on Ctrl-C, tell the truth in their exit
status, and write a report page that a real browser draws."""

import json
import logging
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_environment import cli_environment

from fgm_drake.cli import main
from fgm_drake.report_page import write_report_page
from fgm_drake.systems.batch import (
    LOCK_NAME,
    BatchInUse,
    WorkerQueues,
    batch_lock,
    load_results,
)
from fgm_drake.systems.trial_records import TrialSpec

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"
BROWSER = next((b for b in ("chromium", "chromium-browser", "google-chrome")
                if shutil.which(b)), None)
needs_browser = pytest.mark.skipif(
    BROWSER is None, reason="no Chromium on this machine (.ci/run installs Debian's chromium)")


def _trials_command(output, *extra):
    return [sys.executable, "-m", "fgm_drake.cli", "trials", str(PAPER), "--name", "default",
            "--output", str(output), "--no-progress", *extra]


def _wait_for(condition, timeout_s=240.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return False


def _chromium(url, tmp_path, *, screenshot=None, window=(1200, 1400)):
    """Headless Chromium on a file:// page: the DOM after load, or a screenshot."""
    command = [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
               "--disable-background-networking", "--disable-component-update",
               "--disable-sync", f"--user-data-dir={tmp_path / 'chromium-profile'}",
               f"--window-size={window[0]},{window[1]}", "--virtual-time-budget=5000",
               *([f"--screenshot={screenshot}"] if screenshot else ["--dump-dom"]), url]
    result = subprocess.run(command, check=True, capture_output=True, text=True, timeout=120)
    if screenshot is None:
        return result.stdout
    image = cv2.imread(str(screenshot))
    assert image is not None, "Chromium wrote no screenshot"
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _pixels_near(image, rgb, tolerance=12):
    return int(np.all(np.abs(image.astype(int) - rgb) <= tolerance, axis=2).sum())


# --- The lock -----------------------------------------------------------------


def _write_lock(folder, **owner):
    folder.mkdir(parents=True, exist_ok=True)
    holder = {"pid": os.getpid(), "host": socket.gethostname(), "started": "earlier"}
    holder.update(owner)
    (folder / LOCK_NAME).write_text(json.dumps(holder))


def test_a_live_batch_holds_its_folder_until_it_ends(tmp_path):
    with batch_lock(tmp_path) as lock:
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        with pytest.raises(BatchInUse, match=rf"{tmp_path} is in use by another batch \(pid "
                                             rf"{os.getpid()} on "):
            with batch_lock(tmp_path):
                pass
    assert not (tmp_path / LOCK_NAME).exists()
    with pytest.raises(RuntimeError), batch_lock(tmp_path):
        raise RuntimeError("a batch that fails")
    assert not (tmp_path / LOCK_NAME).exists(), "an error left the lock behind"


def test_stale_locks_are_taken_over(tmp_path, caplog):
    finished = subprocess.run(["true"], check=True)
    dead = subprocess.Popen(["true"])
    dead.wait()
    assert finished.returncode == 0
    cases = {"dead pid": {"pid": dead.pid},
             "pid reused by another process": {"start_ticks": "1"}}
    for name, owner in cases.items():
        _write_lock(tmp_path, **owner)
        with caplog.at_level(logging.WARNING), batch_lock(tmp_path) as lock:
            assert json.loads(lock.read_text())["pid"] == os.getpid(), name
        assert "stale lock" in caplog.text, name
        caplog.clear()
    # Garbage: being written when it is young, stale when it is old.
    (tmp_path / LOCK_NAME).write_text("")
    with pytest.raises(BatchInUse):
        with batch_lock(tmp_path):
            pass
    old = time.time() - 60
    os.utime(tmp_path / LOCK_NAME, (old, old))
    with batch_lock(tmp_path):
        pass


def test_a_lock_from_another_host_is_respected(tmp_path):
    _write_lock(tmp_path, host="elsewhere")
    with pytest.raises(BatchInUse, match=f"on elsewhere.*delete {tmp_path / LOCK_NAME}"):
        with batch_lock(tmp_path):
            pass


# --- Whole batches --------------------------------------------------------------


@pytest.mark.browser
@needs_browser
def test_a_second_batch_on_the_same_folder_refuses_and_the_report_page_draws(
        tmp_path, capsys):
    output = tmp_path / "batch"
    first = subprocess.Popen(_trials_command(output, "--objects", "glue", "--trials", "1",
                                             "--html"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=cli_environment())
    assert _wait_for(lambda: (output / LOCK_NAME).exists()), "the first batch took no lock"
    start = time.perf_counter()
    code = main(["trials", str(PAPER), "--name", "default", "--output", str(output),
                 "--objects", "glue", "--trials", "1", "--no-progress"])
    refused_in = time.perf_counter() - start
    err = capsys.readouterr().err
    assert code == 2
    assert f"{output} is in use by another batch (pid {first.pid} on" in err
    assert "give another --output" in err
    assert refused_in < 10.0
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    records = load_results(output / "trials.jsonl")
    assert [r["id"] for r in records] == ["fgm/glue/000"], "the refused batch ran trials"
    assert not (output / LOCK_NAME).exists(), "the lock outlived the batch"
    assert f"report page: {output / 'index.html'}" in out

    page = (output / "index.html").read_text()
    stem = "fgm_glue_000"
    assert f'href="replays/{stem}.html"' in page
    assert (output / "replays" / f"{stem}.html").is_file()
    assert f'src="overlays/{stem}.png"' in page
    dom = _chromium((output / "index.html").as_uri(), tmp_path)
    assert dom.count("<table>") == 3 and "<td>glue</td>" in dom
    image = _chromium((output / "index.html").as_uri(), tmp_path,
                      screenshot=tmp_path / "page.png")
    # Drawn: the tables' header cells, the green frame of the successful
    # trial, and the picture inside it (the overlay's yellow jaws).
    assert _pixels_near(image, (223, 230, 240), 3) > 2000, "no table drawn"
    assert _pixels_near(image, (44, 160, 44), 10) > 4 * 200, "no trial frame drawn"
    jaws = (image[..., 0] > 200) & (image[..., 1] > 200) & (image[..., 2] < 90)
    assert jaws.sum() > 20, "the trial pictures are not drawn"


def test_ctrl_c_saves_the_finished_trials_stops_the_workers_and_says_how_to_resume(tmp_path):
    output = tmp_path / "batch"
    # 8 trials, so that on a loaded machine the batch cannot finish all of
    # them between its first record and the signal (with 4 it once did).
    # A terminal's batch takes Ctrl-C, even where this test runs with SIGINT
    # ignored (a shell's background job, whose children inherit that).
    process = subprocess.Popen(
        _trials_command(output, "--name", "table2", "--objects", "glue", "mouse", "--trials", "4",
                        "--workers", "2"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        env=cli_environment(), preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    results = output / "trials.jsonl"
    assert _wait_for(lambda: results.exists() and results.read_text().count("\n") >= 1)
    listing = subprocess.run(["pgrep", "-P", str(process.pid), "-f", "spawn_main"],
                             capture_output=True, text=True).stdout
    workers = [int(pid) for pid in listing.split()]
    assert workers, "the batch started no workers"
    # As a terminal's Ctrl-C does: SIGINT to the whole process group.
    os.killpg(process.pid, signal.SIGINT)
    out, err = process.communicate(timeout=60)
    # What the batch did instead, should it not stop.
    assert process.returncode == 130, (
        f"exit {process.returncode} with {len(load_results(results))} records; "
        f"stderr: {err!r}; stdout ends: {out[-400:]!r}")
    match = re.search(r"interrupted: (\d+) trials? saved in (\S+); run the same command again "
                      r"to resume", err)
    assert match, err
    saved = load_results(results)
    assert int(match.group(1)) == len(saved) and 1 <= len(saved) < 8
    assert match.group(2) == str(output)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert not (output / LOCK_NAME).exists()

    def running(pid):
        status = Path(f"/proc/{pid}/status")
        return status.exists() and "zombie" not in status.read_text().lower()

    assert _wait_for(lambda: not any(running(pid) for pid in workers), 10.0), \
        "workers outlived the interrupted batch"


@pytest.mark.parametrize("outcome, reason", [
    ("error", "the worker running it died: BrokenProcessPool"),
    ("physics_error", "the simulation blew up during the hold at t = 9.120 s: non-finite "
     "state of glue::glue"),
])
def test_a_batch_with_a_trial_in_error_exits_1_after_writing_everything(
        tmp_path, capsys, outcome, reason):
    # A trial whose worker died, or whose simulation blew up, as the batch
    # records it; the rest of the batch (nothing here) runs, then the
    # command says so and exits 1.
    tmp_path.joinpath("trials.jsonl").write_text(json.dumps(
        {"id": "fgm/glue/000", "object": "glue", "trial": 0, "planner": "fgm",
         "outcome": outcome, "reason": reason}) + "\n")
    code = main(["trials", str(PAPER), "--name", "default", "--objects", "glue", "--trials",
                 "1", "--output", str(tmp_path), "--no-progress"])
    captured = capsys.readouterr()
    assert code == 1
    assert "1 of 1 trial ended in error or physics_error (fgm/glue/000)" in captured.err
    assert "ran 0 trials, skipped 1" in captured.out
    summary = (tmp_path / "summary.md").read_text()
    assert f"fgm/glue/000`: {outcome}: {reason}" in summary
    assert f"| {outcome} |" in summary  # a column of the outcome table
    page = (tmp_path / "index.html").read_text()
    assert f'class="trial outcome-{outcome}"' in page and "no picture" in page
    # Titled by the scenario, not by the folder (tmp_path's name); one trial, not "1 trials".
    assert "<title>Grasp trials: default</title>" in page
    assert "<h1>Grasp trials: default &middot; 1 trial</h1>" in page


def test_the_report_page_links_each_trial_to_what_it_has(tmp_path):
    (tmp_path / "overlays").mkdir()
    (tmp_path / "replays").mkdir()
    cv2.imwrite(str(tmp_path / "overlays" / "fgm_tape_000.png"), np.zeros((48, 64, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "overlays" / "fgm_tape_001.png"), np.zeros((48, 64, 3), np.uint8))
    (tmp_path / "replays" / "fgm_tape_001.html").write_text("<html></html>")
    records = [{"id": "fgm/tape/001", "outcome": "collision", "reason": "finger <touched> tape"},
               {"id": "fgm/tape/000", "outcome": "success", "reason": "lifted"},
               {"id": "fgm/tape/002", "outcome": "error", "reason": "boom"}]
    page = write_report_page(tmp_path, records, title="t", tables=[("T", ["a"], [[1.23456]])],
                             plots=[]).read_text()
    cards = re.findall(r'<(a|div) class="trial outcome-(\w+)"( href="([^"]+)")?', page)
    assert cards == [("a", "success", ' href="overlays/fgm_tape_000.png"',
                      "overlays/fgm_tape_000.png"),
                     ("a", "collision", ' href="replays/fgm_tape_001.html"',
                      "replays/fgm_tape_001.html"),
                     ("div", "error", "", "")]
    assert "finger &lt;touched&gt; tape" in page and "<td>1.23</td>" in page
    assert "<script" not in page


def test_an_interrupted_dask_batch_cancels_its_tasks(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    from fgm_drake.systems.batch import run_batch
    from fgm_drake.systems.scenario import load_scenario, with_changes

    small = with_changes(load_scenario(PAPER, "default"), objects=["glue"], trials_per_object=3)

    def interrupt(record):
        raise KeyboardInterrupt  # what Ctrl-C raises in the batch's main thread

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            with pytest.raises(KeyboardInterrupt):
                run_batch(small, tmp_path, scheduler=client, progress=False,
                          on_record=interrupt, overlays=False)
            # Cancelled, the next trial goes at once; left alone it would
            # run its 2-3 s (and the third after it).
            assert _wait_for(lambda: not client.run_on_scheduler(
                lambda dask_scheduler: len(dask_scheduler.tasks)), 2.0), \
                "the cluster still holds the batch's trials"
    assert len(load_results(tmp_path / "trials.jsonl")) == 1
    assert not (tmp_path / LOCK_NAME).exists()


_WORKER_THREADS = """
import os, cv2
from fgm_drake.systems.executors import _init_worker
_init_worker(os.getppid(), {threads})
print(cv2.getNumThreads(), os.environ["LP_NUM_THREADS"], os.environ["OPENCV_FOR_THREADS_NUM"])
"""


@pytest.mark.parametrize("user", [None, "3"])
def test_a_worker_caps_its_library_threads_at_its_share_unless_the_user_set_them(user):
    from fgm_drake.systems.executors import THREAD_VARIABLES, threads_per_worker

    assert threads_per_worker(1) == (os.cpu_count() or 1)
    assert threads_per_worker(4 * (os.cpu_count() or 1)) == 1
    environment = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    if user is not None:
        environment.update(dict.fromkeys(THREAD_VARIABLES, user))
    done = subprocess.run([sys.executable, "-c", _WORKER_THREADS.format(threads=1)],
                          env=environment, capture_output=True, text=True, check=True)
    expected = user or "1"
    assert done.stdout.split() == [expected, expected, expected]


def test_workers_get_contiguous_shares_and_take_from_others_when_done():
    specs = [TrialSpec(name, index, trial)
             for index, name in enumerate(["a", "b", "c", "d", "e"]) for trial in range(4)]
    queues = WorkerQueues(specs, 2)
    assert len(queues) == 20
    taken = {0: [], 1: []}
    # Worker 1 is three times as fast as worker 0.
    while True:
        got = [queues.take(1) for _ in range(3)] + [queues.take(0)]
        for worker, spec in zip([1, 1, 1, 0], got, strict=True):
            if spec is not None:
                taken[worker].append(spec)
        if all(spec is None for spec in got):
            break
    ids = [s.id for s in taken[0] + taken[1]]
    assert sorted(ids) == sorted(s.id for s in specs), "every trial once"
    # Each worker's own share comes first, in order: worker 0 starts at the
    # front, worker 1 at the middle.
    assert taken[0][0] == specs[0] and taken[1][0] == specs[10]
    # Worker 1 ran out and took from the back of worker 0's share.
    assert taken[1][-1].object in {"b", "c"} and len(taken[1]) > 10
    # Few objects per worker: no object but the one cut by the split on both.
    objects = [{s.object for s in taken[w]} for w in (0, 1)]
    assert len(objects[0] & objects[1]) <= 2
    queues.give_back(0, specs[0])
    assert len(queues) == 1 and queues.take(1) == specs[0]


@pytest.mark.parametrize(("workers", "warmed"), [(1, False), (2, True)])
def test_the_batch_process_loads_the_kernels_before_it_spawns_workers(monkeypatch, workers,
                                                                      warmed):
    # From a cold numba cache each worker would compile every kernel at once;
    # the batch process fills the cache first (a worker then only loads it).
    from fgm_drake import compile_kernels
    from fgm_drake.systems import executors
    from fgm_drake.systems.scenario import load_scenario

    calls = []
    monkeypatch.setattr(compile_kernels, "ready", lambda: calls.append(True))
    executors.run_in_processes(load_scenario(PAPER, "default"), [], None, workers,
                               lambda record: None)
    assert bool(calls) == warmed


def test_workers_that_die_as_they_start_stop_the_batch_and_record_nothing(tmp_path):
    # A script calling run_batch at its top level: every spawned worker
    # imports it and runs it again, and dies. Before, each of the batch's
    # trials became an "error" record, which a rerun then skipped.
    script = tmp_path / "unguarded.py"
    output = tmp_path / "out"
    script.write_text(
        "from pathlib import Path\n"
        "from fgm_drake.systems.batch import run_batch\n"
        "from fgm_drake.systems.scenario import load_scenario, with_changes\n"
        f"scenario = with_changes(load_scenario(Path({str(PAPER)!r}), 'default'),\n"
        "                        objects=['glue'], trials_per_object=2)\n"
        f"run_batch(scenario, Path({str(output)!r}), workers=2, progress=False)\n")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            timeout=300, cwd=tmp_path)
    assert result.returncode != 0
    assert "WorkersDoNotStart: worker processes die as they start, before any trial" in (
        result.stderr)
    assert 'under `if __name__ == "__main__":`' in result.stderr
    assert load_results(output / "trials.jsonl") == []
