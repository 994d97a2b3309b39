"""Experiment files: YAML in, a frozen, fully validated :class:`ExperimentConfig` out.

An experiment file is a YAML mapping (``yaml.safe_load``, duplicate keys rejected) with the
top-level keys of :class:`ExperimentConfig`. Every key is checked; unknown keys are errors.
Every problem is collected and reported at once, each as
``<file>: <key path>: expected ..., got ...`` (a :class:`ConfigError`).

Overrides (``--set KEY=VALUE``, ablation ``set`` blocks)
---------------------------------------------------------
``KEY`` is a dotted path into the file's mapping. A list item is addressed by its 0-based
index (``controllers.1.K2`` or ``controllers[1].K2``) or, for lists of named items
(controllers, ablations), by its ``name`` (``controllers.nn_ftsmc.K2``). Missing
intermediate mappings are created (the validator then checks the key exists in the schema).
``VALUE`` is parsed with ``yaml.safe_load`` as one YAML value: ``5``, ``1.0e-3``, ``true``,
``null``, ``abc``, ``[300, 600, 600]``; it is never evaluated as code. Note that YAML 1.1
reads ``1e-3`` (no dot) as a string; number fields accept such strings.

Mapping to the FMU
------------------
``plant`` holds the controller's *nominal* parameters (defaults = the FMU's defaults,
:class:`dualarm_plant.PlantParams`); the FMU gets them after ``uncertainty`` is applied
(``PlantParams.scaled`` / ``scaled_by``), through ``dualarm_plant.flat.flatten``.
``timing.plant_step`` is the FMU's RK4 step parameter: each control period h is split into
``ceil(h / plant_step)`` equal RK4 steps, so when h is not a multiple of it the plant
integrates with the slightly smaller step ``h / ceil(h / plant_step)``.
"""

from __future__ import annotations

import copy
import json
import re
import sys
import typing
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, SerializeAsAny, ValidationError,
                      WithJsonSchema, model_serializer, model_validator)
from pydantic_core import PydanticCustomError

from dualarm.controllers import CONTROLLERS, Controller, controller_class
from dualarm.disturbance import DisturbanceSettings
from dualarm.plot_names import PLOT_NAMES
from dualarm.trajectory import QuinticPath, TrajectorySettings
from dualarm_plant import (ClosedChain, InitialState, IntegratorSettings, PlantConfig, PlantError, PlantParams)

EXIT_OK, EXIT_BAD_INPUT = 0, 2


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


