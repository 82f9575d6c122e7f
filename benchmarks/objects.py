"""Development sets of our own (boxes, concave objects): grasp trials per kind.

Generates the sets of ``benchmarks/object_sets.py`` (SDF around one mesh
each, as a user brings them), writes a scenario file per set that is the
``table2`` setup of ``scenarios/paper.yaml`` with these objects (loaded with
the scenario schema, only ``objects`` and ``trials_per_object`` replaced,
written out in full with Drake's ``yaml_dump_typed``), and runs it with
``fgm-drake trials <set>.yaml --name <set> --workers W --output DIR``.
Prints one markdown table per set: per object the trials, successes,
success rate and the count of every outcome of ``trial_records.OUTCOMES``,
and the total; then every failure with the record's reason.

Usage::

    python benchmarks/objects.py [--sets boxes concave] [--workers 1]
        [--trials-boxes 10] [--trials-concave 10] [--resume]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import RESULTS, header, load_average, markdown_table  # noqa: E402
from object_sets import SETS, default_out, generate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "results.md"
# The section of docs/results.md this script rewrites, between these lines.
BEGIN = "<!-- benchmarks/objects.py writes this section: begin -->"
END = "<!-- benchmarks/objects.py writes this section: end -->"
TITLES = {"boxes": "Boxes and cylinders", "concave": "Concave objects"}


def results_folder(set_name: str) -> Path:
    return RESULTS / f"objects_{set_name}"


def fgm_drake_command() -> str:
    """The ``fgm-drake`` of this interpreter's environment, else the one on PATH."""
    beside = Path(sys.executable).with_name("fgm-drake")
    found = str(beside) if beside.is_file() else shutil.which("fgm-drake")
    if not found:
        raise SystemExit("fgm-drake not found beside this Python or on PATH; install the "
                         "project (pip install -e .) into the environment that runs this")
    return found


def write_scenario(set_name: str, sdfs: list[Path], trials: int, scenario_file: Path,
                   name: str, target: Path) -> None:
    """Writes the scenario ``set_name`` into ``target``: scenario ``name``
    of ``scenario_file`` with the set's objects, ``trials`` per object."""
    from pydrake.common.yaml import yaml_dump_typed

    from fgm_drake.systems.scenario import ObjectModel, load_scenario, with_changes

    base = load_scenario(scenario_file, name)
    scenario = with_changes(base, objects=[ObjectModel(file=str(p), name=p.stem) for p in sdfs],
                            trials_per_object=trials)
    text = yaml_dump_typed(scenario, child_name=set_name)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(f"# {set_name}: the {name} setup of {scenario_file}, written by "
                      f"benchmarks/objects.py\n{text}")
    # What the command will load must be what was meant: the same scenario.
    again = yaml_dump_typed(load_scenario(target, set_name), child_name=set_name)
    if again != text:
        raise RuntimeError(f"{target} does not load back as the scenario written")


def run_set(set_name: str, trials: int, workers: int, output: Path, scenario_file: Path,
            name: str, object_dir: Path, resume: bool) -> tuple[list[dict], float]:
    """Runs the set's batch; returns its records and the wall time [s]."""
    sdfs = generate(set_name, object_dir)
    scenario = output / f"{set_name}.yaml"
    write_scenario(set_name, sdfs, trials, scenario_file, name, scenario)
    batch = output / set_name
    if batch.exists() and not resume:
        shutil.rmtree(batch)  # records of other objects or code would be skipped, not rerun
    command = [fgm_drake_command(), "trials", str(scenario), "--name", set_name,
               "--workers", str(workers), "--output", str(batch), "--no-progress"]
    print("$", " ".join(command), flush=True)
    start = time.perf_counter()
    status = subprocess.run(command).returncode
    wall = time.perf_counter() - start
    # 1: some trial ended in error or physics_error, which the table counts.
    if status not in (0, 1):
        raise SystemExit(f"fgm-drake trials ended with status {status} on {scenario}")
    return read_records(batch / "trials.jsonl"), wall


def read_records(path: Path) -> list[dict]:
    if not path.is_file():
        raise SystemExit(f"{path} does not exist: the batch wrote no records")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def outcome_table(set_name: str, records: list[dict]) -> str:
    """Per object (in the set's order) trials, successes, success % and
    outcome counts, then the total."""
    from fgm_drake.systems.trial_records import OUTCOMES

    by_object: dict[str, Counter] = {}
    for kind in SETS[set_name]:
        by_object[kind.name] = Counter()
    for record in records:
        by_object.setdefault(record["object"], Counter())[record["outcome"]] += 1
    rows = []
    total = Counter()
    for obj, counts in by_object.items():
        if not counts:
            continue
        total += counts
        rows.append(_row(obj, counts, OUTCOMES))
    rows.append(_row("**total**", total, OUTCOMES))
    return markdown_table(["object", "trials", "successes", "success %",
                           *(o for o in OUTCOMES if o != "success")], rows)


def _row(label: str, counts: Counter, outcomes: tuple[str, ...]) -> list:
    trials = sum(counts.values())
    return [label, trials, counts["success"],
            f"{100.0 * counts['success'] / trials:.1f}" if trials else "-",
            *(counts.get(o, 0) for o in outcomes if o != "success")]


