"""Complete validation of a raw config: schema, controllers, baseline, seed, ablations, the path."""

from __future__ import annotations

import copy
import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from pydantic_core import PydanticCustomError

from dualarm.controllers import CONTROLLERS
from dualarm.paper import match_controllers
from dualarm.plot_names import PLOT_NAMES
from dualarm.suggest import did_you_mean
from dualarm_plant import Plant, PlantConfig, PlantError
from dualarm_plant.flat import flatten, unflatten

from .fields import _check_name
from .limits import MAX_RUN_BYTES, format_bytes, run_memory_bytes
from .extends import load_composed
from .messages import ConfigError, _show, format_path, pydantic_errors
from .overrides import _apply_overrides, set_key
from .path_check import _check_path
from .schema import Ablation, ControllerSpec, ExperimentConfig, _controller_settings_class


def _validate_controllers(items: Any, source: str, errors: list[str],
                          folders: Sequence[Path] = ()) -> list[ControllerSpec] | Any:
    """The controllers' specs (each checked by its type's ``Settings``); their problems go to ``errors``.
    ``folders`` are searched first for ``module:Class`` types."""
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
            settings_cls = _controller_settings_class(type_name, folders)
        except (TypeError, KeyError, ValueError, ImportError, AttributeError) as exc:
            found = _show(type_name) if "type" in item else "nothing"
            if isinstance(type_name, str) and ":" in type_name:
                errors.append(f"{where}.type: expected \"module:ClassName\" naming a Controller subclass (the "
                              f"module beside the file, or installed), got {found} ({str(exc)[:1000]})")
            else:
                hint = did_you_mean(type_name, CONTROLLERS) if isinstance(type_name, str) else ""
                errors.append(f"{where}.type: expected one of {known} or \"module:ClassName\" (a controller of "
                              f"your own), got {found}{hint}")
            continue
        rest = {k: v for k, v in item.items() if k not in ("name", "type")}
        try:
            settings = settings_cls.model_validate(rest)
        except ValidationError as exc:
            errors.extend(pydantic_errors(exc, source, settings_cls, ("controllers", i)))
            continue
        except Exception as exc:      # a user's Settings validator that raises something pydantic does not wrap
            errors.append(f"{where}: expected settings that {type_name}.Settings accepts, got an error from it: "
                          f"{type(exc).__name__}: {str(exc)[:200]}")
            continue
        if ok:
            specs.append(ControllerSpec(name=name, type=type_name, settings=settings))
    return specs



def _refused_names(items: Any, specs: Any) -> set[str]:
    """The names (as written) of the controllers :func:`_validate_controllers` refused; ``"?"`` for one
    without a usable name."""
    if not isinstance(items, list) or not isinstance(specs, list):
        return set()
    kept = {spec.name for spec in specs}
    names = [item.get("name") if isinstance(item, dict) else None for item in items]
    refused = {n if isinstance(n, str) else "?" for n in names if n not in kept}
    return refused if len(specs) < len(items) else set()


def _check_paper(config: ExperimentConfig, source: str) -> list[str]:
    """``paper`` matches the paper's controllers to the file's (:func:`dualarm.paper.match_controllers`),
    and ``outputs.plots`` names the paper's Figs. 2-5 page only in a file compared with the paper; ``all``
    (or a list of every plot, as a resolved config writes ``all``) draws it only there."""
    errors = []
    if config.paper is not None:
        named = {"ftsmc": config.paper.ftsmc, "nn_ftsmc": config.paper.nn_ftsmc}
        _, problems = match_controllers(named, [(c.name, c.type) for c in config.controllers])
        errors += [f"{source}: {format_path(['paper', key] if key else ['paper'])}: expected {expected}, got {got}"
                   for key, expected, got in problems]
    elif "paper_figures" in config.outputs.plots and set(config.outputs.plots) != set(PLOT_NAMES):
        errors.append(f"{source}: outputs.plots: expected paper_figures only in a file with paper: table1 (the "
                      f"paper's Figs. 2-5 beside this run's), got paper_figures with paper: null")
    return errors


