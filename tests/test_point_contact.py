"""The point-contact grasp (the authors' plant) against the equations of the authors' model note, written
out here independently in numpy (matrices, ``np.linalg.pinv``, ``np.linalg.lstsq``) from the authors'
MATLAB files; and the plant, config and controllers that use it.

The tolerances follow from conditioning: E^+ and the least squares lose digits in proportion to cond(E)
and cond(Hp) (their printed E is nearly singular), so each comparison allows 1e-14 relative times the
condition number involved, far below any modelling difference (a dropped or kept Ydot term changes
the results at 1e-3 relative).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dualarm.config import ConfigError, load_experiment, validate
from dualarm.controllers import FTSMC, Measurement, Reference
from dualarm.controllers.ftsmc import FTSMCSettings, reference_velocity
from dualarm_plant import (InitialState, IntegratorSettings, PlanarArms, Plant, PlantConfig, PlantParams, PlantState,
                           PointContactChain, SingularPoseError, flat)

#: The authors' Simulink integrator's joint angles at t = 0 (hands on the object's sides at (0.5429, 1.3999)).
Q_SLX = (3 * math.pi / 4, 19 * math.pi / 12, 5 * math.pi / 3, math.pi / 4, 5 * math.pi / 12, math.pi / 3)
#: Their geometry (parasyst3.m): arm 2's base at 1.0858 m, L = b = 0.5 m, I = M L^3 b / 12, g = 9.8.
AUTHORS = dict(bases=((0.0, 0.0), (1.0858, 0.0)), object_size=(0.5, 0.5), object_inertia=0.5 ** 3 * 0.5 / 12,
               gravity=9.8, grasp="point_contact")
VARIANTS = [("corrected", "corrected"), ("printed", "printed"), ("corrected", "printed")]


def _params(E: str, Y2: str, **changes) -> PlantParams:
    return PlantParams(**{**AUTHORS, "point_contact_E": E, "point_contact_Y2": Y2, **changes})


def _note(params: PlantParams, z, dz, q, keep_dY: bool) -> dict[str, np.ndarray]:
    """The note's composite model at (z, dz, q), from the authors' files, in matrices."""
    x, y, th = z
    c, s = math.cos(th), math.sin(th)
    n, t = np.array([c, s]), np.array([s, -c])
    arms = PlanarArms(params)
    q2 = np.reshape(q, (2, 3))
    tips = arms.forward_kinematics(q2)[:, :2]
    J = arms.jacobian(q2)[:, :2, :]                                           # position Jacobians (2, 2, 3)
    L = params.object_size[0]
    Y = [(x - tips[0, 0]) * s - (y - tips[0, 1]) * c,
         (x - tips[1, 0]) * s - (y - tips[1, 1]) * (s if params.point_contact_Y2 == "printed" else c)]
    A = np.zeros((6, 3))
    for i in range(2):
        JB = n @ J[i]
        A[3 * i:3 * i + 3] = np.outer(JB / (JB @ JB), [c, s, -Y[i]])
    dq = (A @ dz).reshape(2, 3)
    Jdot = arms.jacobian_dot(q2, dq)[:, :2, :]
    Adot = np.zeros((6, 3))
    for i, half in ((0, L / 2), (1, -L / 2)):
        JB = n @ J[i]
        B = JB / (JB @ JB)
        dY = (np.array([s, -c, half]) @ dz - np.array([s, -c]) @ (J[i] @ dq[i])) if keep_dY else 0.0
        dJB = np.array([-s, c]) * dz[2] @ J[i] + n @ Jdot[i]
        da = np.array([-s * dz[2], c * dz[2], -dY])
        Adot[3 * i:3 * i + 3] = np.outer(B, da - dJB @ A[3 * i:3 * i + 3])
    BT = np.zeros((6, 4))
    BT[0:3, 0], BT[0:3, 1] = J[0].T @ n, J[0].T @ t
    BT[3:6, 2], BT[3:6, 3] = -(J[1].T @ n), J[1].T @ t
    sign = 1.0 if params.point_contact_E == "printed" else -1.0
    E = np.array([[c, s, -c, s], [s, -c, -s, -c], [-Y[0], L / 2, Y[1], sign * L / 2]])
    E_pinv = np.linalg.pinv(E)
    M0 = np.diag([params.object_mass, params.object_mass, params.object_inertia])
    G0 = np.array([0.0, params.object_mass * params.gravity, 0.0])
    Hh, Cc, Gg = arms.dynamics(q2, dq)
    H, C = np.zeros((6, 6)), np.zeros((6, 6))
    H[:3, :3], H[3:, 3:], C[:3, :3], C[3:, 3:] = Hh[0], Hh[1], Cc[0], Cc[1]
    return {"A": A, "Adot": Adot, "BT": BT, "E": E, "E_pinv": E_pinv, "Hp": H @ A + BT @ E_pinv @ M0,
            "Cp": C @ A + H @ Adot, "Gp": Gg.reshape(6) + BT @ E_pinv @ G0, "M0": M0, "G0": G0}


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (np.array([0.56, 1.41, 0.05]) + rng.normal(scale=[0.03, 0.03, 0.1]), rng.normal(size=3),
               np.array(Q_SLX) + rng.normal(scale=0.15, size=6), rng)


def _close(got, want, rtol: float, what: str) -> None:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    scale = max(float(np.max(np.abs(want))), 1e-300)
    assert float(np.max(np.abs(got - want))) <= rtol * scale, (what, float(np.max(np.abs(got - want))) / scale)


@pytest.mark.parametrize("E, Y2", VARIANTS)
def test_model_follows_the_notes_equations(E, Y2):
    params = _params(E, Y2)
    chain = PointContactChain(params)
    for z, dz, q, rng in _states(40, seed=3):
        state = chain.terms(z, dz, q)
        plant_note, ctrl_note = _note(params, z, dz, q, keep_dY=False), _note(params, z, dz, q, keep_dY=True)
        tol = 1e-14 * np.linalg.cond(ctrl_note["E"]) ** 2
        for keep, note in ((False, plant_note), (True, ctrl_note)):
            mats = chain.matrices(state, keep_dY=keep)
            for name in ("A", "Adot", "BT", "E", "E_pinv", "Hp", "Cp", "Gp"):
                _close(mats[name], note[name], max(tol, 1e-13), f"{name} (keep_dY={keep}) at z = {z}")
        y, w = rng.normal(size=3), rng.normal(size=3)
        _close(chain.joint_rates(state, y).ravel(), ctrl_note["A"] @ y, 1e-14, "A y")
        # the controllers' products: Hp zddot_r + Cp zdot_r + Gp with Ydot kept (their controller)
        fn = ctrl_note["Hp"] @ w + ctrl_note["Cp"] @ y + ctrl_note["Gp"]
        got = chain.reference_torques(state, y, w) + chain.contact_torques(state, ctrl_note["M0"] @ w + ctrl_note["G0"])
        _close(got.ravel(), fn, max(tol, 1e-13), "Hp zddot_r + Cp zdot_r + Gp")
        # the plant: least squares with Ydot dropped (Cp_system_ref.m)
        tau = rng.normal(scale=20.0, size=6)
        Hp = plant_note["Hp"]
        want = np.linalg.lstsq(Hp, tau - plant_note["Cp"] @ dz - plant_note["Gp"], rcond=None)[0]
        _close(chain.zddot(state, tau.tolist()), want, max(1e-14 * np.linalg.cond(Hp) ** 2, 1e-12), "zddot")
        # contact forces f_c = E^+ (M0 zddot + G0) (F_force.m) as wrenches on the object, no moment
        f = plant_note["E_pinv"] @ (plant_note["M0"] @ want + plant_note["G0"])
        n, t = np.array([math.cos(z[2]), math.sin(z[2])]), np.array([math.sin(z[2]), -math.cos(z[2])])
        F = np.r_[f[0] * n + f[1] * t, 0.0, -f[2] * n + f[3] * t, 0.0]
        _close(chain.wrench_floats(state, tuple(want)), F, max(tol, 1e-12), "F")


def test_the_plant_drops_ydot_and_the_controller_keeps_it():
    """The two Adot of the note differ by B_i Ydot_i in the third column: a check that could fail."""
    params = _params("corrected", "corrected")
    z, dz, q, _ = next(_states(1, seed=4))
    state = PointContactChain(params).terms(z, dz, q)
    plant, ctrl = (PointContactChain(params).matrices(state, keep_dY=k)["Adot"] for k in (False, True))
    assert np.allclose(plant[:, :2], ctrl[:, :2], rtol=0, atol=1e-15)
    assert np.max(np.abs(plant[:, 2] - ctrl[:, 2])) > 1e-3


def test_printed_E_is_singular_where_both_hands_have_one_tangential_offset():
    """E(3,4) = +L/2 puts row 3 in the span of rows 1-2 when Y_1 = Y_2; the corrected sign never does."""
    z, q = np.array([0.5429, 1.4, 0.0]), np.array(Q_SLX)
    for E, Y2 in (("printed", "corrected"), ("corrected", "corrected"), ("printed", "printed")):
        chain = PointContactChain(_params(E, Y2))
        if (E, Y2) == ("printed", "corrected"):       # both hands at one height, theta = 0: Y_1 = Y_2
            with pytest.raises(SingularPoseError, match="E E\\^T"):   # singular (but for round-off)
                chain.terms(z, np.zeros(3), q)
        else:                                          # Y2 printed: Y_2 = 0 at theta = 0, Y_1 = 3e-5 m
            state = chain.terms(z, np.zeros(3), q)
            assert np.linalg.cond(np.reshape(state.E, (3, 4))) < (1e6 if E == "printed" else 10.0)


def _plant_config(E: str = "printed", Y2: str = "printed", **initial) -> PlantConfig:
    return PlantConfig(params=_params(E, Y2).scaled(1.3),
                       initial=InitialState(**{"z": (0.562, 1.417, 0.0), "q": Q_SLX, **initial}),
                       integrator=IntegratorSettings(step=1e-3, max_condition=1e4))


def _holding_torque(plant: Plant) -> np.ndarray:
    """The plant's own gravity torque Gp and damping on the joint rates (keeps the open loop near rest)."""
    terms = plant._chain_state
    return plant.chain.matrices(terms)["Gp"] - 20.0 * np.array(plant.output_floats()[15:21])


