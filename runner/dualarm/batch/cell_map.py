"""The status map of a swept batch file: per sweep point (cell) and controller, the simulated status beside
the predicted one and the least improvement over the baseline, as a Markdown table and as heatmaps.

It works on the batch summary's frame (:func:`dualarm.batch.summary.summary_rows`: one row per run with
``sweep:<key>`` columns, ``<controller>.status``, ``<controller>.predicted`` from the run's
``metrics.json`` ``stability`` entry (``dualarm stability``), ``<controller>.improvement_pct.<axis>``,
``<controller>.improvement_pct_window.<axis>``, ``baseline`` and ``start_off_path``). The batch summary
draws it (``summary.md``, ``plots/<experiment>_map_status.png`` and ``..._map_improvement.png``);
``python -m dualarm.batch.cell_map OUT [--json]`` prints the table again from ``OUT/summary.csv``.

- Cells: one per sweep point; the runs of its seeds pooled (the worst status, the least improvement,
  "unstable" if any run was predicted unstable).
- Statuses, best to worst: ok, oscillating, diverged, error (a controller that failed, a run that
  errored, was damaged or did not run). Every cell gets a colour and a label: none is left blank.
- Improvement of a cell: the least over x, y, theta of the improvement over the baseline, over the
  whole run for a run that starts on its path and over the metrics window (``metrics.window``) for one
  that starts off it (the reaching phase from the initial error dominates its whole-run RMSE). None
  where the controller or the baseline is not ok.
- Agreement: a cell agrees when "predicted stable" equals "simulated ok" (cells with a prediction); counted
  over all cells, over the distinct predictions (cells whose runs got the same spectral radius repeat one
  prediction: the keys the model does not see, such as the start and the disturbance, are named) and over
  the cells where the model holds (every run ``in_range``: on the path or a start inside the boundary
  layers, no disturbance past them; ``dualarm stability``'s notes say why not).
- Heatmap axes: the two independent swept keys with the most values (x the first; a key whose value
  follows from an earlier one, such as a ``zip`` partner, is left out); one panel per combination of
  the other keys' values, one row of panels per controller.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from dualarm.config import ExperimentConfig
from dualarm.plots import DPI, wrapped_title

STATUSES = ("ok", "oscillating", "diverged", "error")
STATUS_COLOURS = ListedColormap(["#4caf50", "#ff9800", "#e53935", "#9e9e9e"])
AXES = ("x", "y", "theta")
#: Improvements below this (%) are drawn at it (a diverging baseline comparison can reach -1e6 %).
FLOOR_PCT = -100.0


#: Units of commonly swept keys (axis labels); other keys are shown in the config's units, unnamed.
KEY_UNITS = {"timing.control_period": "s", "timing.plant_step": "s", "timing.duration": "s",
             "uncertainty.mass_factor": "x nominal", "disturbance.scale": "x the signal",
             "plant.object_mass": "kg", "plant.gravity": "m/s^2"}


def key_label(key: str) -> str:
    """A swept key with its unit, for an axis label."""
    return f"{key} ({KEY_UNITS[key]})" if key in KEY_UNITS else key


def starts_off_path(config: ExperimentConfig) -> bool:
    """True if the run's initial object pose differs from its path's first waypoint (by > 1e-9)."""
    start = np.asarray(config.plant.initial.z, dtype=float)
    return bool(np.any(np.abs(start - np.asarray(config.trajectory.waypoints[0], dtype=float)) > 1e-9))


def independent_keys(frame: pd.DataFrame) -> list[str]:
    """Swept keys (``sweep:`` prefix dropped) whose values are not a function of an earlier kept key's."""
    keys: list[str] = []
    for column in (c for c in frame.columns if c.startswith("sweep:") and frame[c].notna().any()):
        if not any(frame.groupby(f"sweep:{k}")[column].nunique().max() <= 1 for k in keys):
            keys.append(column.removeprefix("sweep:"))
    return keys


