"""Trials of issue 10's reference commit and of today's code, side by side on this host.

Issue 10 measured its trials with the code of the reference plans' commit
(``tests/data/reference_plans.json``, the "before" of ``planner.py``) on
its own machine: 3.0 s per trial per worker, 110 ``table2`` trials in
165 s on 2 workers. This host runs at a different speed (by up to 1.5x
within minutes, and from day to day), so its absolute figures alone do
not say how far today's code is from the goal (1.0 s per trial, 110
trials in under 90 s). This script runs that commit's own ``fgm-drake
trials`` (its files read with ``git archive`` into a folder beside this
tree's temporary files; its ``fgm_drake``, ``systems``, ``models`` and
``scenarios`` imported from there, by a child process of this
interpreter, with this environment's Drake, numpy and OpenCV) and today's,
object by object in turn, on the same scenario name, and compares the
wall time per trial its records hold. Today's runs twice per object: with
glibc's malloc (``FGM_DRAKE_MALLOC=system``, as the reference ran) and as
users get it (``auto``: tcmalloc preloaded when installed).

The outcomes differ: the planner and the scenarios changed since (the
hidden space, the hold selection, round Gaussians). The ratio is the
speed of the trial pipeline on this host; divided into the issue's 3.0 s
it estimates today's trial on the issue's machine. The first trial of
each object (which builds and warms up its station) is left out of the
medians. Usage::

    python benchmarks/reference_trials.py [--name table2] [--trials 3] [--objects glue tape]
    python benchmarks/reference_trials.py --batch [--workers 2]

Writes ``results/reference_trials.md``.

``--batch`` times whole batches instead, as issue 10 measured its 165 s:
each path's ``fgm-drake trials --name NAME --workers W`` over all the
scenario's trials, start-up and report included, from start to exit;
today's (as users run it) before and after the reference's, so that the
host's drift shows and the ratio takes their mean. The ratio of the batch
times, divided into the issue's 165 s and 3.0 s per trial per worker (its
batch time x workers / trials), estimates today's on the issue's machine
like for like: both figures from 2-worker batches with their start-up.
Writes ``results/reference_batches.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _legacy import reference_commit  # noqa: E402
from _report import header, load_average, markdown_table, save  # noqa: E402

from fgm_drake.systems.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# Issue 10's figures for the reference commit on its machine.
ISSUE_S_PER_TRIAL = 3.0
ISSUE_BATCH_S = 165.0
GOAL_S_PER_TRIAL = 1.0
GOAL_BATCH_S = 90.0

# Makes the reference commit's files the ones imported, in the batch's
# process and in every worker it spawns (as sitecustomize.py on their
# PYTHONPATH): its fgm_drake first on the path, and its systems, models and
# scenarios for fgm_drake.<name> (the installed package maps those to this
# tree's folders).
_SITECUSTOMIZE = """
import importlib.abc, importlib.util, os, sys
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
class _Reference(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        parts = name.split(".")
        if len(parts) < 2 or parts[0] != "fgm_drake" or parts[1] not in (
                "systems", "models", "scenarios"):
            return None
        folder = root + "/" + "/".join(parts[1:])
        init = folder + "/__init__.py"
        if os.path.isdir(folder) and os.path.exists(init):
            return importlib.util.spec_from_file_location(
                name, init, submodule_search_locations=[folder])
        if os.path.exists(folder + ".py"):
            return importlib.util.spec_from_file_location(name, folder + ".py")
        return None
sys.meta_path.insert(0, _Reference())
"""


def reference_tree(commit: str) -> Path:
    """The commit's files in a folder of their own (made once per commit)."""
    folder = Path(tempfile.gettempdir()) / "fgm_drake_reference" / commit[:12]
    if not (folder / ".complete").exists():
        archive = subprocess.run(["git", "archive", "--format=tar", commit], cwd=ROOT,
                                 capture_output=True, check=True).stdout
        folder.mkdir(parents=True, exist_ok=True)
        with tarfile.open(fileobj=BytesIO(archive)) as tar:
            tar.extractall(folder, filter="data")
        (folder / ".complete").write_text(commit)
    (folder / "_boot").mkdir(exist_ok=True)
    (folder / "_boot" / "sitecustomize.py").write_text(_SITECUSTOMIZE)
    return folder


def _command(path: str, reference: Path) -> tuple[list[str], dict]:
    environment = dict(os.environ)
    if path == "reference":
        environment["PYTHONPATH"] = os.pathsep.join([str(reference / "_boot"), str(reference)])
        return ([sys.executable, "-m", "fgm_drake.cli", "trials",
                 str(reference / "scenarios" / "paper.yaml")], environment)
    environment["FGM_DRAKE_MALLOC"] = path.removeprefix("today_")
    return ([sys.executable, "-m", "fgm_drake.cli", "trials",
             str(ROOT / "scenarios" / "paper.yaml")], environment)


PATHS = ("reference", "today_system", "today_auto")


def _records(folder: Path) -> list[dict]:
    file = folder / "trials.jsonl"
    return [json.loads(line) for line in file.read_text().splitlines()] if file.exists() else []


def _run_trials(path: str, reference: Path, target: Path, *options: str) -> dict:
    """Runs one path's ``fgm-drake trials ... --output target`` with
    ``options``, timed from start to exit; its fgm records, the wall time
    [s] and the load average before and after. Exits on a failed command or
    a trial that raised."""
    command, environment = _command(path, reference)
    target.parent.mkdir(parents=True, exist_ok=True)
    load_before = load_average()
    started = time.perf_counter()
    done = subprocess.run([*command, *options, "--output", str(target), "--no-progress"],
                          cwd=target.parent, env=environment, capture_output=True, text=True)
    wall = time.perf_counter() - started
    records = [r for r in _records(target) if r["planner"] == "fgm"]
    errors = [r for r in records if r["outcome"] == "error"]
    if done.returncode not in (0, 1) or errors:  # 1: a trial raised, the batch ran
        first = f"; the first, {errors[0]['id']}: {errors[0]['reason']}" if errors else ""
        raise SystemExit(f"{path} failed (exit {done.returncode}, {len(errors)} of "
                         f"{len(records)} trials raised{first}):\n{done.stderr[-3000:]}")
    return {"path": path, "wall": wall, "records": records,
            "load": (load_before, load_average())}


def _timed_batch(path: str, reference: Path, name: str, workers: int, target: Path) -> dict:
    """One path's whole batch of scenario ``name`` on ``workers`` workers
    into ``target``, timed from start to exit."""
    run = _run_trials(path, reference, target, "--name", name, "--workers", str(workers))
    print(f"{path:13s} batch {run['wall']:6.1f} s, {len(run['records'])} trials", flush=True)
    return run


def batches(args, commit: str, reference: Path) -> None:
    """``--batch``: whole batches of each path, today's around the reference's."""
    out = Path(tempfile.mkdtemp(prefix="fgm_drake_reference_batches-"))
    runs = [_timed_batch(path, reference, args.name, args.workers, out / f"{index}_{path}")
            for index, path in enumerate(("today_auto", "reference", "today_auto"))]
    counts = {len(run["records"]) for run in runs}
    if len(counts) != 1:
        raise SystemExit(f"the batches ran different numbers of trials: {sorted(counts)}")
    trials = counts.pop()
    today_wall = statistics.mean(run["wall"] for run in runs if run["path"] == "today_auto")
    reference_wall = runs[1]["wall"]
    ratio = reference_wall / today_wall
    stored = {r["id"]: r["outcome"] for r in _records(ROOT / "benchmarks" / "results" / args.name)
              if r["planner"] == "fgm"}

    def as_stored(run) -> str:
        if run["path"] == "reference" or not stored:
            return ""
        same = sum(stored.get(r["id"]) == r["outcome"] for r in run["records"])
        return f"{same} of {len(run['records'])}"

    rows = [[f"{index + 1}: {run['path']}", run["wall"],
             run["wall"] * args.workers / trials,
             statistics.median(r["wall_time_s"] for r in run["records"]),
             sum(r["outcome"] == "success" for r in run["records"]), as_stored(run),
             f"{run['load'][0]} -> {run['load'][1]}"] for index, run in enumerate(runs)]
    table = markdown_table(
        ["run", "batch s (start to exit)", "s per trial per worker (batch x workers / trials)",
         "median trial s inside a worker", "successes",
         f"outcomes as stored (`results/{args.name}/trials.jsonl`)",
         "load average before -> after"], rows)
    there_batch = ISSUE_BATCH_S / ratio
    there_trial = ISSUE_S_PER_TRIAL / ratio
    in_worker = statistics.median(r["wall_time_s"] for run in runs if run["path"] == "today_auto"
                                  for r in run["records"])
    host = reference_wall / ISSUE_BATCH_S
    text = (
        header(f"Batches of the reference commit and of today's code ({args.name})")
        + f"- reference: commit {commit[:10]} (issue 10's code), its own `fgm-drake trials` "
        "run from `git archive` of it with this environment's packages (glibc's malloc); "
        "today: this tree's `fgm-drake trials` as users run it (tcmalloc preloaded when "
        "installed).\n"
        f"- each: `fgm-drake trials --name {args.name} --workers {args.workers}` over all "
        f"{trials} trials, timed from start to exit (start-up, validation and report "
        "included); today's before and after the reference's.\n\n"
        + table + "\n"
        f"The reference's batch takes {reference_wall:.0f} s here against issue 10's "
        f"{ISSUE_BATCH_S:.0f} s on its machine: this host is {host:.2f}x slower. Today's "
        f"batch (the mean of its two runs, {today_wall:.0f} s) is {ratio:.2f}x faster, "
        f"which puts it at about **{there_batch:.0f} s on the issue's machine** (goal "
        f"{GOAL_BATCH_S:.0f} s: {'met' if there_batch < GOAL_BATCH_S else 'missed'}) and "
        f"its trials at about **{there_trial:.2f} s per trial per worker** counted as the "
        f"issue counted its {ISSUE_S_PER_TRIAL:.1f} s (batch time x workers / trials; goal "
        f"{GOAL_S_PER_TRIAL:.1f} s: {'met' if there_trial <= GOAL_S_PER_TRIAL else 'missed'}); "
        f"the median trial inside a worker, {in_worker:.2f} s here, would be about "
        f"{in_worker / host:.2f} s there if it scaled alike (goal {GOAL_S_PER_TRIAL:.1f} s: "
        f"{'met' if in_worker / host <= GOAL_S_PER_TRIAL else 'missed'}). Estimates from "
        "one host's ratio, not measurements on that machine.\n")
    print(text)
    print(f"saved {save('reference_batches.md', text)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--name", default="table2", help="scenario name (in both commits)")
    parser.add_argument("--trials", type=int, default=3, help="trials per object and path")
    parser.add_argument("--objects", nargs="+", help="only these objects")
    parser.add_argument("--batch", action="store_true",
                        help="time each path's whole batch instead (results/reference_batches.md)")
    parser.add_argument("--workers", type=int, default=2, help="workers of --batch's batches")
    args = parser.parse_args()
    commit = reference_commit()
    reference = reference_tree(commit)
    if args.batch:
        return batches(args, commit, reference)
    objects = args.objects or load_scenario(ROOT / "scenarios" / "paper.yaml",
                                            args.name).objects
    out = Path(tempfile.mkdtemp(prefix="fgm_drake_reference_trials-"))
    load_before = load_average()
    per_object: dict[str, dict[str, list[dict]]] = {}
    for obj in objects:
        per_object[obj] = {}
        for path in PATHS:
            run = _run_trials(path, reference, out / path / obj, "--name", args.name,
                              "--objects", obj, "--trials", str(args.trials))
            records = sorted(run["records"], key=lambda r: r["trial"])
            per_object[obj][path] = records
            print(f"{obj:12s} {path:13s} {run['wall']:6.1f} s: "
                  + " ".join(f"{r['wall_time_s']:.2f}" for r in records), flush=True)
    load_after = load_average()

    def steady(records: list[dict]) -> list[float]:
        return [r["wall_time_s"] for r in records[1:]]

    rows, pooled = [], {path: [] for path in PATHS}
    for obj, paths in per_object.items():
        medians = {path: statistics.median(steady(paths[path])) for path in PATHS}
        for path in PATHS:
            pooled[path] += steady(paths[path])
        rows.append([obj, *(medians[p] for p in PATHS),
                     medians["reference"] / medians["today_system"],
                     medians["reference"] / medians["today_auto"],
                     *(" ".join(r["outcome"] or "error" for r in paths[p])
                       for p in ("reference", "today_auto")),
                     statistics.median(r["sim_time_s"] for r in paths["reference"]),
                     statistics.median(r["sim_time_s"] for r in paths["today_auto"])])
    overall = {path: statistics.median(pooled[path]) for path in PATHS}
    rows.append(["all", *(overall[p] for p in PATHS),
                 overall["reference"] / overall["today_system"],
                 overall["reference"] / overall["today_auto"], "", "", "", ""])
    table = markdown_table(
        ["object", "reference s/trial", "today (glibc) s/trial", "today (auto) s/trial",
         "reference / today (glibc)", "reference / today (auto)", "reference outcomes",
         "today outcomes", "reference simulated s", "today simulated s"], rows)
    speed_up = overall["reference"] / overall["today_auto"]
    there = ISSUE_S_PER_TRIAL / speed_up
    host = overall["reference"] / ISSUE_S_PER_TRIAL
    text = (
        header(f"Trials of the reference commit and of today's code ({args.name})")
        + f"- reference: commit {commit[:10]} (issue 10's code), its own `fgm-drake trials` "
        "and scenario file, run from `git archive` of it with this environment's "
        "packages; today: this tree's `fgm-drake trials`, with glibc's malloc "
        "(`FGM_DRAKE_MALLOC=system`) and as users get it (`auto`).\n"
        f"- {args.trials} trials per object and path, one process per object and path, "
        "the paths in turn object by object; medians of the wall time per trial in the "
        "records, each object's first trial (its station's build and warm-up) left out.\n"
        f"- load average (1 / 5 / 15 min) at the start {load_before}, at the end "
        f"{load_after} on {os.cpu_count()} cores.\n\n"
        + table + "\n"
        f"The reference's trials take {overall['reference']:.2f} s here against issue 10's "
        f"{ISSUE_S_PER_TRIAL:.1f} s on its machine (its batch's start-up included, so a "
        f"trial there took less): this host is at least {host:.2f}x slower. "
        f"Today's code is {speed_up:.2f}x faster than the reference here "
        f"({overall['reference'] / overall['today_system']:.2f}x with glibc's malloc), "
        f"which puts today's trial at about {there:.2f} s or less on the issue's machine (goal "
        f"{GOAL_S_PER_TRIAL:.1f} s: {'met' if there <= GOAL_S_PER_TRIAL else 'missed'}), "
        f"and its 110 trials at about {ISSUE_BATCH_S / speed_up:.0f} s if the batch's "
        f"start-up scaled alike (goal {GOAL_BATCH_S:.0f} s): an estimate, not a "
        "measurement on that machine.\n")
    print(text)
    print(f"saved {save('reference_trials.md', text)}")


if __name__ == "__main__":
    main()
