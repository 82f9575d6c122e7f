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
(everything but the clocks).

``--variant LABEL:YAML`` runs the scenario with YAML's fields merged onto
it (nested fields keep the scenario's other values) as well, e.g.
``--variant 'kinematic:{control: {transfer: kinematic}}'``; the scenario as
named always runs first, as ``stored``. ``--rounds N`` runs every
allocator and variant N times, one after the other in turn, so that the
host's drift shows. Usage::

    python benchmarks/trial_batch.py [--name table2] [--workers 2] [--output DIR]
    python benchmarks/trial_batch.py --malloc system auto
    python benchmarks/trial_batch.py --rounds 2 \\
        --variant 'kinematic:{control: {transfer: kinematic}}'
"""

from __future__ import annotations

import argparse
import json
import os
import re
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
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed  # noqa: E402

from fgm_drake import allocator  # noqa: E402
from fgm_drake.systems.results import without_clocks  # noqa: E402
from fgm_drake.systems.scenario import Scenario, load_scenario  # noqa: E402

# The label of the scenario as its file names it (no variant merged on).
STORED = "stored"

ROOT = Path(__file__).resolve().parents[1]


def _records(path: Path, planner: str = "fgm") -> dict[str, dict]:
    records = (json.loads(line) for line in path.read_text().splitlines() if line.strip())
    return {r["id"]: r for r in records if r["planner"] == planner}



def _allocator(choice: str) -> str:
    """The library ``fgm-drake`` preloads for FGM_DRAKE_MALLOC=choice."""
    library = allocator.find_allocator({allocator.ENVIRONMENT_VARIABLE: choice})
    return "the C library's malloc" if library is None else str(library)


def _variant(text: str) -> tuple[str, str]:
    """``LABEL:YAML`` -> (label, YAML), for argparse."""
    label, sep, fields = text.partition(":")
    label = label.strip()
    # The label names the variant's folders and results file.
    if (not sep or not fields.strip() or label == STORED
            or not re.fullmatch(r"[A-Za-z0-9_-]+", label)):
        raise argparse.ArgumentTypeError(
            f"expected LABEL:YAML (a label of letters, digits, _ or -, other than {STORED!r}, "
            f"then the scenario fields to change), e.g. "
            f"'kinematic:{{control: {{transfer: kinematic}}}}'; got {text!r}")
    return label, fields


def _variant_file(args, label: str, fields: str, folder: Path) -> Path:
    """A scenario file (``folder/LABEL.yaml``) holding ``args.name`` with
    ``fields`` merged onto it; raises ValueError (naming the field) for a
    field the schema lacks or a bad value."""
    scenario = load_scenario(args.scenario, args.name)
    try:
        changed = yaml_load_typed(schema=Scenario, data=fields, defaults=scenario)
    except RuntimeError as error:
        raise ValueError(f"--variant {fields!r}: {error}") from None
    changed.validate()
    path = folder / f"{label}.yaml"
    folder.mkdir(parents=True, exist_ok=True)
    body = yaml_dump_typed(changed)
    path.write_text(f"{args.name}:\n" + "".join(f"  {line}\n" for line in body.splitlines()))
    return path


def _batch(args, choice: str, output: Path, scenario_file: Path | None = None) -> dict:
    """Runs the batch once with FGM_DRAKE_MALLOC=choice into ``output``,
    on ``scenario_file`` (default: the scenario as named)."""
    shutil.rmtree(output, ignore_errors=True)
    command = [str(Path(sys.executable).with_name("fgm-drake")), "trials",
               str(scenario_file or args.scenario), "--name", args.name,
               "--workers", str(args.workers), "--output", str(output), "--no-progress"]
    environ = allocator.child_environment(choice)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load_before = load_average()
    start = time.perf_counter()
    # A batch whose trials ended in `error` exits 1 after writing every
    # record: reported below; a command that ran no trial is a failure.
    returncode = subprocess.run(command, stdout=subprocess.DEVNULL, env=environ).returncode
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if not (output / "trials.jsonl").exists():
        raise SystemExit(f"`{' '.join(command)}` exited {returncode} and recorded no trial")
    records = _records(output / "trials.jsonl")
    return {
        "choice": choice, "command": command, "wall": wall, "records": records,
        "returncode": returncode,
        "cpu": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "load": (load_before, load_average()),
        "trial_wall": statistics.median(r["wall_time_s"] for r in records.values()),
    }


def _same_records(a: dict[str, dict], b: dict[str, dict]) -> int:
    return sum(without_clocks(a[i]) == without_clocks(b[i]) for i in a if i in b)


def _means(runs: list[dict]) -> str:
    """Each allocator and variant's mean over its rounds, against the first's."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for run in runs:
        groups.setdefault((run["variant"], run["choice"]), []).append(run)
    (first_variant, _), base = next(iter(groups.items()))
    base_wall = statistics.fmean(run["wall"] for run in base)
    base_trial = statistics.fmean(run["trial_wall"] for run in base)
    rows = []
    for (variant, choice), group in groups.items():
        wall = statistics.fmean(run["wall"] for run in group)
        trial = statistics.fmean(run["trial_wall"] for run in group)
        successes = sorted({sum(r["outcome"] == "success" for r in run["records"].values())
                            for run in group})
        rows.append([f"`{variant}`, {choice}", len(group), f"{wall:.1f}",
                     f"{base_wall / wall:.2f}", f"{trial:.2f}", f"{base_trial / trial:.2f}",
                     " / ".join(str(n) for n in successes)])
    return ("\n## Means over the rounds\n\n" + markdown_table(
        ["variant, allocator", "rounds", "batch s", f"speed-up on `{first_variant}`",
         "median s per trial", "speed-up per trial", "successes"], rows))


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
    parser.add_argument("--variant", type=_variant, action="append", default=[],
                        metavar="LABEL:YAML",
                        help="also run the scenario with these fields changed (repeatable)")
    parser.add_argument("--rounds", type=int, default=1,
                        help="run every allocator and variant this many times, in turn")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    for choice in args.malloc:
        try:
            _allocator(choice)
        except ValueError as error:
            parser.error(str(error))
    labels = [label for label, _ in args.variant]
    if len(set(labels)) != len(labels):
        parser.error(f"--variant labels must differ: {labels}")
    output = args.output or Path(tempfile.mkdtemp(prefix="fgm_batch_"))
    try:
        variants = [(STORED, None)] + [
            (label, _variant_file(args, label, fields, output / "scenarios"))
            for label, fields in args.variant]
    except ValueError as error:
        parser.error(str(error))
    single = len(args.malloc) == 1 and len(variants) == 1 and args.rounds == 1
    runs = []
    for round_index in range(args.rounds):
        for label, scenario_file in variants:
            for choice in args.malloc:
                folder = output if single else output / f"{label}_{choice}_{round_index + 1}"
                run = _batch(args, choice, folder, scenario_file)
                run["variant"] = label
                run["label"] = (f"{choice}" if not args.variant else
                                f"{label}, {choice}" if len(args.malloc) > 1 else label)
                if args.rounds > 1:
                    run["label"] += f" ({round_index + 1})"
                runs.append(run)

    old = _records(args.reference)
    text = header(f"A timed batch ({args.name}, {args.workers} workers)")
    for run in runs:
        new = run["records"]
        changed = [[i, old[i]["outcome"], new[i]["outcome"], new[i].get("reason", "")]
                   for i in sorted(new) if i in old and old[i]["outcome"] != new[i]["outcome"]]
        missing = sorted(set(old) - set(new))
        text += (
            f"\n## {run['label']}: FGM_DRAKE_MALLOC={run['choice']} "
            f"({_allocator(run['choice'])})\n\n"
            f"- `{' '.join(['fgm-drake', *run['command'][1:]])}`\n"
            f"- load average (1 / 5 / 15 min) before {run['load'][0]}, after {run['load'][1]}, "
            f"on {os.cpu_count()} cores\n\n"
            f"{len(new)} trials in **{run['wall']:.1f} s** from start to exit (start-up, every "
            f"trial, summary, plots and report page); CPU {run['cpu']:.1f} s in all "
            f"({run['cpu'] / len(new):.2f} s per trial); median wall time per trial inside a "
            f"worker {run['trial_wall']:.2f} s."
            + (f" The command exited {run['returncode']} (trials in `error`)."
               if run["returncode"] else "") + "\n\n"
            f"Outcomes against {args.reference.relative_to(ROOT)}: {len(new) - len(changed)} of "
            f"{len(new)} the same"
            + (f", {len(missing)} stored trials not run" if missing else "") + ".\n"
        )
        if changed:
            text += "\n" + markdown_table(["trial", "stored", "now", "reason now"], changed)
    if len(runs) > 1:
        first = runs[0]
        rows = [[f"`{run['label']}`", f"{run['wall']:.1f}", f"{first['wall'] / run['wall']:.2f}",
                 f"{run['cpu'] / len(run['records']):.2f}", f"{run['trial_wall']:.2f}",
                 f"{first['trial_wall'] / run['trial_wall']:.2f}",
                 f"{_same_records(first['records'], run['records'])} of {len(run['records'])}"]
                for run in runs]
        text += ("\n## Side by side (one after the other in this run)\n\n" + markdown_table(
            ["run", "batch s", f"speed-up on `{first['label']}`",
             "CPU s per trial", "median s per trial", "speed-up per trial",
             f"records as `{first['label']}`'s (but the clocks)"], rows))
        if args.variant or args.rounds > 1:
            text += _means(runs)
    print(text)
    stem = "" if args.scenario.name == "paper.yaml" else f"{args.scenario.stem}_"
    suffix = "" if args.malloc == ["auto"] else "_malloc_" + "_".join(
        Path(choice).name for choice in args.malloc)
    suffix += "".join(f"_{label}" for label in labels)
    print(f"saved {save(f'trial_batch_{stem}{args.name}{suffix}.md', text)}")


if __name__ == "__main__":
    main()
