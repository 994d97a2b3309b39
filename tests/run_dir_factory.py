"""Fabricate a run directory in the brief's format, for report tests that need no simulation.

The signals are realistic in shape, not simulated: the config's quintic reference
(``dualarm.trajectory``), decaying tracking errors, joint angles from the plant
package's inverse kinematics (so the animation draws a real closed chain), the
configured disturbance (``dualarm.disturbance``), and metrics computed from the
fabricated signals with ``dualarm.metrics`` (so a test can compare the report's
numbers with metrics.json). The config is a real resolved one (``ExperimentConfig``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from dualarm.config import ExperimentConfig
from dualarm.disturbance import make_disturbance
from dualarm.metrics import controller_metrics, improvements, internal_wrenches
from dualarm.trajectory import QuinticPath
from dualarm_plant import ClosedChain

#: Tracking-error amplitudes (m, m, rad) of the fabricated runs, by controller type.
ERROR_SCALES = {"ftsmc": np.array([4e-3, 3e-3, 2e-2]), "nn_ftsmc": np.array([1e-3, 1.2e-3, 6e-3])}
#: Sizes of the signals each controller type records (as the controllers declare them).
SIGNALS = {"ftsmc": {"s": 6, "s_0": 3, "Fz_d": 3},
           "nn_ftsmc": {"s": 6, "s_0": 3, "Dhat": 6, "Fz_d": 3, "W_norm": 1, "W0_norm": 1}}


def _columns(name: str, size: int) -> list[str]:
    return [name] if size == 1 else [f"{name}[{i}]" for i in range(1, size + 1)]


def _timeseries(t: np.ndarray, name: str, config, chain: ClosedChain) -> dict[str, np.ndarray]:
    """One controller's columns (signal name -> (N, size) array), in the brief's order; ``name`` its type."""
    n = t.size
    z_d, dz_d, _ = QuinticPath(config.trajectory).evaluate(t)
    e = ERROR_SCALES[name] * np.exp(-t / 0.5)[:, None] * np.sin(np.outer(t, [7.0, 9.0, 11.0]) + 0.3)
    z = z_d - e
    dz = np.gradient(z, t, axis=0)
    q = np.array([chain.configuration(zk).ravel() for zk in z])
    tau_d = make_disturbance(config.disturbance, config.seed).evaluate(t)
    tau = 20.0 * np.cos(np.outer(t, np.arange(1, 7))) + 5.0
    F = 3.0 * np.sin(np.outer(t, np.arange(1, 7)) + 1.0)
    Fz = F[:, :3] + F[:, 3:]
    cols = {"t": t[:, None], "z": z, "z_d": z_d, "e": e, "dz": dz, "dz_d": dz_d, "ddz": np.gradient(dz, t, axis=0),
            "q": q, "dq": np.gradient(q, t, axis=0), "tau": tau, "tau_d": tau_d, "F": F, "Fz": Fz,
            "F_int": internal_wrenches(z[:, 2], F, config.nominal_params()), "condition": np.full((n, 1), 12.0)}
    for signal, size in SIGNALS[name].items():
        if signal == "Dhat":
            cols[signal] = tau_d * (1 - np.exp(-t / 0.2))[:, None] + 0.5
        elif signal == "Fz_d":
            cols[signal] = Fz + 0.1 * np.sin(np.outer(t, [13.0, 17.0, 19.0]))
        else:
            cols[signal] = 1e-3 * np.cos(np.outer(t, np.arange(1, size + 1)))
    return cols


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    header, blocks = [], []
    for name, arr in cols.items():
        header += _columns(name, arr.shape[1])
        blocks.append(arr)
    np.savetxt(path, np.hstack(blocks), delimiter=",", header=",".join(header), comments="", fmt="%.10g")


def make_run_dir(path: Path, *, duration: float = 0.4, control_period: float = 0.002,
                 diverge: str | None = None, ablations: bool = True,
                 outputs: dict | None = None, paper: str | dict | None = "table1",
                 controllers: tuple[tuple[str, str], ...] = (("ftsmc", "ftsmc"), ("nn_ftsmc", "nn_ftsmc"))) -> Path:
    """Write a complete run directory into ``path``: by default controllers ``ftsmc`` and ``nn_ftsmc``
    (types ftsmc, nn_ftsmc) compared with the paper (``paper: table1``).

    Parameters
    ----------
    duration, control_period : s
    diverge : name of a controller whose run stops at 60 % of the duration (last sample NaN).
    ablations : write one ablation (config and metrics.json).
    outputs : the config's ``outputs`` block (default: everything on).
    paper : the config's ``paper`` key.
    controllers : (name, type) of each controller, types ftsmc or nn_ftsmc; the first is the baseline.
    """
    raw = {"name": "fabricated_table1", "description": "A fabricated run for report tests.", "seed": 1,
           "controllers": [{"name": n, "type": t} for n, t in controllers], "baseline": controllers[0][0],
           "paper": paper,
           "timing": {"duration": duration, "control_period": control_period, "plant_step": control_period / 2},
           "outputs": outputs if outputs is not None else {"plots": "all", "animation": True}}
    names = [n for n, _ in controllers]
    if ablations:
        raw["ablations"] = [{"name": "normalised_rbf", "set": {f"controllers.{names[-1]}.rbf.normalised": True}}]
    config = ExperimentConfig.model_validate(raw)   # schema only: the path checks are not the report's
    chain = ClosedChain(config.plant_config().params)
    t_full = 0.0 + np.arange(config.timing.steps + 1) * control_period
    (path / "timeseries").mkdir(parents=True, exist_ok=True)
    controllers = {}
    for spec in config.controllers:
        t = t_full[: int(0.6 * t_full.size)] if spec.name == diverge else t_full
        cols = _timeseries(t, spec.type, config, chain)
        controllers[spec.name] = {
            "status": "diverged" if spec.name == diverge else "ok",
            "error": f"tracking error past bound at t = {t[-1]:.4f} s" if spec.name == diverge else None,
            "t_end": float(t[-1]),
            **controller_metrics(cols["e"], cols["tau"], cols["F_int"])}
        if spec.name == diverge:
            cols["z"][-1] = cols["e"][-1] = np.nan
        _write_csv(path / "timeseries" / f"{spec.name}.csv", cols)
    metrics = {"baseline": names[0], "controllers": controllers,
               "improvement_pct": improvements(controllers, names[0]), "ablations": []}
    if ablations:
        base = controllers[names[0]]["rmse"]
        metrics["ablations"].append({
            "name": "normalised_rbf", "set": {f"controllers.{names[-1]}.rbf.normalised": True},
            "controllers": {names[0]: {"rmse": dict(base), "status": "ok"},
                            names[-1]: {"rmse": {a: 0.9 * v for a, v in base.items()}, "status": "ok"}}})
    (path / "config.yaml").write_text(yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False))
    (path / "versions.json").write_text(json.dumps(
        {"dualarm": "0.1.0", "fmu_sha256": "0" * 64, "numpy": np.__version__, "fmpy": "0.3.32",
         "pythonfmu": "0.7.0", "python": "3.11"}, indent=2))
    (path / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return path
