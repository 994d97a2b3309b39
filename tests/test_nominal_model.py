"""The controllers' nominal model on the C kernel against the Python ClosedChain it replaces.

The C mirrors the Python float code operation by operation (compiled without fused multiply-adds), and
both call the same libm, so products and closed-loop torques agree bit for bit here; the assertions
allow round-off (1e-12 relative for one product; 1e-9 relative for the torques of a 1 s closed loop,
where round-off would be amplified by the feedback and, for NN-FTSMC, accumulated in the weights).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualarm.benchmarks.controllers import closed_loop
from dualarm.controllers import CONTROLLERS, nominal_model
from dualarm.controllers.nominal_model import nominal_chain
from dualarm.native_model import NativeChain
from dualarm_fmu.native_build import NativeBuildError, find_compiler
from dualarm_plant import ClosedChain, PlantParams, UnreachablePoseError

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler for the kernel")

PARAMS = PlantParams().scaled(1.1)        # not the defaults: every constant goes through the kernel's init


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        z = np.array([rng.uniform(0.5, 1.25), rng.uniform(1.35, 1.95), rng.uniform(-0.1, 0.4)])
        yield z, rng.uniform(-1.0, 1.0, 3), rng.uniform(-1.0, 1.0, 3), rng.uniform(-20.0, 20.0, 3)


def test_nominal_chain_is_the_kernel_when_a_compiler_exists():
    chain = nominal_chain(PARAMS)
    assert isinstance(chain, NativeChain)
    assert chain.body.m_o == ClosedChain(PARAMS).body.m_o


def test_kernel_products_equal_the_python_chain():
    kernel, python = NativeChain(PARAMS), ClosedChain(PARAMS)
    for z, dz, y, w in _states(200, seed=11):
        tk, tp = kernel.terms(z, dz), python.terms(z, dz)
        for name, args in (("joint_rates", (y,)), ("reference_torques", (y, w)), ("contact_torques", (w,))):
            got, want = getattr(kernel, name)(tk, *args), getattr(python, name)(tp, *args)
            assert got.shape == (2, 3)
            assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max(), err_msg=f"{name} at z = {z}")


def test_kernel_terms_are_independent_and_results_are_fresh_arrays():
    kernel = NativeChain(PARAMS)
    (z1, dz1, y, _), (z2, dz2, _, _) = _states(2, seed=12)
    t1 = kernel.terms(z1, dz1)
    before = kernel.joint_rates(t1, y)
    kernel.terms(z2, dz2)                                   # a later state does not touch an earlier one
    again = kernel.joint_rates(t1, y)
    assert_allclose(again, before, rtol=0, atol=0)
    again += 1.0                                           # the caller owns the result
    assert_allclose(kernel.joint_rates(t1, y), before, rtol=0, atol=0)


def test_kernel_raises_the_plant_error_for_an_unreachable_pose():
    """The loop stops a controller on an ArithmeticError; the kernel raises the plant's error class."""
    with pytest.raises(UnreachablePoseError, match="arm 1: hand pose .* out of reach"):
        NativeChain(PlantParams()).terms(np.array([10.0, 10.0, 0.0]), np.zeros(3))
    assert issubclass(UnreachablePoseError, ArithmeticError)


def test_kernel_rejects_a_bad_parameter():
    with pytest.raises(ValueError, match="expected a positive number"):
        NativeChain(PlantParams(object_mass=-1.0))


def test_without_a_compiler_the_controllers_fall_back_to_the_python_chain(monkeypatch):
    nominal_model.native_available.cache_clear()
    monkeypatch.setattr(nominal_model, "library", _no_library)
    try:
        with pytest.warns(RuntimeWarning, match="Python nominal model"):
            chain = nominal_chain(PARAMS)
        assert isinstance(chain, ClosedChain)
        with warnings.catch_warnings():
            warnings.simplefilter("error")                 # warned once, not per controller
            assert isinstance(CONTROLLERS["ftsmc"](CONTROLLERS["ftsmc"].Settings(), PARAMS, 1e-3).chain, ClosedChain)
    finally:
        nominal_model.native_available.cache_clear()


def _no_library():
    raise NativeBuildError("no C compiler: 'no-such-compiler-dualarm' is not on PATH. Install one")


class _PythonModel:
    """A controller type's subclass whose nominal model is the Python ClosedChain."""

    @staticmethod
    def of(cls):
        class OnPython(cls):
            def __init__(self, settings, nominal, period):
                super().__init__(settings, nominal, period)
                self.chain = ClosedChain(nominal)
                if hasattr(self, "law"):
                    self.law = None                        # FTSMC's law in Python too, on the Python chain
        OnPython.__name__ = cls.__name__ + "OnPython"
        return OnPython


@pytest.mark.parametrize("name", ["ftsmc", "nn_ftsmc", "computed_torque"])
def test_closed_loop_torques_on_the_kernel_equal_those_on_the_python_chain(name, monkeypatch):
    """1 s of the paper loop (1.3x plant, authors' disturbance) with each nominal model: same torques."""
    kernel_run = closed_loop(name, duration=1.0)
    monkeypatch.setitem(CONTROLLERS, name + "_on_python", _PythonModel.of(CONTROLLERS[name]))
    python_run = closed_loop(name + "_on_python", duration=1.0)
    assert kernel_run.status == python_run.status == "ok"
    scale = np.abs(python_run.tau).max()
    assert_allclose(kernel_run.tau, python_run.tau, rtol=0, atol=1e-9 * scale)
    assert_allclose(kernel_run.e, python_run.e, rtol=0, atol=1e-9 * np.abs(python_run.e).max())
