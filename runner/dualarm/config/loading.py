"""Reading YAML and JSON within bounds: experiment files, ``--set`` values, and every file read back from a
run, batch or cache folder.

An experiment file is read with :func:`load_raw` (safe YAML, duplicate keys rejected, into a plain dict);
the files dualarm wrote (``config.yaml``, ``metrics.json``, ``versions.json``, ``manifest.json``,
``batch.json``) with :func:`load_record`, within :data:`RECORD` (a folder received from elsewhere is
read with the same care as an experiment file). A file is refused (a :class:`ConfigError` for an
experiment file, a :class:`FileProblem` for a record, each naming the file and, where there is one,
the line) when it

- is not a regular file (a directory, a FIFO, a device such as ``/dev/zero``): checked on the
  opened descriptor before anything is read, and a FIFO is opened without blocking;
- is larger than its bound's bytes (:data:`MAX_FILE_BYTES` for an experiment file): at most that
  many bytes (plus one) are ever read;
- is not UTF-8, or holds characters YAML does not allow (checked on the text before parsing);
- nests collections deeper than :data:`MAX_DEPTH`;
- has more YAML nodes than its bound (:data:`MAX_NODES` for an experiment file), counting every
  alias as the nodes it stands for. Depth and nodes are counted on the parser's events (libyaml's
  parser, when PyYAML has it), one at a time, before anything is composed: the refusal comes at the
  first node past the bound, before any node or value is built (a kilobyte of nested aliases that
  would expand to a billion items, or a flat list of a megabyte, is refused in a fraction of a
  second; a document within the bounds is then parsed again and composed);
- has an alias that refers to its own anchor (a recursive value), a mapping or list used as a
  key, or a duplicate key.

Merge keys (``<<: *defaults``, as in ``benchmarks/oscillation_cases.yaml``) are supported: the keys written
beside one take precedence over the merged ones, and a merged alias counts as the nodes it stands for.

Numbers are read as YAML 1.2 reads them: ``1.0e4`` and ``1e-3`` are floats (:data:`YAML12_FLOAT`), not
the strings of PyYAML's YAML 1.1 rules.

JSON records are parsed by :mod:`json` from at most their bound's bytes and then walked (no recursion)
to check their depth and node count.
"""

from __future__ import annotations

import json
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.events import AliasEvent, CollectionEndEvent, CollectionStartEvent, NodeEvent

from .messages import ConfigError, _show

#: Largest experiment file read (bytes). The shipped ones are under 4 KB.
MAX_FILE_BYTES = 1_000_000
#: Deepest nesting of mappings and lists (the schema's deepest key path is 6 levels).
MAX_DEPTH = 50
#: Most YAML nodes in one document, every alias counted as the nodes it expands to
#: (the shipped files have a few hundred).
MAX_NODES = 100_000
#: Largest file read back from a run, batch or cache folder (bytes): a run's metrics.json is tens of KB.
MAX_RECORD_BYTES = 16 * 2**20
#: Most nodes of such a file: twice an experiment file's (a resolved config adds its defaults, a few
#: hundred nodes); composing this many YAML nodes takes about two seconds.
MAX_RECORD_NODES = 2 * MAX_NODES


@dataclass(frozen=True)
class Bounds:
    """The most bytes, nodes (aliases counted as what they expand to) and nesting levels of one file."""

    max_bytes: int
    max_nodes: int
    max_depth: int = MAX_DEPTH


#: An experiment file, and each ``--set`` value.
EXPERIMENT = Bounds(MAX_FILE_BYTES, MAX_NODES)
#: A file dualarm wrote, read back from a run, batch or cache folder.
RECORD = Bounds(MAX_RECORD_BYTES, MAX_RECORD_NODES)

#: What YAML does not allow in a stream (PyYAML's ``Reader.NON_PRINTABLE``).
_NOT_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD\U00010000-\U0010FFFF]")
_MERGE_TAG = "tag:yaml.org,2002:merge"
_LIBYAML_TOO_DEEP = "exceeded maximum nesting depth"