def test_joint_angles_are_states_integrated_from_A_zdot():
    plant = Plant(_plant_config())
    assert plant.get_state().x.size == 12 and np.array_equal(plant.get_state().x[6:], Q_SLX)
    h, qs, dqs = 1e-3, [], []
    for _ in range(60):
        out = plant.output_floats()
        qs.append(out[9:15])
        dqs.append(out[15:21])
        plant.step(_holding_torque(plant) + 2.0, np.zeros(6), h)
    qs, dqs = np.array(qs), np.array(dqs)
    central = (qs[2:] - qs[:-2]) / (2 * h)                     # dq/dt, O(h^2)
    assert np.max(np.abs(dqs).max()) > 1e-2, "the torque should move the joints"
    assert np.max(np.abs(central - dqs[1:-1])) <= 1e-3 * np.max(np.abs(dqs))
    # the plant's outputs q, dq are its state and A zdot
    state = plant._chain_state
    np.testing.assert_array_equal(plant.outputs().q, plant.get_state().x[6:])
    np.testing.assert_allclose(plant.outputs().dq, plant.chain.joint_rates(state, plant.outputs().dz).ravel(),
                               rtol=0, atol=1e-15)


def test_state_round_trip_and_size():
    plant = Plant(_plant_config())
    for _ in range(5):
        plant.step(_holding_torque(plant), np.zeros(6), 1e-3)
    snapshot, before = plant.get_state(), plant.output_floats()
    plant.step(np.ones(6), np.zeros(6), 1e-3)
    plant.set_state(snapshot)
    assert plant.output_floats() == before
    with pytest.raises(ValueError, match="12 entries, got 6"):
        plant.set_state(PlantState(t=0.0, x=np.zeros(6), tau=np.zeros(6), tau_d=np.zeros(6)))


