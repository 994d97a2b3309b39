"""Controller benchmarks and the closed-loop evidence behind the paper experiment's defaults.

- :func:`measure` (``dualarm bench controllers``): microseconds per control step of each registered
  controller at its default (paper) settings, split into the nominal-model part
  (the nominal model's ``terms`` and the chain products the law calls) and the controller's own part.
- :func:`closed_loop`: one controller in the loop of ``dualarm run`` (:func:`dualarm.experiment.simulate`),
  configured by keyword arguments, by default against the in-process plant
  (:class:`dualarm.inprocess_plant.InProcessPlant`, the FMU's physics without the FMU); the tests use it.
- :func:`evidence` (``python -m dualarm.benchmarks.controllers evidence``): the table of RMSE per
  variant (period, normalisation, exponent, Gamma, object wrench, adaptation sign, the authors'
  variant) printed as Markdown.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import numpy as np
from threadpoolctl import threadpool_limits

from dualarm_plant import ClosedChain, PlantParams

from ..config import validate
from ..controllers import CONTROLLERS, Measurement, Reference
from ..controllers.nominal_model import nominal_chain
from ..native_model import NativeChain
from ..disturbance import DisturbanceSettings
from ..experiment import BASE_COLUMNS, ControllerRun, simulate
from ..fmi import PlantFMU
from ..inprocess_plant import InProcessPlant
from ..trajectory import QuinticPath, TrajectorySettings


@dataclass(frozen=True)
class LoopResult:
    """A closed-loop run: the arrays of a :class:`dualarm.experiment.ControllerRun` the research loops use.

    Attributes
    ----------
    t : (K,) s, control instants reached: ``k * period`` up to the end, or up to the instant the
        run was stopped as diverged (that row holds the outputs there; its torque is NaN if the
        controller gave none)
    e : (K, 3) tracking error ``z_d - z`` at those instants, (m, m, rad)
    tau : (K, 6) N m, torque applied from each instant
    tau_d : (K, 6) N m, disturbance applied from each instant
    diagnostics : (K, n) the controller's signals, in its ``signals`` order
    status : "ok" | "diverged"
    error : why it diverged (None if ok)
    metrics : the run's metrics, as ``dualarm run`` writes them for one controller
    """

    t: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    tau_d: np.ndarray
    diagnostics: np.ndarray
    status: str
    error: str | None
    metrics: dict

    @classmethod
    def of(cls, run: ControllerRun) -> "LoopResult":
        """The columns of ``run``'s timeseries table."""
        column = {name: i for i, name in enumerate(run.header)}

        def block(name: str, size: int) -> np.ndarray:
            first = column[f"{name}[1]"]
            return run.data[:, first:first + size]

        n_base = sum(size for _, size in BASE_COLUMNS)
        return cls(t=run.data[:, column["t"]], e=block("e", 3), tau=block("tau", 6), tau_d=block("tau_d", 6),
                   diagnostics=run.data[:, n_base:], status=run.metrics["status"], error=run.metrics["error"],
                   metrics=run.metrics)

    def rmse(self) -> dict[str, float]:
        """RMSE of x (m), y (m), theta (rad) over the samples (NaN if diverged)."""
        if self.status != "ok":
            return {"x": math.nan, "y": math.nan, "theta": math.nan}
        return dict(self.metrics["rmse"])


