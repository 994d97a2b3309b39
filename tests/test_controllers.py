"""FTSMC, NN-FTSMC and computed torque: their formulas, their interface, and short closed loops."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydantic import ValidationError

from dualarm.benchmarks.controllers import closed_loop
from dualarm.controllers import (CONTROLLERS, FTSMC, NNFTSMC, ComputedTorque, Controller, Measurement, RBFNetwork,
                                 RBFSettings, Reference, controller_class)
from dualarm.controllers.ftsmc import reference_velocity, sat, sig
from dualarm.controllers.rbf import MIN_EXPONENT, centre_matrix
from dualarm.disturbance import DisturbanceSettings
from dualarm.trajectory import QuinticPath, TrajectorySettings
from dualarm_plant import ClosedChain, PlantParams, grasp_matrix, grasp_pseudoinverse

Z0 = np.array([0.54, 1.4, 0.0])
GAMMA = np.array([300.0, 600.0, 600.0])
BETA = np.array([100.0, 100.0, 150.0])


def test_sat_is_a_boundary_layer_sign():
    x = np.array([-3.0, -0.1, -0.02, 0.0, 0.05, 0.1, 7.0])
    assert_allclose(sat(x, 0.1), [-1.0, -1.0, -0.2, 0.0, 0.5, 1.0, 1.0], rtol=1e-15, err_msg="sat(x, 0.1)")


def test_sig_is_the_odd_power_of_the_paper():
    e = np.array([-0.8, -1e-3, 0.0, 2e-4, 1.5])
    # e^(m/n) with odd m, n is real and odd: (e^(1/n))^m with the real n-th root
    assert_allclose(sig(e, 5 / 3), np.cbrt(e) ** 5, rtol=1e-13, err_msg="sig^(5/3) vs real cube root ^ 5")
    assert_allclose(sig(e, 1.0), e, rtol=0, atol=0, err_msg="sig^1 is the identity")
    assert_allclose(sig(-e, 7 / 5), -sig(e, 7 / 5), rtol=0, atol=0, err_msg="sig^a is odd")


def test_reference_signals_match_finite_differences():
    """zddot_r is the time derivative of zdot_r along a smooth error path (eq. 6)."""
    a = 5 / 3
    path = QuinticPath()

    def signals(t):
        z_d, dz_d, ddz_d = (v[0] for v in path.evaluate(np.array([t])))
        w = np.array([3.0, 5.0, 7.0])
        z = z_d - 1e-3 * np.array([np.sin(w[0] * t) + 0.2, np.cos(w[1] * t), np.sin(w[2] * t + 1.0)])
        dz = dz_d - 1e-3 * w * np.array([np.cos(w[0] * t), -np.sin(w[1] * t), np.cos(w[2] * t + 1.0)])
        return reference_velocity(z_d - z, dz_d - dz, dz_d, ddz_d, GAMMA, BETA, a)

    h = 1e-6
    for t in (0.3, 0.9, 1.6):
        dz_r, ddz_r = signals(t)
        fd = (signals(t + h)[0] - signals(t - h)[0]) / (2 * h)
        # central difference: truncation ~h^2 |d3 zdot_r| < 1e-7, rounding ~eps |zdot_r| / h ~ 1e-10
        assert_allclose(ddz_r, fd, rtol=1e-6, atol=1e-7, err_msg=f"zddot_r vs d/dt zdot_r at t = {t}")


def test_rbf_features_match_a_direct_evaluation():
    rng = np.random.default_rng(1)
    for normalised in (False, True):
        settings = RBFSettings(nodes=257, centres=(-2.0, 1.5), width=0.9, normalised=normalised)
        net = RBFNetwork(settings, n_inputs=5, n_outputs=2)
        x = rng.uniform(-1.5, 1.5, 5)
        c = np.linspace(-2.0, 1.5, 257)
        direct = np.exp(-np.sum((x[None, :] - c[:, None]) ** 2, axis=1) / (2 * 0.9**2))
        if normalised:
            direct /= direct.sum()
        # the expansion sum(x^2) - 2 c sum(x) + n c^2 cancels terms of size ~20 in an exponent: ~1e-14 absolute
        assert_allclose(net.features(x), direct, rtol=1e-12, err_msg=f"features, normalised={normalised}")
    net = RBFNetwork(RBFSettings(nodes=4, centres=(0.0, 1.0), width=1.0), n_inputs=2, n_outputs=3)
    phi = net.features(np.array([0.2, 0.4])).copy()
    net.adapt(phi, np.array([1.0, -2.0, 0.5]))
    net.adapt(phi, np.array([1.0, -2.0, 0.5]))
    assert_allclose(net.weights, 2 * np.outer(phi, [1.0, -2.0, 0.5]), rtol=1e-15, err_msg="two rank-1 updates")
    assert_allclose(net.output(phi), 2 * (phi @ phi) * np.array([1.0, -2.0, 0.5]), rtol=1e-14, err_msg="W^T phi")
    assert_allclose(net.weight_norm(), np.linalg.norm(net.weights), rtol=1e-14, err_msg="weight norm")


@pytest.mark.parametrize("layout", ["diagonal", "random"])
def test_per_coordinate_rbf_features_match_a_direct_evaluation(layout):
    ranges = ((1.7, 2.6), (-1.9, -1.2), (-0.8, 0.0), (0.0, 0.7))
    widths = (0.3, 0.2, 0.25, 0.15)
    settings = RBFSettings(nodes=300, centre_ranges=ranges, widths=widths, layout=layout, seed=3)
    c = centre_matrix(settings, 4)
    low, high = np.array(ranges).T
    if layout == "diagonal":
        assert_allclose(c, low + (high - low) * np.linspace(0, 1, 300)[:, None], rtol=1e-15)
    else:   # Latin hypercube: in each coordinate one centre per stratum, at its midpoint
        strata = (c - low) / (high - low) * 300 - 0.5
        assert_allclose(np.sort(strata, axis=0), np.arange(300.0)[:, None] * np.ones(4), atol=1e-9)
        assert abs(np.corrcoef(c[:, 0], c[:, 1])[0, 1]) < 0.2, "coordinates shuffled independently"
    rng = np.random.default_rng(2)
    for normalised in (False, True):
        net = RBFNetwork(settings.model_copy(update={"normalised": normalised}), n_inputs=4, n_outputs=1)
        x = low + (high - low) * rng.uniform(size=4)
        direct = np.exp(-0.5 * np.sum(((x - c) / np.array(widths)) ** 2, axis=1))
        if normalised:
            direct /= direct.sum()
        # exponents up to ~60 from terms of ~1e3 (x c / b^2): ~1e-13 absolute
        assert_allclose(net.features(x), direct, rtol=1e-11, err_msg=f"{layout}, normalised={normalised}")


def test_per_coordinate_rbf_settings_are_checked():
    with pytest.raises(ValidationError, match="one entry per input coordinate, got 2 and 3"):
        RBFSettings(centre_ranges=((0, 1), (0, 1)), widths=(1.0, 1.0, 1.0))
    with pytest.raises(ValidationError, match="low <= high"):
        RBFSettings(centre_ranges=((0, 1), (2, 1)))
    with pytest.raises(ValidationError, match=r"the arm network \(q_dq\) has 12 inputs but its RBF settings list 6"):
        NNFTSMC.Settings(rbf={"widths": [1.0] * 6})
    with pytest.raises(ValidationError, match="object network .* has 6 inputs .* list 12 .* give it its own rbf_0"):
        NNFTSMC.Settings(rbf={"widths": [1.0] * 12})
    settings = NNFTSMC.Settings(rbf={"widths": [1.0] * 12}, rbf_0={"widths": [0.1] * 3}, object_inputs="s")
    ctrl = NNFTSMC(settings, PlantParams(), 1e-3)
    assert (ctrl.arm_net.settings, ctrl.object_net.settings) == (settings.rbf, settings.rbf_0), "each its own layer"
    assert ctrl.object_net.features(np.zeros(3)).shape == (settings.rbf_0.nodes,)


@pytest.mark.parametrize("arm, obj", [("q_dq", "z_dz"), ("e_de", "zd_dzd"), ("s", "s"), ("zd_dzd", "e_de")])
def test_network_inputs_are_the_named_signals(arm, obj):
    settings = NNFTSMC.Settings(arm_inputs=arm, object_inputs=obj, rbf={"nodes": 40, "width": 0.7})
    ctrl = NNFTSMC(settings, PlantParams(), 1e-3)
    meas, ref, _ = _state_on_sliding_surface(0.5, np.array([1e-3, -2e-3, 5e-4]))
    off = Measurement(meas.z, meas.dz + np.array([1e-2, 0.0, -1e-2]), meas.q, meas.dq)
    ctrl.step(0.5, off, ref)
    s, s_0 = ctrl.diagnostics()[:6], ctrl.diagnostics()[6:9]
    signals = {"q_dq": np.concatenate([off.q, off.dq]), "z_dz": np.concatenate([off.z, off.dz]),
               "e_de": np.concatenate([ref.z_d - off.z, ref.dz_d - off.dz]),
               "zd_dzd": np.concatenate([ref.z_d, ref.dz_d])}
    phi, phi_0 = ctrl.network_features(off, ref)
    assert_allclose(phi, ctrl.arm_net.features(s if arm == "s" else signals[arm]), rtol=1e-12)
    assert_allclose(phi_0, ctrl.object_net.features(s_0 if obj == "s" else signals[obj]), rtol=1e-12)


def test_rbf_features_far_from_every_centre_stay_normal_floats():
    """Far-off features are floored at exp(MIN_EXPONENT) ~ 1e-100 instead of underflowing to subnormals.

    Subnormal features leak into the weights through the adaptation law and make every later
    product ~100x slower; features above the floor are untouched (exact same formula).
    """
    settings = RBFSettings(nodes=8000, centres=(-2.0, 2.0), width=10.0)
    net = RBFNetwork(settings, n_inputs=12, n_outputs=6)
    x = np.full(12, 60.0)                       # exponents from -201.8 (c = 2) to -230.6 (c = -2)
    phi = net.features(x).copy()
    c = np.linspace(-2.0, 2.0, 8000)
    exponent = -np.sum((x[None, :] - c[:, None]) ** 2, axis=1) / (2 * 10.0**2)
    floored = exponent < MIN_EXPONENT
    assert floored.any() and (~floored).any(), "the input must put features on both sides of the floor"
    assert np.all(phi >= np.finfo(float).tiny), "a feature is subnormal or zero"
    assert_allclose(phi[floored], np.exp(MIN_EXPONENT), rtol=1e-12, err_msg="floored features")
    # the expansion sums terms of ~4e4 (x^T x = 43200) to ~1 ulp, ~1e-11, then / (2 b^2) = 200:
    # ~5e-14 absolute in the exponent, so ~5e-14 relative in phi; 1e-11 leaves a margin
    assert_allclose(phi[~floored], np.exp(exponent[~floored]), rtol=1e-11, err_msg="features above the floor")
    # Farther out every exponent is below -708 (-835 to -893): unfloored, each feature would be
    # subnormal or zero.
    phi = net.features(np.full(12, 120.0))
    assert np.all(phi >= np.finfo(float).tiny), "a feature is subnormal or zero"
    assert_allclose(phi, np.exp(MIN_EXPONENT), rtol=1e-12, err_msg="features far from every centre")


def _state_on_sliding_surface(t, offset):
    """A measurement with tracking error ``offset`` and ``s_0 = 0`` (zdot = zdot_r), and its reference."""
    z_d, dz_d, ddz_d = (v[0] for v in QuinticPath().evaluate(np.array([t])))
    z = z_d - offset
    e = z_d - z
    dz = dz_d + GAMMA * e + BETA * sig(e, 5 / 3)
    terms = ClosedChain(PlantParams()).terms(z, dz)
    return Measurement(z, dz, terms.q.reshape(6), terms.dq.reshape(6)), Reference(z_d, dz_d, ddz_d), terms


def test_ftsmc_on_its_nominal_plant_accelerates_as_zddot_r_on_the_sliding_surface():
    """With s_0 = 0 and an exact model, eq. 21 gives zddot = zddot_r (Lemma 1: A^T J_B^T E^+ = I)."""
    nominal = PlantParams()
    meas, ref, terms = _state_on_sliding_surface(0.8, np.array([2e-3, -1e-3, 4e-3]))
    ctrl = FTSMC(FTSMC.Settings(), nominal, 1e-3)
    tau = ctrl.step(0.8, meas, ref)
    chain = ClosedChain(nominal)
    zddot = chain.acceleration(terms, tau.reshape(2, 3))
    e, de = ref.z_d - meas.z, ref.dz_d - meas.dz
    _, ddz_r = reference_velocity(e, de, ref.dz_d, ref.ddz_d, GAMMA, BETA, 5 / 3)
    assert_allclose(ctrl.diagnostics()[6:9], 0.0, atol=1e-12, err_msg="s_0 on the sliding surface")
    # zddot_r ~ 10 m/s^2 here; one 3x3 solve and the products around it: ~1e-12 relative
    assert_allclose(zddot, ddz_r, rtol=1e-9, atol=1e-9, err_msg="plant acceleration vs zddot_r")
    # the contact wrenches the plant computes sum to F_z^d = H_z zddot_r + g_z at the object centre
    F = chain.wrenches(terms, zddot, tau.reshape(2, 3)).reshape(6)
    assert_allclose(grasp_matrix(terms.W) @ F, ctrl.diagnostics()[9:12], rtol=1e-9, atol=1e-9,
                    err_msg="E F vs F_z^d")


def test_k3_term_acts_on_the_object_as_minus_k3_sat_s0():
    """The K_3 term, mapped through J_B^T E^+, is -K_3 sat(s_0) in object space (A^T J_B^T E^+ = I)."""
    terms = ClosedChain(PlantParams()).terms(Z0, np.zeros(3))
    E = grasp_matrix(terms.W)
    JtEp = np.zeros((6, 3))
    JtEp[:3], JtEp[3:] = terms.J[0].T @ grasp_pseudoinverse(E)[:3], terms.J[1].T @ grasp_pseudoinverse(E)[3:]
    assert_allclose(terms.A.reshape(6, 3).T @ JtEp, np.eye(3), atol=1e-12, err_msg="A^T J_B^T E^+ = I")


def test_computed_torque_on_its_nominal_plant_accelerates_as_commanded():
    nominal = PlantParams()
    meas, ref, terms = _state_on_sliding_surface(1.1, np.array([-1e-3, 3e-3, 2e-3]))
    ctrl = ComputedTorque(ComputedTorque.Settings(), nominal, 1e-3)
    tau = ctrl.step(1.1, meas, ref)
    zddot = ClosedChain(nominal).acceleration(terms, tau.reshape(2, 3))
    assert_allclose(zddot, ctrl.diagnostics()[:3], rtol=1e-9, atol=1e-9, err_msg="zddot vs commanded zddot_c")


def _constant_disturbance():
    """A constant joint disturbance in the range of A at the start pose, and a path that rests there."""
    A = ClosedChain(PlantParams()).terms(Z0, np.zeros(3)).A.reshape(6, 3)
    tau_c = A @ np.array([3.0, -2.0, 1.0])                 # N m, up to 6.6 per joint
    dist = DisturbanceSettings(kind="sinusoids", sinusoids=[
        {"amplitude": float(a), "frequency": 0.0, "phase": math.pi / 2, "joints": [j + 1]}
        for j, a in enumerate(tau_c)])
    rest = TrajectorySettings(waypoints=[tuple(Z0), tuple(Z0)], durations=[1.0])
    return A, tau_c, dist, rest


def test_constant_joint_disturbance_is_learned_and_beats_ftsmc():
    A, tau_c, dist, rest = _constant_disturbance()
    run = dict(period=0.8e-3, duration=0.4, mass_factor=1.0, disturbance=dist, trajectory=rest)
    ftsmc = closed_loop("ftsmc", **run)
    arm_only = closed_loop("nn_ftsmc", {"Gamma_0": 0.0}, **run)
    both = closed_loop("nn_ftsmc", **run)
    assert ftsmc.status == arm_only.status == both.status == "ok", (ftsmc.error, arm_only.error, both.error)
    nn = NNFTSMC.signals
    dhat = slice(9, 9 + nn["Dhat"])
    # the arm network alone learns the disturbance itself (the exact model leaves D = tau_d). Dhat moves
    # along A s_0, so it matches tau_d exactly in object space (A^T, measured 3e-11) and, as tau_d was put
    # in range(A), nearly in joint space: what it picked up while A moved during the ~1e-5 m transient lies
    # in the squeeze space null(A^T) and is never corrected (measured 5.6e-5 N m of 6.6 N m).
    dhat_end = arm_only.diagnostics[-1, dhat]
    assert_allclose(A.T @ dhat_end, A.T @ tau_c, rtol=0, atol=1e-8, err_msg="A^T Dhat vs A^T tau_d")
    assert_allclose(dhat_end, tau_c, rtol=0, atol=1e-3, err_msg="Dhat vs tau_d")
    # with both networks the work is shared; at rest on the path the object's balance is
    # A^T Dhat + (F_z^d - g_z0) = A^T tau_d in object space (measured 4e-8 N: the K_1 s left at s ~ 1e-10)
    fz_d = both.diagnostics[-1, 15:18] - np.array([0.0, 9.81, 0.0])
    assert_allclose(A.T @ both.diagnostics[-1, dhat] + fz_d, A.T @ tau_c, rtol=0, atol=1e-6,
                    err_msg="object-space compensation of both networks vs A^T tau_d")
    # FTSMC keeps a steady error (tens of um: K_1 and the boundary layer only); adaptation removes it
    tail = slice(-50, None)
    for res in (arm_only, both):
        assert np.all(np.max(np.abs(res.e[tail]), axis=0) < 1e-3 * np.max(np.abs(ftsmc.e[tail]), axis=0)), (
            f"steady error NN {np.max(np.abs(res.e[tail]), axis=0)} vs FTSMC {np.max(np.abs(ftsmc.e[tail]), axis=0)}")
        assert all(res.rmse()[k] < ftsmc.rmse()[k] for k in ("x", "y", "theta")), (res.rmse(), ftsmc.rmse())


def test_printed_adaptation_sign_diverges():
    _, _, dist, rest = _constant_disturbance()
    run = dict(period=0.8e-3, duration=0.4, mass_factor=1.0, disturbance=dist, trajectory=rest)
    printed = closed_loop("nn_ftsmc", {"adaptation_sign": "printed"}, **run)
    assert printed.status == "diverged", printed.rmse()
    assert printed.t[-1] < 0.1, f"diverged only at {printed.t[-1]} s"   # measured 0.043 s: ~54 periods


def test_registry_and_user_classes():
    assert {"ftsmc", "nn_ftsmc", "computed_torque"} <= set(CONTROLLERS)
    assert controller_class("nn_ftsmc") is NNFTSMC
    assert controller_class("dualarm.controllers.computed_torque:ComputedTorque") is ComputedTorque
    with pytest.raises(ValueError, match="unknown controller type 'pid'"):
        controller_class("pid")
    with pytest.raises(ValueError, match="cannot load"):
        controller_class("dualarm.controllers:NoSuchClass")
    with pytest.raises(ValueError, match="cannot load"):
        controller_class(":FTSMC")
    with pytest.raises(ValueError, match="not a subclass"):
        controller_class("dualarm.trajectory:QuinticPath")


def test_a_user_class_is_loaded_by_module_and_name(tmp_path, monkeypatch):
    (tmp_path / "user_ctrl.py").write_text(
        "import numpy as np\n"
        "from dualarm.controllers import Controller, ControllerSettings\n"
        "class Constant(Controller):\n"
        "    class Settings(ControllerSettings):\n"
        "        level: float = 1.0\n"
        "    signals = {'level': 1}\n"
        "    def step(self, t, meas, ref):\n"
        "        self._diagnostics[0] = self.settings.level\n"
        "        return np.full(6, self.settings.level)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    cls = controller_class("user_ctrl:Constant")
    ctrl = cls(cls.Settings(level=2.5), PlantParams(), 1e-3)
    meas, ref, _ = _state_on_sliding_surface(0.5, np.zeros(3))
    assert_allclose(ctrl.step(0.5, meas, ref), np.full(6, 2.5), err_msg="user controller's torque")
    assert_allclose(ctrl.diagnostics(), [2.5], err_msg="user controller's signal")
    with pytest.raises(ValidationError, match="extra"):
        cls.Settings(levle=1.0)


def test_settings_reject_unknown_keys_and_are_frozen():
    with pytest.raises(ValidationError, match="extra"):
        FTSMC.Settings(K4=(1.0, 1.0, 1.0))
    with pytest.raises(ValidationError, match="extra"):
        NNFTSMC.Settings(rbf={"nodes": 10, "sigma": 2.0})
    with pytest.raises(ValidationError, match="at most 3 items"):
        FTSMC.Settings(gamma=(1.0, 2.0, 3.0, 4.0))
    with pytest.raises(ValidationError, match="greater than or equal to 1"):
        FTSMC.Settings(exponent=0.6)
    with pytest.raises(ValidationError, match="adaptation_sign"):
        NNFTSMC.Settings(adaptation_sign="flipped")
    settings = NNFTSMC.Settings()
    with pytest.raises(ValidationError, match="frozen"):
        settings.Gamma = 1.0
    with pytest.raises(TypeError, match="needs NNFTSMCSettings"):
        NNFTSMC(FTSMC.Settings(), PlantParams(), 1e-3)


@pytest.mark.parametrize("name", ["ftsmc", "nn_ftsmc", "computed_torque"])
def test_step_returns_torques_and_diagnostics_in_signal_order(name):
    cls: type[Controller] = CONTROLLERS[name]
    ctrl = cls(cls.Settings(), PlantParams(), 1e-3)
    meas, ref, _ = _state_on_sliding_surface(0.5, np.array([1e-3, 0.0, -1e-3]))
    tau = ctrl.step(0.5, meas, ref)
    assert tau.shape == (6,) and np.all(np.isfinite(tau))
    d = ctrl.diagnostics()
    assert d.shape == (sum(cls.signals.values()),)
    if name == "nn_ftsmc":
        first = d.copy()
        off_surface = Measurement(meas.z, meas.dz + 1e-3, meas.q, meas.dq)
        ctrl.step(0.501, off_surface, ref)
        assert ctrl.diagnostics()[18] > 0.0 and ctrl.diagnostics()[19] > 0.0, "weights adapt when s != 0"
        ctrl.reset()
        assert_allclose(ctrl.step(0.5, meas, ref), tau, rtol=1e-15, err_msg="reset restores the initial weights")
        assert_allclose(ctrl.diagnostics()[:18], first[:18], rtol=1e-15, err_msg="same diagnostics after reset")
