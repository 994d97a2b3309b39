"""Reading an experiment file: YAML (safe loader, duplicate keys rejected) into a plain dict."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .messages import ConfigError, _show


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects duplicate keys instead of keeping the last one."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first on line {seen[key] + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_raw(path: Path | str) -> dict:
    """Read an experiment file into a plain dict (``yaml.safe_load``, duplicate keys rejected).

    Raises
    ------
    ConfigError
        If the file cannot be read, is not valid YAML, or is not a mapping.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError([f"{path}: expected a readable experiment file, got {exc.strerror or exc}"]) from None
    try:
        raw = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "(file)"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError([f"{path}: {where}: expected valid YAML, got {problem}"]) from None
    if not isinstance(raw, dict):
        raise ConfigError([f"{path}: (file): expected a mapping of top-level keys, got {_show(raw)}"])
    return raw
