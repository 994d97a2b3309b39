"""The C plant (``dualarm_fmu/native``) against the numpy plant it mirrors, at round-off.

The C keeps the Python's order of operations and is compiled without fused multiply-adds, so the
two agree far below the bounds asserted here (1e-12 relative at a state, 1e-10 over a 1 s
trajectory, the issue's bounds): on x86-64 they are bit-identical. The bounds leave room for a
libm or compiler that rounds a transcendental function differently by an ulp, which a chaotic
open-loop trajectory can grow by a few orders of magnitude over 1000 steps.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from dualarm_plant import (ClosedChain, InitialState, IntegratorSettings, Plant, PlantConfig, PlantParams, PlantState,
                           PointContactChain, SingularPoseError, UnreachablePoseError, flat)

from dualarm_fmu.native_build import NATIVE_DIR, find_compiler

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")

STATES = 200


@pytest.fixture(scope="module")
def native():
    from dualarm import native_model
    return native_model


def _random_states(rng: np.random.Generator, n: int):
    z0 = np.array(PlantConfig().initial.z)
    for _ in range(n):
        yield z0 + rng.uniform([-0.1, -0.1, -0.3], [0.5, 0.4, 0.4]), rng.uniform(-2.0, 2.0, 3), rng.uniform(-30, 30, 6)


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))


def test_parameter_offsets_match_the_flat_table():
    header = (NATIVE_DIR / "dualarm_model.h").read_text()
    offsets = {m[0]: int(m[1]) for m in re.findall(r"DA_(P_\w+|N_PARAMETERS) = (\d+)", header)}
    k = 0
    for f in flat.FIELDS:
        assert offsets["P_" + f.stem.upper()] == k, f.stem
        k += len(f.scalars())
    assert offsets["N_PARAMETERS"] == k == len(flat.PARAMETERS)


def test_chain_terms_match_numpy_at_random_states(native):
    params = PlantParams()
    chain, c_chain = ClosedChain(params), native.NativeChain(params)
    rng = np.random.default_rng(1)
    checked = 0
    for z, dz, tau_net in _random_states(rng, STATES):
        try:
            state = chain.evaluate(*z.tolist(), *dz.tolist())
        except (UnreachablePoseError, SingularPoseError):
            with pytest.raises((UnreachablePoseError, SingularPoseError)):
                c_chain.terms(z, dz)
            continue
        c_state = c_chain.terms(z, dz)
        zddot = chain.zddot(state, tau_net.tolist())
        c_zddot = c_chain.zddot(c_state, tau_net)
        assert _rel(zddot, c_zddot) <= 1e-12, ("zddot", z, dz)
        F = chain.wrench_floats(state, zddot, tau_net.tolist())
        assert _rel(F, c_chain.wrenches(c_state, c_zddot, tau_net)) <= 1e-12, ("F", z, dz)
        assert _rel(chain.condition(state), c_chain.condition(c_state)) <= 1e-12
        terms = chain.terms(z, dz)
        y, w = rng.normal(size=3), rng.normal(size=3)
        assert _rel(terms.q, [[t.q1, t.q2, t.q3] for t in state.arms]) == 0.0
        assert _rel(chain.joint_rates(terms, y), c_chain.joint_rates(c_state, y)) <= 1e-12
        assert _rel(chain.reference_torques(terms, y, w), c_chain.reference_torques(c_state, y, w)) <= 1e-12
        assert _rel(chain.contact_torques(terms, w), c_chain.contact_torques(c_state, w)) <= 1e-12
        checked += 1
    assert checked >= 150, f"only {checked} of {STATES} random states were reachable"


def test_plant_outputs_match_numpy_at_random_states(native):
    """q, dq, zddot, F through the whole output path, with the state and torques set directly."""
    rng = np.random.default_rng(2)
    plant, c_plant = Plant(PlantConfig()), native.NativePlant(PlantConfig())
    checked = 0
    for z, dz, tau in _random_states(rng, STATES):
        try:
            plant.set_state(PlantState(t=0.5, x=np.r_[z, dz], tau=tau, tau_d=np.zeros(6)))
        except (UnreachablePoseError, SingularPoseError):
            continue
        c_plant.set_state(PlantState(t=0.5, x=np.r_[z, dz], tau=tau, tau_d=np.zeros(6)))
        restored = c_plant.get_state()
        assert restored.t == 0.5 and np.array_equal(restored.x, np.r_[z, dz]) and np.array_equal(restored.tau, tau)
        expected, got = np.array(plant.output_floats()), c_plant.outputs()
        for name, part in (("ddz", slice(6, 9)), ("q", slice(9, 15)), ("dq", slice(15, 21)), ("F", slice(21, 27))):
            assert _rel(expected[part], got[part]) <= 1e-12, (name, z, dz)
        checked += 1
    assert checked >= 150


@pytest.mark.parametrize("h", [1e-3, 8e-4, 2.5e-3])
def test_trajectory_over_one_second_matches_numpy(native, holding_torque, h):
    plant, c_plant = Plant(PlantConfig()), native.NativePlant(PlantConfig())
    steps = round(1.0 / h)
    worst = 0.0
    for k in range(steps):
        tau = holding_torque + 0.4 * np.sin(7.0 * k * h + np.arange(6))
        tau_d = 0.2 * np.cos(3.0 * k * h + np.arange(6))
        plant.step(tau, tau_d, h)
        c_plant.step(tau, tau_d, h)
        a, b = np.array(plant.output_floats()), c_plant.outputs()
        worst = max(worst, float(np.max(np.abs(a - b) / (1.0 + np.abs(a)))))
    assert worst <= 1e-10, f"C vs numpy over 1 s at h = {h}: {worst:.3g}"
    assert abs(c_plant.outputs()[0] - PlantConfig().initial.z[0]) > 1e-3, "the profile should move the object"


def test_errors_are_the_plant_packages(native, holding_torque):
    c_plant = native.NativePlant(PlantConfig())
    before = c_plant.outputs()
    with pytest.raises(ValueError, match="positive finite"):
        c_plant.step(holding_torque, np.zeros(6), 0.0)
    from dualarm_plant import NonFiniteError
    with pytest.raises(NonFiniteError, match="non-finite input"):
        c_plant.step(np.r_[np.nan, holding_torque[1:]], np.zeros(6), 1e-3)
    with pytest.raises(UnreachablePoseError, match="out of reach"):
        c_plant.set_state(PlantState(t=0.0, x=np.array([3.0, 3.0, 0.0, 0, 0, 0]), tau=np.zeros(6), tau_d=np.zeros(6)))
    np.testing.assert_array_equal(c_plant.outputs(), before, err_msg="a refused step or set keeps the state")
    with pytest.raises(ValueError, match="expected a positive number"):
        native.NativePlant(flat.unflatten({}).__class__(params=PlantParams(object_mass=-1.0)))


def test_parameter_rules_are_flats(native):
    """The C's range check of every parameter accepts exactly what flat.unflatten accepts."""
    import ctypes
    rule = native.library().da_parameter_rule
    rule.argtypes, rule.restype = [ctypes.c_int, ctypes.c_double], ctypes.c_char_p
    index = 0
    for f in flat.FIELDS:
        for _ in f.scalars():
            for value in (-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, float("nan"), float("inf")):
                c_says = rule(index, value)
                python_says = flat._check(f.check, value, f.codes)
                assert (c_says is None) == (python_says == ""), (f.stem, value, c_says, python_says)
                if c_says is not None:
                    assert c_says.decode() == python_says
            index += 1


