"""A whole batch, timed: ``fgm-drake trials`` on W workers, start-up included,
and its outcomes compared trial by trial with a stored batch.

Runs ``fgm-drake trials SCENARIO --name NAME --workers W --output DIR`` as a
child process (DIR is made fresh), times it from start to exit, and reports
the CPU time the batch and its workers used, the machine's load average
before and after (other jobs share the cores), the median wall time per
trial inside the workers, and every trial whose outcome differs from the
stored records (``--reference``, by default the fgm records of
``benchmarks/results/table2/trials.jsonl``; the ids match). Usage::

    python benchmarks/trial_batch.py [--name table2] [--workers 2] [--output DIR]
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
from _report import header, markdown_table, save  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _records(path: Path, planner: str = "fgm") -> dict[str, dict]:
    records = (json.loads(line) for line in path.read_text().splitlines() if line.strip())
    return {r["id"]: r for r in records if r["planner"] == planner}


def _load() -> str:
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, help="batch folder (default: a temporary one)")
    parser.add_argument("--reference", type=Path,
                        default=ROOT / "benchmarks" / "results" / "table2" / "trials.jsonl")
    args = parser.parse_args()
    output = args.output or Path(tempfile.mkdtemp(prefix="fgm_batch_"))
    shutil.rmtree(output, ignore_errors=True)
    command = [str(Path(sys.executable).with_name("fgm-drake")), "trials", str(args.scenario),
               "--name", args.name, "--workers", str(args.workers), "--output", str(output),
               "--no-progress"]
    load_before = _load()
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    load_after = _load()

    new = _records(output / "trials.jsonl")
    old = _records(args.reference)
    changed = [[i, old[i]["outcome"], new[i]["outcome"], new[i].get("reason", "")]
               for i in sorted(new) if i in old and old[i]["outcome"] != new[i]["outcome"]]
    missing = sorted(set(old) - set(new))
    trial_wall = statistics.median(r["wall_time_s"] for r in new.values())
    text = header(f"A timed batch ({args.name}, {args.workers} workers)") + (
        f"- `{' '.join(['fgm-drake', *command[1:]])}`\n"
        f"- load average (1 / 5 / 15 min) before {load_before}, after {load_after}, on "
        f"{os.cpu_count()} cores\n\n"
        f"{len(new)} trials in **{wall:.1f} s** from start to exit (start-up, every trial, "
        f"summary, plots and report page); CPU {usage.ru_utime + usage.ru_stime:.1f} s in all "
        f"({(usage.ru_utime + usage.ru_stime) / len(new):.2f} s per trial); median wall time "
        f"per trial inside a worker {trial_wall:.2f} s.\n\n"
        f"Outcomes against {args.reference.relative_to(ROOT)}: {len(new) - len(changed)} of "
        f"{len(new)} the same"
        + (f", {len(missing)} stored trials not run" if missing else "") + ".\n"
    )
    if changed:
        text += "\n" + markdown_table(["trial", "stored", "now", "reason now"], changed)
    print(text)
    stem = "" if args.scenario.name == "paper.yaml" else f"{args.scenario.stem}_"
    print(f"saved {save(f'trial_batch_{stem}{args.name}.md', text)}")


if __name__ == "__main__":
    main()
