"""The stability predictor against simulation, oscillation in a run, window metrics and the robust NN-FTSMC."""

import json

import numpy as np
import pytest

from dualarm.cli import main
from dualarm.config import validate
from dualarm.experiment import simulate
from dualarm.inprocess_plant import InProcessPlant
from dualarm.metrics import window_metrics
from dualarm.stability import predict

LAYERS_1 = {"boundary_layer": 1.0, "boundary_layer_0": 1.0}
OFFSET_START = [0.562, 1.417, 0.0]          # the paper's Figs. 3-4; the reference starts at (0.54, 1.4, 0)


def _config(controllers, period=0.8e-3, duration=1.5, mass=1.3, scale=1.0, start=None, window=(1.0, None)):
    raw = {"name": "t", "controllers": [{"name": n, "type": t, **s} for n, t, s in controllers],
           "timing": {"duration": duration, "control_period": period, "plant_step": period},
           "uncertainty": {"mass_factor": mass}, "disturbance": {"kind": "authors", "scale": scale},
           "metrics": {"window": list(window)}}
    if start is not None:
        raw["plant"] = {"initial": {"z": start}}
    return validate(raw, source="test")


def _run(config, i=0):
    return simulate(InProcessPlant(), config.controllers[i], config).metrics


# ----------------------------------------------------------------------------- oscillation in a run
def test_known_limit_cycle_is_oscillating_and_a_smooth_run_is_ok():
    """FTSMC with layers 0.1 at 1 ms chatters (issue 8: ~158 N m); at 0.8 ms it is smooth."""
    cycle = _run(_config([("ftsmc", "ftsmc", {})], period=1e-3))
    assert cycle["status"] == "oscillating" and cycle["t_oscillation"] is not None
    assert "period-2 alternation" in cycle["error"] and cycle["torque_check"]["largest_excess"] > 0.5
    smooth = _run(_config([("ftsmc", "ftsmc", {})], period=0.8e-3, duration=1.0))
    assert smooth["status"] == "ok" and smooth["t_oscillation"] is None


# ----------------------------------------------------------------------------- the predictor
def test_predicted_period_limit_matches_simulation():
    """Stable at 0.9 x the predicted largest period, oscillating or diverged at 1.1 x (FTSMC, paper gains)."""
    base = _config([("ftsmc", "ftsmc", {})])
    verdict = predict(base, base.controllers[0])
    assert verdict.stable and verdict.max_gain is None
    assert 0.6e-3 < verdict.max_period_s < 1.2e-3
    below = _run(_config([("ftsmc", "ftsmc", {})], period=0.9 * verdict.max_period_s))
    above = _run(_config([("ftsmc", "ftsmc", {})], period=1.1 * verdict.max_period_s))
    assert below["status"] == "ok"
    assert above["status"] in ("oscillating", "diverged")


def test_predicted_unstable_nn_ftsmc_diverges():
    """The paper's NN-FTSMC (Gamma = 200) at mass factor 2: predicted unstable at 0.8 ms, and it diverges;
    its largest stable gain is below 200 and a gain well under it runs."""
    config = _config([("nn", "nn_ftsmc", {})], mass=2.0, duration=1.0)
    verdict = predict(config, config.controllers[0])
    assert not verdict.stable and verdict.max_gain is not None and verdict.max_gain < 200.0
    assert _run(config)["status"] == "diverged"
    g = 0.5 * verdict.max_gain
    assert _run(_config([("nn", "nn_ftsmc", {"Gamma": g, "Gamma_0": g})], mass=2.0, duration=1.0))["status"] == "ok"


