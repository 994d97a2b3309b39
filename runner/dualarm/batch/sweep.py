"""Expansion of an experiment file's ``sweep:`` block into single runs.

Syntax (all parts optional; the runs are the product of the grid axes, the zip groups and the seeds)::

    sweep:
      grid:                                   # every combination of the listed keys
        uncertainty.factor: {start: 1.0, stop: 1.6, num: 7}    # linspace, both ends included
        timing.control_period: [0.0008, 0.0005]              # explicit values
        disturbance.scale: {start: 0, stop: 10, step: 2.5}   # start + k*step up to stop
      zip:                                    # each group: keys that change together
        - {controllers[1].gains.gamma: [...], controllers[1].gains.beta: [...]}
      cases:                                  # named conditions, each a set of overrides (as ablations)
        - {name: heavy_object, set: {uncertainty.factors: {object_mass: 3.0}}}
        - {name: noise, set: {disturbance.kind: noise, disturbance.seed: 1}}
      seeds: 10                               # Monte Carlo: 10 seeds per point

A case's overrides are applied before the grid and zip values of its run; its name is the run's
swept value ``case`` (the ``sweep:case`` column of the batch summary). A case that sets ``seed`` (or a
swept ``seed``) fixes its runs' seed, e.g. one noise realisation or uncertainty draw per case.

Seeds are derived with ``numpy.random.SeedSequence(entropy).spawn(seeds)``, where ``entropy`` is
the file's top-level ``seed`` (0 if it has none); seed k is the same at every grid point (common
random numbers, so points differ only by their swept values). Each run's seed is written into its
resolved config (top-level ``seed``), so a run directory reproduces on its own.

Runs are ordered seed-major (every point with the first seed, then every point with the second
...), so a batch stopped early has covered the whole grid with its first seeds.
"""

from __future__ import annotations

import copy
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from dualarm import timeseries_keep
from dualarm.config import ConfigError, ExperimentConfig, apply_overrides, set_key, validate
from dualarm.config.checks import apply_set
from dualarm.config.extends import load_composed
from dualarm.config.limits import CONFIRM_BATCH_RUNS, MAX_BATCH_RUNS, axis_count, sweep_run_count

SEED_ENTROPY_DEFAULT = 0
#: The swept value that names a run's case (``sweep.cases``).
CASE = "case"


@dataclass(frozen=True)
class PlannedRun:
    """One run of a batch: where it came from and its resolved config.

    Attributes
    ----------
    source : the experiment file
    index : position of the run within its file's expansion (0-based)
    params : swept dotted key -> value of this run, in the sweep block's order
    seed : the run's seed (None when the file has no ``seeds`` and no ``seed``)
    config : the resolved, validated config of the run
    """

    source: Path
    index: int
    params: dict[str, Any]
    seed: int | None
    config: ExperimentConfig


def range_values(spec: Mapping[str, Any] | Sequence[Any]) -> list[Any]:
    """The values of one grid axis.

    Parameters
    ----------
    spec : a list of values, or ``{start, stop, num}`` (``num`` values evenly spaced, both ends
        included), or ``{start, stop, step}`` (``start + k*step`` for k = 0, 1, ... while the value
        does not pass ``stop``; ``stop`` is included when it is on the grid, to 1e-9 of a step).

    Returns
    -------
    list of the axis's values (Python floats for ranges)
    """
    if not isinstance(spec, Mapping):
        return list(spec)
    start, stop = float(spec["start"]), float(spec["stop"])
    if spec.get("num") is not None:
        return [float(v) for v in np.linspace(start, stop, int(spec["num"]))]
    step = float(spec["step"])
    return [start + k * step for k in range(int(axis_count(spec)))]


def derive_seeds(entropy: int | None, count: int) -> list[int]:
    """``count`` independent 32-bit seeds from ``SeedSequence(entropy)`` (entropy None -> 0)."""
    root = np.random.SeedSequence(SEED_ENTROPY_DEFAULT if entropy is None else entropy)
    return [int(child.generate_state(1, dtype=np.uint32)[0]) for child in root.spawn(count)]


