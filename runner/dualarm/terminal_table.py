"""Tables printed on the terminal: columns as wide as their longest cell (tabulate), whatever a status says."""

from __future__ import annotations

from collections.abc import Sequence

from tabulate import tabulate


def terminal_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Aligned plain-text table: text left-aligned, numbers right-aligned (already formatted strings are taken
    as they are; None prints as ``-``)."""
    return tabulate([["-" if cell is None else cell for cell in row] for row in rows], headers=list(headers),
                    tablefmt="simple", disable_numparse=True, stralign="left")