# ----------------------------------------------------------------------------- field types
def _show(value: Any) -> str:
    """A found value as the user wrote it (JSON flow style; strings quoted)."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


def _expected(what: str) -> PydanticCustomError:
    return PydanticCustomError("expected", "expected " + what.replace("{", "{{").replace("}", "}}"))


def _is_number(x: Any) -> bool:
    if isinstance(x, bool):
        return False
    if isinstance(x, str):
        try:
            float(x)
        except ValueError:
            return False
        return True
    return isinstance(x, (int, float))


_NUMBER_WORDS = {"": "a number", "positive": "a positive number", "non-negative": "a non-negative number"}


def _number_check(kind: str) -> Callable[[Any], float]:
    """Validator of one number (booleans rejected); ``kind`` is "", "positive" or "non-negative"."""
    what = _NUMBER_WORDS[kind]

    def check(x: Any) -> float:
        if not _is_number(x):
            raise _expected(what)
        v = float(x)
        if not np.isfinite(v) or (kind == "positive" and not v > 0) or (kind == "non-negative" and not v >= 0):
            raise _expected(what)
        return v

    return check


def _number_schema(kind: str) -> dict[str, Any]:
    return {"": {"type": "number"}, "positive": {"type": "number", "exclusiveMinimum": 0},
            "non-negative": {"type": "number", "minimum": 0}}[kind]


def _number(kind: str) -> Any:
    """A float field type (see :func:`_number_check`)."""
    return Annotated[float, BeforeValidator(_number_check(kind)), WithJsonSchema(_number_schema(kind))]


Number = _number("")
Positive = _number("positive")


def _vector_check(n: int, kind: str, what: str) -> Callable[[Any], tuple[float, ...]]:
    item = _number_check(kind)

    def check(x: Any) -> tuple[float, ...]:
        if not isinstance(x, (list, tuple)) or len(x) != n:
            raise _expected(what)
        try:
            return tuple(item(v) for v in x)
        except PydanticCustomError:
            raise _expected(what) from None

    return check


def _numbers_phrase(n: int, kind: str, unit: str) -> str:
    return f"{n} {kind + ' ' if kind else ''}numbers" + (f" ({unit})" if unit else "")


def _vector(n: int, kind: str = "", unit: str = "") -> Any:
    """A tuple of exactly n numbers (``kind`` as in :func:`_number_check`), given as a YAML list."""
    schema = {"type": "array", "items": _number_schema(kind), "minItems": n, "maxItems": n}
    return Annotated[tuple[float, ...], BeforeValidator(_vector_check(n, kind, _numbers_phrase(n, kind, unit))),
                     WithJsonSchema(schema)]


def _per_arm(n: int, kind: str = "", unit: str = "") -> Any:
    """Two lists (arm 1, arm 2) of n numbers each."""
    what = "2 lists (arm 1, arm 2) of " + _numbers_phrase(n, kind, unit)
    inner = _vector_check(n, kind, what)

    def check(x: Any) -> tuple[tuple[float, ...], ...]:
        if not isinstance(x, (list, tuple)) or len(x) != 2:
            raise _expected(what)
        return tuple(inner(arm) for arm in x)

    schema = {"type": "array", "minItems": 2, "maxItems": 2,
              "items": {"type": "array", "items": _number_schema(kind), "minItems": n, "maxItems": n}}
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


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ------------------------------------------------------------------------------- sections
_P = PlantParams()
_I = InitialState()
_S = IntegratorSettings()


class InitialSection(_Model):
    """Object state at the start time (the FMU's initial state)."""

    z: _vector(3, unit="m, m, rad") = Field(_I.z, description="object pose x, y (m), theta (rad)")
    dz: _vector(3, unit="m/s, m/s, rad/s") = Field(_I.dz, description="object velocity")


class PlantSection(_Model):
    """The controller's nominal plant parameters (every ``PlantParams`` field; defaults = the FMU's)."""

    link_lengths: _per_arm(3, "positive", "m") = Field(_P.link_lengths, description="m, [arm][link]")
    link_masses: _per_arm(3, "positive", "kg") = Field(_P.link_masses, description="kg")
    link_com: _per_arm(3, "non-negative", "m") = Field(_P.link_com, description="m, proximal joint to centre of mass")
    link_inertias: _per_arm(3, "non-negative", "kg m^2") = Field(_P.link_inertias,
                                                                 description="kg m^2, about the centre of mass")
    bases: _per_arm(2, unit="m") = Field(_P.bases, description="m, world position of each arm's first joint")
    elbows: Elbows = Field(_P.elbows, description="sign of q2 on each arm's inverse-kinematics branch")
    grasp_points: _per_arm(2, unit="m") = Field(_P.grasp_points, description="m, contact points in the object frame")
    hand_angles: _vector(2, unit="rad") = Field(_P.hand_angles, description="rad, phi_Ei = theta + alpha_i")
    object_mass: Positive = Field(_P.object_mass, description="kg")
    object_inertia: Positive = Field(_P.object_inertia, description="kg m^2, about the centre of mass")
    object_size: _vector(2, "positive", "m") = Field(_P.object_size, description="m, width and height (drawing only)")
    gravity: Number = Field(_P.gravity, description="m/s^2, along -y")
    initial: InitialSection = InitialSection()
    max_condition: Positive = Field(_S.max_condition,
                                    description="largest arm Jacobian condition number the plant (and the path "
                                                "check) accepts")

    def params(self) -> PlantParams:
        """The nominal :class:`PlantParams`."""
        fields = self.model_dump(exclude={"initial", "max_condition"})
        return PlantParams(**{k: _as_tuple(v) for k, v in fields.items()})


def _as_tuple(v: Any) -> Any:
    return tuple(_as_tuple(x) for x in v) if isinstance(v, (list, tuple)) else v


Scalable = Literal["link_masses", "link_inertias", "link_com", "link_lengths", "object_mass", "object_inertia",
                   "gravity"]


class RandomFactors(_Model):
    """Seeded random factors, one per listed field, uniform in [low, high] (top-level ``seed``)."""

    fields: tuple[Scalable, ...] = ("link_masses", "link_inertias", "object_mass", "object_inertia")
    low: Positive = 0.7
    high: Positive = 1.3

    @model_validator(mode="after")
    def _ordered(self) -> "RandomFactors":
        if not self.low <= self.high:
            raise _expected(f"low <= high, got low = {self.low}, high = {self.high}")
        return self


class UncertaintySection(_Model):
    """How the plant (FMU) differs from the controller's nominal model.

    The plant's parameters are ``nominal.scaled(mass_factor)`` (masses and inertias of links
    and object), then each entry of ``factors`` multiplies its field, then ``random`` draws.
    """

    mass_factor: Positive = Field(1.3, description="plant masses and inertias = nominal x this (paper: 1.3)")
    factors: dict[Scalable, Positive] = Field(default_factory=dict,
                                              description="per-field factors, applied after mass_factor")
    random: RandomFactors | None = Field(None, description="seeded random factors (needs top-level seed)")

    def perturb(self, nominal: PlantParams, seed: int | None) -> PlantParams:
        """The plant's parameters for nominal parameters ``nominal``."""
        params = nominal.scaled(self.mass_factor).scaled_by(**self.factors)
        if self.random is not None:
            rng = np.random.default_rng([0 if seed is None else seed, 1])   # stream 1: uncertainty
            draws = rng.uniform(self.random.low, self.random.high, size=len(self.random.fields))
            params = params.scaled_by(**{f: float(d) for f, d in zip(self.random.fields, draws)})
        return params


class TimingSection(_Model):
    """Time grid ``t_k = k h``, k = 0 .. floor(duration / h)."""

    duration: Positive = Field(3.0, description="s; the last step ends at the largest k h <= duration")
    control_period: Positive = Field(1e-3, description="s; h, the zero-order hold of tau")
    plant_step: Positive = Field(_S.step, description="s; the FMU's largest internal RK4 step: each period h is "
                                                      "split into ceil(h / plant_step) equal RK4 steps, so if h is "
                                                      "not a multiple the plant steps by h / ceil(h / plant_step)")

    @model_validator(mode="after")
    def _fits(self) -> "TimingSection":
        if self.control_period > self.duration:
            raise _expected(f"control_period <= duration, got control_period = {self.control_period}, "
                            f"duration = {self.duration}")
        return self

    @property
    def steps(self) -> int:
        """Number of control periods K (the grid has K + 1 points)."""
        return int(np.floor(self.duration / self.control_period + 1e-9))


def _plot_names(x: Any) -> tuple[str, ...]:
    if x == "all":
        return PLOT_NAMES
    if not (isinstance(x, (list, tuple)) and all(isinstance(v, str) and v in PLOT_NAMES for v in x)):
        raise _expected(f'"all" or a list of plot names ({", ".join(PLOT_NAMES)})')
    return tuple(x)


PlotNames = Annotated[tuple[str, ...], BeforeValidator(_plot_names),
                      WithJsonSchema({"anyOf": [{"const": "all"},
                                                {"type": "array", "items": {"enum": list(PLOT_NAMES)}}]})]


class OutputsSection(_Model):
    """What the report draws."""

    plots: PlotNames = Field(PLOT_NAMES, description='plots to draw: "all" or a list of names')
    animation: bool = Field(True, description="write animation.gif")


class DivergenceSection(_Model):
    """When a run is stopped as diverged (besides NaN and FMU errors)."""

    max_abs_error: _vector(3, "positive", "m, m, rad") = Field(
        (0.1, 0.1, 0.5), description="bound on |z_d - z| per axis (m, m, rad)")


class Ablation(_Model):
    """A variant of the experiment: the same file with these overrides, every controller re-run."""

    name: Name
    set: dict[str, Any] = Field(description="dotted key -> value (override syntax of --set)")


def _range_or_list(x: Any) -> Any:
    if isinstance(x, list):
        if not x:
            raise _expected("a non-empty list or {start, stop, num | step}")
        return tuple(x)
    if isinstance(x, dict):
        return SweepRange.model_validate(x)
    raise _expected("a non-empty list or {start, stop, num | step}")


class SweepRange(_Model):
    """``start`` to ``stop`` inclusive, in ``num`` points or steps of ``step``."""

    start: Number
    stop: Number
    num: int | None = Field(None, ge=1)
    step: Positive | None = None

    @model_validator(mode="after")
    def _one(self) -> "SweepRange":
        if (self.num is None) == (self.step is None):
            raise _expected("exactly one of num and step")
        return self


SweepValues = Annotated[tuple[Any, ...] | SweepRange, BeforeValidator(_range_or_list)]


class SweepSection(_Model):
    """Variants for ``dualarm batch`` (expanded there; ``dualarm run`` refuses files with one)."""

    grid: dict[str, SweepValues] = Field(default_factory=dict, description="dotted key -> values; full product")
    zip: tuple[dict[str, tuple[Any, ...]], ...] = Field((), description="groups of keys varied together")
    seeds: int | None = Field(None, ge=1, description="Monte Carlo: repeat every variant with this many seeds")

    @model_validator(mode="after")
    def _zip_lengths(self) -> "SweepSection":
        for group in self.zip:
            lengths = {len(v) for v in group.values()}
            if len(lengths) > 1:
                raise _expected(f"lists of one length in each zip group, got lengths {sorted(lengths)}")
        return self


# ---------------------------------------------------------------------------- controllers
def _controller_settings_class(type_name: str) -> type[BaseModel]:
    cls = controller_class(type_name)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise TypeError(f"{type_name} is not a Controller subclass")
    return cls.Settings


class ControllerSpec(_Model):
    """One controller to compare: ``{name, type, ...settings}`` in the file.

    ``type`` is a registry name or ``package.module:ClassName``; the other keys are checked
    by that class's ``Settings`` model.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

    name: Name
    type: str
    settings: SerializeAsAny[BaseModel]

    @model_validator(mode="before")
    @classmethod
    def _from_flat(cls, data: Any) -> Any:
        if isinstance(data, dict) and "settings" not in data and "type" in data:
            rest = {k: v for k, v in data.items() if k not in ("name", "type")}
            return {"name": data.get("name"), "type": data["type"],
                    "settings": _controller_settings_class(data["type"]).model_validate(rest)}
        return data

    @model_serializer(mode="wrap")
    def _to_flat(self, handler: Any) -> dict[str, Any]:
        out = handler(self)
        return {"name": out["name"], "type": out["type"], **out["settings"]}

    @property
    def cls(self) -> type[Controller]:
        """The controller class."""
        return controller_class(self.type)


# ------------------------------------------------------------------------------ the config
class ExperimentConfig(_Model):
    """One experiment: a plant, a path, a disturbance, controllers to compare, and how to run them."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

    name: Name = Field(description="run name; results go to reports/<name>/")
    description: str = ""
    seed: int | None = Field(None, description="seeds the disturbance noise and random uncertainty")
    plant: PlantSection = PlantSection()
    uncertainty: UncertaintySection = UncertaintySection()
    trajectory: TrajectorySettings = Field(default_factory=TrajectorySettings)
    disturbance: DisturbanceSettings = Field(default_factory=DisturbanceSettings)
    controllers: tuple[ControllerSpec, ...] = Field(min_length=1)
    baseline: Name | None = Field("ftsmc", description="controller the improvement % is measured against; "
                                                       "if left at the default and absent, no improvement %")
    timing: TimingSection = TimingSection()
    outputs: OutputsSection = OutputsSection()
    divergence: DivergenceSection = DivergenceSection()
    ablations: tuple[Ablation, ...] = ()
    sweep: SweepSection | None = None

    @property
    def baseline_name(self) -> str | None:
        """The baseline controller's name, or None if the config has none."""
        names = [c.name for c in self.controllers]
        return self.baseline if self.baseline in names else None

    def nominal_params(self) -> PlantParams:
        """The controller's nominal parameters."""
        return self.plant.params()

    def plant_config(self) -> PlantConfig:
        """What the FMU is initialised with: perturbed parameters, initial state, integrator."""
        return PlantConfig(params=self.uncertainty.perturb(self.nominal_params(), self.seed),
                           initial=InitialState(z=self.plant.initial.z, dz=self.plant.initial.dz),
                           integrator=IntegratorSettings(step=self.timing.plant_step,
                                                         max_condition=self.plant.max_condition))


# --------------------------------------------------------------------------- YAML loading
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


# ------------------------------------------------------------------------------ overrides
def format_path(loc: Sequence[str | int]) -> str:
    """``("controllers", 1, "gamma")`` -> ``controllers[1].gamma``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(file)"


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
    """A copy of ``raw`` with each ``KEY=VALUE`` applied in order (VALUE parsed by ``yaml.safe_load``).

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
        head = f"{source} (--set {item})"
        key, sep, text = item.partition("=")
        if not sep:
            errors.append(f"{head}: (override): expected KEY=VALUE, got {_show(item)}")
            continue
        try:
            value = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError as exc:
            errors.append(f"{head}: {key}: expected one YAML value, got {_show(text)} "
                          f"({getattr(exc, 'problem', exc)})")
            continue
        try:
            set_key(out, key.strip(), value)
        except ValueError as exc:
            errors.append(f"{head}: {exc}")
    return out, errors


# ----------------------------------------------------------------------------- validation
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
        return f"unknown key{keys}, got {_show(err['input'])}"
    if kind == "missing":
        return "expected a value (required key), got nothing"
    if kind == "expected":
        return f"{err['msg']}, got {_show(err['input'])}"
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


def _validate_controllers(items: Any, source: str, errors: list[str]) -> list[ControllerSpec] | Any:
    if not isinstance(items, list):
        return items          # the model reports the type error
    specs: list[ControllerSpec] = []
    seen: dict[str, int] = {}
    known = ", ".join(CONTROLLERS)
    for i, item in enumerate(items):
        where = f"{source}: controllers[{i}]"
        if not isinstance(item, dict):
            errors.append(f"{where}: expected a mapping with name and type, got {_show(item)}")
            continue
        ok = True
        name = item.get("name")
        try:
            _check_name(name)
        except PydanticCustomError as exc:
            errors.append(f"{where}.name: {exc.message()}, got {_show(name) if 'name' in item else 'nothing'}")
            ok = False
        else:
            if name in seen:
                errors.append(f"{where}.name: expected a name not used by another controller "
                              f"(controllers[{seen[name]}] is also named so), got {_show(name)}")
                ok = False
            seen.setdefault(name, i)
        type_name = item.get("type")
        try:
            if not isinstance(type_name, str):
                raise TypeError
            settings_cls = _controller_settings_class(type_name)
        except (TypeError, KeyError, ValueError, ImportError, AttributeError):
            errors.append(f"{where}.type: expected one of {known} or \"package.module:ClassName\" "
                          f"naming a Controller subclass, got {_show(type_name) if 'type' in item else 'nothing'}")
            continue
        rest = {k: v for k, v in item.items() if k not in ("name", "type")}
        try:
            settings = settings_cls.model_validate(rest)
        except ValidationError as exc:
            errors.extend(pydantic_errors(exc, source, settings_cls, ("controllers", i)))
            continue
        if ok:
            specs.append(ControllerSpec(name=name, type=type_name, settings=settings))
    return specs


_KINEMATIC_FIELDS = ("link_lengths", "bases", "elbows", "grasp_points", "hand_angles")


def _path_condition(chain: ClosedChain, z_d: np.ndarray) -> np.ndarray:
    """Worst arm Jacobian condition number at each pose of ``z_d`` (N, 3), at rest; raises PlantError."""
    evaluate, condition = chain.evaluate, chain.condition
    return np.array([condition(evaluate(x, y, theta, 0.0, 0.0, 0.0)) for x, y, theta in z_d.tolist()])


class _PathInputs(_Model):
    """What the path check depends on: the sections of an experiment that fix geometry and path."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    seed: int | None = None
    plant: PlantSection = PlantSection()
    uncertainty: UncertaintySection = UncertaintySection()
    trajectory: TrajectorySettings = Field(default_factory=TrajectorySettings)


def _check_path(raw: Mapping, source: str) -> list[str]:
    """Waypoints reachable and the sampled path clear of singular poses, for nominal and plant geometry.

    Runs whenever the sections it needs are valid, even if other parts of the file are not
    (so these errors are listed with the rest). The path is sampled at 1000 points (2 ms apart
    on the paper's path), then 200 more around the worst sample, so a path that grazes a
    singular pose between samples is still caught.
    """
    try:
        inputs = _PathInputs.model_validate(raw)
    except ValidationError:
        return []     # reported by the full validation
    return [f"{source}: {problem}" for problem in _path_problems(inputs)]


#: Memo of :func:`_geometry_problems`: (trajectory JSON, kinematic fields, max_condition) -> problems.
#: The check depends on nothing else, so a sweep over masses, seeds or gains checks its path once.
_PATH_PROBLEMS: dict[tuple, list[tuple[str, str]]] = {}
_PATH_MEMO_SIZE = 256


def _path_problems(config: _PathInputs) -> list[str]:
    """The problems of :func:`_check_path`, each ``<key path>: expected ..., got ...``."""
    limit = config.plant.max_condition
    nominal = config.plant.params()
    plant = config.uncertainty.perturb(nominal, config.seed)
    geometries = [("", nominal)]
    if any(getattr(nominal, f) != getattr(plant, f) for f in _KINEMATIC_FIELDS):
        geometries = [(" (nominal geometry)", nominal), (" (plant geometry)", plant)]
    path_key = json.dumps(config.trajectory.model_dump(mode="json"), sort_keys=True)
    errors: list[str] = []
    for which, params in geometries:
        key = (path_key, tuple(getattr(params, f) for f in _KINEMATIC_FIELDS), limit)
        if key not in _PATH_PROBLEMS:
            if len(_PATH_PROBLEMS) >= _PATH_MEMO_SIZE:
                _PATH_PROBLEMS.clear()
            _PATH_PROBLEMS[key] = _geometry_problems(config.trajectory, ClosedChain(params), limit)
        errors.extend(head + which + tail for head, tail in _PATH_PROBLEMS[key])
    return errors


def _geometry_problems(trajectory: TrajectorySettings, chain: ClosedChain, limit: float) -> list[tuple[str, str]]:
    """The path's problems on one geometry, each split where the geometry's name goes: (head, tail)."""
    problems: list[tuple[str, str]] = []
    for j, wp in enumerate(trajectory.waypoints):
        try:
            chain.configuration(np.asarray(wp, dtype=float))
        except PlantError as exc:
            problems.append((f"trajectory.waypoints[{j}]: expected a pose both arms can reach",
                             f", got {_show(list(wp))} ({exc})"))
    if problems:
        return problems
    path = QuinticPath(trajectory)
    t = np.linspace(0.0, path.duration, 1000)
    try:
        cond = _path_condition(chain, path.evaluate(t)[0])
        k = int(np.argmax(cond))
        t = np.concatenate([t, np.linspace(t[max(k - 1, 0)], t[min(k + 1, t.size - 1)], 200)])
        cond = np.concatenate([cond, _path_condition(chain, path.evaluate(t[1000:])[0])])
    except PlantError as exc:
        return [("trajectory: expected a path both arms can follow", f", got: {exc}")]
    k = int(np.argmax(cond))
    if not cond[k] <= limit:
        z_k = path.evaluate(t[k:k + 1])[0][0]
        problems.append(("trajectory: expected a path clear of singular poses",
                         f" (arm Jacobian condition <= plant.max_condition = {limit:g}), got condition "
                         f"{cond[k]:.3g} at t = {t[k]:.4f} s, z_d = {_show(z_k.round(6).tolist())}"))
    return problems


def _check_ablations(raw: dict, config: ExperimentConfig, source: str) -> list[str]:
    errors = []
    names: dict[str, int] = {}
    for i, ab in enumerate(config.ablations):
        where = f"{source}: ablations[{i}] ({ab.name})"
        if ab.name in names:
            errors.append(f"{source}: ablations[{i}].name: expected a name not used by another ablation "
                          f"(ablations[{names[ab.name]}]), got {_show(ab.name)}")
        names.setdefault(ab.name, i)
        variant, problems = _apply_ablation(raw, ab)
        errors.extend(f"{where}: {p}" for p in problems)
        try:
            validate(variant, where)
        except ConfigError as exc:
            errors.extend(exc.errors)
    return errors


def _apply_ablation(raw: Mapping, ablation: Ablation) -> tuple[dict, list[str]]:
    base = {k: v for k, v in copy.deepcopy(dict(raw)).items() if k not in ("ablations", "sweep")}
    problems = []
    for key, value in ablation.set.items():
        if key.split(".")[0].split("[")[0] in ("ablations", "sweep", "name"):
            problems.append(f"set.{key}: expected a key other than name, ablations and sweep, got {_show(key)}")
            continue
        try:
            set_key(base, key, copy.deepcopy(value))
        except ValueError as exc:
            problems.append(f"set: {exc}")
    return base, problems


def variant_raw(raw: Mapping, ablation: Ablation, source: str = "config") -> dict:
    """The raw config of an ablation variant: ``raw`` without ablations and sweep, plus the variant's ``set``.

    Raises
    ------
    ConfigError
        If a ``set`` key cannot address ``raw``.
    """
    variant, problems = _apply_ablation(raw, ablation)
    if problems:
        raise ConfigError([f"{source}: ablation {ablation.name}: {p}" for p in problems])
    return variant


def validate(raw: Mapping, source: str, *, for_run: bool = False) -> ExperimentConfig:
    """Check a raw config (from :func:`load_raw` / :func:`apply_overrides`) completely.

    Parameters
    ----------
    raw : mapping
        The file's content.
    source : str
        Named at the start of every error (the file path).
    for_run : bool
        If True, a ``sweep`` block is an error (``dualarm run`` runs one experiment).

    Raises
    ------
    ConfigError
        With every problem found: schema errors, controller settings, duplicate names,
        unreachable waypoints or a path through a singular pose, bad ablations.
    """
    errors: list[str] = []
    data = dict(raw)
    if "controllers" in data:
        data["controllers"] = _validate_controllers(data["controllers"], source, errors)
    try:
        config = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        found = pydantic_errors(exc, source, ExperimentConfig)
        if errors and isinstance(raw.get("controllers"), list) and raw["controllers"]:
            # every item failed and was reported above; "at least 1 item" would be noise
            found = [e for e in found if not e.startswith(f"{source}: controllers: ")]
        errors.extend(found)
        config = None
    if config is not None:
        if "baseline" in data and config.baseline is not None and config.baseline_name is None:
            errors.append(f"{source}: baseline: expected the name of a controller "
                          f"({', '.join(c.name for c in config.controllers)}) or null, got {_show(config.baseline)}")
        if config.uncertainty.random is not None and config.seed is None:
            errors.append(f"{source}: seed: expected an integer seed for uncertainty.random, got null")
        errors.extend(_check_ablations(dict(raw), config, source))
    errors.extend(_check_path(raw, source))
    if for_run and raw.get("sweep") is not None:
        errors.append(f"{source}: sweep: expected no sweep block in a file for 'dualarm run' "
                      f"(run sweeps with 'dualarm batch {source}'), got {_show(raw['sweep'])}")
    if errors:
        raise ConfigError(errors)
    return config


def load_experiment(path: Path | str, overrides: Sequence[str] = (), *, for_run: bool = False) -> ExperimentConfig:
    """Load, override and validate an experiment file (:func:`load_raw`, :func:`apply_overrides`, :func:`validate`)."""
    source = str(path)
    raw, errors = _apply_overrides(load_raw(path), overrides, source)
    try:
        config = validate(raw, source, for_run=for_run)
    except ConfigError as exc:
        errors += exc.errors
    if errors:
        raise ConfigError(errors)
    return config


# ------------------------------------------------------------------------------ the schema
def json_schema() -> dict:
    """JSON Schema (draft 2020-12) of experiment files, for editors.

    Each controller item is one of the registered types: ``{name, type, ...}`` with the keys
    of that type's ``Settings`` model.
    """
    schema = ExperimentConfig.model_json_schema(mode="validation")
    defs = schema.setdefault("$defs", {})
    variants = []
    for type_name, cls in CONTROLLERS.items():
        sub = cls.Settings.model_json_schema(mode="validation", ref_template="#/$defs/{model}")
        defs.update(sub.pop("$defs", {}))
        props = {"name": {"type": "string", "pattern": "^[A-Za-z0-9][A-Za-z0-9_.-]*$"},
                 "type": {"const": type_name}, **sub.get("properties", {})}
        variants.append({"type": "object", "title": type_name, "properties": props,
                         "required": ["name", "type", *sub.get("required", [])], "additionalProperties": False})
    defs["ControllerSpec"] = {"description": ControllerSpec.__doc__.split("\n")[0], "oneOf": variants}
    schema["title"] = "dualarm experiment file"
    return schema


# ------------------------------------------------------------------------------ the CLI
def cli_validate(args: Any) -> int:
    """``dualarm validate FILE... [--set K=V ...]``: print ``FILE: ok`` or every error; exit 2 if any."""
    status = EXIT_OK
    for path in args.files:
        try:
            load_experiment(path, getattr(args, "overrides", []) or [])
        except ConfigError as exc:
            print("\n".join(exc.errors), file=sys.stderr)
            status = EXIT_BAD_INPUT
        else:
            print(f"{path}: ok")
    return status


def cli_schema(args: Any) -> int:
    """``dualarm schema``: print the JSON Schema of experiment files."""
    print(json.dumps(json_schema(), indent=2))
    return EXIT_OK
