"""Report sections on the window metrics, the predicted stability, and why our errors differ from the paper's.

Each function takes a :class:`dualarm.report.RunRecord` (the saved files of a run directory) and returns
Markdown lines; ``dualarm.report.render_markdown`` places them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dualarm.disturbance import DisturbanceSettings, describe
from dualarm.metrics import AXES
from dualarm.paper import ROLE_NAMES, TABLE1_RMSE

_UNITS = {"x": "m", "y": "m", "theta": "rad"}


def _num(v: Any) -> str:
    return "-" if v is None else f"{v:.4g}"


def window_lines(record) -> list[str]:
    """RMSE and max |e| over the metrics window, and the improvement there, per controller."""
    ctrl = record.metrics["controllers"]
    if not all("window" in m for m in ctrl.values()):
        return []
    imp = record.metrics.get("improvement_pct_window", {}) or {}
    improved = record.metrics.get("baseline") is not None      # baseline: null: no improvement column
    t0, t1 = next(iter(ctrl.values()))["window"]["t"]
    lines = [f"### Over the window t = {_num(t0)} to {_num(t1)} s", "",
             "| controller | status | RMSE x (m) | RMSE y (m) | RMSE theta (rad) | max abs e_x (m) | max abs e_y (m) "
             "| max abs e_theta (rad) |" + (" improvement x, y, theta (%) |" if improved else ""),
             "|---|---|---|---|---|---|---|---|" + ("---|" if improved else "")]
    for name, m in ctrl.items():
        w = m["window"]
        i = imp.get(name)
        lines.append(f"| {name} | {m['status']} | " + " | ".join(_num(w["rmse"][a]) for a in AXES) + " | "
                     + " | ".join(_num(w["max_abs_error"][a]) for a in AXES) + " |"
                     + ((" " + (", ".join(_num(i[a]) for a in AXES) if i else "-") + " |") if improved else ""))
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
             "| controller | spectral radius | predicted | slowest mode | simulated | largest stable period (ms) "
             "| largest stable gain |",
             "|---|---|---|---|---|---|---|"]
    for name, p in predicted.items():
        status = record.metrics["controllers"].get(name, {}).get("status", "-")
        if "error" in p:
            lines.append(f"| {name} | - | not predicted: {p['error']} | - | {status} | - | - |")
            continue
        mode = (p.get("slowest_mode") or {}).get("description", "-")
        lines.append(f"| {name} | {p['spectral_radius']:.6g} | {'stable' if p['stable'] else '**unstable**'} | {mode} | "
                     f"{status} | {_num(p['max_period_s'] * 1e3 if p['max_period_s'] else None)} | "
                     f"{_num(p['max_gain'])} |")
    unstable = [n for n, p in predicted.items() if "error" not in p and not p["stable"]]
    if unstable:
        lines += ["", f"**Warning**: {', '.join(unstable)} predicted unstable at this control period."]
    outside = [(n, note) for n, p in predicted.items() if "error" not in p and p.get("in_range") is False
               for note in p.get("notes", [])]
    if outside:
        lines += ["", "**Where the model cannot speak** (it is linearised on the path, inside the boundary layers):", ""]
        lines += [f"- {n}: {note}" for n, note in outside]
    return lines + [""]


def magnitude_lines(record) -> list[str]:
    """Why this run's errors are what they are next to the paper's Table 1, every figure from this run (placed
    by ``render_markdown`` only for a run compared with the paper).

    The figures are the run's own and its ablations' (``metrics.json``); the authors' point-contact plant is
    a plant of this project (``plant.grasp: point_contact``), so a run on it, or an ablation of the run
    setting it, gives its numbers. The controllers compared are those standing for the paper's (config
    ``paper``) and the run's other controllers of type ``ftsmc`` (other FTSMC gains). Within 1.5x of
    Table 1 on every axis counts as reproduced.
    """
    cfg = record.config
    ctrl = record.metrics["controllers"]
    plant = cfg.get("plant", {}) or {}
    start = np.asarray(plant.get("initial", {}).get("z", [0.54, 1.4, 0.0]), dtype=float)
    path0 = np.asarray(cfg.get("trajectory", {}).get("waypoints", [[0.54, 1.4, 0.0]])[0], dtype=float)
    offset = start - path0
    dist = cfg.get("disturbance") or {}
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
             + "; the paper's Fig. 2 peaks near 20 N m (kind paper_fig2: 5 d1, 5 d2, 10 d3). The authors add it to "
               "the torque, this FMU's tau_d opposes the torque: a negative scale is their sign.")
    types = {c["name"]: c.get("type") for c in cfg.get("controllers", [])}
    roles = {name: role for role, name in record.paper.items()}      # controller -> the paper's role
    others = [n for n in ctrl if types.get(n) == "ftsmc" and n not in roles]
    paper_types = [n for n in ctrl if n in roles] + others
    ftsmc = [n for n in paper_types if roles.get(n, "ftsmc") == "ftsmc"]
    ablations = record.metrics.get("ablations") or []
    nn_verdicts: list[bool] = []
    items = []                                   # one bullet per ablation
    if plant.get("grasp") == "point_contact":
        s.append(_contact_plant_text(plant))
        s += _against_table1(ctrl, paper_types, roles, "this run", nn_verdicts)
        for ab in ablations:
            touched = _touched_controllers(ab["set"], types)
            names = [n for n in paper_types if n in touched] if touched is not None else ftsmc
            found = _against_table1(ab["controllers"], names, roles, None, nn_verdicts)
            if found:
                items.append(f"- Ablation {ab['name']} ({_set_text(ab['set'])}): " + " ".join(found))
    else:
        s += _against_table1(ctrl, ftsmc[:1], roles, "this run", [])
        s.append("This run's plant is the rigid grasp of docs/math.md: each arm's A = J^-1 W has full rank and the "
                 "grasp matrix E is well conditioned, so the controllers track to a fraction of a millimetre once the "
                 "reaching phase is over.")
        contact = [ab for ab in ablations if ab["set"].get("plant.grasp") == "point_contact"]
        for ab in contact:
            s.append(f"The ablation {ab['name']} runs the same controllers on the authors' point-contact plant "
                     "(their Simulink model: each hand held along the object's normal only, so each arm's A has "
                     "rank 1, with their grasp matrix and object inertia).")
            s += _against_table1(ab["controllers"], paper_types, roles, f"the ablation {ab['name']}", nn_verdicts)
        if not contact:
            s.append("The authors' point-contact plant is run by experiments/paper_authors_model.yaml "
                     "(plant.grasp: point_contact); its report gives the figures on that plant.")
    verdict = []
    if nn_verdicts:
        verdict = ["So the paper's NN-FTSMC column is "
                   + ("reproduced within 1.5x by at least one of these runs." if any(nn_verdicts)
                      else "not reproduced by any of these runs on the authors' plant."), ""]
    return (["### Why the magnitudes differ from the paper's", "", " ".join(s), ""]
            + (items + [""] if items else []) + verdict)


def _set_text(values: dict) -> str:
    return ", ".join(f"{k} = {v}" for k, v in values.items())


def _touched_controllers(values: dict, types: dict) -> set[str] | None:
    """The controllers an ablation's ``set`` changes, if it changes nothing else (else None: all of them)."""
    names = set()
    for key in values:
        parts = key.split(".")
        if parts[0] != "controllers" or len(parts) < 3 or parts[1] not in types:
            return None
        names.add(parts[1])
    return names