def test_stability_cli_prints_one_json_line(tmp_path, capsys):
    path = tmp_path / "e.yaml"
    path.write_text("name: e\ncontrollers:\n  - {name: f, type: ftsmc}\ntiming: {duration: 1.0, control_period: 8.0e-4, "
                    "plant_step: 8.0e-4}\n")
    assert main(["stability", str(path), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    entry = json.loads(out[0])["controllers"]["f"]
    assert {"spectral_radius", "stable", "max_period_s", "max_gain", "slowest_mode", "notes", "in_range"} <= set(entry)
    assert entry["max_gain"] is None and entry["notes"] == [] and entry["in_range"] is True
    assert entry["slowest_mode"]["description"].startswith("stable, halving in")


def test_slowest_mode_doubling_time_is_the_simulated_growth(fmu_path):
    """The paper's NN-FTSMC just past its largest stable gain (221.9 at 0.8 ms): Gamma = 226 is predicted
    'unstable, doubling in 0.18 s' at about 116 Hz; the simulated torques' 100-135 Hz content doubles as fast."""
    from dualarm.fmi import PlantFMU

    G = {"Gamma": 226.0, "Gamma_0": 226.0}
    config = _config([("nn", "nn_ftsmc", G)], duration=3.5)
    verdict = predict(config, config.controllers[0])
    assert not verdict.stable and 1.0 < verdict.spectral_radius < 1.01
    assert verdict.mode.describe().startswith("unstable, doubling in") and 100.0 < verdict.mode.frequency_hz < 135.0
    with PlantFMU(fmu_path) as fmu:
        run = simulate(fmu, config.controllers[0], config)
    col = {c: i for i, c in enumerate(run.header)}
    t, tau = run.data[:, col["t"]], run.data[:, [col[f"tau[{j}]"] for j in range(1, 7)]]

    def band_amplitude(t0: float, width: float = 0.4) -> float:
        x = tau[(t >= t0) & (t < t0 + width)]
        x = (x - x.mean(axis=0)) * np.hanning(len(x))[:, None]
        f = np.fft.rfftfreq(len(x), t[1] - t[0])
        return float(np.sqrt(np.sum(np.abs(np.fft.rfft(x, axis=0)[(f > 100) & (f < 135)]) ** 2)))

    simulated = 1.0 * np.log(2.0) / np.log(band_amplitude(3.0) / band_amplitude(2.0))   # after the path, held
    assert simulated == pytest.approx(verdict.mode.time_s, rel=0.1)         # measured: 0.183 against 0.183


def test_off_path_start_is_noted_where_the_model_cannot_speak():
    """Issue 14: from the paper's offset the paper's NN-FTSMC at 0.8 ms (layers 0.1) diverges although the model
    says stable (radius 0.99); the verdict now says that the start is outside its range, and dualarm run warns."""
    from dualarm.stability import predictions, stability_warnings

    config = _config([("nn", "nn_ftsmc", {})], start=OFFSET_START, duration=0.5)
    verdict = predict(config, config.controllers[0])
    assert verdict.stable and 0.98 < verdict.spectral_radius < 1.0
    assert not verdict.in_range and verdict.start_layer_ratio > 100.0          # |s| = 128 x the 0.1 layer
    assert "27.8 mm off the path" in verdict.notes[0] and "cannot speak" in verdict.notes[0]
    assert _run(config)["status"] == "diverged"
    warnings = stability_warnings(predictions(config))
    assert len(warnings) == 1 and warnings[0].startswith("nn: the prediction (stable) may not hold: the start is")
    on_path = _config([("nn", "nn_ftsmc", {})], duration=0.5)
    assert predict(on_path, on_path.controllers[0]).in_range and stability_warnings(predictions(on_path)) == []


def test_large_disturbance_is_noted():
    """The linear model's response to 20 x the authors' disturbance takes FTSMC's sliding variables past their
    0.1 layers (1.9 x; simulated: 3.2 x); at x 1 it stays inside (0.23 x; simulated 0.21 x)."""
    small, large = (_config([("f", "ftsmc", {})], scale=k, duration=3.0) for k in (1.0, 20.0))
    v_small, v_large = (predict(c, c.controllers[0]) for c in (small, large))
    assert v_small.in_range and 0.15 < v_small.disturbance_layer_ratio < 0.3
    assert not v_large.in_range and v_large.disturbance_layer_ratio > 1.0
    assert "the disturbance is large for the model" in v_large.notes[0]


# ----------------------------------------------------------------------------- window metrics
def test_window_metrics_cover_only_the_window():
    t = np.arange(0.0, 3.0, 0.5)
    e = np.zeros((6, 3))
    e[:2] = 1.0                                   # t = 0, 0.5: large; t >= 1: zero
    w = window_metrics(t, e, (1.0, None))
    assert w["t"] == [1.0, 2.5] and w["rmse"] == {"x": 0.0, "y": 0.0, "theta": 0.0}
    assert window_metrics(t, e, (0.0, 0.5))["rmse"]["x"] == 1.0
    assert window_metrics(t, e, (5.0, None))["rmse"]["x"] is None


# ----------------------------------------------------------------------------- the robust variant
@pytest.mark.parametrize("period, mass", [(1e-3, 2.0), (2e-3, 2.0), (0.5e-3, 1.0)])
def test_robust_nn_ftsmc_beats_ftsmc_on_map_cells(period, mass):
    """On-path cells of the stability map (its 3 s, the authors' disturbance x 1): the robust variant stays ok
    with an RMSE >= 90 % below FTSMC's on every axis."""
    config = _config([("ftsmc", "ftsmc", LAYERS_1), ("robust", "nn_ftsmc_robust", LAYERS_1)], period=period,
                     mass=mass, duration=3.0)
    ftsmc, robust = _run(config, 0), _run(config, 1)
    assert ftsmc["status"] == "ok" and robust["status"] == "ok"
    for axis in ("x", "y", "theta"):
        assert robust["rmse"][axis] <= 0.1 * ftsmc["rmse"][axis], axis


def test_robust_nn_ftsmc_after_the_paper_offset_start():
    """The paper's offset start and Fig. 2's disturbance at 1 ms: the paper's NN-FTSMC diverges in the
    reaching phase; the robust variant's RMSE over t >= 1 s is >= 90 % below FTSMC's."""
    config = _config([("ftsmc", "ftsmc", LAYERS_1), ("nn", "nn_ftsmc", LAYERS_1),
                      ("robust", "nn_ftsmc_robust", LAYERS_1)], period=1e-3, duration=2.0, scale=5.0,
                     start=OFFSET_START)
    ftsmc, nn, robust = _run(config, 0), _run(config, 1), _run(config, 2)
    assert ftsmc["status"] == "ok" and robust["status"] == "ok" and nn["status"] == "diverged"
    for axis in ("x", "y", "theta"):
        assert robust["window"]["rmse"][axis] <= 0.1 * ftsmc["window"]["rmse"][axis], axis