def _status(row: pd.Series, name: str) -> str:
    value = row.get(f"{name}.status")
    return value if value in STATUSES else "error"


def _radius(row: pd.Series, name: str) -> float | None:
    value = row.get(f"{name}.predicted_radius")
    return float(value) if value is not None and np.isfinite(value) else None


def _in_range(row: pd.Series, name: str) -> bool | None:
    value = row.get(f"{name}.prediction_in_range")
    return None if value is None or (isinstance(value, float) and np.isnan(value)) else bool(value)


def _improvement(row: pd.Series, name: str) -> float | None:
    window = "_window" if bool(row.get("start_off_path")) else ""
    values = [row.get(f"{name}.improvement_pct{window}.{a}") for a in AXES]
    finite = [float(v) for v in values if v is not None and np.isfinite(v)]
    return min(finite) if len(finite) == len(AXES) else None


def cells(frame: pd.DataFrame, controllers: Sequence[str]) -> list[dict[str, Any]]:
    """One dict per sweep point: ``point`` (key -> value), ``baseline``, and per controller ``status``,
    ``predicted`` (True / False / None), ``improvement`` (%, None where not ok), ``radii`` (the runs' predicted
    spectral radii, sorted) and ``in_range`` (True if every run stays where the model holds, False if one does
    not, None if not known)."""
    keys = independent_keys(frame)
    groups = frame.groupby([f"sweep:{k}" for k in keys], sort=False) if keys else [((), frame)]
    out = []
    for point, group in groups:
        point = point if isinstance(point, tuple) else (point,)
        entry: dict[str, Any] = {"point": dict(zip(keys, point)), "controllers": {},
                                 "baseline": next((b for b in group.get("baseline", []) if isinstance(b, str)), None)}
        for name in controllers:
            statuses = [_status(row, name) for _, row in group.iterrows()]
            predicted = [row.get(f"{name}.predicted") for _, row in group.iterrows()]
            imps = [_improvement(row, name) for _, row in group.iterrows()]
            ranges = [_in_range(row, name) for _, row in group.iterrows()]
            status = max(statuses, key=STATUSES.index)
            entry["controllers"][name] = {
                "status": status,
                "predicted": False if "unstable" in predicted else (True if "stable" in predicted else None),
                "improvement": None if None in imps or status != "ok" else min(imps),
                "radii": tuple(sorted({r for r in (_radius(row, name) for _, row in group.iterrows()) if r is not None})),
                "in_range": False if False in ranges else (True if ranges and None not in ranges else None)}
        out.append(entry)
    return out


def summary(map_cells: Sequence[dict]) -> dict[str, Any]:
    """Per controller: cells ok, ok where the baseline is ok, least improvement (over the cells where both
    are ok) and the predictor's agreement with simulation."""
    result: dict[str, Any] = {"cells": len(map_cells), "controllers": {}}
    names = list(map_cells[0]["controllers"]) if map_cells else []
    for name in names:
        of = [c["controllers"][name] for c in map_cells]
        base_ok = [c for c in map_cells if c["baseline"] in c["controllers"]
                   and c["controllers"][c["baseline"]]["status"] == "ok"]
        held = [c for c in base_ok if c["controllers"][name]["status"] == "ok"]
        imps = [c["controllers"][name]["improvement"] for c in held if c["controllers"][name]["improvement"] is not None]
        predicted = [c for c in of if c["predicted"] is not None]
        agree = [c for c in predicted if c["predicted"] == (c["status"] == "ok")]
        held_in = [c for c in predicted if c["in_range"]]
        distinct = {c["radii"] for c in predicted if c["radii"]}
        result["controllers"][name] = {
            "ok": sum(c["status"] == "ok" for c in of),
            **{s: sum(c["status"] == s for c in of) for s in STATUSES[1:]},
            "ok_where_baseline_ok": f"{len(held)} of {len(base_ok)}",
            "least_improvement_pct": min(imps) if imps else None,
            "predictor_agrees": f"{len(agree)} of {len(predicted)}" if predicted else None,
            "distinct_predictions": len(distinct) if distinct else None,
            "agrees_where_model_holds": (f"{sum(c['predicted'] == (c['status'] == 'ok') for c in held_in)} of "
                                         f"{len(held_in)}") if any(c["in_range"] is not None for c in predicted) else None}
    result["keys_not_in_prediction"] = keys_not_in_prediction(map_cells)
    return result