def test_initial_joint_angles_default_to_the_grasp_points():
    """initial.q None: the hands at their grasp points at z0 (rigid inverse kinematics), so Y_1 = Y_2 = 0."""
    config = PlantConfig(params=PlantParams(grasp="point_contact"))
    plant = Plant(config)
    rigid = Plant(PlantConfig())
    np.testing.assert_allclose(plant.outputs().q, rigid.outputs().q, rtol=0, atol=1e-15)
    assert [a.Y for a in plant._chain_state.arms] == pytest.approx([0.0, 0.0], abs=1e-12)
    # flat: the FMU's q0 parameters carry them, and unflatten gives them back
    values = flat.flatten(config)
    assert [values[f"q0[{k}]"] for k in range(1, 7)] == pytest.approx(rigid.outputs().q.tolist(), abs=1e-15)
    assert values["grasp"] == 1.0 and values["point_contact_E"] == -1.0 and values["point_contact_Y2"] == 0.0
    back = flat.unflatten(values)
    assert back.params == config.params and back.initial.q == pytest.approx(tuple(rigid.outputs().q))
    assert flat.unflatten(flat.flatten(PlantConfig())).initial.q is None, "the rigid grasp's q follows from z0"
    with pytest.raises(ValueError, match=r"grasp: expected 0 \(rigid\) or 1 \(point_contact\), got 2.0"):
        flat.unflatten({"grasp": 2.0})


