"""``report.md``, the plots and the animation of one run directory, from its saved files only.

Reads the run directory's ``config.yaml``, ``versions.json``, ``metrics.json`` and
``timeseries/<controller>.csv`` (the brief's format); never simulates. Writes
``plots/*.png``, ``animation.gif`` (if ``outputs.animation``) and ``report.md``, each
atomically. Everything written depends only on those files, so the same run directory
gives the same report.
"""

from __future__ import annotations

import json
import math
import os
import sys
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd
from pydantic import ValidationError

from dualarm import timeseries_keep
from dualarm.config import OutputsSection, PaperSection, PlantSection, UncertaintySection
from dualarm.config.loading import FileProblem, load_record
from dualarm.metrics import AXES
from dualarm.paper import PAPER_PERIOD, ROLE_NAMES, TABLE1_IMPROVEMENT, TABLE1_RMSE, match_controllers
from dualarm.printable import printable
from dualarm.plots import PlotData, axes_drawn, columns, planned_plots, plot_groups, write_plots
from dualarm.progress import Progress, progress_mode
from dualarm.run_pool import InlineExecutor, available_cores, executor
from dualarm.metrics_file import read_metrics
from dualarm.report_networks import network_lines
from dualarm.report_sections import magnitude_lines, stability_lines, window_lines
from dualarm.files import NotOursError, PathNameError, check_name, write_text
from dualarm.results import (RunDirError, changed_files, damage, files_under, manifest_entries,
                             read_manifest, run_dir_lock, write_manifest)
from dualarm_plant import PlantParams

EXIT_OK, EXIT_BAD_INPUT = 0, 2

#: Where the report's equations and model notes are documented (in the dualarm repository).
DOCS_MATH, DOCS_AUTHORS = "docs/math.md", "docs/authors-model.md"

_UNITS = {"x": "m", "y": "m", "theta": "rad"}

#: Controller settings the paper leaves open (shown under "Assumptions").
_PAPER_SILENT_SETTINGS = ("exponent", "K2", "K3", "boundary_layer", "boundary_layer_0", "arm_inputs",
                          "object_inputs", "object_wrench", "adaptation_sign", "rbf.normalised")

#: Modelling assumptions fixed by the plant model (not configurable).
MODEL_ASSUMPTIONS = (
    "Rigid grasp: each hand is welded to its contact point r_i on the object at a fixed angle alpha_i "
    "(no slip, no contact model); the closed chain has 3 degrees of freedom.",
    "Planar: both arms and the object move in one vertical plane, gravity along -y.",
    "Inverse kinematics on one fixed elbow branch per arm (plant.elbows); the joint state follows "
    "from the object state, so the grasp constraint holds exactly.",
    "Links are rigid bodies with the given mass, centre-of-mass distance and inertia; no joint friction, "
    "no actuator limits.",
    "The object is a planar rigid body: H_z = diag(m_o, m_o, I_o), C_z = 0, g_z = [0, m_o g, 0].",
    "The same disturbance signal is applied to every controller of the run.",
)
#: Said of a run with a sliding-mode controller (one with a ``boundary_layer`` setting).
SATURATION_ASSUMPTION = "sgn in the sliding-mode control laws is replaced by a boundary-layer saturation."


@dataclass(frozen=True)
class RunRecord:
    """The saved files of one run directory.

    Attributes
    ----------
    run_dir : Path
    config : the resolved config (config.yaml)
    versions : versions.json
    metrics : metrics.json
    runs : controller name -> its timeseries, in config order
    paper : the paper's role ("ftsmc", "nn_ftsmc") -> the controller standing for it (config ``paper``;
        empty when the run is not compared with the paper)
    """

    run_dir: Path
    config: dict
    versions: dict
    metrics: dict
    runs: dict[str, pd.DataFrame]
    paper: dict[str, str]

    def role(self, name: str) -> str | None:
        """The paper's controller that controller ``name`` stands for, or None."""
        return next((r for r, n in self.paper.items() if n == name), None)


def _read_structured(path: Path) -> dict:
    """A mapping from a YAML or JSON file of the run folder, read within the record bounds."""
    try:
        data = load_record(path)
    except FileProblem as exc:
        if exc.missing:
            raise RunDirError(f"{path.parent} is not a run directory: missing {path.name}") from None
        raise RunDirError(str(exc)) from None
    if not isinstance(data, dict):
        raise RunDirError(f"{path}: expected a mapping, got {type(data).__name__}")
    return data


