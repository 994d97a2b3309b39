"""A batch's summary: ``summary.csv`` (one row per run), ``cells.csv`` (statistics per grid cell), ``summary.md``
and plots.

A *cell* is one point of a file's sweep (one combination of its swept values; a file without a sweep is one
cell); its runs differ only by their Monte Carlo seed. Statistics are per cell and controller, over the cell's
seeds only, never pooled over the grid (a deterministic grid is not a sample): ``cells.csv`` has one row per
(file, cell, controller) with ``n`` (the cell's seeds, its runs), ``finished`` (those in which the controller
finished, status ``ok``: the samples), the counts of the other statuses, and per metric its mean, standard
deviation (ddof = 1) and the 95 % confidence interval of the mean, ``m -/+ t_{0.975, k-1} s / sqrt(k)`` over the k
finished seeds (Student's t, ``scipy.stats.t``); with k < 2 there is no interval (``ci`` says so, the bounds are
empty). A diverged or oscillating controller is counted, not averaged, and marked in the plots. RMSE and
improvement are given over the whole run and over the metrics window (``metrics.window``). ``summary.md``
tabulates the cells; each swept key gets a plot against it with one line per controller and value of the other
keys (a key that only follows another, a ``zip`` partner, gets none: it is named beside the key it follows). A
swept file also gets its status map (:mod:`dualarm.batch.cell_map`).
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import stats

from dualarm.batch import cell_map
from dualarm.batch.store import ERROR, RunStore
from dualarm.metrics_file import read_metrics
from dualarm.files import is_leftover, write_text
from dualarm.printable import printable
from dualarm.results import OutDirError, RunDirError, changed_files, manifest_entries, write_manifest
from dualarm.batch.sweep import PlannedRun
from dualarm.plots import AXES, DPI, save_png, wrapped_title

CONFIDENCE = 0.95
UNITS = {"x": "m", "y": "m", "theta": "rad"}
BASE_COLUMNS = ["run_id", "file", "experiment", "index", "seed", "status", "error"]
CONTROLLER_METRICS = ("rmse", "max_abs_error")
CONTROLLER_SCALARS = ("rms_torque", "rms_internal_force")
#: The status map's heatmaps (``<experiment>_map_<field>.png``).
MAP_FIELDS = ("status", "improvement")
#: The summary's files at the top of a batch folder (its plots go to plots/).
SUMMARY_FILES = ("summary.csv", "cells.csv", "summary.md")
#: How runs that are not ok are marked in the sweep plots: marker, colour.
NOT_OK_MARKS = {"oscillating": ("^", "#ff9800"), "diverged": ("X", "#e53935")}


@dataclass(frozen=True)
class MeanCI:
    """Sample statistics of one metric: n, mean, std (ddof 1), and the 95 % CI of the mean (lo, hi)."""

    n: int
    mean: float
    std: float
    lo: float
    hi: float


def mean_ci(values: Sequence[float], confidence: float = CONFIDENCE) -> MeanCI:
    """Mean, standard deviation and the Student-t confidence interval of the mean of finite ``values``."""
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    n = x.size
    if n == 0:
        return MeanCI(0, math.nan, math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if n < 2:
        return MeanCI(1, mean, math.nan, math.nan, math.nan)
    std = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * std / math.sqrt(n)
    return MeanCI(n, mean, std, mean - half, mean + half)


def param_column(key: str) -> str:
    """The summary.csv column of a swept key."""
    return f"sweep:{key}"


def summary_rows(runs: Sequence[PlannedRun], ids: Sequence[str], store: RunStore) -> pd.DataFrame:
    """One row per planned run: where it came from, swept values, seed, status, error and metrics.

    Metric columns are ``<controller>.<metric>.<axis>`` (rmse, max_abs_error), ``<controller>.<scalar>``
    (rms_torque, rms_internal_force), ``<controller>.status`` and ``<controller>.improvement_pct.<axis>``.
    """
    rows = []
    for run, rid in zip(runs, ids):
        record = store.status(rid) or {"status": "not run", "errors": []}
        row: dict[str, Any] = {"run_id": rid, "file": str(run.source), "experiment": run.config.name,
                               "index": run.index, "seed": run.seed, "status": record["status"],
                               "error": _first_lines(record.get("errors", []))}
        row.update({param_column(k): _cell(v) for k, v in run.params.items()})
        row["start_off_path"] = cell_map.starts_off_path(run.config)
        if record["status"] not in (ERROR, "not run"):
            try:
                row.update(_metric_cells(read_metrics(store.run_dir(rid) / "metrics.json")))
            except RunDirError as exc:   # damaged after it finished: shown, never a blocker
                row["status"], row["error"] = "damaged", str(exc)
        rows.append(row)
    frame = pd.DataFrame(rows)
    for column in BASE_COLUMNS:
        if column not in frame:
            frame[column] = None
    return frame


def _metric_cells(metrics: dict) -> dict[str, Any]:
    cells: dict[str, Any] = {}
    for name, m in metrics["controllers"].items():
        cells[f"{name}.status"] = m["status"]
        for metric in CONTROLLER_METRICS:
            for axis in AXES:
                cells[f"{name}.{metric}.{axis}"] = (m.get(metric) or {}).get(axis)
        for scalar in CONTROLLER_SCALARS:
            cells[f"{name}.{scalar}"] = m.get(scalar)
    for key in ("improvement_pct", "improvement_pct_window"):
        for name, pct in (metrics.get(key) or {}).items():
            for axis in AXES:
                cells[f"{name}.{key}.{axis}"] = (pct or {}).get(axis)
    cells.update(_window_and_prediction_cells(metrics))
    return cells


def _window_and_prediction_cells(metrics: dict) -> dict[str, Any]:
    """``baseline``, ``<controller>.window_rmse.<axis>``, ``<controller>.predicted`` ("stable", "unstable", or
    None without a verdict), ``<controller>.predicted_radius`` (its spectral radius) and
    ``<controller>.prediction_in_range`` (the run stays where the model holds; None if not known) of one run's
    metrics."""
    cells: dict[str, Any] = {"baseline": metrics.get("baseline")}
    predicted = metrics.get("stability") or {}
    for name, m in metrics["controllers"].items():
        window = (m.get("window") or {}).get("rmse") or {}
        for axis in AXES:
            cells[f"{name}.window_rmse.{axis}"] = window.get(axis)
        verdict = predicted.get(name) or {}
        cells[f"{name}.predicted"] = None if "stable" not in verdict else ("stable" if verdict["stable"] else "unstable")
        cells[f"{name}.predicted_radius"] = verdict.get("spectral_radius")
        cells[f"{name}.prediction_in_range"] = verdict.get("in_range")
    return cells


def _first_lines(errors: Sequence[str]) -> str:
    """Each error's last non-empty line (a traceback's exception line), joined by ' | '."""
    lines = [next((ln for ln in reversed(e.strip().splitlines()) if ln.strip()), "") for e in errors]
    return " | ".join(lines)


def _cell(value: Any) -> Any:
    return value if isinstance(value, (int, float, str, bool)) or value is None else json.dumps(value)


def controllers_of(frame: pd.DataFrame) -> list[str]:
    """Controller names in the order their columns appear."""
    return list(dict.fromkeys(c.removesuffix(".rmse.x") for c in frame.columns if c.endswith(".rmse.x")))


def _samples(frame: pd.DataFrame, controller: str, column: str) -> list[float]:
    """The column's values in rows where the controller finished its run."""
    ok = frame.get(f"{controller}.status") == "ok"
    return frame.loc[ok, column].astype(float).tolist() if column in frame else []