def closed_loop(controller_type: str, settings: Mapping[str, Any] | None = None, *, period: float = 0.8e-3,
                duration: float = 3.0, mass_factor: float = 1.3, nominal: PlantParams | None = None,
                disturbance: DisturbanceSettings | None = None, trajectory: TrajectorySettings | None = None,
                plant_step: float = 1e-3, error_bound: float = 0.5,
                plant: PlantFMU | InProcessPlant | None = None) -> LoopResult:
    """Run one controller against ``nominal.scaled(mass_factor)`` by :func:`dualarm.experiment.simulate`.

    The loop of ``dualarm run``: the controller runs at ``t_k = k * period``, k = 0..floor(duration /
    period); its torque and the disturbance at ``t_k`` are held over ``[t_k, t_k + period)``
    (zero-order hold). The run stops as diverged on a plant error, a non-finite output or torque,
    or a tracking error beyond ``error_bound`` (m or rad) on any axis.

    Parameters
    ----------
    controller_type : registered name or "package.module:ClassName"
    settings : the controller's settings as a mapping (validated by its ``Settings``)
    period : s;  duration : s;  mass_factor : plant masses and inertias / nominal
    nominal : the controller's model, default ``PlantParams()``
    disturbance : default the authors' signals;  trajectory : default the paper's path
    plant_step : s, the plant's largest internal RK4 step
    error_bound : m or rad, divergence bound on ``|z_d - z|`` per axis
    plant : the plant to run against, default a new :class:`dualarm.inprocess_plant.InProcessPlant`
        (a ``PlantFMU`` gives the same numbers)

    Raises
    ------
    ConfigError
        If an argument or a setting is invalid (each problem named as ``closed_loop: <key>: ...``).
    """
    raw: dict[str, Any] = {
        "name": "closed_loop",
        "controllers": [{"name": "controller", "type": controller_type, **(settings or {})}],
        "timing": {"duration": duration, "control_period": period, "plant_step": plant_step},
        "uncertainty": {"mass_factor": mass_factor},
        "divergence": {"max_abs_error": [error_bound] * 3},
    }
    if nominal is not None:
        raw["plant"] = asdict(nominal)
    if disturbance is not None:
        raw["disturbance"] = disturbance.model_dump(mode="json")
    if trajectory is not None:
        raw["trajectory"] = trajectory.model_dump(mode="json")
    config = validate(raw, source="closed_loop")
    run = simulate(plant if plant is not None else InProcessPlant(), config.controllers[0], config)
    return LoopResult.of(run)


class _CachedModel:
    """Stands in for a controller's ``ClosedChain`` to time the controller's own work alone.

    ``terms`` and the products (``joint_rates``, ``reference_torques``, ``contact_torques``) return
    results computed beforehand by the real chain (at stand-in arguments, of the right shapes);
    ``body`` is the real chain's.
    """

    def __init__(self, chain: ClosedChain) -> None:
        self.body = chain.body
        self.terms_result = None
        self.products = (None, None, None)

    def terms(self, z: np.ndarray, dz: np.ndarray, q: np.ndarray | None = None):
        return self.terms_result

    def joint_rates(self, terms, y: np.ndarray) -> np.ndarray:
        return self.products[0].copy()

    def reference_torques(self, terms, dz_r: np.ndarray, ddz_r: np.ndarray) -> np.ndarray:
        return self.products[1].copy()

    def contact_torques(self, terms, F_z: np.ndarray) -> np.ndarray:
        return self.products[2].copy()


def _products(chain: ClosedChain | NativeChain, terms, dz_d: np.ndarray, ddz_d: np.ndarray, F_z: np.ndarray):
    """The chain's products a controller step calls, at stand-in arguments (reference motion, a wrench)."""
    return (chain.joint_rates(terms, dz_d), chain.reference_torques(terms, dz_d, ddz_d),
            chain.contact_torques(terms, F_z))


