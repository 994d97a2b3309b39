"""Config error messages: :class:`ConfigError` and the ``<file>: <key path>: expected ..., got ...`` lines."""

from __future__ import annotations

import json
import re
import typing
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel, ValidationError
from pydantic_core import PydanticCustomError

from dualarm.suggest import did_you_mean


class ConfigError(ValueError):
    """An experiment file (or its overrides) is invalid.

    Attributes
    ----------
    errors : list of str
        Every problem found, each ``<file>: <key path>: expected ..., got ...``.
    """

    def __init__(self, errors: Sequence[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


#: Longest rendering of a found value in a message (characters); longer ones end in "...".
SHOW_LIMIT = 200


class _Full(Exception):
    """The rendering reached :data:`SHOW_LIMIT`."""


def _show(value: Any) -> str:
    """A found value as the user wrote it (JSON flow style; strings quoted), at most :data:`SHOW_LIMIT` characters.

    Rendered piece by piece and stopped at the limit, so the cost is bounded whatever the value's
    size (a list repeated by YAML aliases a billion times is never expanded).
    """
    pieces: list[str] = []
    room = [SHOW_LIMIT + 1]

    def emit(text: str) -> None:
        pieces.append(text)
        room[0] -= len(text)
        if room[0] <= 0:
            raise _Full

    def walk(v: Any) -> None:
        if isinstance(v, dict):
            emit("{")
            for i, (k, x) in enumerate(v.items()):
                emit(", " if i else "")
                emit(_scalar(k if isinstance(k, str) else str(k)) + ": ")
                walk(x)
            emit("}")
        elif isinstance(v, (list, tuple)):
            emit("[")
            for i, x in enumerate(v):
                emit(", " if i else "")
                walk(x)
            emit("]")
        else:
            emit(_scalar(v))

    try:
        walk(value)
    except _Full:
        text = "".join(pieces)
        return text[:SHOW_LIMIT - 3] + "..."
    return "".join(pieces)


def _scalar(v: Any) -> str:
    """One scalar in JSON (strings cut to :data:`SHOW_LIMIT` first; integers too long to print by size)."""
    if isinstance(v, str):
        return json.dumps(v[:SHOW_LIMIT + 1])
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 3 * SHOW_LIMIT:
        return f"<an integer of {v.bit_length()} bits>"
    if v is None or isinstance(v, (bool, int, float)):
        return json.dumps(v)
    return repr(v)[:SHOW_LIMIT + 1]


def prefix(text: str, limit: int = SHOW_LIMIT) -> str:
    """``text`` as it is when it has at most ``limit`` characters, else its first ones and "..." (``limit`` in all)."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _expected(what: str) -> PydanticCustomError:
    return PydanticCustomError("expected", "expected " + what.replace("{", "{{").replace("}", "}}"))



def format_path(loc: Sequence[str | int]) -> str:
    """``("controllers", 1, "gamma")`` -> ``controllers[1].gamma``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(file)"


_EXPECTED = {
    "missing": "a value (required key)",
    "int_type": "an integer", "int_parsing": "an integer", "int_from_float": "an integer",
    "float_type": "a number", "float_parsing": "a number",
    "bool_type": "true or false", "bool_parsing": "true or false",
    "string_type": "a string", "dict_type": "a mapping", "model_type": "a mapping",
    "list_type": "a list", "tuple_type": "a list", "literal_error": None,
    "too_short": None, "too_long": None, "greater_than": None, "greater_than_equal": None,
    "less_than": None, "less_than_equal": None,
}


def _model_at(model: Any, loc: Sequence[str | int]) -> type[BaseModel] | None:
    """The pydantic model class that ``loc`` addresses inside ``model``, if it is one."""
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(model, type) and issubclass(model, BaseModel)) or part not in model.model_fields:
            return None
        model = _unwrap_model(model.model_fields[part].annotation)
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def _unwrap_model(annotation: Any) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _unwrap_model(arg)
        if found is not None:
            return found
    return None


def _message(err: dict, model: type[BaseModel] | None, loc: Sequence[str | int]) -> str:
    kind = err["type"]
    if kind == "extra_forbidden":
        parent = _model_at(model, loc[:-1]) if model is not None else None
        keys = f" (expected one of: {', '.join(parent.model_fields)})" if parent is not None else ""
        return f"unknown key{keys}, got {_show(err['input'])}{_key_hint(loc[-1], parent, model)}"
    if kind == "missing":
        return "expected a value (required key), got nothing"
    if kind == "expected":   # a check that names what it found says so itself
        return err["msg"] if ", got " in err["msg"] else f"{err['msg']}, got {_show(err['input'])}"
    if kind in ("too_short", "too_long"):
        ctx = err.get("ctx", {})
        bound = f"at least {ctx.get('min_length')}" if kind == "too_short" else f"at most {ctx.get('max_length')}"
        return f"expected {bound} items, got {_show(err['input'])}"
    if kind in ("value_error", "assertion_error"):
        msg = re.sub(r"^(Value|Assertion) error, ", "", err["msg"])
        return msg if msg.startswith("expected") and ", got" in msg else f"expected {msg}, got {_show(err['input'])}"
    what = _EXPECTED.get(kind)
    if what is None:
        what = err["msg"][0].lower() + err["msg"][1:]
        what = re.sub(r"^input should be ", "", what)
    return f"expected {what}, got {_show(err['input'])}"


def _key_paths(model: type[BaseModel], prefix: tuple[str, ...] = (), depth: int = 4) -> list[tuple[str, ...]]:
    """Every key path of ``model``'s fields, into nested models down to ``depth`` levels."""
    paths = []
    for name, field in model.model_fields.items():
        paths.append((*prefix, name))
        inner = _unwrap_model(field.annotation)
        if inner is not None and depth > 1:
            paths += _key_paths(inner, (*prefix, name), depth - 1)
    return paths


def _key_hint(key: Any, parent: type[BaseModel] | None, model: type[BaseModel] | None) -> str:
    """"Did you mean": a close key of the same mapping, else a key of that name elsewhere in the file (a swept or
    --set key missing its section: ``mass_factor`` -> ``uncertainty.mass_factor``)."""
    if parent is not None:
        hint = did_you_mean(key, parent.model_fields)
        if hint:
            return hint
    if model is None:
        return ""
    elsewhere = [".".join(p) for p in _key_paths(model) if p[-1] == key and len(p) > 1]
    return " (did you mean " + " or ".join(f'"{p}"' for p in elsewhere[:2]) + "?)" if elsewhere else ""


def pydantic_errors(exc: ValidationError, source: str, model: type[BaseModel] | None = None,
                    prefix: Sequence[str | int] = ()) -> list[str]:
    """Format a pydantic ``ValidationError`` as ``<source>: <key path>: expected ..., got ...`` lines."""
    out = []
    short: dict[tuple, tuple[int, Any]] = {}   # fixed-length list given too few items: one line per list
    for err in exc.errors(include_url=False):
        loc = [p for p in err["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("function-")))]
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):
            parent = tuple(loc[:-1])
            if parent not in short:
                out.append(parent)            # placeholder, filled below
            short[parent] = (max(loc[-1] + 1, short.get(parent, (0, None))[0]), err["input"])
            continue
        out.append(f"{source}: {format_path([*prefix, *loc])}: {_message(err, model, loc)}")
    return [f"{source}: {format_path([*prefix, *line])}: expected {short[line][0]} items, "
            f"got {_show(short[line][1])}" if isinstance(line, tuple) else line for line in out]