def _fmt_value(v: Any) -> str:
    """A swept value for a heading: floats to 6 significant digits (1.4000000000000001 -> 1.4)."""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


#: Columns of cells.csv per metric, after ``<metric>.``.
STAT_COLUMNS = ("mean", "std", "ci_low", "ci_high")
#: The metrics of cells.csv: (summary.csv column suffix, unit); improvement columns only where there is a baseline.
CELL_METRICS = tuple((f"{metric}.{axis}", UNITS[axis]) for metric in ("rmse", "window_rmse", "max_abs_error")
                     for axis in AXES) + (("rms_torque", "N m"), ("rms_internal_force", "N")) + tuple(
    (f"{metric}.{axis}", "%") for metric in ("improvement_pct", "improvement_pct_window") for axis in AXES)
def cell_statistics(frame: pd.DataFrame) -> pd.DataFrame:
    """cells.csv: one row per (file, cell, controller) of summary.csv's ``frame`` (module docstring).

    Columns: ``file``, ``experiment``, ``sweep:<key>`` per swept key, ``controller``, ``n`` (seeds in the cell),
    ``finished``, ``oscillating``, ``diverged``, ``other`` (error, not run, damaged), ``ci`` ("student-t 95 %, k
    finished seeds" or why there is none), then ``<metric>.mean``, ``.std``, ``.ci_low``, ``.ci_high`` per metric of
    :data:`CELL_METRICS` that the runs recorded.
    """
    rows = []
    for file, group in frame.groupby("file", sort=False):
        group = group.dropna(axis=1, how="all")
        keys = [param_column(k) for k in swept_keys(group)]
        cells = group.groupby(keys, sort=False, dropna=False) if keys else [((), group)]
        for point, cell in cells:
            point = point if isinstance(point, tuple) else (point,)
            for name in controllers_of(group):
                status = cell.get(f"{name}.status", pd.Series(dtype=object))
                finished = int((status == "ok").sum())
                row: dict[str, Any] = {"file": file, "experiment": cell["experiment"].iloc[0], **dict(zip(keys, point)),
                                       "controller": name, "n": len(cell), "finished": finished,
                                       "oscillating": int((status == "oscillating").sum()),
                                       "diverged": int((status == "diverged").sum())}
                row["other"] = len(cell) - finished - row["oscillating"] - row["diverged"]
                row["ci"] = (f"student-t 95 %, {finished} finished seeds" if finished >= 2 else
                             "none: one finished seed" if finished == 1 else "none: no finished seed")
                for metric, _ in CELL_METRICS:
                    column = f"{name}.{metric}"
                    if column not in group:
                        continue
                    st = mean_ci(_samples(cell, name, column))
                    row.update(zip((f"{metric}.{c}" for c in STAT_COLUMNS),
                                   (_none(st.mean), _none(st.std), _none(st.lo), _none(st.hi))))
                rows.append(row)
    return pd.DataFrame(rows)