def _time_steps(cls: type, nominal: PlantParams, period: float, repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """Seconds per ``step`` of a controller on a short stretch of the paper's reference, one sample per call:
    the whole step, and the step with its nominal-model calls served from a cache (the controller's own part)."""
    path = QuinticPath()
    t = 0.5 + np.arange(repeats) * period
    z_d, dz_d, ddz_d = path.evaluate(t)
    rng = np.random.default_rng(0)
    z = z_d + 1e-4 * rng.standard_normal(z_d.shape)
    dz = dz_d + 1e-3 * rng.standard_normal(dz_d.shape)
    chain = ClosedChain(nominal)
    terms = [chain.terms(z[k], dz[k]) for k in range(repeats)]
    F_z = chain.body.wrench(np.zeros(3))
    products = [_products(chain, terms[k], dz_d[k], ddz_d[k], F_z) for k in range(repeats)]
    meas = [Measurement(z[k], dz[k], terms[k].q.reshape(6), terms[k].dq.reshape(6)) for k in range(repeats)]
    refs = [Reference(z_d[k], dz_d[k], ddz_d[k]) for k in range(repeats)]
    whole, own = np.empty(repeats), np.empty(repeats)
    ctrl = cls(cls.Settings(), nominal, period)
    for k in range(repeats):
        t0 = time.perf_counter()
        ctrl.step(t[k], meas[k], refs[k])
        whole[k] = time.perf_counter() - t0
    ctrl = cls(cls.Settings(), nominal, period)
    cache = _CachedModel(ctrl.chain)
    ctrl.chain = cache
    for k in range(repeats):
        cache.terms_result, cache.products = terms[k], products[k]
        t0 = time.perf_counter()
        ctrl.step(t[k], meas[k], refs[k])
        own[k] = time.perf_counter() - t0
    return whole, own


def _us(samples: np.ndarray) -> dict[str, float]:
    """Median and minimum of timing samples (s) in µs; on a shared machine the minimum is the steadier figure."""
    return {"median": round(float(np.median(samples)) * 1e6, 2), "min": round(float(np.min(samples)) * 1e6, 2)}


def _time_model(nominal: PlantParams, repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """Seconds per call of the plant-model work in a controller step: ``terms`` of the controllers' nominal
    model (:func:`dualarm.controllers.nominal_model.nominal_chain`), then the products FTSMC calls on its
    result (``joint_rates``, ``reference_torques``, ``contact_torques``)."""
    chain = nominal_chain(nominal)
    z_d, dz_d, ddz_d = QuinticPath().evaluate(np.linspace(0.5, 1.5, repeats))
    F_z = chain.body.wrench(np.zeros(3))
    terms_s, products_s = np.empty(repeats), np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter()
        terms = chain.terms(z_d[k], dz_d[k])
        t1 = time.perf_counter()
        _products(chain, terms, dz_d[k], ddz_d[k], F_z)
        t2 = time.perf_counter()
        terms_s[k], products_s[k] = t1 - t0, t2 - t1
    return terms_s, products_s


@threadpool_limits.wrap(limits=1, user_api="blas")  # measured as the time loops run it
def measure(repeats: int = 2000) -> dict:
    """µs per control step of each registered controller at its default (the paper's) settings.

    Every figure is ``{"median", "min"}`` over ``repeats`` calls. ``model``: ``terms`` (of the nominal model),
    ``products`` (``joint_rates``, ``reference_torques`` and ``contact_torques`` on its result). Per controller:
    ``step`` the whole ``step``; ``own`` the same step with the plant-model calls served from a cache, i.e. the
    controller's own work (the rest of ``step`` is the model part).
    """
    nominal = PlantParams()
    terms_s, products_s = _time_model(nominal, repeats)
    result: dict[str, Any] = {"repeats": repeats, "load_average_1min": round(os.getloadavg()[0], 2),
                              "model_us": {"terms": _us(terms_s), "products": _us(products_s)},
                              "controllers_us": {}}
    for name in ("ftsmc", "ftsmc_integral", "nn_ftsmc", "computed_torque"):
        whole, own = _time_steps(CONTROLLERS[name], nominal, 1e-3, repeats)
        result["controllers_us"][name] = {"step": _us(whole), "own": _us(own)}
    return result


@dataclass(frozen=True)
class Variant:
    """One row of the evidence table: settings for both controllers at one period."""

    name: str
    period: float = 0.8e-3
    common: dict = field(default_factory=dict)       # FTSMC gains shared by both controllers
    nn: dict = field(default_factory=dict)           # NN-FTSMC-only settings



_AUTHORS = {"common": {"gamma": (300.0, 600.0, 900.0), "exponent": 2.0}}   # the authors' code's FTSMC gains

VARIANTS: tuple[Variant, ...] = (
    Variant("defaults (0.8 ms, a = 5/3, K2 = 5, K3 = 50, layers 0.1, nominal + network wrench)"),
    Variant("period 1 ms (the paper's)", period=1e-3),
    Variant("period 0.88 ms", period=0.88e-3),
    Variant("period 0.5 ms", period=0.5e-3),
    Variant("1 ms, Gamma = Gamma_0 = 100", period=1e-3, nn={"Gamma": 100.0, "Gamma_0": 100.0}),
    Variant("1 ms, Gamma = Gamma_0 = 50", period=1e-3, nn={"Gamma": 50.0, "Gamma_0": 50.0}),
    Variant("K2 = K3 = 0", common={"K2": (0.0,) * 6, "K3": (0.0,) * 3}),
    Variant("normalised features (h / sum h)", nn={"rbf": {"normalised": True}}),
    Variant("exponent a = 1.2", common={"exponent": 1.2}),
    Variant("exponent a = 7/5", common={"exponent": 1.4}),
    Variant("Gamma = Gamma_0 = 50", nn={"Gamma": 50.0, "Gamma_0": 50.0}),
    Variant("Gamma = Gamma_0 = 400", nn={"Gamma": 400.0, "Gamma_0": 400.0}),
    Variant("object wrench network only (eq. 8)", nn={"object_wrench": "network"}),
    Variant("object wrench network only, 0.5 ms", period=0.5e-3, nn={"object_wrench": "network"}),
    Variant("object inputs [e_p, edot_p]", nn={"object_inputs": "e_de"}),
    Variant("printed adaptation sign", nn={"adaptation_sign": "printed"}),
    Variant("authors' code: theta gain 900, a = 2, 8000 nodes, width 10", **_AUTHORS,
            nn={"rbf": {"nodes": 8000, "width": 10.0}}),
    Variant("period 0.92 ms", period=0.92e-3),
    Variant("period 0.95 ms", period=0.95e-3),
    Variant("K2 = K3 = 0, 0.2 ms", period=0.2e-3, common={"K2": (0.0,) * 6, "K3": (0.0,) * 3}),
    Variant("authors' code, Gamma = Gamma_0 = 25 (Gamma N as ours)", **_AUTHORS,
            nn={"rbf": {"nodes": 8000, "width": 10.0}, "Gamma": 25.0, "Gamma_0": 25.0}),
    Variant("authors' code, 0.4 ms", period=0.4e-3, **_AUTHORS, nn={"rbf": {"nodes": 8000, "width": 10.0}}),
    Variant("1 ms, Gamma = 100, object wrench network only", period=1e-3,
            nn={"Gamma": 100.0, "Gamma_0": 100.0, "object_wrench": "network"}),
)


def evidence(variants: tuple[Variant, ...] = VARIANTS, duration: float = 3.0) -> list[dict]:
    """RMSE of FTSMC and NN-FTSMC per variant on the paper experiment (1.3x plant, authors' disturbance).

    Returns one dict per variant: name, period, and per controller status, rmse, error.
    """
    rows = []
    for v in variants:
        row = {"name": v.name, "period_ms": v.period * 1e3}
        for name, settings in (("ftsmc", v.common), ("nn_ftsmc", {**v.common, **v.nn})):
            res = closed_loop(name, settings, period=v.period, duration=duration)
            row[name] = {"status": res.status, "rmse": res.rmse(), "error": res.error,
                         "max_abs_error": float(np.max(np.abs(res.e))) if len(res.t) else math.nan,
                         "t_end": float(res.t[-1]) if len(res.t) else 0.0}
        rows.append(row)
        print(_markdown_row(row), file=sys.stderr, flush=True)
    return rows


def _fmt(r: dict, axis: str) -> str:
    return f"{r['rmse'][axis]:.3g}" if r["status"] == "ok" else f"div@{r['t_end']:.3f}s"


def _markdown_row(row: dict) -> str:
    cells = [row["name"], f"{row['period_ms']:.2f}"]
    for r in (row["ftsmc"], row["nn_ftsmc"]):
        cells += [_fmt(r, a) for a in ("x", "y", "theta")] + [f"{r['max_abs_error']:.2g}"]
    return "| " + " | ".join(cells) + " |"


def markdown_table(rows: list[dict]) -> str:
    """The evidence rows as a Markdown table (RMSE and max |e| in m / rad; ``div@t`` = diverged at t)."""
    head = ("| variant | period ms | FTSMC x | FTSMC y | FTSMC theta | FTSMC max abs e "
            "| NN x | NN y | NN theta | NN max abs e |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    return "\n".join([head] + [_markdown_row(r) for r in rows])


def main(argv: list[str] | None = None) -> int:
    """``python -m dualarm.benchmarks.controllers [measure|evidence] [--json]``."""
    parser = argparse.ArgumentParser(prog="python -m dualarm.benchmarks.controllers")
    parser.add_argument("what", choices=["measure", "evidence"], nargs="?", default="measure")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.what == "measure":
        result = measure()
        print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    else:
        rows = evidence()
        print(json.dumps(rows) if args.json else markdown_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
