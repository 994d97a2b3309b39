"""Text from configs and saved files made safe to show: control characters written as escapes.

A description (or any other string of a config) may hold control characters: YAML's double-quoted
``"\\e[2J"`` is the terminal's "clear screen". :func:`printable` writes each as a visible escape
(``\\x1b``, ``\\u202e``) before the text goes into ``report.md`` or ``summary.md``, so a reader's
terminal or editor shows what the file says and never acts on it.
"""

from __future__ import annotations

import re

#: C0 controls but tab and newline, DEL, C1 controls, and the bidirectional overrides and isolates
#: (which reorder what is displayed).
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def printable(text: str) -> str:
    """``text`` with every control character of :data:`_CONTROL` as ``\\xNN`` (up to U+00FF) or ``\\uNNNN``."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}" if ord(m.group()) < 0x100
                        else f"\\u{ord(m.group()):04x}", text)
