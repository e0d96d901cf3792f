"""Markdown tables of run results (sweeps, batches)."""
from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

__all__ = ["format_cell", "markdown_lines"]


def format_cell(v: Any) -> str:
    """A table cell: empty for None, 4 significant digits for floats, ``str`` otherwise."""
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown_lines(columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> list[str]:
    """Header, separator and one line per row (missing cells empty)."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(format_cell(r.get(c)) for c in columns) + " |" for r in rows]
    return lines