def _none(value: float) -> float | None:
    return value if np.isfinite(value) else None


def _estimate(row: pd.Series, metric: str) -> str:
    """``mean [ci_low, ci_high]`` of one cell's metric, or the mean alone when it has no interval."""
    mean = row.get(f"{metric}.mean")
    if mean is None or pd.isna(mean):
        return "-"
    low, high = row.get(f"{metric}.ci_low"), row.get(f"{metric}.ci_high")
    return f"{mean:.4g}" + ("" if low is None or pd.isna(low) else f" [{low:.4g}, {high:.4g}]")


def _cell_label(row: pd.Series, keys: Sequence[str]) -> str:
    return ", ".join(f"{k} = {_fmt_value(row[param_column(k)])}" for k in keys) or "all runs"


def _cell_tables(cells: pd.DataFrame, keys: Sequence[str]) -> list[str]:
    """The per-cell tables of one file: RMSE, RMSE over the window, improvement over the baseline (each where
    recorded), every figure the mean over the cell's finished seeds with its 95 % CI."""
    lines = []
    tables = (("RMSE", "rmse", UNITS), ("RMSE over the metrics window (`metrics.window`)", "window_rmse", UNITS),
              ("Improvement over the baseline, % (positive: lower RMSE than the baseline)", "improvement_pct",
               dict.fromkeys(AXES, "%")),
              ("Improvement over the baseline over the window, %", "improvement_pct_window", dict.fromkeys(AXES, "%")))
    for title, metric, units in tables:
        shown = cells[cells[f"{metric}.x.mean"].notna()] if f"{metric}.x.mean" in cells else cells.iloc[0:0]
        if shown.empty:
            continue
        lines += ["", f"### {title}, per cell: mean [95 % CI] over the seeds", "",
                  "| cell | controller | seeds | finished | " + " | ".join(f"{a} ({units[a]})" for a in AXES) + " |",
                  "|---|---|---:|---:|" + "---|" * len(AXES)]
        for _, row in shown.iterrows():
            lines.append(f"| {_cell_label(row, keys)} | {row['controller']} | {row['n']} | {row['finished']} | "
                         + " | ".join(_estimate(row, f"{metric}.{a}") for a in AXES) + " |")
    if lines:
        few = cells[cells["finished"] < 2]
        lines += ["", "No CI where a cell has fewer than two finished seeds (`cells.csv`, column `ci`)." if len(few)
                  else "Every CI from Student's t over the cell's finished seeds (`cells.csv`)."]
    return lines