#: The fastest safe loader PyYAML has: libyaml's parser and composer when it was built with them.
_SafeLoader = yaml.CSafeLoader if yaml.__with_libyaml__ else yaml.SafeLoader


def _check_events(text: str, bounds: Bounds) -> None:
    """Raise ``yaml.YAMLError`` at the first parser event past ``bounds``' depth or node count (every alias
    counted as the nodes of its anchor), or at an alias inside its own anchor's value; nothing is composed."""
    open_anchors: list[tuple[str | None, int]] = []   # per open collection: its anchor, the count at its start
    sizes: dict[str, int] = {}                          # anchor -> nodes of its finished value
    count = 0
    for event in yaml.parse(text, Loader=_SafeLoader):
        if isinstance(event, CollectionEndEvent):
            anchor, start = open_anchors.pop()
            if anchor is not None:
                sizes[anchor] = count - start + 1
            continue
        if not isinstance(event, NodeEvent):
            continue
        mark = event.start_mark
        if len(open_anchors) + 1 > bounds.max_depth:
            raise ComposerError(None, None, f"nesting deeper than {bounds.max_depth} levels (the limit)", mark)
        if isinstance(event, AliasEvent):
            if any(anchor == event.anchor for anchor, _ in open_anchors):
                raise ComposerError(None, None, "an alias inside the value of its own anchor (a recursive value)",
                                    mark)
            count += sizes.get(event.anchor, 1)       # an undefined alias: the composer says so
        else:
            count += 1
            if isinstance(event, CollectionStartEvent):
                open_anchors.append((event.anchor, count))
            elif event.anchor is not None:
                sizes[event.anchor] = 1
        if count > bounds.max_nodes:
            raise ComposerError(None, None, f"a document of more than {bounds.max_nodes} YAML nodes counting "
                                            "alias expansions (the limit), reached here", mark)


