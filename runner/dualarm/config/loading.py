"""Reading an experiment file: YAML (safe loader, duplicate keys rejected) into a plain dict, within bounds.

A file is refused (a :class:`ConfigError` naming the file and, where there is one, the line) when it

- is not a regular file (a directory, a FIFO, a device such as ``/dev/zero``): checked on the
  opened descriptor before anything is read, and a FIFO is opened without blocking;
- is larger than :data:`MAX_FILE_BYTES`: at most that many bytes (plus one) are ever read;
- is not UTF-8, or holds characters YAML does not allow;
- nests collections deeper than :data:`MAX_DEPTH`;
- has more than :data:`MAX_NODES` YAML nodes counting every alias as the nodes it stands for
  (counted on the composed node graph, where an alias is one shared node, before any value is
  built: a kilobyte of nested aliases that would expand to a billion items is refused at once);
- has an alias that refers to its own anchor (a recursive value), a mapping or list used as a
  key, or a duplicate key.

Numbers are read as YAML 1.2 reads them: ``1.0e4`` and ``1e-3`` are floats (:data:`YAML12_FLOAT`), not
the strings of PyYAML's YAML 1.1 rules.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.events import AliasEvent

from .messages import ConfigError, _show

#: Largest experiment file read (bytes). The shipped ones are under 4 KB.
MAX_FILE_BYTES = 1_000_000
#: Deepest nesting of mappings and lists (the schema's deepest key path is 6 levels).
MAX_DEPTH = 50
#: Most YAML nodes in one document, every alias counted as the nodes it expands to
#: (the shipped files have a few hundred).
MAX_NODES = 100_000


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` within :data:`MAX_DEPTH` and :data:`MAX_NODES`, duplicate and complex keys rejected."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict[int, int] = {}    # id(node) -> nodes it expands to (the nodes are kept by the tree)

    def compose_node(self, parent: Any, index: Any) -> yaml.Node:
        event = self.peek_event()
        alias = isinstance(event, AliasEvent)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ComposerError(None, None, f"nesting deeper than {MAX_DEPTH} levels (the limit)",
                                    event.start_mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if alias:
            if id(node) not in self._sizes:
                raise ComposerError(None, None, "an alias inside the value of its own anchor (a recursive value)",
                                    event.start_mark)
            return node
        if isinstance(node, yaml.SequenceNode):
            size = 1 + sum(self._sizes[id(child)] for child in node.value)
        elif isinstance(node, yaml.MappingNode):
            size = 1 + sum(self._sizes[id(k)] + self._sizes[id(v)] for k, v in node.value)
        else:
            size = 1
        if size > MAX_NODES:
            raise ComposerError(None, None, f"a value of more than {MAX_NODES} YAML nodes counting alias "
                                            f"expansions (the limit), here {size}", event.start_mark)
        self._sizes[id(node)] = size
        return node

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, TypeError, OverflowError) as exc:   # e.g. an integer of more than 4300 digits
            raise ConstructorError(None, None, f"a value Python can hold ({exc})", node.start_mark) from None


def _construct_mapping(loader: _BoundedLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            kind = "mapping" if isinstance(key_node, yaml.MappingNode) else "list"
            raise ConstructorError(None, None, f"a {kind} as a key (keys are names or numbers)",
                                   key_node.start_mark)
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ConstructorError(None, None, f"duplicate key {key!r:.200} (first on line {seen[key] + 1})",
                                   key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_BoundedLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


#: Numbers with an exponent that YAML 1.2 (and JSON) read as floats but PyYAML's YAML 1.1 rules leave as
#: strings: an exponent without a sign or a mantissa without a dot (``1.0e4``, ``1e-3``, ``2E5``).
YAML12_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


def _read_yaml12_floats(loader: type[yaml.SafeLoader] | type[yaml.SafeDumper]) -> None:
    """Make ``loader`` (or a dumper's quoting) resolve :data:`YAML12_FLOAT` as floats, so that the values ``validate`` checks and those
    the JSON Schema is given are the same numbers (``dualarm schema``; a string is never a number to either)."""
    loader.add_implicit_resolver("tag:yaml.org,2002:float", YAML12_FLOAT, list("-+0123456789."))


_read_yaml12_floats(_BoundedLoader)


class SafeDumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes a string this module's loader would read as a float (``"1e3"``), so that
    what is written reads back as it was."""


_read_yaml12_floats(SafeDumper)


def _read_bounded(path: Path) -> bytes:
    """The bytes of a regular file of at most :data:`MAX_FILE_BYTES`; raises ConfigError otherwise."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError([f"{path}: expected a readable experiment file, got {exc.strerror or exc}"]) from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket or other special file")
        raise ConfigError([f"{path}: (file): expected a regular experiment file, got {kind}"])
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise ConfigError([f"{path}: expected a readable experiment file, got {exc.strerror or exc}"]) from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError([f"{path}: (file): expected an experiment file of at most {MAX_FILE_BYTES} bytes "
                           f"(the limit), got more"])
    return data


def parse_yaml(text: str) -> Any:
    """One YAML document parsed within the bounds of this module (raises ``yaml.YAMLError``)."""
    loader = _BoundedLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def yaml_problem(exc: yaml.YAMLError, text: str) -> tuple[str, str]:
    """``(where, problem)`` of a YAML error: ``"line N"`` (or ``"(file)"``) and what was wrong."""
    mark = getattr(exc, "problem_mark", None)
    if isinstance(exc, yaml.reader.ReaderError):     # a character YAML does not allow: a position, no mark
        line = text.count("\n", 0, exc.position) + 1
        character = exc.character if isinstance(exc.character, int) else ord(exc.character)
        return f"line {line}", f"a character YAML does not allow (U+{character:04X})"
    where = f"line {mark.line + 1}" if mark is not None else "(file)"
    return where, getattr(exc, "problem", None) or str(exc)


def load_raw(path: Path | str) -> dict:
    """Read an experiment file into a plain dict (safe YAML, duplicate keys rejected, bounded: module docstring).

    Raises
    ------
    ConfigError
        If the file cannot be read, is not a regular file, is too large, is not UTF-8, is not
        valid YAML within the bounds, or is not a mapping.
    """
    path = Path(path)
    data = _read_bounded(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError([f"{path}: line {line}: expected UTF-8 text, got the byte "
                           f"0x{data[exc.start]:02x} at offset {exc.start}"]) from None
    try:
        raw = parse_yaml(text)
    except yaml.YAMLError as exc:
        where, problem = yaml_problem(exc, text)
        raise ConfigError([f"{path}: {where}: expected valid YAML, got {problem}"]) from None
    if not isinstance(raw, dict):
        raise ConfigError([f"{path}: (file): expected a mapping of top-level keys, got {_show(raw)}"])
    return raw