def load_run(run_dir: Path, runs: Mapping[str, pd.DataFrame] | None = None) -> RunRecord:
    """Read a run directory (``runs``: its timeseries, already read and checked, e.g. by :func:`draw_figures`).

    Raises
    ------
    RunDirError
        Naming the first missing or malformed file.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirError(f"{run_dir} is not a run directory: " + ("not a directory" if run_dir.exists()
                                                                   else "no such directory"))
    problem = damage(run_dir) if read_manifest(run_dir) is not None else None
    if problem is not None:
        raise RunDirError(f"{run_dir} is damaged: {problem}")
    config = _read_structured(run_dir / "config.yaml")
    versions = _read_structured(run_dir / "versions.json")
    metrics = read_metrics(run_dir / "metrics.json")
    names = [c.get("name") for c in config.get("controllers", []) if isinstance(c, dict)]
    if not names:
        raise RunDirError(f"{run_dir / 'config.yaml'}: expected a list of controllers, found none")
    period = (config.get("timing") or {}).get("control_period")
    step = _kept_stride(run_dir, config)
    known, runs = dict(runs or {}), {}
    for name in names:
        if name not in metrics["controllers"]:
            raise RunDirError(f"{run_dir / 'metrics.json'}: no metrics for controller {name!r}")
        path = run_dir / "timeseries" / f"{name}.csv"
        if step is None:
            continue
        if not path.is_file():
            raise RunDirError(f"{run_dir} is not a run directory: missing timeseries/{name}.csv")
        runs[name] = known[name] if name in known else _read_timeseries(path, metrics["controllers"][name], period,
                                                                        step)
    return RunRecord(run_dir, config, versions, metrics, runs, _paper_roles(run_dir, config))


def _paper_roles(run_dir: Path, config: Mapping) -> dict[str, str]:
    """config.yaml's ``paper`` matched to its controllers (:func:`dualarm.paper.match_controllers`)."""
    raw = config.get("paper")
    if raw is None:
        return {}
    try:
        section = PaperSection.model_validate(raw)
    except ValidationError as exc:
        raise RunDirError(f"{run_dir / 'config.yaml'}: paper: {exc}") from None
    roles, problems = match_controllers({"ftsmc": section.ftsmc, "nn_ftsmc": section.nn_ftsmc},
                                        [(c.get("name"), c.get("type")) for c in config["controllers"]
                                         if isinstance(c, dict)])
    if problems:
        key, expected, got = problems[0]
        raise RunDirError(f"{run_dir / 'config.yaml'}: paper{'.' + key if key else ''}: expected {expected}, got {got}")
    return roles


def _kept_stride(run_dir: Path, config: Mapping) -> int | None:
    """Control steps between the rows of the run's timeseries (``outputs.timeseries`` of config.yaml; a folder
    written before the setting existed kept every step), None if it kept none."""
    setting = (config.get("outputs") or {}).get("timeseries", timeseries_keep.FULL)
    try:
        return timeseries_keep.stride(timeseries_keep.parse(setting))
    except ValueError:
        raise RunDirError(f"{run_dir / 'config.yaml'}: outputs.timeseries: expected {timeseries_keep.EXPECTED}, "
                          f"got {setting!r:.60}") from None


def _read_timeseries(path: Path, metrics: Mapping, period: Any, step: int = 1) -> pd.DataFrame:
    """One controller's timeseries, refused if truncated: it must end with a whole line and its rows
    must run from t = 0 to metrics.json's ``t_end`` every ``step`` control periods, and hold its last
    row (no rows only for a controller whose status is "error" and that failed before its first sample)."""
    t_end = metrics["t_end"]
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() == 0:
            raise RunDirError(f"{path}: empty file")
        f.seek(-1, os.SEEK_END)
        whole = f.read(1) == b"\n"
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        raise RunDirError(f"{path}: cannot be parsed ({exc})") from None
    for col in ("t", "z[1]", "z_d[1]", "e[1]", "q[1]", "tau_d[1]"):
        if col not in frame.columns:
            raise RunDirError(f"{path}: missing column {col!r}")
    t = pd.to_numeric(frame["t"], errors="coerce").to_numpy(dtype=float)
    never_started = metrics["status"] == "error" and len(frame) == 0
    rows = (len(timeseries_keep.kept_rows(round(t_end / period) + 1, step))
            if isinstance(period, (int, float)) and period > 0 and t_end is not None and not never_started
            else len(frame))
    # t is written with 12 significant digits: 1e-9 relative is far above its rounding, far below a period
    if not whole or len(frame) != rows or not np.all(np.isfinite(t)) or \
            (len(frame) and t_end is not None and not math.isclose(t[-1], t_end, rel_tol=1e-9, abs_tol=1e-12)):
        last = f"{t[-1]:.6g} s" if len(frame) else "no rows"
        raise RunDirError(f"{path}: truncated or damaged: {len(frame)} rows ending at t = {last}"
                          + ("" if whole else " (the last line is cut)")
                          + f", metrics.json says the run ended at t = {t_end} s ({rows} rows)")
    return frame