class _BoundedLoader(_SafeLoader):
    """The safe loader with duplicate, complex and merge keys rejected and Python's value errors as YAML errors
    (run on a document :func:`_check_events` passed)."""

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
        if key_node.tag == _MERGE_TAG:
            continue          # merged by SafeConstructor below; the keys written beside it take precedence
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ConstructorError(None, None, f"duplicate key {key!r:.200} (first on line {seen[key] + 1})",
                                   key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return _SafeLoader.construct_mapping(loader, node, deep=deep)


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


class FileProblem(ValueError):
    """A file that cannot be read within its bounds.

    Attributes
    ----------
    path : the file
    where : ``"line N"``, ``"(file)"`` or ``""`` (it could not be opened)
    problem : ``expected ..., got ...``
    missing : True when the file does not exist
    """

    def __init__(self, path: Path, where: str, problem: str, missing: bool = False) -> None:
        self.path, self.where, self.problem, self.missing = Path(path), where, problem, missing
        super().__init__(f"{path}: {where + ': ' if where else ''}{problem}")


def read_bounded(path: Path | str, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; raises :class:`FileProblem` otherwise
    (``what`` names the file's kind in the message, e.g. ``"experiment file"``)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise FileProblem(path, "", f"expected a readable {what}, got {exc.strerror or exc}",
                          missing=isinstance(exc, FileNotFoundError)) from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket or other special file")
        raise FileProblem(path, "(file)", f"expected a regular {what}, got {kind}")
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(max_bytes + 1)
        except OSError as exc:
            raise FileProblem(path, "", f"expected a readable {what}, got {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        article = "an" if what[0] in "aeiou" else "a"
        raise FileProblem(path, "(file)", f"expected {article} {what} of at most {max_bytes} bytes (the limit), "
                                          "got more")
    return data


def _text(path: Path, data: bytes) -> str:
    """``data`` decoded as UTF-8, or :class:`FileProblem` naming the line of the first bad byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise FileProblem(path, f"line {line}", f"expected UTF-8 text, got the byte 0x{data[exc.start]:02x} "
                                                f"at offset {exc.start}") from None


def parse_yaml(text: str, bounds: Bounds = EXPERIMENT) -> Any:
    """One YAML document parsed within ``bounds`` (raises ``yaml.YAMLError``; module docstring)."""
    bad = _NOT_PRINTABLE.search(text)
    if bad is not None:
        raise yaml.reader.ReaderError("<text>", bad.start(), ord(bad.group()), "utf-8",
                                      "a character YAML does not allow")
    try:
        _check_events(text, bounds)
    except yaml.MarkedYAMLError as exc:
        if exc.problem != _LIBYAML_TOO_DEEP:
            raise
        # libyaml's scanner, reading ahead, met its own limit (1000 levels) before this check met ours
        raise ComposerError(None, None, f"nesting deeper than {bounds.max_depth} levels (the limit)",
                            exc.problem_mark) from None
    loader = _BoundedLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def yaml_problem(exc: yaml.YAMLError, text: str) -> tuple[str, str]:
    """``(where, problem)`` of a YAML error: ``"line N"`` (or ``"(file)"``) and what was wrong."""
    if isinstance(exc, yaml.reader.ReaderError):     # a character YAML does not allow: a position, no mark
        line = text.count("\n", 0, exc.position) + 1
        character = exc.character if isinstance(exc.character, int) else ord(exc.character)
        return f"line {line}", f"a character YAML does not allow (U+{character:04X})"
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}" if mark is not None else "(file)"
    return where, getattr(exc, "problem", None) or str(exc)


def _yaml_value(path: Path, text: str, bounds: Bounds) -> Any:
    try:
        return parse_yaml(text, bounds)
    except yaml.YAMLError as exc:
        where, problem = yaml_problem(exc, text)
        raise FileProblem(path, where, f"expected valid YAML, got {problem}") from None


def _json_value(path: Path, text: str, bounds: Bounds) -> Any:
    """One JSON document within ``bounds``' depth and node count, or :class:`FileProblem`."""
    def refuse(where: str, problem: str) -> FileProblem:
        return FileProblem(path, where, f"expected valid JSON, got {problem}")

    try:
        value = json.loads(text)
    except RecursionError:
        raise refuse("(file)", f"nesting deeper than {bounds.max_depth} levels (the limit)") from None
    except json.JSONDecodeError as exc:
        raise refuse(f"line {exc.lineno}", f"{exc.msg} (column {exc.colno})") from None
    except ValueError as exc:                     # an integer of more than 4300 digits
        raise refuse("(file)", f"a value Python can hold ({exc})") from None
    stack, nodes = [(value, 1)], 0
    while stack:
        item, depth = stack.pop()
        nodes += 1
        if nodes > bounds.max_nodes:
            raise refuse("(file)", f"more than {bounds.max_nodes} JSON values (the limit)")
        if isinstance(item, (dict, list)):
            if depth > bounds.max_depth:
                raise refuse("(file)", f"nesting deeper than {bounds.max_depth} levels (the limit)")
            stack.extend((child, depth + 1) for child in (item.values() if isinstance(item, dict) else item))
    return value


def load_record(path: Path | str, bounds: Bounds = RECORD) -> Any:
    """A YAML (``.yaml``, ``.yml``) or JSON (any other name) file dualarm wrote, read within ``bounds``.

    Raises
    ------
    FileProblem
        Naming the file, the line where there is one, what was expected and what was found
        (``missing`` set when there is no such file).
    """
    path = Path(path)
    text = _text(path, read_bounded(path, bounds.max_bytes))
    if path.suffix in (".yaml", ".yml"):
        return _yaml_value(path, text, bounds)
    return _json_value(path, text, bounds)


def load_raw(path: Path | str) -> dict:
    """Read an experiment file into a plain dict (safe YAML, duplicate keys rejected, bounded: module docstring).

    Raises
    ------
    ConfigError
        If the file cannot be read, is not a regular file, is too large, is not UTF-8, is not
        valid YAML within the bounds, or is not a mapping.
    """
    path = Path(path)
    try:
        raw = _yaml_value(path, _text(path, read_bounded(path, EXPERIMENT.max_bytes, "experiment file")), EXPERIMENT)
    except FileProblem as exc:
        raise ConfigError([str(exc)]) from None
    if not isinstance(raw, dict):
        raise ConfigError([f"{path}: (file): expected a mapping of top-level keys, got {_show(raw)}"])
    return raw