def _check_ablations(raw: dict, config: ExperimentConfig, source: str, known: set[str],
                     folders: Sequence[Path] = ()) -> tuple[list[str], list[ExperimentConfig]]:
    """Errors of the ablations, and the config of each valid variant.

    A variant's error that is one of the file's own (``known``, without the ``<source>: `` prefix)
    is left out: the variant inherited it, and the file's line already says it.
    """
    errors = []
    variants = []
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
            variants.append(_validate(variant, where, for_run=False, whole_run=False, folders=folders))
        except ConfigError as exc:
            errors.extend(e for e in exc.errors if e.removeprefix(f"{where}: ") not in known)
    return errors, variants


def _check_initial(config: ExperimentConfig, source: str) -> list[str]:
    """The plant (the FMU's physics) can start at ``plant.initial``: both arms reach it, clear of singular poses
    (for the point contact: its initial state evaluates, E E^T and Hp regular)."""
    problem = _plant_problem(config.plant_config())
    if problem is None:
        return []
    key, text = problem
    if key == "plant":
        return [f"{source}: plant: expected parameters the plant FMU accepts (after uncertainty), got {text}"]
    initial = config.plant.initial
    if config.plant.grasp == "point_contact":
        return [f"{source}: plant.initial: expected a state the point-contact plant can start from (its E E^T and "
                f"Hp regular, arm Jacobian condition <= plant.max_condition = {config.plant.max_condition:g}), got "
                f"z = {_show(list(initial.z))}, q = {_show(None if initial.q is None else list(initial.q))} ({text})"]
    return [f"{source}: plant.initial.z: expected a pose both arms can reach (plant geometry) with arm Jacobian "
            f"condition <= plant.max_condition = {config.plant.max_condition:g}, "
            f"got {_show(list(initial.z))} ({text})"]


@functools.lru_cache(maxsize=256)   # a sweep over gains or seeds builds the same plant for every run
def _plant_problem(plant_config: PlantConfig) -> tuple[str, str] | None:
    """``(key, problem)`` if the FMU would refuse ``plant_config``, else None; the FMU's path: parameters
    flattened and checked by the FMU's own rules, then the plant built at its initial state."""
    try:
        checked = unflatten(flatten(plant_config))
    except PlantError as exc:          # a point contact without initial.q whose hands cannot reach z0
        return "plant.initial.z", str(exc)
    except ValueError as exc:
        return "plant", str(exc)[:300]
    try:
        Plant(checked)
    except PlantError as exc:
        return "plant.initial.z", str(exc)
    return None


def _check_memory(configs: Sequence[ExperimentConfig], source: str) -> list[str]:
    """The run's estimated timeseries memory is within :data:`MAX_RUN_BYTES`."""
    estimate = run_memory_bytes(configs)
    if estimate <= MAX_RUN_BYTES:
        return []
    main = configs[0]
    return [f"{source}: timing: expected a run whose timeseries fit in {format_bytes(MAX_RUN_BYTES)} (the limit), "
            f"got an estimated {format_bytes(estimate)} for "
            f"{len(main.controllers)} controllers x {main.timing.duration / main.timing.control_period + 1:.4g} steps"
            + (f" and {len(configs) - 1} ablations" if len(configs) > 1 else "")]


def _apply_ablation(raw: Mapping, ablation: Ablation) -> tuple[dict, list[str]]:
    base = {k: v for k, v in copy.deepcopy(dict(raw)).items() if k not in ("ablations", "sweep")}
    return base, apply_set(base, ablation.set)


def apply_set(raw: dict, overrides: Mapping[str, Any]) -> list[str]:
    """Apply a ``set`` block (an ablation's or a sweep case's: dotted key -> value) to ``raw`` in place; the
    problems, one line each (a key that addresses nothing; ``name``, ``ablations`` and ``sweep`` are not set)."""
    problems = []
    for key, value in overrides.items():
        if key.split(".")[0].split("[")[0] in ("ablations", "sweep", "name"):
            problems.append(f"set.{key}: expected a key other than name, ablations and sweep, got {_show(key)}")
            continue
        try:
            set_key(raw, key, copy.deepcopy(value))
        except ValueError as exc:
            problems.append(f"set: {exc}")
    return problems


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