def _section(model, raw: Any, record: RunRecord):
    try:
        return model.model_validate(raw if raw is not None else {})
    except ValidationError as exc:
        raise RunDirError(f"{record.run_dir / 'config.yaml'}: {exc}") from None


def plant_params(record: RunRecord) -> PlantParams:
    """The simulated plant's parameters: the config's nominal ``plant`` block perturbed by ``uncertainty``."""
    nominal = _section(PlantSection, record.config.get("plant"), record).params()
    return _section(UncertaintySection, record.config.get("uncertainty"), record).perturb(
        nominal, record.config.get("seed"))


# ------------------------------------------------------------------------------ formatting
def _num(v: Any) -> str:
    """A metric with 4 significant digits (as the report shows every measured number)."""
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return f"{float(v):.4g}"


def _flatten(value: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """Nested mappings as (dotted key, leaf value) pairs, in order."""
    if isinstance(value, Mapping) and value:
        out = []
        for k, v in value.items():
            out += _flatten(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    return [(prefix, value)]


def _show(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{}" if not value else json.dumps(value)
    return str(value)


def _ratio(value: float | None, reference: float) -> float | None:
    """``value / reference``, None for a missing value (a run with no finite sample)."""
    return None if value is None else value / reference


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _table(header: Iterable[str], rows: Iterable[Iterable[Any]]) -> list[str]:
    header = list(header)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def _settings_text(pairs: Iterable[tuple[str, Any]]) -> str:
    return ", ".join(f"`{k}` = {_show(v)}" for k, v in pairs)


# ---------------------------------------------------------------------------------- sections
def _controllers(record: RunRecord) -> list[dict]:
    return [c for c in record.config["controllers"] if isinstance(c, dict)]


def _what_ran(record: RunRecord) -> list[str]:
    cfg = record.config
    timing = cfg.get("timing", {})
    lines = ["## What ran", ""]
    rows = [("name", cfg.get("name", record.run_dir.name)),
            ("description", cfg.get("description") or "-"),
            ("duration", f"{_show(timing.get('duration'))} s"),
            ("control period", f"{_show(timing.get('control_period'))} s"),
            ("plant step (RK4, largest)", f"{_show(timing.get('plant_step'))} s"),
            ("seed", _show(cfg.get("seed"))),
            ("uncertainty", _settings_text(_flatten(cfg.get("uncertainty", {})))),
            ("disturbance", _settings_text(_flatten(cfg.get("disturbance", {})))),
            ("trajectory", _settings_text(_flatten(cfg.get("trajectory", {})))),
            ("baseline", _show(record.metrics.get("baseline"))),
            ("compared with the paper", _paper_text(record))]
    lines += _table(("item", "value"), rows)
    lines += ["", "### Controllers", ""]
    for c in _controllers(record):
        settings = [(k, v) for k, v in _flatten(c) if k not in ("name", "type")]
        lines.append(f"- **{c['name']}** (type `{c.get('type')}`): {_settings_text(settings)}")
    return lines + [""]


def _paper_text(record: RunRecord) -> str:
    """The "compared with the paper" entry of What ran: which controller stands for which of the paper's."""
    if not record.paper:
        return "no (config `paper` is null): this report describes the file's own controllers"
    return ("the paper's Table 1 and Figs. 2-5 (config `paper: table1`): "
            + ", ".join(f"{ROLE_NAMES[r]} = {n}" for r, n in record.paper.items()))


def _assumptions(record: RunRecord, params: PlantParams) -> list[str]:
    cfg = record.config
    timing = cfg.get("timing", {})
    paper = bool(record.paper)
    lines = ["## Assumptions where the paper is silent" if paper else "## Settings and modelling assumptions", "",
             "Chosen in this run's config (the paper does not state them):" if paper else "This run's config:", ""]
    geometry = [("link_lengths (m)", params.link_lengths), ("link_masses (kg)", params.link_masses),
                ("link_com (m)", params.link_com), ("link_inertias (kg m^2)", params.link_inertias),
                ("bases (m)", params.bases), ("elbows", params.elbows), ("grasp_points (m)", params.grasp_points),
                ("hand_angles (rad)", params.hand_angles), ("object_mass (kg)", params.object_mass),
                ("object_inertia (kg m^2)", params.object_inertia), ("object_size (m)", params.object_size),
                ("gravity (m/s^2)", params.gravity)]
    lines.append("- Plant geometry and masses (the simulated plant, after the uncertainty): "
                 + ", ".join(f"{k} = {_show(v)}" for k, v in geometry))
    lines.append("- Controller's nominal model: the config's `plant` block; plant = nominal with "
                 + _settings_text(_flatten(cfg.get("uncertainty", {}))))
    lines.append(("- Disturbance (the paper shows only its Fig. 2): " if paper else "- Disturbance: ")
                 + _settings_text(_flatten(cfg.get("disturbance", {}))))
    period = timing.get("control_period")
    if isinstance(period, (int, float)):
        lines.append(f"- Control period {_show(period * 1e3)} ms"
                     + (f" (the authors' Simulink model: {_show(PAPER_PERIOD * 1e3)} ms fixed step)" if paper else "")
                     + f"; plant RK4 step at most {_show(timing.get('plant_step'))} s.")
    for c in _controllers(record) if paper else ():
        flat = dict(_flatten(c))
        chosen = [(k, flat[k]) for k in _PAPER_SILENT_SETTINGS if k in flat]
        if chosen:
            lines.append(f"- {c['name']}: {_settings_text(chosen)}")
    lines += ["", "Modelling assumptions of the plant model:", ""]
    lines += [f"- {a}" for a in MODEL_ASSUMPTIONS]
    if any("boundary_layer" in c for c in _controllers(record)):
        lines.append(f"- {SATURATION_ASSUMPTION}")
    return lines + ["", f"The equations of the plant and the controllers are in `{DOCS_MATH}` of the dualarm "
                    "repository, with the tests that check each of them.", ""]


def _results(record: RunRecord) -> list[str]:
    ctrl = record.metrics["controllers"]
    names = list(ctrl)
    imp = record.metrics.get("improvement_pct", {}) or {}
    baseline = record.metrics.get("baseline")
    heading = "### RMSE beside the paper's Table 1" if record.paper else "### RMSE"
    lines = ["## Results", "", heading, ""]
    header = ["tracking error"]
    for n in names:
        header.append(f"{n} (ours)" if record.paper else n)
        if record.role(n):
            header.append(f"{ROLE_NAMES[record.role(n)]} (paper)")
    imp_names = [n for n in names if n in imp]
    header += [f"improvement {n} vs {baseline} ({'ours, ' if record.paper else ''}%)" for n in imp_names]
    paper_improvement = "nn_ftsmc" in record.paper
    if paper_improvement:
        header.append("improvement (paper, %)")
    rows = []
    for axis in AXES:
        row = [f"{axis} ({_UNITS[axis]})"]
        for n in names:
            row.append(_num(ctrl[n]["rmse"][axis]) + ("" if ctrl[n]["status"] == "ok" else f" ({ctrl[n]['status']})"))
            if record.role(n):
                row.append(f"{TABLE1_RMSE[record.role(n)][axis]:g}")
        row += [_num(imp[n][axis]) if imp[n] else "-" for n in imp_names]
        if paper_improvement:
            row.append(f"{TABLE1_IMPROVEMENT[axis]:g}")
        rows.append(row)
    lines += _table(header, rows)
    lines += ["", "Improvement = 100 (RMSE of the baseline - RMSE) / RMSE of the baseline; "
              "'-' where either run diverged.", ""] if baseline is not None else \
        ["", "No baseline (config `baseline: null`): no improvement is computed.", ""]
    lines += _paper_ratios(record)

    lines += ["### Per controller", ""]
    lines += _table(["controller", "status", "t_end (s)", "max abs e_x (m)", "max abs e_y (m)", "max abs e_theta (rad)",
                     "RMS torque (N m)", "RMS internal force (N)"],
                    [[n, ctrl[n]["status"], _num(ctrl[n].get("t_end")),
                      *(_num(ctrl[n]["max_abs_error"][a]) for a in AXES),
                      _num(ctrl[n].get("rms_torque")), _num(ctrl[n].get("rms_internal_force"))] for n in names])
    lines += ["", "### Runs not ok (diverged or oscillating)", ""]
    diverged = [n for n in names if ctrl[n]["status"] != "ok"]
    if diverged:
        lines += [f"- **{n}**: {ctrl[n]['status']} at t = {_num(ctrl[n].get('t_end'))} s: "
                  f"{_one_line(ctrl[n].get('error') or 'no cause recorded')}" for n in diverged]
    else:
        lines.append("None: every controller ran to the end.")
    return lines + [""]


def _paper_ratios(record: RunRecord) -> list[str]:
    """Our RMSE over the paper's, for the controllers that stand for the paper's (none without ``paper``)."""
    if not record.paper:
        return []
    ctrl = record.metrics["controllers"]
    lines = ["### Ratio of our RMSE to the paper's", ""]
    lines += _table(["controller"] + list(AXES),
                    [[f"{n} / {ROLE_NAMES[r]}"] + [_num(_ratio(ctrl[n]["rmse"][a], TABLE1_RMSE[r][a])) for a in AXES]
                     for r, n in record.paper.items()])
    return lines + [""]


def _closeness(record: RunRecord) -> list[str]:
    """The "how close to the paper and why" paragraph, from the numbers (none without ``paper``)."""
    if not record.paper:
        return []
    ctrl = record.metrics["controllers"]
    imp = record.metrics.get("improvement_pct", {}) or {}
    lines = ["### How close to the paper, and why", ""]
    sentences = []
    ratios_all = []
    for kind, n in record.paper.items():
        if ctrl[n]["status"] != "ok":
            sentences.append(f"{n} stopped ({ctrl[n]['status']}) at t = {_num(ctrl[n]['t_end'])} s, so its RMSE "
                             "(over the truncated run) "
                             f"is not comparable with the paper's {ROLE_NAMES[kind]} values.")
            continue
        ratios = [ctrl[n]["rmse"][a] / TABLE1_RMSE[kind][a] for a in AXES]
        ratios_all += ratios
        sentences.append(f"{n}'s RMSE is {', '.join(_num(r) for r in ratios)} times the paper's "
                         f"{ROLE_NAMES[kind]} values on x, y and theta.")
    if ratios_all:
        lo, hi = min(ratios_all), max(ratios_all)
        if hi < 0.5:
            sentences.append(f"All our errors are smaller than the paper's, by a factor between {_num(1 / hi)} "
                             f"and {_num(1 / lo)}.")
        elif lo > 2.0:
            sentences.append(f"All our errors are larger than the paper's, by a factor between {_num(lo)} "
                             f"and {_num(hi)}.")
        else:
            sentences.append(f"Our errors are within a factor {_num(max(hi, 1 / lo))} of the paper's.")
    n = record.paper.get("nn_ftsmc")
    if n is not None and n in imp:
        values = imp[n]
        if not values:
            sentences.append(f"The improvement of {n} over the baseline is not available (a run diverged).")
        else:
            better = [a for a in AXES if values[a] > 0]
            ours = ", ".join(f"{_num(values[a])} %" for a in AXES)
            paper = ", ".join(f"{TABLE1_IMPROVEMENT[a]:g} %" for a in AXES)
            verdict = ("is reproduced in direction on all three axes" if len(better) == 3 else
                       f"is reproduced in direction on {len(better)} of 3 axes ({', '.join(better) or 'none'})")
            gap = ", ".join(_num(values[a] - TABLE1_IMPROVEMENT[a]) for a in AXES)
            sentences.append(f"The paper's improvement of NN-FTSMC over FTSMC ({paper} on x, y, theta) {verdict}: "
                             f"{n}'s is {ours} ({gap} percentage points from the paper's).")
    if ratios_all:
        sentences.append("Differences in setup that bear on this comparison: " + "; ".join(_setup_differences(record))
                         + ".")
    return lines + [" ".join(sentences), ""]


def _setup_differences(record: RunRecord) -> list[str]:
    """Where this run's setup differs from the paper's, stated from the config and the recorded signals."""
    out = ["the paper gives no K2, K3, boundary layer, geometry, masses or disturbance amplitudes "
           "(this run's values are under Assumptions)"]
    ctrl = record.metrics["controllers"]
    finished = [n for n in record.runs if ctrl[n]["status"] == "ok"]
    if finished:
        frame = record.runs[finished[0]]
        rms_d = float(np.sqrt(np.nanmean(columns(frame, "tau_d", 6) ** 2)))
        rms_tau = float(ctrl[finished[0]]["rms_torque"])
        out.append(f"the disturbance here has an RMS of {_num(rms_d)} N m per joint, "
                   f"{_num(100 * rms_d / rms_tau)} % of {finished[0]}'s RMS joint torque ({_num(rms_tau)} N m)")
    period = record.config.get("timing", {}).get("control_period")
    if isinstance(period, (int, float)) and not math.isclose(period, PAPER_PERIOD):
        out.append(f"the control period is {_show(period * 1e3)} ms, the authors' is {_show(PAPER_PERIOD * 1e3)} ms")
    out.append("every controller here gets the same disturbance, while the authors' published code applies five "
               f"times the disturbance to its NN-FTSMC loop and once to FTSMC (`{DOCS_AUTHORS}`)")
    return out


def _ablations(record: RunRecord) -> list[str]:
    lines = ["## Ablations", ""]
    abl = record.metrics.get("ablations") or []
    if not abl:
        return lines + ["No ablations in this run.", ""]
    rows = []
    for a in abl:
        change = ", ".join(f"`{k}` = {_show(v)}" for k, v in (a.get("set") or {}).items())
        for n, m in (a.get("controllers") or {}).items():
            rmse = m.get("rmse") or {}
            rows.append([a.get("name"), change, n, m.get("status"), *(_num(rmse.get(ax)) for ax in AXES)])
    return lines + _table(["ablation", "set", "controller", "status", "RMSE x (m)", "RMSE y (m)",
                           "RMSE theta (rad)"], rows) + [""]


def _figures(record: RunRecord, plots: Mapping[str, Path], animation: Path | None) -> list[str]:
    lines = ["## Plots", ""]
    if not record.runs:
        return lines + ["No timeseries kept (config `outputs.timeseries: none`), so no plots.", ""]
    if not plots and animation is None:
        return lines + ["No plots requested (config `outputs`).", ""]
    for stem, path in plots.items():
        rel = path.relative_to(record.run_dir).as_posix()
        lines += [f"![{stem}]({rel})", ""]
    if animation is not None:
        lines += [f"![animation]({animation.relative_to(record.run_dir).as_posix()})", ""]
    return lines


def _versions(record: RunRecord) -> list[str]:
    rows = [(k, f"{len(v)} packages (listed in versions.json)" if isinstance(v, dict) else _show(v))
            for k, v in record.versions.items()]
    return ["## Versions", ""] + _table(("package", "version"), rows) + [""]


def _origin(simulated: bool) -> str:
    """The report's first line: what made it."""
    if simulated:
        return ("Results of a simulation by dualarm (`dualarm run` or `dualarm batch`; versions at the end), "
                "written from the files it saved in this directory.")
    return ("Redrawn by `dualarm report` from this directory's saved files (no simulation): the results are those "
            "of the simulation that wrote them (versions at the end).")


def _version_note(record: RunRecord) -> list[str]:
    """A note when the run folder was written by another dualarm version than the one drawing this report."""
    written_by, running = record.versions.get("dualarm"), metadata.version("dualarm")
    if written_by == running:
        return []
    shown = f"dualarm {_show(written_by)}" if isinstance(written_by, str) else "an unknown dualarm version"
    return [f"Note: this folder was written by {shown}; this report is drawn by dualarm {running}. The results "
            "are the saved ones; the report's sections, checks and wording are those of the version drawing it.", ""]


def render_markdown(record: RunRecord, params: PlantParams, plots: Mapping[str, Path],
                    animation: Path | None, *, simulated: bool = False) -> str:
    """The text of report.md (depends only on the run directory's files, the drawn file names and whether
    it is written right after the simulation, ``simulated``, or redrawn by ``dualarm report``, and on the
    version drawing it when that is not the version that wrote the folder). Control characters from the
    config or the saved files are written as escapes (:func:`dualarm.printable.printable`)."""
    name = record.config.get("name", record.run_dir.name)
    lines = [f"# {name}", "", _origin(simulated), ""] + _version_note(record)
    lines += _what_ran(record)
    lines += _results(record) + window_lines(record) + stability_lines(record)
    lines += _closeness(record) + (magnitude_lines(record) if record.paper else [])
    lines += network_lines(record)
    lines += _ablations(record)
    lines += _assumptions(record, params)
    lines += _figures(record, plots, animation)
    lines += _versions(record)
    return printable("\n".join(lines))


# ------------------------------------------------------------------------------ entry points
@dataclass
class Figures:
    """The plots and animation of a run folder, being drawn (:func:`draw_figures`).

    Attributes
    ----------
    record : the run folder's config, timeseries and paper roles (no metrics beyond the controllers')
    params : the simulated plant's parameters
    plots : the file stems of one drawing task (plots of one layout, :func:`dualarm.plots.plot_groups`) -> future of
        their PNGs' paths, in drawing order
    animation : future of the GIF's path, or None if the config asks for none (or no timeseries was kept)
    targets : the folder's files being written, relative (the plots, the animation and report.md)
    stale : our earlier plots and animation, unchanged, that this config no longer asks for (removed by
        :func:`write_report`)
    """

    record: RunRecord
    params: PlantParams
    plots: dict[tuple[str, ...], Future]
    animation: Future | None
    targets: set[str]
    stale: set[str]


def draw_figures(run_dir: Path, controllers: Mapping[str, Mapping] | None = None, pool: Executor | None = None,
                 progress: Progress | None = None) -> Figures:
    """Start drawing the plots and animation that ``outputs`` asks for, from the run folder's config.yaml and
    timeseries (the plots of one layout one task of ``pool``, the GIF another; in this process without one).

    ``controllers`` are the main controllers' metrics (status, t_end), read from metrics.json when not given
    (a run writes its figures before its ablations end, and so before metrics.json). A file at one of the paths
    to draw that the folder's manifest does not list, or lists but that changed since it was written (an edited
    report.md), is refused before anything is drawn; ``plots/`` must be a folder, not a link. Every figure is
    written ``inside`` the run folder (:mod:`dualarm.files`).

    Raises
    ------
    RunDirError
        As :func:`load_run` (a file missing or damaged), or a file of the user's at a path to draw.
    """
    run_dir = Path(run_dir)
    if controllers is None:
        record = load_run(run_dir)
    else:
        record = _partial_record(run_dir, controllers)
    outputs = _section(OutputsSection, record.config.get("outputs"), record)
    params = plant_params(record)
    ctrl = record.metrics["controllers"]
    data = PlotData(experiment=str(record.config.get("name", record.run_dir.name)), runs=record.runs,
                    diverged={n: float(ctrl[n]["t_end"]) for n in record.runs if ctrl[n]["status"] != "ok"},
                    paper=record.paper)
    own = read_manifest(record.run_dir) or {}
    plot_dir = record.run_dir / "plots"
    gif = record.run_dir / "animation.gif"
    stems = planned_plots(data, outputs.plots) if record.runs else []   # outputs.timeseries: none: nothing to draw
    animate = outputs.animation and bool(record.runs)
    targets = [plot_dir / f"{stem}.png" for stem in stems]
    targets += [record.run_dir / "report.md"] + ([gif] if animate else [])
    if os.path.lexists(plot_dir) and (plot_dir.is_symlink() or not plot_dir.is_dir()):
        raise RunDirError(f"{record.run_dir}: plots is a symbolic link or not a folder; dualarm draws only into "
                          "a plots folder of its own (nothing drawn; remove or rename it)")
    names = {p.relative_to(record.run_dir).as_posix() for p in targets}
    stale = {name for name in own if (name.startswith("plots/") and name.endswith(".png") or name == "animation.gif")
             and name not in names}   # our earlier plots and animation that this config no longer asks for
    foreign = sorted(name for name in names if os.path.lexists(record.run_dir / name) and name not in own)
    if foreign:
        raise RunDirError(f"{record.run_dir}: would overwrite files dualarm did not write: {', '.join(foreign)} "
                          "(move them away first)")
    changed = changed_files(record.run_dir, names | stale)
    if changed:
        raise RunDirError(f"{record.run_dir}: {', '.join(changed)} changed since dualarm wrote it; nothing was "
                          "redrawn (your edits are kept: move the file away first)")
    pool = pool if pool is not None else InlineExecutor()
    progress = progress if progress is not None else Progress(data.experiment)
    animation = None
    if animate:   # the longest task first
        progress.stage("animation", 1)
        animation = pool.submit(_write_animation, record.runs, params, gif, data.experiment, record.run_dir)
        animation.add_done_callback(lambda _: progress.advance("animation"))
    progress.stage("plots", len(stems))
    plots = {}
    # one task per layout (its plots drawn on one figure), the groups with the most axes first
    for group in sorted(plot_groups(data, stems), key=lambda g: axes_drawn(data, g), reverse=True):
        plots[tuple(group)] = pool.submit(write_plots, data, group, plot_dir, inside=record.run_dir)
        plots[tuple(group)].add_done_callback(lambda _, n=len(group): progress.advance("plots", n))
    return Figures(record, params, plots, animation, names, stale)


def _write_animation(runs: dict[str, pd.DataFrame], params: PlantParams, path: Path, title: str,
                     inside: Path) -> Path:
    from dualarm.animation import write_animation   # matplotlib and PIL only when a GIF is drawn

    return write_animation(runs, params, path, title=title, inside=inside)


def _partial_record(run_dir: Path, controllers: Mapping[str, Mapping]) -> RunRecord:
    """The run folder's config and timeseries, with ``controllers`` standing in for metrics.json."""
    config = _read_structured(run_dir / "config.yaml")
    period = (config.get("timing") or {}).get("control_period")
    step = _kept_stride(run_dir, config)
    names = [c.get("name") for c in config.get("controllers", []) if isinstance(c, dict)]
    runs = {} if step is None else {
        name: _read_timeseries(run_dir / "timeseries" / f"{name}.csv", controllers[name], period, step)
        for name in names}
    return RunRecord(run_dir, config, {}, {"controllers": dict(controllers)}, runs, _paper_roles(run_dir, config))


def write_report(run_dir: Path, *, simulated: bool = False, figures: Figures | None = None,
                 pool: Executor | None = None, progress: Progress | None = None) -> Path:
    """Draw the plots and animation the config's ``outputs`` asks for (or wait for ``figures``, started by
    :func:`draw_figures`), then write report.md.

    Only files of ours are replaced or removed: a file at one of the paths to draw that the run
    folder's manifest does not list, or that it lists but that changed since it was written (an
    edited report.md), is refused (nothing drawn), and of the earlier plots and animation only those
    the manifest lists, unchanged, are removed when the config no longer asks for them. ``plots/``
    must be a folder, not a link. The manifest is rewritten last with what the folder now holds of
    ours (the files not redrawn keep the size and hash recorded when they were written).

    Parameters
    ----------
    run_dir : a run directory (config.yaml, versions.json, metrics.json, timeseries/<controller>.csv).
    simulated : True when called by the simulation that wrote ``run_dir`` (``dualarm run``, a batch), False
        when redrawn from saved files (``dualarm report``); report.md's first line says which.
    figures : the figures already being drawn (``dualarm run`` starts them before the ablations end)
    pool : where to draw them otherwise (default: this process)
    progress : the job's progress (stages "plots", "animation", "report")

    Returns
    -------
    Path of report.md.

    Raises
    ------
    RunDirError
        If ``run_dir`` is not a run directory, is damaged (a file missing or truncated, metrics.json
        of the wrong shape: names the file and what is wrong) or holds a file of the user's at a path to draw.
    """
    figures = figures if figures is not None else draw_figures(Path(run_dir), None, pool, progress)
    record = load_run(Path(run_dir), runs=figures.record.runs)
    progress = progress if progress is not None else Progress(str(record.config.get("name", record.run_dir.name)))
    plots = {stem: path for group, future in figures.plots.items() for stem, path in zip(group, future.result())}
    gif = figures.animation.result() if figures.animation is not None else None
    progress.stage("report", 1)
    for name in sorted(figures.stale):
        (record.run_dir / name).unlink(missing_ok=True)
    text = render_markdown(record, figures.params, plots, gif, simulated=simulated)
    path = write_text(record.run_dir / "report.md", text, inside=record.run_dir)
    present = files_under(record.run_dir)
    kept = {name: entry for name, entry in (manifest_entries(record.run_dir) or {}).items()
            if name in present and name not in figures.targets}
    write_manifest(record.run_dir, figures.targets & present, keep=kept)
    progress.advance("report")
    return path


def cli_report(args: Any) -> int:
    """``dualarm report DIR``: redraw plots, animation and report.md from saved results (no simulation).

    Exit 0 with the report's path printed, or 2 if DIR is not a readable run directory (the missing,
    damaged or foreign file named) or another dualarm process is writing it.
    """
    run_dir = Path(args.dir)
    if run_dir.name in ("", ".", ".."):
        run_dir = run_dir.resolve()      # "report ." : the folder by its own name (its lock sits beside it)
    try:
        check_name(run_dir, "report")
        with run_dir_lock(run_dir), executor(available_cores()) as pool, \
                Progress(run_dir.name, progress_mode(getattr(args, "quiet", False))) as progress:
            path = write_report(run_dir, pool=pool, progress=progress)
    except (RunDirError, NotOursError, PathNameError) as exc:
        print(f"dualarm report: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(path)
    return EXIT_OK