def _map_lines(group: pd.DataFrame, controllers: Sequence[str], plots: Sequence[Path], out: Path) -> list[str]:
    """The status map section of one swept file: its table and heatmaps (``cell_map``)."""
    if not cell_map.independent_keys(group):
        return []
    lines = ["", "### Status map: simulated and predicted, per sweep point", ""]
    lines += cell_map.markdown(cell_map.cells(group, controllers))
    lines += ["", "Improvement: the least over x, y, theta; over the metrics window for runs that start off the "
              "path. A cell agrees when predicted stable (`dualarm stability`) equals simulated ok."]
    for path in (p for p in plots if _is_map(p)):
        lines += ["", f"![{path.stem}]({path.relative_to(out).as_posix()})"]
    return lines


def _is_map(path: Path) -> bool:
    return path.stem.endswith(tuple(f"_map_{field}" for field in MAP_FIELDS))


def swept_keys(frame: pd.DataFrame) -> list[str]:
    """The swept keys present in a frame (without the ``sweep:`` prefix)."""
    return [c.removeprefix("sweep:") for c in frame.columns if c.startswith("sweep:") and frame[c].notna().any()]


def summary_markdown(frame: pd.DataFrame, cells: pd.DataFrame, plots: dict[str, list[Path]], out: Path) -> str:
    """summary.md: per experiment file, status counts and the statistics of every cell (``cells``:
    :func:`cell_statistics`), the status map and the plots."""
    lines = ["# Batch summary", "",
             f"{len(frame)} runs; status: " + ", ".join(f"{k} {v}" for k, v in frame["status"].value_counts().items()),
             "", "Statistics per cell (one point of a file's sweep) over its seeds only, over the seeds in which the "
             "controller finished; 95 % CI of the mean from Student's t. Every run's row is in `summary.csv`, every "
             "cell's in `cells.csv`; failed runs' errors are in `runs/<run_id>/batch.json`.", ""]
    for file, group in frame.groupby("file", sort=False):
        group = group.dropna(axis=1, how="all")
        controllers = controllers_of(group)
        keys = swept_keys(group)
        seeds = group.groupby([param_column(k) for k in keys], dropna=False).size() if keys else pd.Series([len(group)])
        lines += [f"## {group['experiment'].iloc[0]} (`{file}`)", "",
                  f"{len(group)} runs" + (f", swept: {', '.join(f'`{k}`' for k in keys)}" if keys else "") +
                  f"; {len(seeds)} cell{'s' if len(seeds) != 1 else ''}, seeds per cell: "
                  + (f"{seeds.min()}" if seeds.min() == seeds.max() else f"{seeds.min()}-{seeds.max()}"), ""]
        bad = group[group["status"] != "ok"]
        for _, row in bad.iterrows():
            lines.append(f"- run `{row['run_id']}` ({row['status']}): {row['error']}")
        if len(bad):
            lines.append("")
        if controllers:
            lines += _cell_tables(cells[cells["file"] == file].dropna(axis=1, how="all"), keys)
            lines += _map_lines(group, controllers, plots.get(str(file), []), out)
        for path in plots.get(str(file), []):
            if not _is_map(path):
                lines += ["", f"![{path.stem}]({path.relative_to(out).as_posix()})"]
        lines.append("")
    return "\n".join(lines)


