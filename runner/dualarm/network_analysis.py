"""What the RBF networks of a run do along its motion: how far their features move, the integral gain they
amount to, and whether what they learned depends on the state.

An adaptive network ``y = W^T phi(x)`` with the law ``W += -g phi u^T`` is an integral term when its
features do not move: its output at the current features then changes by ``-g ||phi||^2 u`` per step.
So the questions for a run are how far ``phi(x_k)`` moves along it, and whether the function learned
by the end, ``y(x) = W_T^T phi(x)``, differs from a constant over the states the run went through.

Per network controller of a run (NN-FTSMC, its robust variant, a user's subclass)
and per network (arm, object), over the run's control steps (sampled evenly, at most
:data:`MAX_FEATURE_VALUES` feature values per network):

- ``feature_change``: the largest relative change of one feature along the run,
  ``max_j (max_k phi_kj - min_k phi_kj) / mean_k phi_kj``;
- ``min_cosine``: the smallest cosine similarity of ``phi(x_k)`` with the first step's ``phi(x_0)``;
- ``off_axis_energy``: ``1 - sigma_1^2 / sum sigma^2`` of the matrix of sampled features: the share of
  the features' energy along the run that one constant feature vector cannot represent (0 for
  constant features);
- ``integral_gain``: [min, max] along the run of the gain with which the output at the current
  features integrates its sliding variable (``Gamma ||phi_k||^2`` for the paper's law, ``k_I`` for the
  normalised one);
- ``learned_variation``: ``RMS_k,i (y_ki - mean_k y_ki) / RMS_k,i y_ki`` with the final weights, i.e. how
  much the learned function varies over the run's states relative to its size (0: a constant, what
  an integral term gives).

The final weights are those of the controller the run left (``ControllerRun.controller``); without it the
controller is rebuilt from the config and stepped on the recorded measurements and the reference
(:mod:`dualarm.replay`: its step is deterministic, so this repeats the run). :func:`run_experiment
<dualarm.experiment.run_experiment>` stores the result in ``metrics.json`` under ``networks``; the report's
section "What the networks add" shows it.

:func:`matched_gains` is ``ftsmc_integral``'s gain rule: the integral gains of a network controller at
the first control step of a file (its start state and the reference there), i.e. the gains of its
constant-features ablation; ``python -m dualarm.network_analysis gains FILE...`` prints them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Sequence

import numpy as np
from scipy.sparse.linalg import svds
from threadpoolctl import threadpool_limits

from dualarm_plant import ClosedChain

from .config import ConfigError, ControllerSpec, ExperimentConfig, load_experiment
from .controllers import NNFTSMC, Controller, Measurement, Reference
from .replay import columns, recorded_inputs
from .trajectory import QuinticPath

#: Most feature values kept per network for the analysis (samples x nodes): 4e6 floats, 32 MB.
MAX_FEATURE_VALUES = 4_000_000
#: Most steps sampled per run (evenly spaced): every 3 ms of the paper's 3 s run.
MAX_SAMPLES = 1000
NETWORK_NAMES = ("arm", "object")


def has_networks(spec: ControllerSpec) -> bool:
    """True if the controller is an NN-FTSMC (the paper's, the robust variant, or a user's subclass)."""
    return issubclass(spec.cls, NNFTSMC)


def _controller(config: ExperimentConfig, spec: ControllerSpec) -> Controller:
    ctrl = spec.cls(spec.settings, config.nominal_params(), config.timing.control_period)
    ctrl.reset()
    return ctrl


# One BLAS thread, as the time loop (dualarm.experiment.simulate): on a busy machine OpenBLAS threads spin-waiting
# for each other made the feature products 20x slower.
@threadpool_limits.wrap(limits=1, user_api="blas")
def analyse(config: ExperimentConfig, spec: ControllerSpec, header: Sequence[str], data: np.ndarray,
            controller: Controller | None) -> dict | None:
    """The network analysis of one controller's recorded run (module docstring), or None if it has no networks
    or no step that gave a torque.

    Parameters
    ----------
    config : the run's config
    spec : the controller's entry in it
    header, data : its timeseries (``dualarm.experiment.ControllerRun``: columns ``t``, ``z``, ``dz``, ``q``,
        ``dq``, ``tau``, one row per control step)
    controller : the controller as the run left it (its final weights); None: it is rebuilt and replayed on the
        recorded inputs (:mod:`dualarm.replay`), which repeats the run

    Returns
    -------
    ``{"samples", "arm": {...}, "object": {...}}`` with the figures of the module docstring per network
    """
    if not has_networks(spec):
        return None
    tau = columns(header, data, "tau", 6)
    rows = int(np.flatnonzero(np.all(np.isfinite(tau), axis=1)).max() + 1) if np.isfinite(tau).any() else 0
    if rows == 0:
        return None
    times, measurements, references = recorded_inputs(config, header, data, rows)
    if controller is None:
        controller = _controller(config, spec)
        for k in range(rows):
            controller.step(times[k], measurements[k], references[k])
    nodes = max(net.weights.shape[0] for net in controller.networks)
    count = max(2, min(MAX_SAMPLES, MAX_FEATURE_VALUES // nodes, rows))
    sampled = np.unique(np.linspace(0, rows - 1, count).round().astype(int)).tolist()
    # the features each sampled step used (held ones for constant_features: the controller has stepped)
    features = [controller.network_features(measurements[k], references[k]) for k in sampled]
    out: dict[str, Any] = {"samples": len(features)}
    gains = np.array([controller.integral_gains(f) for f in features])          # (samples, 2)
    for i, (name, net) in enumerate(zip(NETWORK_NAMES, controller.networks)):
        phi = np.array([f[i] for f in features])                                 # (samples, N)
        out[name] = {**feature_motion(phi), "integral_gain": [float(gains[:, i].min()), float(gains[:, i].max())],
                     "learned_variation": learned_variation(phi @ net.weights)}
    return out


def feature_motion(phi: np.ndarray) -> dict[str, float]:
    """``feature_change``, ``min_cosine``, ``off_axis_energy`` of features ``phi`` (samples, N) along a run."""
    mean = phi.mean(axis=0)
    change = float(np.max((phi.max(axis=0) - phi.min(axis=0)) / np.where(mean > 0, mean, np.inf)))
    norms = np.linalg.norm(phi, axis=1)
    cosine = float(np.min(phi @ phi[0] / (norms * norms[0])))
    energy = float(np.sum(phi**2))                       # sum of sigma^2
    if energy == 0.0:
        return {"feature_change": change, "min_cosine": min(cosine, 1.0), "off_axis_energy": 0.0}
    if min(phi.shape) > 1:                              # the largest singular value alone (ARPACK), not a full SVD
        sigma_1 = float(svds(phi, k=1, return_singular_vectors=False, v0=phi.mean(axis=0) if phi.shape[1] <=
                             phi.shape[0] else phi.mean(axis=1))[0])
    else:
        sigma_1 = math.sqrt(energy)
    return {"feature_change": change, "min_cosine": min(cosine, 1.0),
            "off_axis_energy": min(1.0, max(0.0, 1.0 - sigma_1**2 / energy))}


def learned_variation(y: np.ndarray) -> float:
    """``RMS (y - mean over samples) / RMS y`` of outputs ``y`` (samples, m); 0 for a zero output."""
    size = math.sqrt(float(np.mean(y**2)))
    return math.sqrt(float(np.mean((y - y.mean(axis=0)) ** 2))) / size if size > 0 else 0.0


def first_step(config: ExperimentConfig) -> tuple[Measurement, Reference]:
    """The measurement and reference of a run's first control step: the plant's initial state (joints by the
    plant's inverse kinematics) and the path at t = 0."""
    z0, dz0 = (np.array(v, dtype=float) for v in (config.plant.initial.z, config.plant.initial.dz))
    terms = ClosedChain(config.plant_config().params).terms(z0, dz0)
    z_d, dz_d, ddz_d = (v[0] for v in QuinticPath(config.trajectory).evaluate(np.array([0.0])))
    return Measurement(z0, dz0, terms.q.reshape(6), terms.dq.reshape(6)), Reference(z_d, dz_d, ddz_d)


def matched_gains(config: ExperimentConfig, spec: ControllerSpec) -> tuple[float, float]:
    """``(integral_gain, integral_gain_0)`` of a network controller at the file's first control step: the
    integral term its networks amount to with features held there (``ftsmc_integral``'s gain rule)."""
    ctrl = _controller(config, spec)
    meas, ref = first_step(config)
    k, k_0 = ctrl.integral_gains(ctrl.network_features(meas, ref))
    return float(k), float(k_0)


def main(argv: list[str] | None = None) -> int:
    """``python -m dualarm.network_analysis gains FILE... [--set KEY=VALUE ...] [--json]``: the matched integral gains of each network
    controller of each file (3 significant digits: the figures ``ftsmc_integral`` takes)."""
    parser = argparse.ArgumentParser(prog="python -m dualarm.network_analysis")
    parser.add_argument("what", choices=["gains"])
    parser.add_argument("files", nargs="+")
    parser.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                        help="override a key of every file (as dualarm run --set)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    for path in args.files:
        try:
            config = load_experiment(path, args.overrides)
        except ConfigError as exc:
            print("\n".join(exc.errors), file=sys.stderr)
            return 2
        for spec in filter(has_networks, config.controllers):
            k, k_0 = matched_gains(config, spec)
            rows.append({"file": path, "controller": spec.name, "integral_gain": k, "integral_gain_0": k_0})
    if args.json:
        print(json.dumps(rows))
    else:
        print("| file | controller | integral_gain (N m per rad/s per s) | integral_gain_0 (N per m/s per s) |\n"
              "|---|---|---|---|")
        for r in rows:
            print(f"| {r['file']} | {r['controller']} | {r['integral_gain']:.3g} | {r['integral_gain_0']:.3g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
