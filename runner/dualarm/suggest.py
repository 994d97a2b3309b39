""""Did you mean" for a name the user mistyped: the closest known names by difflib's similarity ratio."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

#: Least difflib similarity ratio of a suggestion (difflib's default: 0.6).
CUTOFF = 0.6


def did_you_mean(word: object, choices: Iterable[object]) -> str:
    """``' (did you mean "x"?)'`` naming the one of ``choices`` closest to ``word``, or ``""`` if none is close
    enough (:data:`CUTOFF`)."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=CUTOFF)
    return f' (did you mean "{close[0]}"?)' if close else ""