def _contact_plant_text(plant: dict) -> str:
    """What the point-contact plant of this run is, with its grasp matrix's condition number at t = 0."""
    printed_E = plant.get("point_contact_E") == "printed"
    text = ("This run's plant is the authors' point-contact model (their Simulink plant, run by the FMU with "
            "grasp = 1: each hand held along the object's normal only, so each arm's A = B_i a_i has rank 1 and "
            "their feedback K_v A s acts along the normals), with the grasp matrix's E(3,4) = "
            + ("+L/2 as their code prints it" if printed_E else "-L/2 (their sign error corrected)")
            + (", Y2 as their Y2_position.m has it" if plant.get("point_contact_Y2") == "printed" else "")
            + f" and object inertia {_num(plant.get('object_inertia'))} kg m^2")
    condition = _initial_grasp_condition(plant)
    if condition is not None:
        text += f"; its E has condition number {condition:.3g} at t = 0"
    return text + "."


def _initial_grasp_condition(plant: dict) -> float | None:
    """2-norm condition number of the point contact's E at the run's initial state (a model evaluation)."""
    from dualarm.config import PlantSection
    from dualarm_plant import PlantError, PointContactChain

    try:
        section = PlantSection.model_validate(plant)
        chain = PointContactChain(section.params())
        z = np.asarray(section.initial.z, dtype=float)
        q = section.initial.q if section.initial.q is not None else chain.initial_joint_angles(z)
        state = chain.terms(z, np.asarray(section.initial.dz, dtype=float), np.asarray(q, dtype=float))
    except (PlantError, ValueError):
        return None
    return float(np.linalg.cond(np.reshape(state.E, (3, 4))))


def _against_table1(ctrl: dict, names: list[str], roles: dict, where: str | None,
                    nn_verdicts: list[bool]) -> list[str]:
    """One sentence per controller of ``names`` comparing its RMSE with the paper's column of its role
    (``roles``: controller -> "ftsmc" | "nn_ftsmc"; a controller without one is an FTSMC): the ratios and
    whether they are within 1.5x on every axis (appended, for the NN-FTSMC, to ``nn_verdicts``). Each
    sentence starts "In <where>" (nothing when ``where`` is None)."""
    out = []
    lead = f"In {where} " if where else ""
    for name in names:
        kind = roles.get(name, "ftsmc")
        paper, label = TABLE1_RMSE[kind], ROLE_NAMES[kind]
        m = ctrl.get(name)
        if m is None:
            continue
        r = m.get("rmse") or {}
        error = " ".join(str(m.get("error") or "").split())              # an FMU's log may span lines
        finished = m["status"] == "ok" or m.get("torque_check") is not None   # ran to the end (torque check)
        if not finished or any(r.get(a) is None for a in AXES):
            out.append(f"{lead}{name} {m['status']}" + (f" ({error})" if error else "") + ".")
            close = False
        else:
            ratios = [r[a] / paper[a] for a in AXES]
            close = all(1 / 1.5 <= v <= 1.5 for v in ratios)
            out.append(f"{lead}{name} has RMSE ({', '.join(_num(r[a]) for a in AXES)}) against the paper's "
                       f"{label} ({', '.join(_num(paper[a]) for a in AXES)}): ratios "
                       f"{', '.join(_num(v) for v in ratios)}, " + ("within" if close else "not within")
                       + " 1.5x on every axis"
                       + (f"; it ran to the end but is {m['status']}: {error}." if m["status"] != "ok" else "."))
        if kind == "nn_ftsmc":
            nn_verdicts.append(close)
    return out