def keys_not_in_prediction(map_cells: Sequence[dict]) -> list[str]:
    """The swept keys that no controller's predicted spectral radius depends on: grouping the cells by all the
    other keys, the radii are the same within every group (cells without radii are left out)."""
    if not map_cells:
        return []
    keys = list(map_cells[0]["point"])
    names = list(map_cells[0]["controllers"])
    out = []
    for key in keys:
        groups: dict = {}
        for c in map_cells:
            rest = tuple((k, json.dumps(v, sort_keys=True, default=str)) for k, v in c["point"].items() if k != key)
            groups.setdefault(rest, []).append(c)
        values = {json.dumps(c["point"][key], sort_keys=True, default=str) for c in map_cells}
        same = all(len({c["controllers"][n]["radii"] for c in group if c["controllers"][n]["radii"]}) <= 1
                   for group in groups.values() for n in names)
        seen = any(c["controllers"][n]["radii"] for c in map_cells for n in names)
        if len(values) > 1 and same and seen:
            out.append(key)
    return out


def markdown(map_cells: Sequence[dict]) -> list[str]:
    """The map's table in Markdown lines."""
    s = summary(map_cells)
    lines = [f"{s['cells']} cells (sweep points).", "",
             "| controller | cells ok | oscillating | diverged | error | ok where the baseline is ok "
             "| least improvement where both are ok (%) | predictor agrees with simulation | distinct predictions "
             "| agrees where the model holds |",
             "|---|---:|---:|---:|---:|---|---:|---|---:|---|"]
    for name, c in s["controllers"].items():
        least = "-" if c["least_improvement_pct"] is None else f"{c['least_improvement_pct']:.1f}"
        lines.append(f"| {name} | {c['ok']} | {c['oscillating']} | {c['diverged']} | {c['error']} "
                     f"| {c['ok_where_baseline_ok']} | {least} | {c['predictor_agrees'] or '-'} "
                     f"| {c['distinct_predictions'] or '-'} | {c['agrees_where_model_holds'] or '-'} |")
    if s["keys_not_in_prediction"]:
        lines += ["", f"The prediction does not depend on {' and '.join(s['keys_not_in_prediction'])}: cells that differ "
                  "only there repeat one prediction (distinct predictions above). The model holds where a run starts "
                  "on its path (or with its sliding variables inside their boundary layers) and no disturbance takes "
                  "them out (`dualarm stability` notes)."]
    return lines


