"""What a batch reports: the tables, ``summary.md`` and ``summary.csv``, the
plots and the report page ``index.html``, all from the records.

:func:`write_report` writes them all into the results folder; the tables
(:func:`summarise` in the paper's Table 2 layout, :func:`outcome_table`,
:func:`timing_table`, :func:`attempts_table`) are ``(columns, rows)``.
"""

from __future__ import annotations

import csv
import statistics
from collections import Counter
from pathlib import Path

from fgm_drake.paper import PAPER_TABLE2
from fgm_drake.report import markdown_table
from fgm_drake.report_page import write_report_page
from fgm_drake.systems.clutter import (
    clearing_summary,
    clearing_table,
    is_pile_record,
    is_scene_record,
    per_pile_table,
    pick_outcome_table,
    pile_table,
)
from fgm_drake.systems.planner_names import PLANNERS
from fgm_drake.systems.trial_records import OUTCOMES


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
        paper = PAPER_TABLE2.get(name)
        row += [paper.paper_pct, paper.lenz_pct] if paper else ["-", "-"]
        rows.append(row)
    average: list[object] = ["average"]
    for planner in planners:
        chosen = [r for r in records if r["planner"] == planner]
        average.append(round(_rate(chosen), 2))
    average.append(len(records) // max(len(planners), 1))
    paper_objects = [o for o in objects if o in PAPER_TABLE2]
    if paper_objects:
        average += [round(statistics.mean(PAPER_TABLE2[o].paper_pct for o in paper_objects), 2),
                    round(statistics.mean(PAPER_TABLE2[o].lenz_pct for o in paper_objects), 2)]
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


def _write_csv(path: Path, columns: list[str], rows: list[list[object]]) -> None:
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        writer.writerows(rows)


def write_summary(records: list[dict], output: Path) -> tuple[Path, Path]:
    """Writes ``summary.md`` (every table and the failures) and ``summary.csv``
    (the Table 2 layout) into ``output``; returns their paths."""
    summary_md, summary_csv = output / "summary.md", output / "summary.csv"
    if not records:
        summary_md.write_text("# Grasp trials\n\nNo trials ran.\n")
        summary_csv.write_text("")
        return summary_md, summary_csv
    columns, rows = summarise(records)
    _write_csv(summary_csv, columns, rows)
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
    paper = [PAPER_TABLE2[o].paper_pct if o in PAPER_TABLE2 else np.nan for o in objects]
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


def write_report(records: list[dict], output: Path, *, name: str | None = None
                 ) -> tuple[Path, Path, list[Path], Path]:
    """Writes ``summary.md``, ``summary.csv``, the plots and the report page
    ``index.html`` into ``output``; returns their paths (summary.md,
    summary.csv, the plots, the page). The page's title names the scenario
    ``name`` (by default the folder)."""
    name = name or output.name
    if records and all(is_scene_record(r) for r in records):
        return _write_clearing_report(records, output, name)
    summary_md, summary_csv = write_summary(records, output)
    plots = write_plots(records, output)
    report = write_report_page(
        output, records, title=f"Grasp trials: {name}",
        tables=[("Success (Table 2 layout)", *summarise_or_empty(records)),
                ("Outcomes", *outcome_table(records)),
                ("Timing (medians)", *timing_table(records))],
        plots=plots)
    return summary_md, summary_csv, plots, report


def _write_clearing_report(records: list[dict], output: Path, name: str
                           ) -> tuple[Path, Path, list[Path], Path]:
    """The report of a clutter batch (scene records, systems/clutter.py);
    of piles, with their tables first."""
    summary_md, summary_csv = output / "summary.md", output / "summary.csv"
    summary_md.write_text(clearing_summary(records))
    columns, rows = clearing_table(records)
    _write_csv(summary_csv, columns, rows)
    piles = any(is_pile_record(r) for r in records)
    tables = [("Objects cleared", columns, rows), ("Picks by outcome",
                                                   *pick_outcome_table(records))]
    if piles:
        tables = [("Piles", *pile_table(records)), ("Each pile", *per_pile_table(records)),
                  *tables]
    report = write_report_page(
        output, records, title=f"Clearing {'a pile' if piles else 'a cluttered table'}: {name}",
        tables=tables, plots=[])
    return summary_md, summary_csv, [], report
