"""The stability map of a batch: per cell and controller, the simulated status beside the predicted one,
and the improvement over the baseline, as a table and as heatmaps.

``python -m dualarm.batch.cell_map OUT [--json]`` reads a batch directory (``OUT/runs/*/config.yaml`` and
``metrics.json``), prints the cells in which each controller is ok, each controller's least improvement
(over the whole run for runs that start on the path, over the metrics window for runs that start off it),
and the predictor's agreement with simulation (a cell agrees when "predicted stable" equals "simulated ok");
it draws ``OUT/plots/map_status.png`` and ``OUT/plots/map_improvement.png``. Statuses: ok, oscillating,
diverged, error (anything else a run recorded).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import yaml
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from dualarm.plots import save_png

STATUS_CODES = {"ok": 0, "oscillating": 1, "diverged": 2, "error": 3}
STATUS_COLOURS = ListedColormap(["#4caf50", "#ff9800", "#e53935", "#9e9e9e"])
AXES = ("x", "y", "theta")


def load_cells(out: Path) -> list[dict]:
    """One dict per run: period_ms, mass, offset (bool), scale, and per controller status, predicted, improvement."""
    cells = []
    for run in sorted((out / "runs").glob("*/metrics.json")):
        m = json.loads(run.read_text())
        cfg = yaml.safe_load((run.parent / "config.yaml").read_text())
        start = np.asarray(cfg["plant"]["initial"]["z"], dtype=float)
        offset = bool(np.any(np.abs(start - np.asarray(cfg["trajectory"]["waypoints"][0], dtype=float)) > 1e-9))
        imp_key = "improvement_pct_window" if offset else "improvement_pct"
        ctrls = {}
        for name, c in m["controllers"].items():
            p = (m.get("stability") or {}).get(name, {})
            imp = (m.get(imp_key) or {}).get(name)
            ctrls[name] = {"status": c["status"] if c["status"] in STATUS_CODES else "error",
                           "predicted": None if "stable" not in p else bool(p["stable"]),
                           "improvement": None if not imp else min(imp[a] for a in AXES)}
        cells.append({"period_ms": round(cfg["timing"]["control_period"] * 1e3, 6),
                      "mass": cfg["uncertainty"]["mass_factor"], "offset": offset,
                      "scale": cfg["disturbance"]["scale"], "baseline": m.get("baseline"), "controllers": ctrls})
    return cells


def summary(cells: list[dict]) -> dict:
    """Counts per controller: ok cells, least improvement where the baseline is ok, predictor agreement."""
    names = list(cells[0]["controllers"]) if cells else []
    out = {"cells": len(cells), "controllers": {}}
    for name in names:
        ok = [c for c in cells if c["controllers"][name]["status"] == "ok"]
        base_ok = [c for c in cells if c["controllers"][c["baseline"]]["status"] == "ok"] if cells[0]["baseline"] else []
        imps = [c["controllers"][name]["improvement"] for c in base_ok]
        held = [c for c in base_ok if c["controllers"][name]["status"] == "ok"]
        predicted = [c for c in cells if c["controllers"][name]["predicted"] is not None]
        agree = [c for c in predicted if c["controllers"][name]["predicted"] == (c["controllers"][name]["status"] == "ok")]
        out["controllers"][name] = {
            "ok": len(ok), "ok_where_baseline_ok": f"{len(held)} of {len(base_ok)}",
            "least_improvement_pct": None if name == cells[0]["baseline"] or None in imps or not imps else min(imps),
            "predictor_agrees": f"{len(agree)} of {len(predicted)}"}
    return out


def _grid(cells: list[dict], offset: bool, scale: float, name: str, field: str):
    periods = sorted({c["period_ms"] for c in cells})
    masses = sorted({c["mass"] for c in cells})
    grid = np.full((len(masses), len(periods)), np.nan)
    text = [["" for _ in periods] for _ in masses]
    for c in cells:
        if c["offset"] != offset or c["scale"] != scale:
            continue
        i, j = masses.index(c["mass"]), periods.index(c["period_ms"])
        ctrl = c["controllers"][name]
        pred = {True: "S", False: "U", None: "?"}[ctrl["predicted"]]
        if field == "status":
            grid[i, j] = STATUS_CODES[ctrl["status"]]
            text[i][j] = f"{ctrl['status'][:3]}\npred {pred}"
        else:
            v = ctrl["improvement"]
            grid[i, j] = np.nan if v is None else max(v, -100.0)
            text[i][j] = (f"{v:.1f}" if v is not None else ctrl["status"][:3]) + f"\npred {pred}"
    return periods, masses, grid, text


def plot(cells: list[dict], field: str) -> Figure:
    """Heatmaps, one panel per controller x (start, scale): status (with the prediction) or least improvement %."""
    names = list(cells[0]["controllers"])
    combos = sorted({(c["offset"], c["scale"]) for c in cells})
    fig = Figure(figsize=(3.6 * len(combos), 2.9 * len(names)), dpi=90, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(len(names), len(combos), squeeze=False))
    for r, name in enumerate(names):
        for k, (offset, scale) in enumerate(combos):
            ax = axes[r, k]
            periods, masses, grid, text = _grid(cells, offset, scale, name, field)
            if field == "status":
                ax.imshow(grid, cmap=STATUS_COLOURS, vmin=-0.5, vmax=3.5, origin="lower", aspect="auto")
            else:
                shown = np.ma.masked_invalid(grid)
                ax.imshow(np.zeros_like(grid), cmap=ListedColormap(["#bdbdbd"]), origin="lower", aspect="auto")
                ax.imshow(shown, cmap="RdYlGn", vmin=0.0, vmax=100.0, origin="lower", aspect="auto")
            for i in range(len(masses)):
                for j in range(len(periods)):
                    ax.text(j, i, text[i][j], ha="center", va="center", fontsize=6.5)
            ax.set_xticks(range(len(periods)), [f"{p:g}" for p in periods])
            ax.set_yticks(range(len(masses)), [f"{m:g}" for m in masses])
            ax.set_xlabel("control period (ms)", fontsize=8)
            ax.set_ylabel("mass factor", fontsize=8)
            ax.set_title(f"{name}: {'offset' if offset else 'on path'}, dist x{scale:g}", fontsize=8)
    what = ("status (green ok, orange oscillating, red diverged, grey error); pred S/U = predicted stable/unstable"
            if field == "status" else "least improvement over the baseline, % (window for offset starts; "
                                      "grey: a run not ok)")
    fig.suptitle(what, fontsize=9)
    return fig


def markdown(cells: list[dict]) -> str:
    """The map's summary table in Markdown."""
    s = summary(cells)
    lines = [f"{s['cells']} cells", "", "| controller | cells ok | ok where the baseline is ok | least improvement (%) "
             "| predictor agrees with simulation |", "|---|---|---|---|---|"]
    for name, c in s["controllers"].items():
        li = "-" if c["least_improvement_pct"] is None else f"{c['least_improvement_pct']:.1f}"
        lines.append(f"| {name} | {c['ok']} | {c['ok_where_baseline_ok']} | {li} | {c['predictor_agrees']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m dualarm.batch.cell_map OUT [--json]``."""
    parser = argparse.ArgumentParser(prog="python -m dualarm.batch.cell_map")
    parser.add_argument("out", type=Path)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    cells = load_cells(args.out)
    if not cells:
        print(f"no finished runs under {args.out}/runs", file=sys.stderr)
        return 2
    (args.out / "plots").mkdir(parents=True, exist_ok=True)
    for field in ("status", "improvement"):
        save_png(plot(cells, field), args.out / "plots" / f"map_{field}.png")
    print(json.dumps(summary(cells)) if args.json else markdown(cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