def _figure(ncols: int) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(4.6 * ncols, 4.2), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, np.atleast_1d(fig.subplots(1, ncols, squeeze=False)[0])


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _positions(values: pd.Series) -> tuple[np.ndarray, list[str] | None]:
    """Numeric x positions of swept values, and tick labels when they are not numbers."""
    numeric = pd.to_numeric(values, errors="coerce")
    if numeric.notna().all():
        return numeric.to_numpy(dtype=float), None
    labels = list(dict.fromkeys(values.astype(str)))
    return np.array([labels.index(v) for v in values.astype(str)], dtype=float), labels


def plot_distributions(frame: pd.DataFrame, controllers: Sequence[str], title: str) -> Figure:
    """RMSE of x, y, theta: a box per controller with every run's value on top."""
    fig, axes = _figure(len(AXES))
    for ax, axis in zip(axes, AXES):
        data = [_samples(frame, name, f"{name}.rmse.{axis}") for name in controllers]
        ax.boxplot(data, showfliers=False)
        ax.set_xticks(range(1, len(controllers) + 1), [_with_not_ok(frame, name) for name in controllers])
        for i, values in enumerate(data, start=1):
            ax.plot(np.full(len(values), float(i)), values, "o", alpha=0.5, markersize=3)
        ax.set_ylabel(f"RMSE {axis} ({UNITS[axis]})")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    wrapped_title(fig, f"{title}: RMSE per controller, every run ({len(frame)} runs, one cell)")
    return fig


def _with_not_ok(frame: pd.DataFrame, name: str) -> str:
    """A controller's name with how many of its runs oscillated or diverged (not in the boxes)."""
    counts = [f"{int((frame[f'{name}.status'] == s).sum())} {s[:3]}" for s in NOT_OK_MARKS
              if (frame[f"{name}.status"] == s).any()]
    return name + (f"\n({', '.join(counts)})" if counts else "")


def _mark_not_ok(ax, frame: pd.DataFrame, x_all: np.ndarray, names: Sequence[str]) -> None:
    """Oscillating and diverged runs at each swept value: a marker near the bottom of the axes, one row per
    controller and status (edge in the controller's colour), labelled with the number of runs."""
    for c, name in enumerate(names):
        for k, (status, (marker, colour)) in enumerate(NOT_OK_MARKS.items()):
            y = 0.04 + 0.06 * (len(NOT_OK_MARKS) * c + k)
            hit = (frame[f"{name}.status"] == status).to_numpy()
            for x in sorted(set(x_all[hit])):
                ax.plot([x], [y], marker=marker, color=colour, markeredgecolor=f"C{c}", markersize=7,
                        linestyle="none", transform=ax.get_xaxis_transform(), clip_on=False)
                ax.annotate(str(int((hit & (x_all == x)).sum())), (x, y), xycoords=ax.get_xaxis_transform(),
                            fontsize=6, xytext=(5, -2), textcoords="offset points")
    for status, (marker, colour) in NOT_OK_MARKS.items():
        if any((frame[f"{n}.status"] == status).any() for n in names):
            ax.plot([], [], marker=marker, color=colour, linestyle="none", label=f"{status}: runs (edge: controller)")


