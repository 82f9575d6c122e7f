"""Planners side by side on the same trials, from one batch's records (for ``peers.py``).

:func:`records_report` gives, per planner, success %, outcome counts and the
median planning time; success per object (optional); the trials one planner
won and ``fgm`` lost, and the reverse; every planner's failures grouped by
outcome with their reasons; the spread of the closing direction; and where a
planner's missed grasps closed (optional, sets the trials up again).
"""

from __future__ import annotations

import sys
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, markdown_table  # noqa: E402

from fgm_drake.systems.batch_report import outcome_table, summarise, timing_table
from fgm_drake.systems.results import RESULTS_NAME, load_results

# The planner the others are measured against.
OURS = "fgm"


def _ratio(ratio: float) -> str:
    """A time ratio as ``712x``, or ``0.46x`` under 10 (so faster is not "0x")."""
    return f"{ratio:.0f}x" if ratio >= 10 else f"{ratio:.2g}x"


def planner_table(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """One row per planner: success %, trials, the outcome counts, the
    median planning time [ms] and how many times ours that is."""
    outcome_columns, outcome_rows = outcome_table(records)
    timings = {row[0]: row[1] for row in timing_table(records)[1]}
    ours_ms = timings.get(OURS)
    rows = []
    for planner, *counts in outcome_rows:
        total = sum(counts)
        success = counts[outcome_columns.index("success") - 1]
        ms = timings[planner]
        rows.append([planner, f"{100.0 * success / total:.1f}", total, *counts,
                     f"{ms:.1f}" if ms != "-" else "-",
                     _ratio(ms / ours_ms) if ms != "-" and ours_ms not in (None, "-") else "-"])
    return (["planner", "success %", "trials", *outcome_columns[1:], "planning ms (median)",
             f"planning time / {OURS}'s"], rows)


def head_to_head(records: list[dict]) -> list[str]:
    """Per planner: the trials it won that ours lost, and the reverse."""
    by_trial = {(r["planner"], r["object"], r["trial"]): r for r in records}
    lines = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        if planner == OURS:
            continue
        won, lost = [], []
        for (name, obj, trial), record in by_trial.items():
            ours = by_trial.get((OURS, obj, trial))
            if name != planner or ours is None:
                continue
            if record["outcome"] == "success" and ours["outcome"] != "success":
                won.append(f"{obj}/{trial:03d} (ours: {ours['outcome']})")
            elif ours["outcome"] == "success" and record["outcome"] != "success":
                lost.append(record["outcome"])
        lost_by_outcome = ", ".join(f"{o} {n}" for o, n in Counter(lost).most_common())
        lines.append(f"- **{planner}** succeeded where {OURS} failed on {len(won)} trials"
                     f"{': ' + ', '.join(won) if won else ''}; failed where {OURS} succeeded "
                     f"on {len(lost)}{' (' + lost_by_outcome + ')' if lost else ''}.")
    return lines


def failures(records: list[dict], examples: int = 3) -> list[str]:
    """Per planner and failed outcome: how many, on which objects, and a
    few of the reasons recorded."""
    grouped: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for record in records:
        if record["outcome"] != "success":
            grouped[(record["planner"], record["outcome"])].append(record)
    lines = []
    for (planner, outcome), chosen in sorted(grouped.items(), key=lambda kv: (kv[0][0],
                                                                              -len(kv[1]))):
        objects = Counter(r["object"] for r in chosen)
        reasons = list(dict.fromkeys(_shortened(r.get("reason", "")) for r in chosen))
        reasons = reasons[:examples]
        lines.append(f"- {planner}, {outcome} ({len(chosen)}): "
                     + ", ".join(f"{o} {n}" for o, n in objects.most_common())
                     + "; e.g. " + " | ".join(f"\"{reason}\"" for reason in reasons))
    return lines


def _axial_spread_deg(angles_deg: list[float]) -> float:
    """The circular spread [deg] of line directions (angles mod 180): 0 when
    all alike, about 52 for directions drawn uniformly."""
    import numpy as np

    doubled = np.radians(np.asarray(angles_deg, float)) * 2
    length = float(np.hypot(np.mean(np.cos(doubled)), np.mean(np.sin(doubled))))
    return float(np.degrees(np.sqrt(-2 * np.log(max(length, 1e-12))))) / 2


def closing_yaw(records: list[dict]) -> tuple[list[str], list[list[object]]]:
    """Per planner: whether its closing direction turns with the object.
    The yaw of the line between the pads (G's y, mod 180) of every played
    grasp: its spread over all trials (the objects lie at any yaw), and the
    median over objects of the spread of that yaw less the object's."""
    import numpy as np
    from pydrake.math import RollPitchYaw, RotationMatrix

    rows = []
    for planner in dict.fromkeys(r["planner"] for r in records):
        yaws, relative = [], defaultdict(list)
        for record in records:
            if record["planner"] != planner or "X_WG" not in record:
                continue
            y_W = RotationMatrix(RollPitchYaw(np.radians(record["X_WG"]["rpy_deg"]))).col(1)
            yaw = float(np.degrees(np.arctan2(y_W[1], y_W[0]))) % 180
            yaws.append(yaw)
            relative[record["object"]].append((yaw - record["object_pose"]["rpy_deg"][2]) % 180)
        per_object = [_axial_spread_deg(v) for v in relative.values() if len(v) >= 3]
        rows.append([planner, len(yaws), f"{_axial_spread_deg(yaws):.1f}" if yaws else "-",
                     f"{np.median(per_object):.1f}" if per_object else "-"])
    return (["planner", "grasps played", "closing yaw spread, all trials (deg)",
             "spread of closing yaw less object yaw, median per object (deg)"], rows)


def closing_lines(records: list[dict], scenario_file: Path, name: str, planner: str,
                  count: int, heights_m: tuple[float, ...] = (0.002, 0.005, 0.010)) -> list[str]:
    """For the first ``count`` ``missed`` trials of ``planner``: the trial
    set up again (the same draws, settled) and how deep [mm] the line
    between the pads of its recorded target runs inside the object's true
    geometry at ``heights_m`` above the fingertips (< 0: how far above or
    beside it the line passes)."""
    import numpy as np
    from pydrake.math import RigidTransform, RollPitchYaw

    from fgm_drake.systems.grasp_planners import closing_line_depth_m
    from fgm_drake.systems.runner import TrialRunner
    from fgm_drake.systems.scenario import load_scenario
    from fgm_drake.systems.trial_records import TrialSpec
    from fgm_drake.systems.trials import setup_trial

    scenario = load_scenario(scenario_file, name)
    labels = scenario.object_labels()
    missed = [r for r in records if r["planner"] == planner and r["outcome"] == "missed"]
    lines = []
    with TrialRunner(scenario) as runner:
        for record in missed[:count]:
            spec = TrialSpec(record["object"], labels.index(record["object"]), record["trial"],
                             planner)
            setup = setup_trial(runner.station(spec), spec)
            X_WG = RigidTransform(RollPitchYaw(np.radians(record["X_WG"]["rpy_deg"])),
                                  record["X_WG"]["xyz"])
            depths = [closing_line_depth_m(setup.station, setup.context, X_WG,
                                           record["opening_m"], h) * 1e3 for h in heights_m]
            lines.append(f"- {record['id']}: " + ", ".join(
                f"{d:+.1f} mm at {h * 1e3:.0f} mm" for d, h in zip(depths, heights_m,
                                                                   strict=True)))
    return lines


def _shortened(reason: str, limit: int = 160) -> str:
    return reason if len(reason) <= limit else reason[:limit] + " ..."


def records_report(folder: Path, title: str, note: str = "", per_object: bool = False,
                   closing_lines_of: tuple[str, int] | None = None,
                   scenario_file: Path | None = None, name: str = "table2") -> str:
    """The report of the batch in ``folder`` (its ``trials.jsonl``), headed
    with :func:`_report.header`."""
    records = load_results(folder / RESULTS_NAME)
    if not records:
        raise SystemExit(f"no records in {folder / RESULTS_NAME}")
    text = header(title)
    if note:
        text += f"- {note}\n"
    text += f"- records: {folder / RESULTS_NAME} ({len(records)} trials)\n\n"
    text += markdown_table(*planner_table(records)) + "\n"
    if per_object:
        text += "\n## Success per object\n\n" + markdown_table(*summarise(records)) + "\n"
    text += f"\n## Against {OURS}, trial by trial\n\n" + "\n".join(head_to_head(records)) + "\n"
    text += "\n## Failures and their reasons\n\n" + "\n".join(failures(records)) + "\n"
    text += ("\n## Does the closing direction turn with the object?\n\n"
             "The yaw of the line between the pads (mod 180 deg) of each played grasp; "
             "uniformly spread directions give about 52 deg. A planner that reads the "
             "object's shape spreads widely over all trials (the objects lie at any yaw) "
             "and little against each object's own yaw.\n\n"
             + markdown_table(*closing_yaw(records)) + "\n")
    if closing_lines_of:
        planner, count = closing_lines_of
        text += (f"\n## Where {planner}'s missed grasps closed\n\n"
                 "How deep the line between the pads runs inside the object's true geometry "
                 "(`closing_line_depth_m`; negative: how far above or beside it the line "
                 "passes), at heights above the fingertips, on the trial set up again:\n\n"
                 + "\n".join(closing_lines(records, scenario_file, name, planner, count))
                 + "\n")
    return text
