"""Tables printed on the terminal: columns as wide as their longest cell (tabulate), whatever a status says."""

from __future__ import annotations

from collections.abc import Sequence

from tabulate import tabulate


def _is_number(cell: object) -> bool:
    try:
        float(str(cell))
    except ValueError:
        return False
    return True


def terminal_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """An aligned plain-text table of cells printed as given (None as ``-``): a column of numbers (or ``-``)
    right-aligned, any other left-aligned."""
    cells = [["-" if cell is None else str(cell) for cell in row] for row in rows]
    align = ["right" if column and all(c == "-" or _is_number(c) for c in column) else "left"
             for column in zip(*cells)] if cells else None
    return tabulate(cells, headers=list(headers), tablefmt="simple", disable_numparse=True, colalign=align)