def plot_against(frame: pd.DataFrame, cells: pd.DataFrame, key: str, names: Sequence[str], metric: str,
                 title: str) -> Figure:
    """Mean and 95 % CI over the seeds of ``<metric>.<axis>`` against a swept key, one line per controller and
    combination of the other independent keys' values (``cells``: :func:`cell_statistics` of the file's runs
    ``frame``); runs that did not finish are marked at their key's value."""
    fig, axes = _figure(len(AXES))
    column = param_column(key)
    others = [k for k in cell_map.independent_keys(frame) if k != key]
    x_all, labels = _positions(frame[column])
    x_of = dict(zip(frame[column].astype(str), x_all))
    combos = cells.groupby([param_column(k) for k in others], sort=False, dropna=False) if others else [((), cells)]
    combos = [(c if isinstance(c, tuple) else (c,), sub) for c, sub in combos]
    for ax, axis in zip(axes, AXES):
        for name in names:
            for j, (combo, sub) in enumerate(combos):
                sub = sub[(sub["controller"] == name) & sub[f"{metric}.{axis}.mean"].notna()] \
                    if f"{metric}.{axis}.mean" in sub else sub.iloc[0:0]
                if sub.empty:
                    continue
                xs = np.array([x_of[str(v)] for v in sub[column]])
                order = np.argsort(xs)
                mean = sub[f"{metric}.{axis}.mean"].to_numpy(dtype=float)[order]
                high = sub.get(f"{metric}.{axis}.ci_high")        # absent where no cell has two finished seeds
                half = np.zeros_like(mean) if high is None else high.to_numpy(dtype=float)[order] - mean
                where = ", ".join(f"{k} = {_fmt_value(v)}" for k, v in zip(others, combo))
                ax.errorbar(xs[order], mean, yerr=np.nan_to_num(half), marker="os^vDP"[j % 6], capsize=3,
                            linestyle=("-", "--", ":", "-.")[j % 4], color=f"C{names.index(name)}",
                            label=name + (f", {where}" if where else ""))
        _mark_not_ok(ax, frame, x_all, names)
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel(cell_map.key_label(key) + _partners(frame, key))
        unit = "%" if metric == "improvement_pct" else UNITS[axis]
        ax.set_ylabel(f"{'improvement' if metric == 'improvement_pct' else 'RMSE'} {axis} ({unit})")
        if metric == "improvement_pct":
            ax.axhline(0.0, color="k", linewidth=0.8)
        else:
            ax.set_yscale("log")  # controllers' RMSEs differ by orders of magnitude
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small")
    what = "improvement over the baseline" if metric == "improvement_pct" else "RMSE"
    seeds = int(cells["n"].max()) if len(cells) else 0
    wrapped_title(fig, f"{title}: {what} against {key}; mean and 95 % CI over the {seeds} seeds of each cell")
    return fig


def _partners(frame: pd.DataFrame, key: str) -> str:
    """`` (with K, ...)``: the swept keys that follow ``key`` (zip partners), which get no plot of their own."""
    column = param_column(key)
    follow = [k for k in swept_keys(frame) if k != key and k not in cell_map.independent_keys(frame)
              and frame.groupby(column)[param_column(k)].nunique().max() <= 1]
    return f"\n(with {', '.join(follow)})" if follow else ""


