"""A whole batch, timed: ``fgm-drake trials`` on W workers, start-up included,
and its outcomes compared trial by trial with a stored batch.

Runs ``fgm-drake trials SCENARIO --name NAME --workers W --output DIR`` as a
child process (DIR is made fresh), times it from start to exit, and reports
the CPU time the batch and its workers used, the machine's load average
before and after (other jobs share the cores), the median wall time per
trial inside the workers, and every trial whose outcome differs from the
stored records (``--reference``, by default the fgm records of
``benchmarks/results/table2/trials.jsonl``; the ids match).

``--malloc`` names the memory allocator the command preloads
(``FGM_DRAKE_MALLOC``, :mod:`fgm_drake.allocator`; default ``auto``, as a
user's command runs); given two or more, the batch runs once with each, in
turn, and the table compares them side by side, with how many records agree
(everything but the clocks). Usage::

    python benchmarks/trial_batch.py [--name table2] [--workers 2] [--output DIR]
    python benchmarks/trial_batch.py --malloc system auto
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, load_average, markdown_table, save  # noqa: E402

from fgm_drake import allocator  # noqa: E402
from fgm_drake.systems.results import without_clocks  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _records(path: Path, planner: str = "fgm") -> dict[str, dict]:
    records = (json.loads(line) for line in path.read_text().splitlines() if line.strip())
    return {r["id"]: r for r in records if r["planner"] == planner}



def _allocator(choice: str) -> str:
    """The library ``fgm-drake`` preloads for FGM_DRAKE_MALLOC=choice."""
    library = allocator.find_allocator({allocator.ENVIRONMENT_VARIABLE: choice})
    return "the C library's malloc" if library is None else str(library)


def _batch(args, choice: str, output: Path) -> dict:
    """Runs the batch once with FGM_DRAKE_MALLOC=choice into ``output``."""
    shutil.rmtree(output, ignore_errors=True)
    command = [str(Path(sys.executable).with_name("fgm-drake")), "trials", str(args.scenario),
               "--name", args.name, "--workers", str(args.workers), "--output", str(output),
               "--no-progress"]
    environ = allocator.child_environment(choice)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load_before = load_average()
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=environ)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    records = _records(output / "trials.jsonl")
    return {
        "choice": choice, "command": command, "wall": wall, "records": records,
        "cpu": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "load": (load_before, load_average()),
        "trial_wall": statistics.median(r["wall_time_s"] for r in records.values()),
    }


def _same_records(a: dict[str, dict], b: dict[str, dict]) -> int:
    return sum(without_clocks(a[i]) == without_clocks(b[i]) for i in a if i in b)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, help="batch folder (default: a temporary one)")
    parser.add_argument("--reference", type=Path,
                        default=ROOT / "benchmarks" / "results" / "table2" / "trials.jsonl")
    parser.add_argument("--malloc", nargs="+", default=["auto"],
                        help="FGM_DRAKE_MALLOC for the command (auto, system, tcmalloc, "
                        "jemalloc or a library); two or more: one batch with each, compared")
    args = parser.parse_args()
    for choice in args.malloc:
        try:
            _allocator(choice)
        except ValueError as error:
            parser.error(str(error))
    output = args.output or Path(tempfile.mkdtemp(prefix="fgm_batch_"))
    runs = [_batch(args, choice, output if len(args.malloc) == 1 else output / choice)
            for choice in args.malloc]

    old = _records(args.reference)
    text = header(f"A timed batch ({args.name}, {args.workers} workers)")
    for run in runs:
        new = run["records"]
        changed = [[i, old[i]["outcome"], new[i]["outcome"], new[i].get("reason", "")]
                   for i in sorted(new) if i in old and old[i]["outcome"] != new[i]["outcome"]]
        missing = sorted(set(old) - set(new))
        text += (
            f"\n## FGM_DRAKE_MALLOC={run['choice']} ({_allocator(run['choice'])})\n\n"
            f"- `{' '.join(['fgm-drake', *run['command'][1:]])}`\n"
            f"- load average (1 / 5 / 15 min) before {run['load'][0]}, after {run['load'][1]}, "
            f"on {os.cpu_count()} cores\n\n"
            f"{len(new)} trials in **{run['wall']:.1f} s** from start to exit (start-up, every "
            f"trial, summary, plots and report page); CPU {run['cpu']:.1f} s in all "
            f"({run['cpu'] / len(new):.2f} s per trial); median wall time per trial inside a "
            f"worker {run['trial_wall']:.2f} s.\n\n"
            f"Outcomes against {args.reference.relative_to(ROOT)}: {len(new) - len(changed)} of "
            f"{len(new)} the same"
            + (f", {len(missing)} stored trials not run" if missing else "") + ".\n"
        )
        if changed:
            text += "\n" + markdown_table(["trial", "stored", "now", "reason now"], changed)
    if len(runs) > 1:
        first = runs[0]
        rows = [[f"`{run['choice']}`", f"{run['wall']:.1f}", f"{first['wall'] / run['wall']:.2f}",
                 f"{run['cpu'] / len(run['records']):.2f}", f"{run['trial_wall']:.2f}",
                 f"{first['trial_wall'] / run['trial_wall']:.2f}",
                 f"{_same_records(first['records'], run['records'])} of {len(run['records'])}"]
                for run in runs]
        text += ("\n## Side by side (one after the other in this run)\n\n" + markdown_table(
            ["FGM_DRAKE_MALLOC", "batch s", f"speed-up on `{first['choice']}`",
             "CPU s per trial", "median s per trial", "speed-up per trial",
             f"records as `{first['choice']}`'s (but the clocks)"], rows))
    print(text)
    stem = "" if args.scenario.name == "paper.yaml" else f"{args.scenario.stem}_"
    suffix = "" if args.malloc == ["auto"] else "_malloc_" + "_".join(
        Path(choice).name for choice in args.malloc)
    print(f"saved {save(f'trial_batch_{stem}{args.name}{suffix}.md', text)}")


if __name__ == "__main__":
    main()