# ---------------------------------------------------------------------------- config and controllers
def _raw(**plant) -> dict:
    return {"name": "pc", "plant": {"grasp": "point_contact", **plant},
            "controllers": [{"name": "ftsmc", "type": "ftsmc", "K2": [0] * 6, "K3": [0] * 3}],
            "timing": {"duration": 0.01}}


def test_config_takes_the_grasp_and_refuses_what_the_plant_cannot_start_from():
    config = validate(_raw(), "f.yaml")
    assert config.plant_config().params.point_contact and config.nominal_params().point_contact
    with pytest.raises(ConfigError) as info:
        validate(_raw(grasp="welded"), "f.yaml")
    assert any("plant.grasp" in e and "welded" in e for e in info.value.errors), info.value.errors
    with pytest.raises(ConfigError) as info:
        validate(_raw(initial={"q": [0.0] * 5}), "f.yaml")
    assert any("plant.initial.q" in e and "6" in e for e in info.value.errors), info.value.errors
    # printed E at the default start: the hands at their grasp points have Y_1 = Y_2 = 0, E singular
    with pytest.raises(ConfigError) as info:
        validate(_raw(point_contact_E="printed"), "f.yaml")
    assert any("plant.initial: expected a state the point-contact plant can start from" in e and "E E^T" in e
               for e in info.value.errors), info.value.errors


def test_ftsmc_on_the_point_contact_model_is_the_authors_composite_law():
    """With K2 = K3 = 0: tau = Hp zddot_r + Cp zdot_r + Gp - K1 A s_0 on the nominal point-contact model."""
    params = _params("printed", "printed")
    z, dz, q, rng = next(_states(1, seed=5))
    settings = FTSMCSettings(K2=(0.0,) * 6, K3=(0.0,) * 3)
    controller = FTSMC(settings, params, 1e-3)
    ref = Reference(z + rng.normal(scale=0.01, size=3), rng.normal(size=3), rng.normal(size=3))
    tau = controller.step(0.0, Measurement(z, dz, q, np.zeros(6)), ref)
    note = _note(params, z, dz, q, keep_dY=True)
    e, de = ref.z_d - z, ref.dz_d - dz
    dz_r, ddz_r = reference_velocity(e, de, ref.dz_d, ref.ddz_d, np.array(settings.gamma), np.array(settings.beta),
                                     settings.exponent)
    want = note["Hp"] @ ddz_r + note["Cp"] @ dz_r + note["Gp"] - 100.0 * note["A"] @ (dz - dz_r)
    _close(tau, want, 1e-14 * np.linalg.cond(note["E"]) ** 2, "FTSMC torque")


def test_authors_reference_acceleration_is_their_code():
    """DAR_SMC_controller_noAdap.m: dd_Xd + lamda*de + beta*alpha_s*(abs(e).*(alpha_s-1))."""
    e, de = np.array([0.02, -0.01, 0.003]), np.array([0.1, 0.2, -0.3])
    gamma, beta, a = np.array([300.0, 600.0, 900.0]), np.array([100.0, 100.0, 150.0]), 2.0
    _, exact = reference_velocity(e, de, 0.0, 0.0, gamma, beta, a)
    _, authors = reference_velocity(e, de, 0.0, 0.0, gamma, beta, a, authors=True)
    np.testing.assert_allclose(authors, gamma * de + beta * a * (np.abs(e) * (a - 1)), rtol=1e-15)
    np.testing.assert_allclose(exact, gamma * de + beta * a * np.abs(e) ** (a - 1) * de, rtol=1e-15)


def test_paper_conditions_ablation_is_the_authors_model_experiment():
    """paper_conditions' authors_plant ablation runs the plant, disturbance and FTSMC of paper_authors_model."""
    from dualarm.experiment import ablation_configs
    conditions = load_experiment("experiments/paper_conditions.yaml")
    variant = dict(zip((a.name for a in conditions.ablations), ablation_configs(conditions)))["authors_plant"]
    authors = load_experiment("experiments/paper_authors_model.yaml")
    assert variant.plant_config() == authors.plant_config()
    assert variant.disturbance == authors.disturbance and variant.trajectory == authors.trajectory
    assert variant.timing == authors.timing
    ftsmc = {c.name: c for c in variant.controllers}["ftsmc"].settings
    want = {c.name: c for c in authors.controllers}["ftsmc"].settings
    assert ftsmc.model_dump(exclude={"boundary_layer", "boundary_layer_0"}) == \
        want.model_dump(exclude={"boundary_layer", "boundary_layer_0"}), "the layers do not act with K2 = K3 = 0"
