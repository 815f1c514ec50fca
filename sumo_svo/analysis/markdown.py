"""The one Markdown table writer of the results tables, and the cell formats they share."""
from __future__ import annotations

from collections.abc import Iterable, Sequence


def markdown_table(head: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A GitHub Markdown table: the header, the `---` line and one line per row (cells as str()). A row
    with another number of cells than the header is a bug in the caller, so it raises."""
    head = [str(h) for h in head]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [str(c) for c in row]
        if len(cells) != len(head):
            raise ValueError(f"a table row has {len(cells)} cells for {len(head)} columns: {cells}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def interval_cell(value: Sequence[float], signed: bool = False, digits: int = 1) -> str:
    """(mean, low, high) -> 'mean [low, high]'; signed adds the sign to all three (differences)."""
    mean, lo, hi = value
    f = f"{{:+.{digits}f}}" if signed else f"{{:.{digits}f}}"
    return f"{f.format(mean)} [{f.format(lo)}, {f.format(hi)}]"