def write_plots(frame: pd.DataFrame, cells: pd.DataFrame, out: Path) -> dict[str, list[Path]]:
    """Every experiment file's plots in ``out/plots``; returns file -> plot paths."""
    plot_dir = out / "plots"
    written: dict[str, list[Path]] = {}
    for file, group in frame.groupby("file", sort=False):
        group = group.dropna(axis=1, how="all")
        controllers = controllers_of(group)
        if not controllers:
            continue
        title = str(group["experiment"].iloc[0])
        prefix = _slug(title)
        file_cells = cells[cells["file"] == file].dropna(axis=1, how="all")
        keys = cell_map.independent_keys(group)
        figures = [] if keys else [(f"{prefix}_rmse_distribution", plot_distributions(group, controllers, title))]
        improved = [n for n in controllers if f"{n}.improvement_pct.x" in group]
        for key in keys:
            figures.append((f"{prefix}_rmse_vs_{_slug(key)}",
                            plot_against(group, file_cells, key, controllers, "rmse", title)))
            if improved:
                figures.append((f"{prefix}_improvement_vs_{_slug(key)}",
                                plot_against(group, file_cells, key, improved, "improvement_pct", title)))
        map_cells = cell_map.cells(group, controllers)
        for field in MAP_FIELDS:
            fig = cell_map.plot(map_cells, field, title)
            if fig is not None:
                figures.append((f"{prefix}_map_{field}", fig))
        written[str(file)] = [save_png(fig, plot_dir / f"{name}.png", inside=out) for name, fig in figures]
    return written


def _summary_files(out: Path) -> list[str]:
    """The summary's files present in the batch folder ``out`` (relative POSIX paths)."""
    plots = out / "plots"
    drawn = sorted(f"plots/{p.name}" for p in plots.iterdir() if not is_leftover(p)) \
        if plots.is_dir() and not plots.is_symlink() else []
    return [name for name in SUMMARY_FILES if os.path.lexists(out / name)] + drawn


def check_summary(out: Path) -> None:
    """Raise :class:`OutDirError` unless the summary of the batch folder ``out`` is ours to rewrite.

    ``plots/`` must be a folder, not a link. The batch folder's ``manifest.json`` lists the summary's
    files as written (size, sha256): a file there that it does not list, or one changed since it was
    written (an edited summary.md), is refused, nothing written. A batch folder of an older version
    (no manifest) may hold summary.csv, cells.csv, summary.md and PNG files in ``plots/`` only.
    """
    plots = out / "plots"
    if os.path.lexists(plots) and (plots.is_symlink() or not plots.is_dir()):
        raise OutDirError(f"{plots} is a symbolic link or not a folder; a batch draws only into a plots folder "
                          "of its own (nothing written; remove or rename it)")
    present = _summary_files(out)
    own = manifest_entries(out)
    if own is None:
        foreign = [n for n in present if n.startswith("plots/") and not (n.endswith(".png") and (out / n).is_file()
                                                                        and not (out / n).is_symlink())]
    else:
        foreign = [n for n in present if n not in own]
    if foreign:
        raise OutDirError(f"{out} holds files a batch did not write ({', '.join(foreign[:5])}); nothing written "
                          "(move them out)")
    changed = changed_files(out, present)
    if changed:
        raise OutDirError(f"{out}: {', '.join(changed[:5])} changed since dualarm wrote it; nothing written "
                          "(your edits are kept: move the file away first)")


def write_summary(runs: Sequence[PlannedRun], ids: Sequence[str], store: RunStore) -> Path:
    """Write summary.csv, cells.csv, summary.md and plots into the batch directory, then its manifest listing
    them; returns summary.csv's path. Checked first (:func:`check_summary`): :class:`OutDirError` if a file of
    the user's stands where the summary goes."""
    out = store.root
    out.mkdir(parents=True, exist_ok=True)
    check_summary(out)
    frame = summary_rows(runs, ids, store)
    csv_path = out / "summary.csv"
    write_text(csv_path, frame.to_csv(index=False), inside=out)
    cells = cell_statistics(frame)
    write_text(out / "cells.csv", cells.to_csv(index=False), inside=out)
    plots = write_plots(frame, cells, out)
    write_text(out / "summary.md", printable(summary_markdown(frame, cells, plots, out)), inside=out)
    written = {*SUMMARY_FILES, *(p.relative_to(out).as_posix() for ps in plots.values() for p in ps)}
    present, own = set(_summary_files(out)), manifest_entries(out)
    kept = {n: entry for n, entry in (own or {}).items() if n in present and n not in written}
    write_manifest(out, written | (present if own is None else set()), keep=kept)   # an older folder's: ours
    return csv_path