def test_the_two_fmu_backends_agree_over_one_second(fmu_path, python_fmu_path, holding_torque):
    from dualarm.fmi import PlantFMU
    h = 1e-3
    with PlantFMU(fmu_path) as native_fmu, PlantFMU(python_fmu_path) as python_fmu:
        for fmu in (native_fmu, python_fmu):
            fmu.initialize({"gravity": 9.5})
        worst = 0.0
        for k in range(round(1.0 / h)):
            tau = holding_torque + 0.4 * np.sin(7.0 * k * h + np.arange(6))
            tau_d = 0.2 * np.cos(3.0 * k * h + np.arange(6))
            for fmu in (native_fmu, python_fmu):
                fmu.step(k * h, h, tau, tau_d)
            a, b = python_fmu.read(), native_fmu.read()
            worst = max(worst, float(np.max(np.abs(a - b) / (1.0 + np.abs(a)))))
    assert worst <= 1e-12, f"native vs python FMU over 1 s: {worst:.3g}"


# ---------------------------------------------------------------------------- the point-contact grasp
Q_SLX = (2.356194490192345, 4.974188368183839, 5.235987755982989, 0.7853981633974483, 1.3089969389957472,
         1.0471975511965976)


def _contact_params(reading: str) -> PlantParams:
    return PlantParams(grasp="point_contact", point_contact_E=reading, point_contact_Y2=reading,
                       bases=((0.0, 0.0), (1.0858, 0.0)), object_size=(0.5, 0.5), object_inertia=0.0052,
                       gravity=9.8).scaled(1.1)


