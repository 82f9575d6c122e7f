"""Markdown tables for summaries and benchmarks."""

from __future__ import annotations


def markdown_table(columns: list[str], rows: list[list[object]]) -> str:
    """A Markdown table; floats get 3 significant digits (whole numbers from 100)."""

    def cell(value: object) -> str:
        if isinstance(value, float):
            return f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"
        return str(value)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
