"""Field types of experiment files: numbers, fixed-length vectors, per-arm lists, names, elbow signs."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, WithJsonSchema
from pydantic_core import PydanticCustomError

from .messages import _expected


def _is_number(x: Any) -> bool:
    """An int or float, not a bool; never a string (the loader reads ``1e-3`` as a float, and the JSON Schema
    says number too)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


_NUMBER_WORDS = {"": "a number", "positive": "a positive number", "non-negative": "a non-negative number"}

#: Largest magnitude of a physical plant quantity in SI units (m, kg, kg m^2, m/s^2, rad): 1000 km,
#: 1000 t. Past it the squares and products in the closed chain's mass matrix lose every digit of
#: the defaults' 0.01-1 scales, and near 1e154 they overflow (``object_inertia: 1e308`` did).
PHYSICAL_BOUND = 1e6
#: Largest model-uncertainty factor (``mass_factor``, ``factors``, ``random.high``): with
#: :data:`PHYSICAL_BOUND` the plant's quantities stay below 1e9, far from overflow.
FACTOR_BOUND = 1e3


def _bound_text(bound: float) -> str:
    return f" of magnitude <= {bound:.0e}".replace("e+0", "e") if bound != float("inf") else ""


def _number_check(kind: str, bound: float = float("inf")) -> Callable[[Any], float]:
    """Validator of one number (booleans rejected); ``kind`` is "", "positive" or "non-negative"; ``|x| <= bound``."""
    what = _NUMBER_WORDS[kind] + _bound_text(bound)

    def check(x: Any) -> float:
        if not _is_number(x):
            raise _expected(what)
        v = float(x)
        if (not abs(v) <= bound or (kind == "positive" and not v > 0) or (kind == "non-negative" and not v >= 0)
                or not np.isfinite(v)):
            raise _expected(what)
        return v

    return check


def _number_schema(kind: str, bound: float = float("inf")) -> dict[str, Any]:
    schema = {"": {"type": "number"}, "positive": {"type": "number", "exclusiveMinimum": 0},
              "non-negative": {"type": "number", "minimum": 0}}[kind]
    if bound != float("inf"):
        schema = {**schema, "maximum": bound, **({} if kind else {"minimum": -bound})}
    return schema


def _number(kind: str, bound: float = float("inf")) -> Any:
    """A float field type (see :func:`_number_check`)."""
    return Annotated[float, BeforeValidator(_number_check(kind, bound)), WithJsonSchema(_number_schema(kind, bound))]


Number = _number("")
Positive = _number("positive")
#: A physical quantity (:data:`PHYSICAL_BOUND`), and an uncertainty factor (:data:`FACTOR_BOUND`).
PhysicalNumber = _number("", PHYSICAL_BOUND)
PhysicalPositive = _number("positive", PHYSICAL_BOUND)
Factor = _number("positive", FACTOR_BOUND)


def _vector_check(n: int, kind: str, what: str, bound: float) -> Callable[[Any], tuple[float, ...]]:
    item = _number_check(kind, bound)

    def check(x: Any) -> tuple[float, ...]:
        if not isinstance(x, (list, tuple)) or len(x) != n:
            raise _expected(what)
        try:
            return tuple(item(v) for v in x)
        except PydanticCustomError:
            raise _expected(what) from None

    return check


def _numbers_phrase(n: int, kind: str, unit: str, bound: float) -> str:
    return f"{n} {kind + ' ' if kind else ''}numbers{_bound_text(bound)}" + (f" ({unit})" if unit else "")


def _vector(n: int, kind: str = "", unit: str = "", bound: float = PHYSICAL_BOUND) -> Any:
    """A tuple of exactly n numbers (``kind``, ``bound`` as in :func:`_number_check`), given as a YAML list."""
    schema = {"type": "array", "items": _number_schema(kind, bound), "minItems": n, "maxItems": n}
    what = _numbers_phrase(n, kind, unit, bound)
    return Annotated[tuple[float, ...], BeforeValidator(_vector_check(n, kind, what, bound)), WithJsonSchema(schema)]


def _per_arm(n: int, kind: str = "", unit: str = "", bound: float = PHYSICAL_BOUND) -> Any:
    """Two lists (arm 1, arm 2) of n numbers each."""
    what = "2 lists (arm 1, arm 2) of " + _numbers_phrase(n, kind, unit, bound)
    inner = _vector_check(n, kind, what, bound)

    def check(x: Any) -> tuple[tuple[float, ...], ...]:
        if not isinstance(x, (list, tuple)) or len(x) != 2:
            raise _expected(what)
        return tuple(inner(arm) for arm in x)

    schema = {"type": "array", "minItems": 2, "maxItems": 2,
              "items": {"type": "array", "items": _number_schema(kind, bound), "minItems": n, "maxItems": n}}
    return Annotated[tuple[tuple[float, ...], ...], BeforeValidator(check), WithJsonSchema(schema)]


def _check_name(x: Any) -> str:
    if not isinstance(x, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", x):
        raise _expected("a name of letters, digits, '_', '.', '-' (starting with a letter or digit)")
    return x


Name = Annotated[str, BeforeValidator(_check_name),
                 WithJsonSchema({"type": "string", "pattern": "^[A-Za-z0-9][A-Za-z0-9_.-]*$"})]


def _check_elbows(x: Any) -> tuple[int, int]:
    if not (isinstance(x, (list, tuple)) and len(x) == 2 and all(v in (1, -1) and not isinstance(v, bool) for v in x)):
        raise _expected("2 elbow signs, each 1 or -1")
    return (int(x[0]), int(x[1]))


Elbows = Annotated[tuple[int, int], BeforeValidator(_check_elbows),
                   WithJsonSchema({"type": "array", "items": {"enum": [1, -1]}, "minItems": 2, "maxItems": 2})]


#: A seed of numpy's SeedSequence: a non-negative integer (booleans are not integers here), below 2^64.
Seed = Annotated[int, Field(ge=0, lt=2**64, strict=True)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
