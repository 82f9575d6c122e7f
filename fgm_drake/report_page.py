"""The report page of a batch of grasp trials, ``DIR/index.html``.

One self-contained HTML file beside the batch's files: the summary tables,
the plots, and a grid with every trial's plan picture framed in the colour
of its outcome, each linking to the trial's Meshcat replay when there is one
(else to the full-size picture). Every link is relative and the page has no
script, so it opens from disk in any browser, with no server.
"""

from __future__ import annotations

import html
from collections import Counter
from pathlib import Path

PAGE_NAME = "index.html"
# Frame colour of each outcome (the matplotlib "tab" palette; error black).
OUTCOME_COLORS = {
    "success": "#2ca02c", "no_grasp": "#7f7f7f", "unreachable": "#9467bd",
    "collision": "#d62728", "missed": "#ff7f0e", "slipped": "#8c564b",
    "dropped": "#e377c2", "physics_error": "#17becf", "error": "#111111",
}
_OTHER_COLOR = "#bcbd22"
# Pictures further down the grid load only when scrolled to: a batch of a
# thousand trials still opens at once.
_EAGER_PICTURES = 48

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 16px 24px; color: #222; background: #fff; }
h1 { font-size: 22px; margin: 4px 0 12px; } h2 { font-size: 17px; margin: 18px 0 6px; }
table { border-collapse: collapse; margin: 4px 0 10px; font-size: 13px; }
th, td { border: 1px solid #b8bec8; padding: 3px 8px; text-align: right; }
th { background: #dfe6f0; } th:first-child, td:first-child { text-align: left; }
.tables { display: flex; flex-wrap: wrap; gap: 0 28px; align-items: flex-start; }
.plots img { height: 300px; width: auto; max-width: 48%; object-fit: contain;
  margin-right: 1%; border: 1px solid #ddd; }
.legend span { display: inline-block; margin-right: 14px; font-size: 13px; }
.legend i { display: inline-block; width: 12px; height: 12px; margin-right: 4px;
  vertical-align: -1px; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(210px, 1fr));
  gap: 10px; }
.trial { display: block; border: 6px solid; border-radius: 4px; padding: 0 0 3px;
  color: #222; text-decoration: none; font-size: 12px; background: #f7f7f7; }
.trial img { width: 100%; height: auto; display: block; }
.trial .missing { aspect-ratio: 4 / 3; display: flex; align-items: center;
  justify-content: center; color: #888; }
.trial b, .trial small { display: block; padding: 2px 5px 0; }
.trial small { color: #555; overflow: hidden; text-overflow: ellipsis; white-space: nowrap; }
"""


def trial_file_stem(trial_id: str) -> str:
    """The file name (no suffix) of a trial's picture and replay:
    ``fgm/tape/003`` -> ``fgm_tape_003``."""
    return trial_id.replace("/", "_")


def _table(columns: list[str], rows: list[list[object]]) -> str:
    def cell(value: object) -> str:
        if isinstance(value, float):
            value = f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"
        return html.escape(str(value))

    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>"
                   for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _trial_card(record: dict, output: Path, index: int) -> str:
    stem = trial_file_stem(record["id"])
    outcome = str(record.get("outcome", "?"))
    picture = output / "overlays" / f"{stem}.png"
    replay = output / "replays" / f"{stem}.html"
    href = (f"replays/{stem}.html" if replay.exists()
            else f"overlays/{stem}.png" if picture.exists() else None)
    loading = "eager" if index < _EAGER_PICTURES else "lazy"
    image = (f'<img src="overlays/{stem}.png" alt="{html.escape(record["id"])}" '
             f'width="640" height="480" loading="{loading}">'
             if picture.exists() else '<div class="missing">no picture</div>')
    reason = html.escape(str(record.get("reason", "")))
    label = (f"<b>{html.escape(record['id'])} &middot; {html.escape(outcome)}"
             f"{' &middot; replay' if replay.exists() else ''}</b><small>{reason}</small>")
    color = OUTCOME_COLORS.get(outcome, _OTHER_COLOR)
    tag = "a" if href else "div"
    link = f' href="{href}"' if href else ""
    return (f'<{tag} class="trial outcome-{html.escape(outcome)}"{link} title="{reason}" '
            f'style="border-color: {color}">{image}{label}</{tag}>')


def write_report_page(
    output: Path,
    records: list[dict],
    *,
    title: str,
    tables: list[tuple[str, list[str], list[list[object]]]],
    plots: list[Path],
) -> Path:
    """Writes ``output/index.html`` and returns its path.

    Parameters
    ----------
    output : the batch's folder; pictures are read from ``overlays/`` and
        replays from ``replays/`` in it, as ``<trial id with / as _>.png``
        and ``.html``.
    records : one dict per trial, with at least ``id`` and ``outcome``
        (``reason`` is shown when present).
    title : the page's heading.
    tables : ``(heading, columns, rows)`` of each summary table.
    plots : PNG files in ``output`` to show.
    """
    counts = Counter(str(r.get("outcome")) for r in records)
    legend = "".join(
        f'<span><i style="background: {OUTCOME_COLORS.get(o, _OTHER_COLOR)}"></i>'
        f"{html.escape(o)} {n}</span>" for o, n in counts.most_common())
    ordered = sorted(records, key=lambda r: str(r["id"]))
    cards = "".join(_trial_card(r, output, i) for i, r in enumerate(ordered))
    table_html = "".join(f"<div><h2>{html.escape(heading)}</h2>{_table(columns, rows)}</div>"
                         for heading, columns, rows in tables)
    plot_html = "".join(f'<img src="{html.escape(p.name)}" alt="{html.escape(p.stem)}">'
                        for p in plots)
    page = (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"
        f"<h1>{html.escape(title)} &middot; {len(records)} "
        f"trial{'' if len(records) == 1 else 's'}</h1>"
        "<p>Success: the object lifted at least 10 cm and still between both fingers 3 s "
        "after the lift. Files: <a href=\"summary.md\">summary.md</a>, "
        "<a href=\"summary.csv\">summary.csv</a>, <a href=\"trials.jsonl\">trials.jsonl</a>.</p>"
        f'<div class="tables">{table_html}</div>'
        + (f'<h2>Plots</h2><div class="plots">{plot_html}</div>' if plots else "")
        + f'<h2>Every trial</h2><p class="legend">{legend}</p><div class="grid">{cards}</div>'
        "</body></html>\n"
    )
    path = output / PAGE_NAME
    path.write_text(page)
    return path