def validate(raw: Mapping, source: str, *, for_run: bool = False, folders: Sequence[Path] = ()) -> ExperimentConfig:
    """Check a raw config (from :func:`load_raw` / :func:`apply_overrides`) completely.

    Parameters
    ----------
    raw : mapping
        The file's content.
    source : str
        Named at the start of every error (the file path).
    for_run : bool
        If True, a ``sweep`` block is an error (``dualarm run`` runs one experiment).
    folders : sequence of Path
        Searched first for the modules of ``module:Class`` controller types (the experiment file's folder,
        then those of the files it extends: :func:`dualarm.config.extends.file_folders`).

    Raises
    ------
    ConfigError
        With every problem found: schema errors, controller settings, duplicate names,
        unreachable waypoints or a path through a singular pose, an initial pose the plant
        cannot start from, bad ablations, sizes past the limits of :mod:`.limits`.
    """
    return _validate(raw, source, for_run=for_run, whole_run=True, folders=folders)


def _validate(raw: Mapping, source: str, *, for_run: bool, whole_run: bool,
              folders: Sequence[Path] = ()) -> ExperimentConfig:
    """:func:`validate`; ``whole_run`` False for an ablation variant (the run's memory is checked with its run)."""
    errors: list[str] = []
    data = dict(raw)
    if "controllers" in data:
        data["controllers"] = _validate_controllers(data["controllers"], source, errors, folders)
    refused = _refused_names(raw.get("controllers"), data.get("controllers"))
    try:
        config = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        found = pydantic_errors(exc, source, ExperimentConfig)
        if raw.get("baseline") in refused:   # the baseline names a refused controller: its error says it
            found = [e for e in found if not e.startswith(f"{source}: baseline: ")]
        if errors and isinstance(raw.get("controllers"), list) and raw["controllers"]:
            # every item failed and was reported above; "at least 1 item" would be noise
            found = [e for e in found if not e.startswith(f"{source}: controllers: ")]
        errors.extend(found)
        config = None
    if config is not None:
        names = [c.name for c in config.controllers]
        # a controller refused above is missing from names: the baseline naming it is not a second error
        if ("baseline" in data and config.baseline is not None and config.baseline_name is None
                and config.baseline not in refused):
            errors.append(f"{source}: baseline: expected the name of a controller ({', '.join(names)}) or null, "
                          f"got {_show(config.baseline)}{did_you_mean(config.baseline, names)}")
        if not refused:    # likewise the paper's roles
            errors.extend(_check_paper(config, source))
        if config.uncertainty.random is not None and config.seed is None:
            errors.append(f"{source}: seed: expected an integer seed for uncertainty.random, got null")
        errors.extend(_check_initial(config, source))
    errors.extend(_check_path(raw, source))
    if config is not None:
        ablation_errors, variants = _check_ablations(dict(raw), config, source,
                                                     {e.removeprefix(f"{source}: ") for e in errors}, folders)
        errors.extend(ablation_errors)
        if whole_run:
            errors.extend(_check_memory([config, *variants], source))
    if for_run and raw.get("sweep") is not None:
        errors.append(f"{source}: sweep: expected no sweep block in a file for 'dualarm run' "
                      f"(run sweeps with 'dualarm batch {source}'), got {_show(raw['sweep'])}")
    if errors:
        raise ConfigError(errors)
    return config


def load_experiment(path: Path | str, overrides: Sequence[str] = (), *, for_run: bool = False) -> ExperimentConfig:
    """Load (with the files it extends: :func:`.extends.load_composed`), override and validate an experiment
    file (:func:`apply_overrides`, :func:`validate`)."""
    composed = load_composed(path)
    raw, errors = _apply_overrides(composed.raw, overrides, composed.source)
    try:
        config = validate(raw, composed.source, for_run=for_run, folders=composed.folders)
    except ConfigError as exc:
        errors += exc.errors
    if errors:
        raise ConfigError(errors)
    return config
