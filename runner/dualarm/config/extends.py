"""``extends: other.yaml``: an experiment file written as the changes to another.

The path is relative to the folder of the file that names it (an absolute path is taken as it is). The
other file may extend a third, up to :data:`MAX_CHAIN` files in one chain; a file that is already in the
chain (a cycle) and a longer chain are refused, naming every file of the chain. The files are merged from
the first of the chain (the one that extends nothing) to the file given: a mapping merges key by key into
the mapping it replaces, at every depth; any other value, a list included, replaces what was there (so a
file that sets ``controllers`` gives the whole list). ``--set`` overrides apply to the merged mapping.
Each file is read within the bounds of :func:`dualarm.config.loading.load_raw`.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .loading import load_raw
from .messages import ConfigError, _show

#: Most files in one chain of ``extends`` (the file given included).
MAX_CHAIN = 8
KEY = "extends"


@dataclass(frozen=True)
class Composed:
    """An experiment file merged with the files it extends.

    Attributes
    ----------
    raw : the merged mapping, without ``extends``
    files : the file given first, then the file it extends, and so on
    """

    raw: dict
    files: tuple[Path, ...]

    @property
    def source(self) -> str:
        """The name its errors start with: the file, and the files it extends if any (``..`` folded away)."""
        head, *rest = self.files
        return f"{head} (extends {', '.join(os.path.normpath(f) for f in rest)})" if rest else str(head)

    @property
    def folders(self) -> tuple[Path, ...]:
        """The files' folders, the given file's first: searched first for ``module:Class`` controllers."""
        return tuple(dict.fromkeys(f.parent for f in self.files))


def merge(base: Mapping[str, Any], changes: Mapping[str, Any]) -> dict:
    """``base`` with ``changes`` merged in: mappings merge key by key, anything else replaces (a copy)."""
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _chain_text(files: list[Path], last: Path) -> str:
    return " -> ".join(os.path.normpath(f) for f in [*files, last])


def load_composed(path: Path | str) -> Composed:
    """Read an experiment file and every file it extends, merged (module docstring).

    Raises
    ------
    ConfigError
        Naming the file and its ``extends`` key: a value that is not a file name, a file that cannot be
        read (with load_raw's reason), a cycle, or a chain of more than :data:`MAX_CHAIN` files.
    """
    files: list[Path] = []
    raws: list[dict] = []
    current = Path(path)
    while True:
        if files:
            child = files[-1]
            if current.resolve() in {f.resolve() for f in files}:
                raise ConfigError([f"{child}: {KEY}: expected a file not already in the chain, got a cycle: "
                                   f"{_chain_text(files, current)}"])
            if len(files) == MAX_CHAIN:
                raise ConfigError([f"{child}: {KEY}: expected at most {MAX_CHAIN} files in a chain of {KEY} "
                                   f"(the limit), got more: {_chain_text(files, current)}"])
        try:
            raw = load_raw(current)
        except ConfigError as exc:
            if not files:
                raise
            raise ConfigError([f"{files[-1]}: {KEY}: {e}" for e in exc.errors]) from None
        files.append(current)
        parent = raw.pop(KEY, None)
        raws.append(raw)
        if parent is None:
            break
        if not isinstance(parent, str) or not parent.strip():
            raise ConfigError([f"{current}: {KEY}: expected the path of another experiment file (relative to "
                               f"this file's folder), got {_show(parent)}"])
        current = current.parent / parent
    merged: dict = {}
    for raw in reversed(raws):
        merged = merge(merged, raw)
    return Composed(merged, tuple(files))
