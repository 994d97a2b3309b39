"""What the networks do along a run: feature motion, integral gain, learned function (by replay), the matched gain
rule of ftsmc_integral, and the report's section."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from dualarm.config import load_experiment, validate
from dualarm.experiment import simulate
from dualarm.inprocess_plant import InProcessPlant
from dualarm.network_analysis import analyse, feature_motion, first_step, learned_variation, matched_gains

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "paper_table1.yaml"


def _run(controller: dict, duration: float = 0.6, period: float = 1e-3, replayed: bool = False):
    """The analysis of a short run, from the controller the run left (or a replay of the run)."""
    config = validate({"name": "analysis", "controllers": [controller], "baseline": None,
                       "timing": {"duration": duration, "control_period": period, "plant_step": period},
                       "outputs": {"plots": [], "animation": False}}, "test")
    run = simulate(InProcessPlant(), config.controllers[0], config)
    assert run.metrics["status"] == "ok", run.metrics["error"]
    return analyse(config, config.controllers[0], run.header, run.data, None if replayed else run.controller)


def test_feature_motion_of_known_matrices():
    rank_one = np.outer([1.0, 2.0, 3.0], [0.5, 0.25, 1.0, 2.0])
    f = feature_motion(rank_one)
    assert f["off_axis_energy"] == pytest.approx(0.0, abs=1e-12) and f["min_cosine"] == pytest.approx(1.0)
    assert f["feature_change"] == pytest.approx((3 - 1) / 2), "(max - min) / mean of one feature"
    f = feature_motion(np.eye(4))
    assert f["off_axis_energy"] == pytest.approx(0.75) and f["min_cosine"] == pytest.approx(0.0, abs=1e-15)
    assert learned_variation(np.ones((5, 3))) == pytest.approx(0.0, abs=1e-15)
    assert learned_variation(np.array([[1.0], [-1.0]])) == pytest.approx(1.0)


def test_the_papers_networks_hardly_move_and_a_replay_gives_the_same_figures():
    a = _run({"name": "nn", "type": "nn_ftsmc"}, period=0.8e-3)          # paper_table1's loop
    assert _run({"name": "nn", "type": "nn_ftsmc"}, period=0.8e-3, replayed=True) == a, \
        "the controller stepped again on the recorded measurements ends with the run's weights"
    for net in ("arm", "object"):
        f = a[net]
        assert f["feature_change"] < 0.01 and f["min_cosine"] > 0.99999 and f["off_axis_energy"] < 1e-5, f
        lo, hi = f["integral_gain"]
        assert 1.9e5 < lo <= hi < 2.0e5, "Gamma ||phi||^2 ~ 200 x 1000 x ~0.97"
        assert f["learned_variation"] < 0.01, f


def test_held_features_learn_a_constant_and_narrow_ones_a_state_dependent_term():
    held = _run({"name": "nn", "type": "nn_ftsmc_robust", "boundary_layer": 1.0, "boundary_layer_0": 1.0,
                 "constant_features": True})
    for net in ("arm", "object"):
        assert held[net]["feature_change"] == 0.0 and held[net]["off_axis_energy"] < 1e-12
        assert held[net]["learned_variation"] < 1e-12 and held[net]["integral_gain"] == [2e4, 2e4]
    # the reference as input, per-coordinate centres over the path's first 0.6 s, widths half the range
    ranges = [[0.54, 0.6], [1.4, 1.45], [0.0, 0.04], [0.0, 0.3], [0.0, 0.25], [0.0, 0.17]]
    layer = {"nodes": 200, "centre_ranges": ranges, "widths": [0.5 * (hi - lo) for lo, hi in ranges],
             "layout": "random", "normalised": True}
    narrow = _run({"name": "nn", "type": "nn_ftsmc_robust", "boundary_layer": 1.0, "boundary_layer_0": 1.0,
                   "arm_inputs": "zd_dzd", "object_inputs": "zd_dzd", "rbf": layer})
    for net in ("arm", "object"):
        assert narrow[net]["feature_change"] > 1.0 and narrow[net]["off_axis_energy"] > 0.1, narrow[net]
        assert narrow[net]["learned_variation"] > 0.05, narrow[net]


def test_ftsmc_integral_in_paper_table1_has_the_matched_gains():
    """The rule: ftsmc_integral takes Gamma ||phi||^2 of the paper's networks at the first step, 3 digits."""
    config = load_experiment(PAPER)
    specs = {c.name: c for c in config.controllers}
    k, k_0 = matched_gains(config, specs["nn_ftsmc"])
    ctrl = specs["nn_ftsmc"].cls(specs["nn_ftsmc"].settings, config.nominal_params(), config.timing.control_period)
    phi, phi_0 = ctrl.network_features(*first_step(config))
    assert_allclose((k, k_0), (200.0 * phi @ phi, 200.0 * phi_0 @ phi_0), rtol=1e-15)
    integral = specs["ftsmc_integral"].settings
    assert (integral.integral_gain, integral.integral_gain_0) == (float(f"{k:.3g}"), float(f"{k_0:.3g}"))
    assert integral.discretisation == "forward_euler" and integral.gate is None, "the paper's networks' timing"
    raw = yaml.safe_load(PAPER.read_text())
    matched = 0
    for ab in raw["ablations"]:          # an ablation that changes the networks gives the integral the rule's gains
        changes = {k: v for k, v in ab["set"].items() if k.startswith("controllers.nn_ftsmc.")}
        if not changes or changes.keys() == {"controllers.nn_ftsmc.constant_features"}:
            continue
        scaled = load_experiment(PAPER, [f"{k}={json.dumps(v)}" for k, v in changes.items()])
        k, k_0 = matched_gains(scaled, scaled.controllers[1])
        expected = {"controllers.ftsmc_integral.integral_gain": float(f"{k:.3g}"),
                    "controllers.ftsmc_integral.integral_gain_0": float(f"{k_0:.3g}")}
        if "controllers.nn_ftsmc.exponent" in changes:   # not the networks: the FTSMC part, the same for both
            expected = {"controllers.ftsmc_integral.exponent": changes["controllers.nn_ftsmc.exponent"]}
        elif changes.keys() == {"controllers.nn_ftsmc.object_wrench"}:
            continue                                     # the nominal-model term, not the integral
        assert {key: ab["set"].get(key) for key in expected} == expected, f"ablation {ab['name']}"
        matched += 1
    assert matched == 4, "Gamma_100 (twice), normalised_features, exponent_7_5"
