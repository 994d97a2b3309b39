"""Report sections on the window metrics, the predicted stability, and why our errors differ from the paper's.

Each function takes a :class:`dualarm.report.RunRecord` (the saved files of a run directory) and returns
Markdown lines; ``dualarm.report.render_markdown`` places them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dualarm.disturbance import DisturbanceSettings, describe
from dualarm.metrics import AXES

_UNITS = {"x": "m", "y": "m", "theta": "rad"}
#: The port of the authors' point-contact model (``docs/authors-model.md``): FTSMC RMSE.
PORT_FTSMC_RMSE = {"x": 0.0124, "y": 0.0129, "theta": 0.0506}


def _num(v: Any) -> str:
    return "-" if v is None else f"{v:.4g}"


def window_lines(record) -> list[str]:
    """RMSE and max |e| over the metrics window, and the improvement there, per controller."""
    ctrl = record.metrics["controllers"]
    if not all("window" in m for m in ctrl.values()):
        return []
    imp = record.metrics.get("improvement_pct_window", {}) or {}
    t0, t1 = next(iter(ctrl.values()))["window"]["t"]
    lines = [f"### Over the window t = {_num(t0)} to {_num(t1)} s", "",
             "| controller | status | RMSE x (m) | RMSE y (m) | RMSE theta (rad) | max abs e_x (m) | max abs e_y (m) "
             "| max abs e_theta (rad) | improvement x, y, theta (%) |", "|---|---|---|---|---|---|---|---|---|"]
    for name, m in ctrl.items():
        w = m["window"]
        i = imp.get(name)
        lines.append(f"| {name} | {m['status']} | " + " | ".join(_num(w["rmse"][a]) for a in AXES) + " | "
                     + " | ".join(_num(w["max_abs_error"][a]) for a in AXES) + " | "
                     + (", ".join(_num(i[a]) for a in AXES) if i else "-") + " |")
    return lines + ["", "For a run that starts off the path the whole-run figures include its reaching phase; "
                    "the window (config `metrics.window`) leaves the first second out.", ""]


def stability_lines(record) -> list[str]:
    """The predictor's verdict per controller (``dualarm stability``), with a warning for unstable ones."""
    predicted = record.metrics.get("stability") or {}
    if not predicted:
        return []
    lines = ["### Predicted stability (`dualarm stability`)", "",
             "Linearised sampled-data model of each loop at poses along the path (plant one-period map, "
             "controller step and adaptation, by finite differences); stable when the spectral radius < 1.", "",
             "| controller | spectral radius | predicted | simulated | largest stable period (ms) | largest stable gain |",
             "|---|---|---|---|---|---|"]
    for name, p in predicted.items():
        status = record.metrics["controllers"].get(name, {}).get("status", "-")
        if "error" in p:
            lines.append(f"| {name} | - | not predicted: {p['error']} | {status} | - | - |")
            continue
        lines.append(f"| {name} | {p['spectral_radius']:.4f} | {'stable' if p['stable'] else '**unstable**'} | "
                     f"{status} | {_num(p['max_period_s'] * 1e3 if p['max_period_s'] else None)} | "
                     f"{_num(p['max_gain'])} |")
    unstable = [n for n, p in predicted.items() if "error" not in p and not p["stable"]]
    if unstable:
        lines += ["", f"**Warning**: {', '.join(unstable)} predicted unstable at this control period."]
    return lines + [""]


def magnitude_lines(record) -> list[str]:
    """Why this run's errors are what they are next to the paper's Table 1, with this run's numbers (placed by
    ``render_markdown`` only for a run compared with the paper)."""
    cfg = record.config
    ctrl = record.metrics["controllers"]
    start = np.asarray(cfg.get("plant", {}).get("initial", {}).get("z", [0.54, 1.4, 0.0]), dtype=float)
    path0 = np.asarray(cfg.get("trajectory", {}).get("waypoints", [[0.54, 1.4, 0.0]])[0], dtype=float)
    offset = start - path0
    dist = cfg.get("disturbance") or {}
    ftsmc = record.paper.get("ftsmc")   # the controller standing for the paper's FTSMC (config `paper`)
    ftsmc = ftsmc if ftsmc is not None and ctrl[ftsmc]["status"] == "ok" else None
    peak = None
    frame = next((f for f in record.runs.values() if len(f)), None)   # a controller that errored at once has no rows
    if frame is not None:
        cols = [c for c in frame.columns if c.startswith("tau_d[")]
        values = np.abs(frame[cols].to_numpy(dtype=float))
        peak = float(np.nanmax(values)) if np.isfinite(values).any() else None   # none: failed before its first row
    s = []
    if np.any(np.abs(offset) > 1e-9):
        s.append(f"This run starts off the path by ({', '.join(_num(v) for v in offset)}) (m, m, rad), as the "
                 "paper's Figs. 3-4 do (about +0.02 m in x and y, read off the pixels).")
    else:
        s.append("This run starts on the path, while the paper's Figs. 3-4 start about 2 cm off it in x and y: "
                 "here there is no reaching phase, and the errors are only what the disturbance, the model error "
                 "and the sampling leave.")
    s.append(f"Its disturbance is {describe(DisturbanceSettings.model_validate(dist))}"
             + (f" (peak {_num(peak)} N m)" if peak is not None else "")
             + "; the paper's Fig. 2 peaks near 20 N m (kind paper_fig2: 5 d1, 5 d2, 10 d3).")
    if ftsmc:
        r, w = ctrl[ftsmc]["rmse"], (ctrl[ftsmc].get("window") or {}).get("rmse") or {}
        s.append(f"{ftsmc} ends with RMSE ({', '.join(_num(r[a]) for a in AXES)}) over the whole run"
                 + (f" and ({', '.join(_num(w.get(a)) for a in AXES)}) after t = 1 s" if w else "")
                 + " against the paper's FTSMC (0.0122, 0.0102, 0.0564): ratios "
                 + ", ".join(_num(r[a] / v) for a, v in zip(AXES, (0.0122, 0.0102, 0.0564))) + ".")
    s.append("The rest of the gap is the plant, not the controller: the authors' Simulink model holds each hand "
             "as a point contact on a side of the object (their A = qdot/zdot map has rank 1 at the start, so "
             "their feedback stiffens x only and gravity pulls y), and a sign error in their grasp matrix makes E "
             "nearly singular (condition number 7.8e4), which with their object-inertia formula gives the "
             "~0.05 rad theta error. A port of their model with the 2 cm offset and Fig. 2's disturbance gives "
             f"FTSMC RMSE ({', '.join(_num(PORT_FTSMC_RMSE[a]) for a in AXES)}), within 1.3x of Table 1. "
             "Our rigid grasp (`docs/math.md`) has a full-rank A and a well-conditioned E, so the same controllers "
             "track to a fraction of a millimetre once the reaching phase is over "
             "(`docs/authors-model.md`).")
    return ["### Why the magnitudes differ from the paper's", "", " ".join(s), ""]
