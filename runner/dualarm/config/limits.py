"""Size limits of experiments and batches, checked by ``validate`` before anything is allocated.

Every figure is computed from the config by arithmetic on floats (never by building the grid,
the timeseries or the list of runs), so a setting that asks for 1e300 of anything is refused
at once:

- :data:`MAX_STEPS` control periods per run (``duration / control_period``);
- :data:`MAX_SUBSTEPS` RK4 steps of the plant per control period (``ceil(control_period / plant_step)``);
- :data:`MAX_RUN_BYTES` of estimated timeseries memory per run (:func:`run_memory_bytes`);
- :data:`MAX_BATCH_RUNS` runs per batch (a file's sweep expansion and all files together,
  :func:`sweep_run_count`); a batch of more than :data:`CONFIRM_BATCH_RUNS` runs needs
  ``dualarm batch --yes``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from dualarm.timeseries_columns import BASE_COLUMNS

#: Control periods per run: 2e6 is 1600 s at the paper's 0.8 ms (a controller steps in ~0.3 ms,
#: so a run of this size takes about 10 minutes per controller).
MAX_STEPS = 2_000_000
#: RK4 steps per control period. The shipped files use 1 (plant_step = control_period); 1000 keeps
#: a period's plant work below ~0.1 s.
MAX_SUBSTEPS = 1000
#: Estimated timeseries memory of one run (bytes), see :func:`run_memory_bytes`.
MAX_RUN_BYTES = 4 * 2**30
#: Bytes per recorded value per control step of the float64 table each controller's run keeps
#: (the run's and its ablations') until the run is written.
TABLE_BYTES_PER_VALUE = 8
#: Bytes per value of one controller's CSV text while it is written: ~19 characters (``%.12g`` and
#: a comma) held three times (the text being formatted, the joined string, its UTF-8 bytes).
#: Together with the tables this matches the measured peak: ``dualarm run
#: experiments/paper_table1.yaml`` at 10 s and 30 s without ablations (25 000 steps apart, 71 + 79
#: columns) differ by 143 MB in peak RSS, 5.7 KB per step; the estimate gives 8 x 150 + 60 x 79 = 5.9 KB.
CSV_BYTES_PER_VALUE = 60
#: Most runs of one batch.
MAX_BATCH_RUNS = 100_000
#: A batch of more runs than this starts only with ``dualarm batch --yes``.
CONFIRM_BATCH_RUNS = 1000

#: Columns every timeseries has before the controller's own signals.
BASE_WIDTH = sum(size for _, size in BASE_COLUMNS)


def timing_problem(duration: float, control_period: float, plant_step: float) -> str | None:
    """What is wrong with a positive, finite time grid, as ``expected ..., got ...``, or None."""
    if control_period > duration:
        return f"expected control_period <= duration, got control_period = {control_period}, duration = {duration}"
    steps = duration / control_period
    if not steps <= MAX_STEPS:
        return (f"expected at most {MAX_STEPS} control periods per run (duration / control_period, the limit), "
                f"got {steps:.4g} (duration = {duration}, control_period = {control_period})")
    substeps = control_period / plant_step
    if not substeps <= MAX_SUBSTEPS:             # ceil(x) <= M exactly when x <= M, M an integer
        return (f"expected at most {MAX_SUBSTEPS} plant RK4 steps per control period (control_period / plant_step, "
                f"the limit), got {substeps:.4g} (control_period = {control_period}, plant_step = {plant_step})")
    return None


def signal_width(controller_cls: type) -> int:
    """Number of timeseries columns of one controller (base columns + its ``signals``)."""
    try:
        return BASE_WIDTH + sum(int(size) for size in controller_cls.signals.values())
    except (AttributeError, TypeError, ValueError):   # a user class with broken signals fails when it runs
        return BASE_WIDTH


def run_memory_bytes(configs: Sequence[Any]) -> float:
    """Estimated peak memory (bytes) of the timeseries of a run.

    Parameters
    ----------
    configs : sequence of ExperimentConfig
        The run's config first, then each of its ablation variants (a run keeps all their tables
        until it is written; only the run's own controllers are written as CSV).

    Returns
    -------
    float
        ``TABLE_BYTES_PER_VALUE`` x every value of every controller of every config, plus
        ``CSV_BYTES_PER_VALUE`` x the values of the run's largest controller; a controller has
        ``duration / control_period + 1`` rows of :func:`signal_width` columns.
    """
    tables, widest = 0.0, 0.0
    for i, config in enumerate(configs):
        rows = config.timing.duration / config.timing.control_period + 1.0
        widths = [signal_width(spec.cls) for spec in config.controllers]
        tables += rows * sum(widths)
        if i == 0:
            widest = rows * max(widths, default=0)
    return TABLE_BYTES_PER_VALUE * tables + CSV_BYTES_PER_VALUE * widest


def axis_count(spec: Mapping[str, Any] | Sequence[Any]) -> float:
    """Number of values of one grid axis (a list, ``{start, stop, num}`` or ``{start, stop, step}``), as a float.

    The ``step`` form has ``floor((stop - start) / step + 1e-9) + 1`` values (none if stop < start):
    ``stop`` is included when it is on the grid, to 1e-9 of a step.
    """
    if not isinstance(spec, Mapping):
        return float(len(spec))
    if spec.get("num") is not None:
        return float(spec["num"])
    count = math.floor((float(spec["stop"]) - float(spec["start"])) / float(spec["step"]) + 1e-9) + 1
    return float(max(count, 0))


def sweep_run_count(sweep: Mapping[str, Any] | None) -> float:
    """Runs of one file: product of the grid axes' and zip groups' lengths and the number of cases, times
    ``seeds`` (1 without a sweep)."""
    if not sweep:
        return 1.0
    count = 1.0
    for spec in (sweep.get("grid") or {}).values():
        count *= axis_count(spec)
    for group in sweep.get("zip") or ():
        count *= float(min((len(v) for v in group.values()), default=0))
    if sweep.get("cases"):
        count *= float(len(sweep["cases"]))
    return count * float(sweep.get("seeds") or 1)


def format_bytes(n: float) -> str:
    """``n`` bytes as ``"1.5 GiB"`` (B, KiB, MiB, GiB, TiB)."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"
