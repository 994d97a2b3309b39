"""Overrides (``--set KEY=VALUE``, ablation ``set`` blocks): dotted keys into a raw config.

Inside a mapping whose keys are themselves dotted keys (``sweep.grid``, each ``sweep.zip`` group, a sweep
case's or an ablation's ``set``), the rest of the key is one key of that mapping:
``sweep.grid.uncertainty.mass_factor=[1, 1.3]`` sets the grid axis ``uncertainty.mass_factor``.

Renaming a controller (``controllers.ftsmc.name=fb``) renames what refers to it: ``baseline`` (also when it
is left at its default, ``ftsmc``), ``paper.ftsmc`` / ``paper.nn_ftsmc``, and the keys
``controllers.<name>...`` of ablations, sweep cases, the grid and the zip groups.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from dualarm.suggest import did_you_mean

from .loading import parse_yaml
from .messages import ConfigError, _show, format_path, prefix
from .schema import ExperimentConfig

#: Where the keys of a mapping are dotted keys (``int``: any list index).
DOTTED_KEY_MAPPINGS = (("sweep", "grid"), ("sweep", "zip", int), ("sweep", "cases", int, "set"),
                       ("ablations", int, "set"))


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
    hint = did_you_mean(part, names) if isinstance(shown, str) else ""
    raise _OverrideError(where, f"expected {choices}, got {_show(shown)}{hint}")


def _holds_dotted_keys(where: Sequence[str | int]) -> bool:
    """Whether the mapping at ``where`` is one of :data:`DOTTED_KEY_MAPPINGS`."""
    return any(len(pattern) == len(where) and all(isinstance(w, int) if p is int else p == w
                                                  for p, w in zip(pattern, where))
               for pattern in DOTTED_KEY_MAPPINGS)


def _renamed_key(key: Any, old: str, new: str) -> Any:
    """A dotted key addressing controller ``old`` by name, made to address ``new``."""
    if not isinstance(key, str):
        return key
    head, sep, rest = key.partition(".")
    name, dot, tail = rest.partition(".")
    return f"controllers.{new}{dot}{tail}" if head == "controllers" and sep and name == old else key


def _rename_keys(mapping: Any, old: str, new: str) -> Any:
    return {_renamed_key(k, old, new): v for k, v in mapping.items()} if isinstance(mapping, dict) else mapping


def follow_rename(raw: dict, old: str, new: str) -> None:
    """Make what refers to controller ``old`` refer to ``new`` (module docstring), in place."""
    if raw.get("baseline", ExperimentConfig.model_fields["baseline"].default) == old:
        raw["baseline"] = new
    paper = raw.get("paper")
    if isinstance(paper, dict):
        for role in ("ftsmc", "nn_ftsmc"):
            if paper.get(role) == old:
                paper[role] = new
    blocks = [item for item in raw.get("ablations") or () if isinstance(item, dict)]
    sweep = raw.get("sweep")
    if isinstance(sweep, dict):
        blocks += [case for case in sweep.get("cases") or () if isinstance(case, dict)]
        if "grid" in sweep:
            sweep["grid"] = _rename_keys(sweep["grid"], old, new)
        if isinstance(sweep.get("zip"), list):
            sweep["zip"] = [_rename_keys(group, old, new) for group in sweep["zip"]]
    for block in blocks:
        if "set" in block:
            block["set"] = _rename_keys(block["set"], old, new)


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
            if isinstance(node, dict) and _holds_dotted_keys(where):
                node[format_path(parts[i:])] = value
                return
            if isinstance(node, dict):
                part = str(part)
                where.append(part)
                if last:
                    old = node.get(part)
                    node[part] = value
                    if (len(where) == 3 and where[0] == "controllers" and part == "name" and isinstance(old, str)
                            and isinstance(value, str) and old != value):
                        follow_rename(raw, old, value)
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
