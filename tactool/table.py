"""Plain-text tables, the one renderer of the reports and the CLI's listings."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def format_table(
    headers: Sequence[str], rows: Sequence[Sequence[Any]], title: str | None = None, align: str | None = None
) -> str:
    """A table with a rule under the header, columns two spaces apart, no trailing spaces.

    ``align``: one ``"l"`` or ``"r"`` per column; by default a column of numbers is
    right-aligned and any other left-aligned. Floats are shown with at most 3 decimals
    (:func:`cell`); other values as ``str``.
    """
    cells = [[cell(v) for v in row] for row in rows]
    widths = [len(h) for h in headers]
    for row in cells:
        for i, v in enumerate(row):
            widths[i] = max(widths[i], len(v))
    if align is None:
        align = "".join("r" if rows and all(_is_number(row[i]) for row in rows) else "l" for i in range(len(headers)))
    if len(align) != len(headers) or set(align) - {"l", "r"}:
        raise ValueError(f"align must be one 'l' or 'r' per column ({len(headers)}), got {align!r}")

    def line(values: Sequence[str]) -> str:
        parts = [v.rjust(w) if a == "r" else v.ljust(w) for v, w, a in zip(values, widths, align, strict=True)]
        return "  ".join(parts).rstrip()

    out = [title] if title else []
    out += [line(list(headers)), "  ".join("-" * w for w in widths)]
    out += [line(row) for row in cells]
    return "\n".join(out)


def cell(v: Any) -> str:
    """A value as a table shows it: floats to 3 significant figures below 1e-3, else to at most
    3 decimals (1 from 1000 up), trailing zeros dropped; anything else as ``str``."""
    if isinstance(v, float):
        if abs(v) < 1e-3 and v != 0:
            return f"{v:.3g}"
        return f"{v:.3f}".rstrip("0").rstrip(".") if abs(v) < 1000 else f"{v:.1f}"
    return str(v)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)