def sweep_points(sweep: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every combination of a sweep block's grid axes and zip groups (seeds excluded).

    Parameters
    ----------
    sweep : the validated block as a mapping (``SweepSection.model_dump()``; zip groups of equal lengths)

    Returns
    -------
    list of {dotted key: value} (a case as ``{"case": name}``, first); one empty dict when the block has
    neither grid, zip nor cases
    """
    axes: list[list[dict[str, Any]]] = [[{key: v} for v in range_values(spec)]
                                        for key, spec in (sweep.get("grid") or {}).items()]
    for group in sweep.get("zip") or ():
        columns = {key: list(values) for key, values in group.items()}
        axes.append([dict(zip(columns, row)) for row in zip(*columns.values())])
    if sweep.get("cases"):
        axes.insert(0, [{CASE: case["name"]} for case in sweep["cases"]])
    points = []
    for combination in itertools.product(*axes):
        point: dict[str, Any] = {}
        for part in combination:
            point.update(part)
        points.append(point)
    return points


def expand_raw(raw: Mapping[str, Any], source: Path, folders: Sequence[Path] = ()) -> list[PlannedRun]:
    """The runs of one raw (already overridden) experiment mapping (``folders``: searched first for
    ``module:Class`` controllers, as in :func:`dualarm.config.validate`; the batch's ``outputs.timeseries``
    default applied as in :func:`expand_files`).

    Raises
    ------
    ConfigError
        Listing every error of the file and of every expanded run (a swept key that addresses
        nothing, a swept value the schema rejects), each run named by its swept values.
    """
    raw = timeseries_keep.with_default(raw, timeseries_keep.BATCH_DEFAULT)
    return _expand(raw, source, validate(raw, str(source), folders=folders), str(source), folders)


def _expand(raw: Mapping[str, Any], source: Path, base: ExperimentConfig, label: str,
            folders: Sequence[Path]) -> list[PlannedRun]:
    """:func:`expand_raw` of a file already validated as ``base`` (its errors start with ``label``)."""
    if base.sweep is None:
        return [PlannedRun(source, 0, {}, base.seed, base)]
    sweep = base.sweep.model_dump(mode="python")
    seeds: list[int | None] = derive_seeds(base.seed, sweep["seeds"]) if sweep.get("seeds") else [base.seed]
    stripped = {k: v for k, v in raw.items() if k != "sweep"}
    cases = {case["name"]: case["set"] for case in sweep.get("cases") or ()}
    errors: list[tuple[int, str, str]] = []         # (run index, run label, problem)
    runs: list[PlannedRun] = []
    for index, (seed, point) in enumerate(itertools.product(seeds, sweep_points(sweep))):
        run_label = f"{label} [run {index}: {_describe(point, seed)}]"
        run = copy.deepcopy(stripped)
        run["seed"] = seed                    # a case or a swept key that sets the seed fixes it
        problems = apply_set(run, cases[point[CASE]]) if CASE in point else []
        if problems:
            errors.extend((index, run_label, f"sweep.cases ({point[CASE]}): {p}") for p in problems)
            continue
        try:
            for key, value in point.items():
                if key != CASE:
                    set_key(run, key, copy.deepcopy(value))
        except ValueError as exc:
            errors.append((index, run_label, f"sweep: {exc}"))
            continue
        try:
            config = validate(run, run_label, folders=folders)
            runs.append(PlannedRun(source, index, point, config.seed, config))
        except ConfigError as exc:
            errors.extend((index, run_label, e.removeprefix(f"{run_label}: ")) for e in exc.errors)
    if errors:
        raise ConfigError(_once(errors))
    return runs


def _once(errors: Sequence[tuple[int, str, str]], shown: int = 10) -> list[str]:
    """One line per distinct problem, at the first run that has it, naming the other runs that have it too
    (the first ``shown`` of them by index)."""
    where: dict[str, list[tuple[int, str]]] = {}
    for index, label, problem in errors:
        where.setdefault(problem, []).append((index, label))
    lines = []
    for problem, runs in where.items():
        others = [str(index) for index, _ in runs[1:]]
        also = ""
        if others:
            more = f" and {len(others) - shown} more" if len(others) > shown else ""
            also = f" (also run{'s' if len(others) > 1 else ''} {', '.join(others[:shown])}{more})"
        lines.append(f"{runs[0][1]}: {problem}{also}")
    return lines


def expand_files(paths: Sequence[Path], overrides: Sequence[str] = (), *, confirmed: bool = False) -> list[PlannedRun]:
    """The runs of every file, after ``--set`` overrides; raises one ConfigError with every file's errors.

    A file that does not set ``outputs.timeseries`` keeps its runs' timeseries every 10 steps
    (:data:`dualarm.timeseries_keep.BATCH_DEFAULT`), and its resolved configs say so.

    The runs are counted from each file's validated sweep block before any is built: more than
    ``MAX_BATCH_RUNS`` in all is an error, and so is more than ``CONFIRM_BATCH_RUNS`` unless
    ``confirmed`` (``dualarm batch --yes``); either message gives the count and the control steps
    it amounts to.
    """
    bases: list[tuple[Path, dict, ExperimentConfig, str, tuple[Path, ...]]] = []
    errors: list[str] = []
    for path in paths:
        try:
            composed = load_composed(path)
            raw = apply_overrides(composed.raw, list(overrides), composed.source)
            raw = timeseries_keep.with_default(raw, timeseries_keep.BATCH_DEFAULT)
            base = validate(raw, composed.source, folders=composed.folders)
            bases.append((path, raw, base, composed.source, composed.folders))
        except ConfigError as exc:
            errors.extend(exc.errors)
    too_many = _batch_size_errors([base[2] for base in bases], confirmed)
    if too_many:
        raise ConfigError(errors + too_many)
    runs: list[PlannedRun] = []
    for path, raw, base, label, folders in bases:
        try:
            runs.extend(_expand(raw, path, base, label, folders))
        except ConfigError as exc:
            errors.extend(exc.errors)
    if errors:
        raise ConfigError(errors)
    return runs


def _batch_size_errors(bases: Sequence[ExperimentConfig], confirmed: bool) -> list[str]:
    """The batch's runs past the limits of ``dualarm.config.limits`` (see :func:`expand_files`), or no error."""
    counts = [sweep_run_count(base.sweep.model_dump(mode="python") if base.sweep else None) for base in bases]
    runs = sum(counts)
    if runs <= CONFIRM_BATCH_RUNS or (confirmed and runs <= MAX_BATCH_RUNS):
        return []
    steps = sum(n * (b.timing.duration / b.timing.control_period + 1) * len(b.controllers) * (1 + len(b.ablations))
                for n, b in zip(counts, bases))
    estimate = f"{runs:.0f} runs, {steps:.3g} controller steps in all"
    if runs > MAX_BATCH_RUNS:
        return [f"batch: expected at most {MAX_BATCH_RUNS} runs (the limit), got {estimate}"]
    return [f"batch: expected at most {CONFIRM_BATCH_RUNS} runs without --yes, got {estimate} "
            f"(run again with --yes to start them)"]


def _describe(point: Mapping[str, Any], seed: int | None) -> str:
    parts = [f"{k}={v}" for k, v in point.items()]
    if seed is not None:
        parts.append(f"seed={seed}")
    return ", ".join(parts) or "base"
