"""Numbers as the report writes them: percentages with their interval, plain values, markdown tables."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


def missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def pct(value: float | None, digits: int = 1) -> str:
    """0.623 -> '62.3%'; '-' for None or NaN."""
    return "-" if missing(value) else f"{100 * float(value):.{digits}f}%"


def interval(ci: Sequence[float | None] | None, digits: int = 1) -> str:
    """[0.5, 0.7] -> '[50.0-70.0%]'; '' without an interval."""
    if not ci or any(missing(v) for v in ci):
        return ""
    lo, hi = ci
    return f"[{100 * lo:.{digits}f}-{100 * hi:.{digits}f}%]"


def rate(
    value: float | None, ci: Sequence[float | None] | None = None, k: int | None = None, n: int | None = None
) -> str:
    """'62.0% [50.1-72.3%] (31/50)', the parts that are known."""
    parts = [pct(value)]
    if interval(ci):
        parts.append(interval(ci))
    if k is not None and n is not None:
        parts.append(f"({k}/{n})")
    return " ".join(parts)


def num(value: Any, digits: int = 3) -> str:
    """A plain value with `digits` significant digits; '-' when missing."""
    if missing(value):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def ms(value: float | None) -> str:
    return "-" if missing(value) else f"{value:.0f}" if value >= 100 else f"{value:.1f}"


def table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    """A markdown table (cells are str()-ed; '|' in a cell is escaped)."""

    def line(cells: Sequence[Any]) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return [line(head), "|" + "---|" * len(head), *(line(r) for r in rows)]


def figure(path: str, alt: str) -> str:
    """A markdown image line."""
    return f"![{alt}]({path})"
