"""Table 2, the calibration scenarios and clutter: the stored batches of ``fgm-drake trials``.

Runs ``fgm-drake trials --name NAME --workers W`` for each scenario named
(default: all of those below) with the planners its stored records hold,
into a fresh working folder (``--work``, default ``trials_output/batches``),
then copies what the results folder keeps into
``benchmarks/results/NAME/``: ``trials.jsonl`` (every trial's record),
``summary.md`` (with this script's header: machine, versions, date, command,
before the command's own summary), ``summary.csv`` and the two plots where
the batch made them. The overlays, replays and report page stay in the
working folder.

=====================================  =========================================
scenario                               planners
=====================================  =========================================
table2                                 fgm, single_gaussian, exhaustive
table2_no_background                   fgm (segmented without the background pair)
table2_calibration_error               fgm, single_gaussian (``--baseline``)
table2_calibration_error_table_plane   fgm, single_gaussian
table2_calibration_error_corrected     fgm, single_gaussian
clutter                                fgm (25 scenes of 4 objects into the bin)
pile                                   fgm (20 piles of 10 objects dropped into a heap)
=====================================  =========================================

Each is 110 trials per planner (clutter: 25 scenes of up to 8 picks); on 2
workers of a 2-core machine a few minutes per planner, the exhaustive
planner's several times that, clutter tens of minutes. Usage::

    python benchmarks/batches.py [--names table2 clutter] [--workers 2]

Writes ``results/<scenario>/`` for each scenario named.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import RESULTS, header, keep_batch_files  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

PLANNERS = {
    "table2": ["fgm", "single_gaussian", "exhaustive"],
    "table2_no_background": ["fgm"],
    "table2_calibration_error": ["fgm", "single_gaussian"],
    "table2_calibration_error_table_plane": ["fgm", "single_gaussian"],
    "table2_calibration_error_corrected": ["fgm", "single_gaussian"],
    "clutter": ["fgm"],
    "pile": ["fgm"],
}
KEPT = ("trials.jsonl", "summary.md", "summary.csv", "success_per_object.png",
        "planning_time_per_object.png")


def run(name: str, workers: int, work: Path) -> Path:
    """One scenario's batch in a fresh ``work / name``; its kept files copied
    into ``RESULTS / name``, which is returned."""
    output = work / name
    if output.exists():
        shutil.rmtree(output)
    command = [str(Path(sys.executable).with_name("fgm-drake")), "trials", "--name", name,
               "--planners", *PLANNERS[name], "--workers", str(workers),
               "--output", str(output), "--no-progress"]
    done = subprocess.run(command, cwd=ROOT, check=False)
    if done.returncode not in (0, 1):  # 1: some trial ended in error; all written
        raise SystemExit(f"{' '.join(command)} exited {done.returncode}")
    target = RESULTS / name
    keep_batch_files(output, target, KEPT)
    summary = target / "summary.md"
    summary.write_text(header(f"Batch: scenario {name}") + (
        f"- `fgm-drake trials --name {name} --planners {' '.join(PLANNERS[name])} "
        f"--workers {workers}`; overlays and the report page in {output}\n\n")
        + summary.read_text())
    return target


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Writes benchmarks/results/<scenario>/ (trials.jsonl, summary.md, summary.csv, "
               "plots) for each scenario named.")
    parser.add_argument("--names", nargs="+", default=list(PLANNERS), choices=list(PLANNERS),
                        help="scenarios of scenarios/paper.yaml to run (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--work", type=Path, default=ROOT / "trials_output" / "batches",
                        help="working folder of the batches (made fresh per scenario)")
    args = parser.parse_args()
    for name in args.names:
        print(f"saved {run(name, args.workers, args.work)}")


if __name__ == "__main__":
    main()