@pytest.mark.parametrize("reading", ["printed", "corrected"])
def test_point_contact_terms_match_numpy_at_random_states(native, reading):
    params = _contact_params(reading)
    chain, c_chain = PointContactChain(params), native.NativeChain(params)
    rng = np.random.default_rng(7)
    for _ in range(STATES):
        z = np.array([0.56, 1.41, 0.05]) + rng.normal(scale=[0.03, 0.03, 0.1])
        dz, q = rng.normal(size=3), np.array(Q_SLX) + rng.normal(scale=0.15, size=6)
        tau, y, w = rng.normal(scale=20.0, size=6), rng.normal(size=3), rng.normal(size=3)
        state, c_state = chain.terms(z, dz, q), c_chain.terms(z, dz, q)
        zddot = chain.zddot(state, tau.tolist())
        assert _rel(zddot, c_chain.zddot(c_state, tau)) <= 1e-12, ("zddot", z)
        assert _rel(chain.wrench_floats(state, zddot), c_chain.wrenches(c_state, zddot, tau)) <= 1e-12
        assert _rel(chain.condition(state), c_chain.condition(c_state)) <= 1e-12
        for name, args in (("joint_rates", (y,)), ("reference_torques", (y, w)), ("contact_torques", (w,))):
            assert _rel(getattr(chain, name)(state, *args), getattr(c_chain, name)(c_state, *args)) <= 1e-12, name
    with pytest.raises(ValueError, match="needs the joint angles"):
        c_chain.terms(z, dz)


@pytest.mark.parametrize("reading", ["printed", "corrected"])
def test_point_contact_trajectory_over_one_second_matches_numpy(native, reading):
    """The authors' plant (nearly singular E when printed) under its own gravity torque, damping and
    sinusoids: C and numpy step [z, dz, q] alike."""
    config = PlantConfig(params=_contact_params(reading), initial=InitialState(z=(0.562, 1.417, 0.0), q=Q_SLX),
                         integrator=IntegratorSettings(step=5e-4, max_condition=1e4))
    plant, c_plant = Plant(config), native.NativePlant(config)
    assert c_plant.state_size == 12 and np.array_equal(c_plant.get_state().x, plant.get_state().x)
    h, worst = 1e-3, 0.0
    for k in range(round(1.0 / h)):
        hold = plant.chain.matrices(plant._chain_state)["Gp"] - 20.0 * np.array(plant.output_floats()[15:21])
        tau = hold + 0.5 * np.sin(7.0 * k * h + np.arange(6))
        plant.step(tau, np.zeros(6), h)
        c_plant.step(tau, np.zeros(6), h)
        a, b = np.array(plant.output_floats()), c_plant.outputs()
        worst = max(worst, float(np.max(np.abs(a - b) / (1.0 + np.abs(a)))))
    assert worst <= 1e-10, f"C vs numpy point contact over 1 s: {worst:.3g}"
    assert np.max(np.abs(c_plant.get_state().x[6:] - Q_SLX)) > 1e-2, "the joint angles should move"
