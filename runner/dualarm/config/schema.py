"""The schema of experiment files: every section as a frozen pydantic model, and its JSON Schema."""

from __future__ import annotations

import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, SerializeAsAny, WithJsonSchema, model_serializer,
                      model_validator)

from dualarm.controllers import CONTROLLERS, Controller, controller_class
from dualarm.controllers.user_code import module_folder
from dualarm.disturbance import DisturbanceSettings
from dualarm.paper import TABLES, match_controllers
from dualarm.plot_names import PLOT_NAMES
from dualarm import timeseries_keep
from dualarm.trajectory import TrajectorySettings
from dualarm_plant import InitialState, IntegratorSettings, PlantConfig, PlantParams

from .fields import (PHYSICAL_BOUND, Elbows, Factor, Name, Number, PhysicalPositive, Positive, Seed, _Model, _number,
                     _per_arm, _vector)
from .limits import (CONFIRM_BATCH_RUNS, MAX_BATCH_RUNS, MAX_RUN_BYTES, MAX_STEPS, MAX_SUBSTEPS, format_bytes,
                     sweep_run_count, timing_problem)
from .loading import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES
from .messages import _expected


_P = PlantParams()
_I = InitialState()
_S = IntegratorSettings()


class InitialSection(_Model):
    """Object state at the start time (the FMU's initial state)."""

    z: _vector(3, unit="m, m, rad") = Field(_I.z, description="object pose x, y (m), theta (rad)")
    dz: _vector(3, unit="m/s, m/s, rad/s") = Field(_I.dz, description="object velocity")
    q: _vector(6, unit="rad") | None = Field(
        None, description="point contact only: joint angles at t = 0 (arm 1 joints 1-3, then arm 2), states of "
                          "their own; null places the hands at their grasp points at z (inverse kinematics)")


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
    object_mass: PhysicalPositive = Field(_P.object_mass, description="kg")
    object_inertia: PhysicalPositive = Field(_P.object_inertia, description="kg m^2, about the centre of mass")
    object_size: _vector(2, "positive", "m") = Field(_P.object_size,
                                                     description="m, width and height (drawing; the width is the "
                                                                 "point contact's L)")
    gravity: _number("non-negative", PHYSICAL_BOUND) = Field(_P.gravity, description="m/s^2, along -y")
    grasp: Literal["rigid", "point_contact"] = Field(
        _P.grasp, description="rigid: each hand welded to its grasp point (math.md); point_contact: the authors' "
                              "Simulink model, each hand held along the object's normal only, joint angles "
                              "integrated (the FMU's structural parameter grasp)")
    point_contact_E: Literal["corrected", "printed"] = Field(
        _P.point_contact_E, description="point contact: E(3,4) = -L/2 (corrected, their F_force.m) or +L/2 "
                                        "(printed, their plant and controller)")
    point_contact_Y2: Literal["corrected", "printed"] = Field(
        _P.point_contact_Y2, description="point contact: Y2 with cos(theta) (corrected) or sin(theta) (printed, "
                                         "their Y2_position.m)")
    initial: InitialSection = InitialSection()
    max_condition: Positive = Field(_S.max_condition,
                                    description="largest arm Jacobian condition number the plant (and the path "
                                                "check) accepts")
    fmi: Literal[2, 3] = Field(2, description="FMI version of the plant FMU the run steps: 2 (2.0) or 3 (3.0, "
                                              "the native FMU built by build-fmu --fmi 3); the same C, the same "
                                              "results")

    def params(self) -> PlantParams:
        """The nominal :class:`PlantParams`."""
        fields = self.model_dump(exclude={"initial", "max_condition", "fmi"})
        return PlantParams(**{k: _as_tuple(v) for k, v in fields.items()})


def _as_tuple(v: Any) -> Any:
    return tuple(_as_tuple(x) for x in v) if isinstance(v, (list, tuple)) else v


Scalable = Literal["link_masses", "link_inertias", "link_com", "link_lengths", "object_mass", "object_inertia",
                   "gravity"]