# A failure's reason is cut here in the summary (a no_grasp's lists every
# rectangle judged); trials.jsonl keeps it whole.
REASON_CHARS = 300


def failures(records: list[dict]) -> str:
    """One line per failed trial: its id, outcome and reason (cut at
    ``REASON_CHARS``)."""
    lines = [f"- `{r['id']}` {r['outcome']}: {_one_line(r.get('reason') or '')}"
             for r in sorted(records, key=lambda r: r["id"]) if r["outcome"] != "success"]
    return "\n".join(lines) + "\n" if lines else "- none\n"


def _one_line(text: str) -> str:
    text = re.sub(r"\s+", " ", text).strip()
    return text if len(text) <= REASON_CHARS else text[:REASON_CHARS].rstrip() + " ..."


def kinds_table(set_name: str) -> str:
    rows = [[k.name, k.what, " x ".join(f"{100 * v:.3g}" for v in k.size_m), k.mass_kg,
             "STL, mm" if k.mesh == "stl_mm" else "OBJ, m",
             "declared" if k.inertia else "left out"] for k in SETS[set_name]]
    return markdown_table(["object", "what", "size x y z [cm]", "mass [kg]", "mesh",
                           "inertia"], rows)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"


def success_line(records: list[dict]) -> str:
    successes = sum(r["outcome"] == "success" for r in records)
    return f"{100.0 * successes / len(records):.1f} % ({successes}/{len(records)})"


def update_docs(docs: Path) -> None:
    """Rewrites the section between ``BEGIN`` and ``END`` of ``docs`` from
    the stored results of every set (appended at the end the first time)."""
    parts = [BEGIN, "## Development sets: boxes and concave objects", "",
             "Objects of our own, generated by `benchmarks/object_sets.py` as a user would "
             "bring them (an SDF around one mesh each: OBJ in metres or STL in millimetres, "
             "half without an inertia; the concave ones one non-convex surface each, not "
             "decomposed), run on the `table2` setup by `benchmarks/objects.py`, which "
             "rewrites this section. Sizes and masses are in each summary.", ""]
    for set_name in SETS:
        stored = results_folder(set_name) / "trials.jsonl"
        if not stored.is_file():
            continue
        records = read_records(stored)
        parts += [f"### {TITLES[set_name]}: {success_line(records)}", "",
                  f"[objects_{set_name}/summary.md](../benchmarks/results/objects_{set_name}/"
                  "summary.md) (every failure with its reason)", "",
                  outcome_table(set_name, records).rstrip("\n"), ""]
    parts.append(END)
    section = "\n".join(parts) + "\n"
    text = docs.read_text()
    if BEGIN in text and END in text:
        before, rest = text.split(BEGIN, 1)
        after = rest.split(END, 1)[1]
        text = before + section + after.lstrip("\n")
    else:
        text = text.rstrip("\n") + "\n\n" + section
    docs.write_text(text)


WRITES = ("Writes benchmarks/results/objects_<set>/ (summary.md, trials.jsonl) and the "
          "section of docs/results.md between its markers; the batches stay under --output, "
          "the models under --objects.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=WRITES)
    parser.add_argument("--sets", nargs="+", choices=list(SETS), default=list(SETS))
    parser.add_argument("--trials-boxes", type=int, default=10, help="trials per box kind")
    parser.add_argument("--trials-concave", type=int, default=10,
                        help="trials per concave kind")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--objects", type=Path, default=default_out(),
                        help="where the models are generated")
    parser.add_argument("--output", type=Path, default=ROOT / "trials_output" / "objects")
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.yaml")
    parser.add_argument("--name", default="table2", help="the scenario whose setup is used")
    parser.add_argument("--resume", action="store_true",
                        help="keep the records already under --output (default: run afresh)")
    parser.add_argument("--commit", default=None,
                        help="the code's commit, for the summary (default: git's HEAD here)")
    parser.add_argument("--docs", type=Path, default=DOCS)
    args = parser.parse_args()
    trials = {"boxes": args.trials_boxes, "concave": args.trials_concave}
    commit = args.commit or git_commit()
    for set_name in args.sets:
        load = load_average()
        records, wall = run_set(set_name, trials[set_name], args.workers, args.output,
                                args.scenario, args.name, args.objects, args.resume)
        table = outcome_table(set_name, records)
        print(f"\n{set_name}: {success_line(records)}, {wall:.0f} s\n\n{table}")
        text = (header(f"Development set `{set_name}`: {TITLES[set_name].lower()}")
                + f"- code: {commit}; setup: `{args.name}` of {args.scenario.name}, "
                  f"{trials[set_name]} trials per object, {args.workers} workers, "
                  f"wall time {wall:.0f} s (load average before: {load})\n\n"
                + f"Success: **{success_line(records)}**\n\n" + table
                + "\n## Failures\n\n" + failures(records)
                + "\n## The objects (benchmarks/object_sets.py)\n\n" + kinds_table(set_name))
        target = results_folder(set_name)
        if target.exists():
            shutil.rmtree(target)
        target.mkdir(parents=True)
        (target / "summary.md").write_text(text)
        shutil.copy2(args.output / set_name / "trials.jsonl", target / "trials.jsonl")
        print(f"saved {target}")
    update_docs(args.docs)
    print(f"updated {args.docs}")


if __name__ == "__main__":
    main()
