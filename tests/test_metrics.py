"""Metrics against values computed by hand."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from dualarm.metrics import (controller_metrics, improvement_pct, improvements, internal_wrenches, max_abs_error,
                             rms_internal_force, rms_torque, rmse)
from dualarm_plant import PlantParams, grasp_matrix, grasp_pseudoinverse, point_maps
from dualarm_plant.grasp import Grasp

E_HAND = np.array([[1.0, 0.0, 2.0], [-1.0, 0.0, -2.0], [1.0, 3.0, 2.0], [-1.0, -3.0, -2.0]])


def test_rmse_and_max_abs_error_by_hand():
    r = rmse(E_HAND)
    # x: all |e| = 1; y: (0 + 0 + 9 + 9) / 4 = 4.5; theta: all |e| = 2
    assert_allclose([r["x"], r["y"], r["theta"]], [1.0, np.sqrt(4.5), 2.0], rtol=1e-15, err_msg="RMSE per axis")
    m = max_abs_error(E_HAND)
    assert [m["x"], m["y"], m["theta"]] == [1.0, 3.0, 2.0]


def test_rms_torque_by_hand():
    tau = np.array([[3.0, 4.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    assert_allclose(rms_torque(tau), np.sqrt(25.0 / 12.0), rtol=1e-15, err_msg="sqrt(mean of all 12 squares)")


def test_internal_wrench_of_a_pure_squeeze_and_of_a_pure_net_wrench():
    params = PlantParams()
    theta = np.array([0.0, 0.0])
    # At theta = 0 the grasp points are (-0.25, 0) and (0.25, 0): equal and opposite x forces squeeze.
    f = 7.0
    squeeze = np.array([[f, 0.0, 0.0, -f, 0.0, 0.0], [2 * f, 0.0, 0.0, -2 * f, 0.0, 0.0]])
    F_int = internal_wrenches(theta, squeeze, params)
    assert_allclose(F_int, squeeze, atol=1e-12, err_msg="a squeeze is all internal")
    assert_allclose(rms_internal_force(F_int), np.sqrt((2 * f**2 + 2 * (2 * f) ** 2) / 4), rtol=1e-12,
                    err_msg="sqrt(mean over samples and contacts of fx^2 + fy^2)")
    E = grasp_matrix(point_maps(Grasp(params).lever_arms(0.3)))
    net = grasp_pseudoinverse(E) @ np.array([1.0, 9.81, 0.2])
    assert_allclose(internal_wrenches(np.array([0.3]), net[None, :], params), 0.0, atol=1e-12,
                    err_msg="least-norm wrenches E^+ Fz have no internal part")


def test_internal_wrench_is_in_the_null_space_of_the_grasp_matrix():
    rng = np.random.default_rng(0)
    theta, F = rng.uniform(-1, 1, 20), rng.normal(0, 10, (20, 6))
    F_int = internal_wrenches(theta, F, PlantParams())
    for k in range(20):
        E = grasp_matrix(point_maps(Grasp(PlantParams()).lever_arms(theta[k])))
        assert_allclose(E @ F_int[k], 0.0, atol=1e-10, err_msg=f"E F_int = 0 at sample {k}")


def test_improvement_is_the_papers_last_column():
    ftsmc = {"x": 0.0122, "y": 0.0102, "theta": 0.0564}
    nn = {"x": 0.003, "y": 0.0042, "theta": 0.0177}
    imp = improvement_pct(ftsmc, nn)
    # by hand: 100 (0.0122 - 0.003) / 0.0122 = 75.41; (0.0102 - 0.0042) / 0.0102 = 58.82; theta 68.62
    assert_allclose([imp["x"], imp["y"], imp["theta"]], [75.4098, 58.8235, 68.6170], atol=5e-4,
                    err_msg="improvement % from the paper's rounded Table 1 entries")
    # the paper prints 75.7 and 59.01: its percentages come from unrounded RMSEs (68.62 agrees)


def test_improvements_skip_the_baseline_and_diverged_runs():
    ok = {"status": "ok", "rmse": {"x": 2.0, "y": 2.0, "theta": 2.0}}
    half = {"status": "ok", "rmse": {"x": 1.0, "y": 1.0, "theta": 1.0}}
    bad = {"status": "diverged", "rmse": {"x": 1.0, "y": 1.0, "theta": 1.0}}
    out = improvements({"base": ok, "a": half, "b": bad}, "base")
    assert out == {"a": {"x": 50.0, "y": 50.0, "theta": 50.0}, "b": None}
    assert improvements({"a": half}, None) == {}


def test_controller_metrics_keys():
    m = controller_metrics(E_HAND, np.ones((4, 6)), np.zeros((4, 6)))
    assert set(m) == {"rmse", "max_abs_error", "rms_torque", "rms_internal_force"}
    assert m["rms_torque"] == 1.0 and m["rms_internal_force"] == 0.0