def _label(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def plot(map_cells: Sequence[dict], field: str, title: str) -> Figure | None:
    """Heatmaps of ``field`` ("status" or "improvement"), one panel per controller x combination of the
    keys past the first two; None if nothing is swept."""
    keys = list(map_cells[0]["point"]) if map_cells else []
    if not keys:
        return None
    values = {k: list(dict.fromkeys(c["point"][k] for c in map_cells)) for k in keys}
    keys.sort(key=lambda k: -len(values[k]))     # stable: ties keep the sweep's order
    xk, yk, rest = keys[0], (keys[1] if len(keys) > 1 else None), keys[2:]
    combos = list(itertools.product(*(values[k] for k in rest)))
    names = list(map_cells[0]["controllers"])
    nx, ny = len(values[xk]), len(values[yk]) if yk else 1
    fig = Figure(figsize=(max(3.6, 0.75 * nx + 1.4) * len(combos), (0.5 * ny + 1.4) * len(names) + 0.6), dpi=DPI,
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(names), len(combos), squeeze=False)
    for r, name in enumerate(names):
        for k, combo in enumerate(combos):
            ax = axes[r, k]
            grid, text = np.full((ny, nx), np.nan), [["" for _ in range(nx)] for _ in range(ny)]
            for c in map_cells:
                if any(c["point"][key] != v for key, v in zip(rest, combo)):
                    continue
                i = values[yk].index(c["point"][yk]) if yk else 0
                j = values[xk].index(c["point"][xk])
                ctrl = c["controllers"][name]
                pred = {True: "pred S", False: "pred U", None: "pred ?"}[ctrl["predicted"]] + (
                    "*" if ctrl.get("in_range") is False else "")
                if field == "status":
                    grid[i, j] = STATUSES.index(ctrl["status"])
                    text[i][j] = f"{ctrl['status'][:3]}\n{pred}"
                else:
                    v = ctrl["improvement"]
                    grid[i, j] = np.nan if v is None else max(v, FLOOR_PCT)
                    shown = "baseline" if name == c["baseline"] else ctrl["status"][:3]
                    text[i][j] = (f"{v:.1f}" if v is not None else shown) + f"\n{pred}"
            if field == "status":
                ax.imshow(grid, cmap=STATUS_COLOURS, vmin=-0.5, vmax=3.5, origin="lower", aspect="auto")
            else:
                ax.imshow(np.zeros_like(grid), cmap=ListedColormap(["#bdbdbd"]), origin="lower", aspect="auto")
                ax.imshow(np.ma.masked_invalid(grid), cmap="RdYlGn", vmin=0.0, vmax=100.0, origin="lower",
                          aspect="auto")
            for i in range(ny):
                for j in range(nx):
                    ax.text(j, i, text[i][j], ha="center", va="center", fontsize=6.5)
            ax.set_xticks(range(nx), [_label(v) for v in values[xk]], fontsize=7)
            ax.set_xlabel(key_label(xk), fontsize=7)
            ax.set_yticks(range(ny), [_label(v) for v in values[yk]] if yk else [""], fontsize=7)
            if yk:
                ax.set_ylabel(key_label(yk), fontsize=7)
            where = ", ".join(f"{key} = {_label(v)}" for key, v in zip(rest, combo))
            ax.set_title(name + (f"\n{where}" if where else ""), fontsize=7)
    what = ("status: green ok, orange oscillating, red diverged, grey error; pred S/U/? = predicted stable/"
            "unstable/no prediction, * = outside the model's range" if field == "status" else
            "least improvement over the baseline, % (over the metrics window for runs that start off the path; "
            "grey: the baseline itself, or it or the controller not ok, the status named)")
    wrapped_title(fig, f"{title}: {what}", fontsize=8)
    return fig


def main(argv: list[str] | None = None) -> int:
    """``python -m dualarm.batch.cell_map OUT [--json]``: the map's table from ``OUT/summary.csv``."""
    from dualarm.batch.summary import controllers_of

    parser = argparse.ArgumentParser(prog="python -m dualarm.batch.cell_map")
    parser.add_argument("out", type=Path, help="a batch directory (written by dualarm batch)")
    parser.add_argument("--json", action="store_true", help="print one JSON line per experiment file")
    args = parser.parse_args(argv)
    path = args.out / "summary.csv"
    if not path.is_file():
        print(f"{path}: not found (run dualarm batch first)", file=sys.stderr)
        return 2
    frame = pd.read_csv(path)
    for file, group in frame.groupby("file", sort=False):
        group = group.dropna(axis=1, how="all")
        map_cells = cells(group, controllers_of(group))
        if args.json:
            print(json.dumps({"file": file, **summary(map_cells)}))
        else:
            print("\n".join([f"{file}:", *markdown(map_cells), ""]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