class RandomFactors(_Model):
    """Seeded random factors, one per listed field, uniform in [low, high] (top-level ``seed``)."""

    fields: tuple[Scalable, ...] = ("link_masses", "link_inertias", "object_mass", "object_inertia")
    low: Factor = 0.7
    high: Factor = 1.3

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

    mass_factor: Factor = Field(1.3, description="plant masses and inertias = nominal x this (paper: 1.3)")
    factors: dict[Scalable, Factor] = Field(default_factory=dict,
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
        problem = timing_problem(self.duration, self.control_period, self.plant_step)
        if problem is not None:
            raise _expected(problem.removeprefix("expected "))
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


def _timeseries_setting(x: Any) -> str:
    try:
        return timeseries_keep.parse(x)
    except ValueError:
        raise _expected(timeseries_keep.EXPECTED) from None


TimeseriesSetting = Annotated[str, BeforeValidator(_timeseries_setting), WithJsonSchema(timeseries_keep.JSON_SCHEMA)]


class OutputsSection(_Model):
    """What a run keeps and what the report draws."""

    plots: PlotNames = Field(PLOT_NAMES, description='plots to draw: "all" or a list of names')
    animation: bool = Field(True, description="write animation.gif")
    stability: bool = Field(True, description="predict each controller's stability (dualarm stability, 0.3-2 s "
                                              "per controller) into metrics.json and the report; false for "
                                              "large sweeps that do not need it")
    timeseries: TimeseriesSetting = Field(
        timeseries_keep.FULL, description='timeseries/<controller>.csv rows kept: "full" (every control step), '
                                          '"every N steps" (and the last row) or "none" (no timeseries, plots or '
                                          f'animation; metrics unchanged). Default: full; a batch\'s runs: '
                                          f'"{timeseries_keep.BATCH_DEFAULT}" unless the file sets it')


class DivergenceSection(_Model):
    """When a run is stopped as diverged (besides NaN and FMU errors), and when a finished run is
    marked as oscillating (``dualarm.oscillation``)."""

    max_abs_error: _vector(3, "positive", "m, m, rad") = Field(
        (0.1, 0.1, 0.5), description="bound on |z_d - z| per axis (m, m, rad)")
    start_transient: Positive = Field(
        0.5, description="s; the torque check (dualarm.oscillation) skips the run's first this many seconds "
                         "(weights from zero, a reaching phase)")
    limit_cycle_amplitude: Positive = Field(
        0.17, description="a run is 'oscillating' where its torques move, above 15 Hz and beyond 3 x the "
                          "disturbance there, by more than this x the torque the path needs (RMS per joint; "
                          "the labelled set's smooth runs: <= 0.042, its limit cycles: >= 0.52 but one small "
                          "growing oscillation at 0.003; dualarm bench oscillation)")
    max_torque_factor: Positive = Field(
        10.0, description="a torque past this x the torque the path needs (the plant's inverse dynamics plus "
                          "the disturbance's peak), after start_transient, is physically absurd: never 'ok'")


class MetricsSection(_Model):
    """What the metrics are computed over, besides the whole run."""

    window: tuple[Annotated[float, Field(ge=0.0, allow_inf_nan=False)],
                  Annotated[float, Field(gt=0.0, allow_inf_nan=False)] | None] = Field(
        (1.0, None), description="s; [t0, t1] of the window metrics (t1 null: to the end of the run)")

    @model_validator(mode="after")
    def _ordered(self) -> "MetricsSection":
        t0, t1 = self.window
        if t1 is not None and not t1 > t0:
            raise _expected(f"window [t0, t1] with t1 > t0 (or t1 null), got [{t0}, {t1}]")
        return self


class PaperSection(_Model):
    """What the report compares this run with (``dualarm.paper``): ``paper: table1`` or the mapping form.

    ``table1`` is the paper's Table 1 (RMSE and improvement of FTSMC and NN-FTSMC) and its Figs. 2-5;
    its FTSMC is the file's controller of type ``ftsmc`` and its NN-FTSMC the one of type ``nn_ftsmc``,
    or the controllers the mapping names (of those types).
    """

    table: Literal[TABLES] = Field(description="the paper's results to compare with: table1 (Table 1, Figs. 2-5)")
    ftsmc: Name | None = Field(None, description="the controller (type ftsmc) standing for the paper's FTSMC; "
                                                 "default: the file's one controller of type ftsmc")
    nn_ftsmc: Name | None = Field(None, description="the controller (type nn_ftsmc) standing for the paper's "
                                                    "NN-FTSMC; default: the file's one controller of type nn_ftsmc")

    @model_validator(mode="before")
    @classmethod
    def _from_shorthand(cls, x: Any) -> Any:
        if isinstance(x, str):
            if x not in TABLES:
                raise _expected(f"{' or '.join(TABLES)}, a mapping (table, ftsmc, nn_ftsmc) or null")
            return {"table": x}
        return x

    @model_serializer(mode="wrap")
    def _shorthand(self, handler: Any) -> Any:
        out = handler(self)
        return out["table"] if out["ftsmc"] is None and out["nn_ftsmc"] is None else out


PaperKey = Annotated[PaperSection | None,
                     WithJsonSchema({"anyOf": [{"enum": list(TABLES)},
                                               PaperSection.model_json_schema(mode="validation"), {"type": "null"}]})]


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
    num: int | None = Field(None, ge=1, strict=True)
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
    cases: tuple[Ablation, ...] = Field((), description="named conditions, each a set of overrides "
                                                        "({name, set}, as an ablation); one run per case")
    seeds: int | None = Field(None, ge=1, strict=True,
                              description="Monte Carlo: repeat every variant with this many seeds")

    @model_validator(mode="after")
    def _zip_lengths(self) -> "SweepSection":
        names = [case.name for case in self.cases]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise _expected(f"cases with distinct names, got {', '.join(repeated)} more than once")
        for group in self.zip:
            lengths = {len(v) for v in group.values()}
            if len(lengths) > 1:
                raise _expected(f"lists of one length in each zip group, got lengths {sorted(lengths)}")
        runs = self.run_count()
        if not runs <= MAX_BATCH_RUNS:
            raise _expected(f"at most {MAX_BATCH_RUNS} runs per batch (grid x zip x seeds, the limit), "
                            f"got {runs:.4g} runs")
        return self

    def run_count(self) -> float:
        """Runs this block expands to (counted, not built; a float, as it may be astronomically large)."""
        return sweep_run_count(self.model_dump(mode="python"))


# ---------------------------------------------------------------------------- controllers
def _controller_settings_class(type_name: str, folders: Sequence[Path] = ()) -> type[BaseModel]:
    cls = controller_class(type_name, folders)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise TypeError(f"{type_name} is not a Controller subclass")
    settings = getattr(cls, "Settings", None)
    if not (isinstance(settings, type) and issubclass(settings, BaseModel)):
        raise TypeError(f"{type_name}.Settings is not a pydantic model")
    return settings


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

    def __reduce__(self) -> tuple:
        """Pickled with the folder its ``module:Class`` was loaded from, so that another process (a batch
        worker) imports the module from there before it unpickles the settings (their class is the user's)."""
        module = self.type.partition(":")[0] if ":" in self.type else None
        folder = module_folder(module) if module else None
        return _unpickle_spec, (self.name, self.type, None if folder is None else str(folder),
                                pickle.dumps(self.settings))


def _unpickle_spec(name: str, type_name: str, folder: str | None, settings: bytes) -> ControllerSpec:
    """The inverse of :meth:`ControllerSpec.__reduce__`."""
    controller_class(type_name, () if folder is None else (Path(folder),))
    return ControllerSpec.model_construct(name=name, type=type_name, settings=pickle.loads(settings))


# ------------------------------------------------------------------------------ the config
class ExperimentConfig(_Model):
    """One experiment: a plant, a path, a disturbance, controllers to compare, and how to run them."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

    name: Name = Field(description="run name; results go to reports/<name>/")
    description: str = ""
    seed: Seed | None = Field(None, description="seeds the disturbance noise and random uncertainty (0 <= seed < 2^64)")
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
    metrics: MetricsSection = MetricsSection()
    ablations: tuple[Ablation, ...] = ()
    sweep: SweepSection | None = None
    paper: PaperKey = Field(None, description="compare the report with the paper: table1 (its Table 1 and Figs. "
                                              "2-5), or null (default: a report of this file's controllers only)")

    @property
    def baseline_name(self) -> str | None:
        """The baseline controller's name, or None if the config has none."""
        names = [c.name for c in self.controllers]
        return self.baseline if self.baseline in names else None

    @property
    def paper_controllers(self) -> dict[str, str]:
        """The paper's role ("ftsmc", "nn_ftsmc") -> the name of the controller standing for it (empty without
        ``paper``); :func:`dualarm.paper.match_controllers` on the validated file."""
        if self.paper is None:
            return {}
        return match_controllers({"ftsmc": self.paper.ftsmc, "nn_ftsmc": self.paper.nn_ftsmc},
                                 [(c.name, c.type) for c in self.controllers])[0]

    def nominal_params(self) -> PlantParams:
        """The controller's nominal parameters."""
        return self.plant.params()

    def plant_config(self) -> PlantConfig:
        """What the FMU is initialised with: perturbed parameters, initial state, integrator."""
        return PlantConfig(params=self.uncertainty.perturb(self.nominal_params(), self.seed),
                           initial=InitialState(z=self.plant.initial.z, dz=self.plant.initial.dz,
                                                q=self.plant.initial.q),
                           integrator=IntegratorSettings(step=self.timing.plant_step,
                                                         max_condition=self.plant.max_condition))



#: A ``module:Class`` controller type: a dotted module name, a colon, a class name.
USER_TYPE_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$"


def json_schema() -> dict:
    """JSON Schema (draft 2020-12) of experiment files, for editors.

    Each controller item is one of the registered types: ``{name, type, ...}`` with the keys
    of that type's ``Settings`` model, or a ``module:Class`` type with any other keys (its ``Settings``,
    unknown to the schema, checks them). ``extends`` names another file; with it, no key is required
    (the merged file is checked by ``dualarm validate``). Numbers are numbers, never strings: the loader
    reads ``1.0e4`` as a float (YAML 1.2), so give the schema the loaded values
    (:func:`dualarm.config.load_raw`, :func:`dualarm.config.load_composed`).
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
    variants.append({"type": "object", "title": "module:Class (a controller of your own)",
                     "description": "a Controller subclass in a module beside the experiment file (searched "
                                    "first) or installed; its other keys are checked by its Settings when the "
                                    "file is validated",
                     "properties": {"name": {"type": "string", "pattern": "^[A-Za-z0-9][A-Za-z0-9_.-]*$"},
                                    "type": {"type": "string", "pattern": USER_TYPE_PATTERN}},
                     "required": ["name", "type"]})
    defs["ControllerSpec"] = {"description": ControllerSpec.__doc__.split("\n")[0], "oneOf": variants}
    # a file that extends another may leave out what that one sets: name and controllers are required of the
    # merged file (dualarm validate checks it), and of a file that extends nothing
    schema["properties"]["extends"] = {"type": "string", "description": "path of an experiment file this one "
                                       "changes (relative to this file's folder): mappings merge, lists replace"}
    required = schema.pop("required")
    schema["if"] = {"required": ["extends"]}
    schema["else"] = {"required": required}
    schema["title"] = "dualarm experiment file"
    schema["description"] = limits_text()
    return schema


def limits_text() -> str:
    """The limits a JSON Schema cannot state, in one paragraph (``dualarm schema`` prints it as the description)."""
    return (f"Checked by 'dualarm validate' besides this schema: a regular UTF-8 file of at most {MAX_FILE_BYTES} "
            f"bytes; YAML nesting <= {MAX_DEPTH} levels and <= {MAX_NODES} nodes counting alias expansions; "
            f"duration / control_period <= {MAX_STEPS}; control_period / plant_step <= {MAX_SUBSTEPS}; estimated "
            f"timeseries memory of a run with its ablations <= {format_bytes(MAX_RUN_BYTES)}; <= {MAX_BATCH_RUNS} "
            f"runs per batch, more than {CONFIRM_BATCH_RUNS} only with 'dualarm batch --yes'; plant.initial.z "
            f"reachable by the plant within plant.max_condition.")
