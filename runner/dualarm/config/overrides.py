"""Overrides (``--set KEY=VALUE``, ablation ``set`` blocks): dotted keys into a raw config."""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from .loading import parse_yaml
from .messages import ConfigError, _show, format_path, prefix


def parse_key(key: str) -> list[str | int]:
    """Split a dotted override key: ``controllers[1].K2`` / ``controllers.1.K2`` -> ``["controllers", 1, "K2"]``.

    Digit-only parts are kept as strings when they address a mapping (see :func:`set_key`).
    """
    if not key or not re.fullmatch(r"[^.\[\]]+(\[\d+\])*(\.[^.\[\]]+(\[\d+\])*)*", key):
        raise ValueError("expected a dotted key such as controllers.1.K2 or timing.control_period")
    parts: list[str | int] = []
    for piece in key.split("."):
        name, *indices = re.split(r"\[(\d+)\]", piece)
        parts.append(name)
        parts.extend(int(i) for i in indices if i != "")
    return parts


def _list_index(node: list, part: str | int, where: list) -> int:
    if isinstance(part, int) or (isinstance(part, str) and part.isdigit()):
        i = int(part)
        if i < len(node):
            return i
    else:
        named = [i for i, item in enumerate(node) if isinstance(item, dict) and item.get("name") == part]
        if len(named) == 1:
            return named[0]
    names = [item.get("name") for item in node if isinstance(item, dict) and "name" in item]
    choices = f"an index 0..{len(node) - 1}" if node else "an index (the list is empty)"
    if names:
        choices += " or a name (" + ", ".join(map(str, names)) + ")"
    shown = int(part) if isinstance(part, str) and part.isdigit() else part
    raise _OverrideError(where, f"expected {choices}, got {_show(shown)}")


class _OverrideError(Exception):
    def __init__(self, where: list, message: str) -> None:
        super().__init__(message)
        self.where = where
        self.message = message


def set_key(raw: dict, key: str, value: Any) -> None:
    """Set ``value`` at dotted ``key`` in ``raw`` in place (syntax: module docstring).

    Raises
    ------
    ValueError
        Message ``<key path>: expected ..., got ...`` if the key cannot address ``raw``.
    """
    try:
        parts = parse_key(key)
    except ValueError as exc:
        raise ValueError(f"{key}: {exc}, got {_show(key)}") from None
    node: Any = raw
    where: list = []
    try:
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            if isinstance(node, dict):
                part = str(part)
                where.append(part)
                if last:
                    node[part] = value
                elif not isinstance(node.get(part), (dict, list)):
                    if node.get(part) is not None:
                        raise _OverrideError(where, f"expected a mapping or list to descend into, "
                                                    f"got {_show(node[part])}")
                    node[part] = {}
                    node = node[part]
                else:
                    node = node[part]
            elif isinstance(node, list):
                idx = _list_index(node, part, where)
                where.append(idx)
                if last:
                    node[idx] = value
                else:
                    node = node[idx]
            else:   # pragma: no cover - guarded above
                raise _OverrideError(where, f"expected a mapping or list, got {_show(node)}")
    except _OverrideError as exc:
        raise ValueError(f"{format_path(exc.where)}: {exc.message}") from None


def apply_overrides(raw: Mapping, overrides: Sequence[str], source: str) -> dict:
    """A copy of ``raw`` with each ``KEY=VALUE`` applied in order (VALUE parsed as safe YAML within the file bounds).

    Raises
    ------
    ConfigError
        Listing every override that is malformed or addresses nothing, as
        ``<source> (--set KEY=VALUE): <key path>: expected ..., got ...``.
    """
    out, errors = _apply_overrides(raw, overrides, source)
    if errors:
        raise ConfigError(errors)
    return out


def _apply_overrides(raw: Mapping, overrides: Sequence[str], source: str) -> tuple[dict, list[str]]:
    """:func:`apply_overrides` that applies the good overrides and returns the errors of the bad ones."""
    out = copy.deepcopy(dict(raw))
    errors = []
    for item in overrides:
        head = f"{source} (--set {prefix(item)})"
        key, sep, text = item.partition("=")
        if not sep:
            errors.append(f"{head}: (override): expected KEY=VALUE, got {_show(item)}")
            continue
        try:
            value = parse_yaml(text) if text.strip() else None
        except yaml.YAMLError as exc:
            errors.append(f"{head}: {key}: expected one YAML value, got {_show(text)} "
                          f"({getattr(exc, 'problem', exc)})")
            continue
        try:
            set_key(out, key.strip(), value)
        except ValueError as exc:
            errors.append(f"{head}: {exc}")
    return out, errors
