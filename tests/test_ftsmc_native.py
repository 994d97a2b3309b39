"""The FTSMC law in C (``dualarm/controllers/native/ftsmc_law.c``) against the Python law on the same C nominal
model, for every controller built on FTSMC, both grasps and both reference accelerations.

Bit for bit (atol 0): both evaluate the same C model products and do the same IEEE operations in the same order
(``pow`` from the same libm, no fused multiply-add under -ffp-contract=off); any real difference (a gain, a sign,
an order of summation) changes the torques in their last bits at least.
"""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from dualarm.controllers import CONTROLLERS, Measurement, Reference
from dualarm.controllers.ftsmc_native import FTSMCLaw
from dualarm.trajectory import QuinticPath
from dualarm_fmu.native_build import find_compiler
from dualarm_plant import ClosedChain, PlantParams, PointContactChain
from dualarm_plant.errors import UnreachablePoseError

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler: the law runs in Python")

CASES = {"ftsmc": ("ftsmc", {}, "rigid"),
         "ftsmc, authors' reference acceleration, exponent 2": ("ftsmc", {"reference_acceleration": "authors",
                                                                        "exponent": 2.0}, "rigid"),
         "ftsmc on the point contact": ("ftsmc", {}, "point_contact"),
         "nn_ftsmc": ("nn_ftsmc", {}, "rigid"),
         "nn_ftsmc on the point contact": ("nn_ftsmc", {}, "point_contact"),
         "nn_ftsmc_robust": ("nn_ftsmc_robust", {}, "rigid"),
         "ftsmc_integral, thin layers": ("ftsmc_integral", {"boundary_layer": 1e-4, "boundary_layer_0": 1e-4},
                                         "rigid")}


def _path(params: PlantParams, steps: int, h: float):
    """Measurements off the paper's path (noise growing past the boundary layers) and its references."""
    chain = PointContactChain(params) if params.point_contact else ClosedChain(params)
    t = np.arange(steps) * h
    z_d, dz_d, ddz_d = QuinticPath().evaluate(t)
    rng = np.random.default_rng(5)
    for k in range(steps):
        scale = 1e-5 if k < steps // 2 else 3e-3
        z, dz = z_d[k] + rng.normal(0.0, scale, 3), dz_d[k] + rng.normal(0.0, 30 * scale, 3)
        terms = chain.terms(z, dz) if not params.point_contact else None
        if terms is not None:
            q, dq = terms.q.reshape(6), terms.dq.reshape(6)
        else:     # the point contact's joint angles are states of their own: the rigid grasp's, a little off
            rigid = ClosedChain(PlantParams()).terms(z, dz)
            q, dq = rigid.q.reshape(6) + rng.normal(0.0, scale, 6), rigid.dq.reshape(6)
        yield float(t[k]), Measurement(z, dz, q, dq), Reference(z_d[k], dz_d[k], ddz_d[k])


@pytest.mark.parametrize("case", CASES)
def test_the_c_law_gives_the_python_law_bit_for_bit(case):
    kind, changes, grasp = CASES[case]
    cls = CONTROLLERS[kind]
    settings, params, h = cls.Settings(**changes), PlantParams(grasp=grasp), 0.8e-3
    fast, python = cls(settings, params, h), cls(settings, params, h)
    assert isinstance(fast.law, FTSMCLaw), "the C law is used"
    python.law = None
    fast.reset()
    python.reset()
    saturated = 0
    for t, meas, ref in _path(params, 300, h):
        assert_array_equal(fast.step(t, meas, ref), python.step(t, meas, ref), err_msg=f"torques at t = {t}")
        assert_array_equal(fast.diagnostics(), python.diagnostics(), err_msg=f"diagnostics at t = {t}")
        saturated += bool(np.any(np.abs(fast.diagnostics()[:6]) > settings.boundary_layer))
    assert saturated > 0, "some steps must be outside the boundary layer (sat clipped)"
    for a, b in zip(fast._sliding(meas, ref), python._sliding(meas, ref)):
        if isinstance(a, (list, np.ndarray)):
            assert_array_equal(a, b)


def test_the_c_law_raises_the_model_error_for_an_unreachable_pose():
    controller = CONTROLLERS["ftsmc"](CONTROLLERS["ftsmc"].Settings(), PlantParams(), 1e-3)
    far = Measurement(np.array([10.0, 10.0, 0.0]), np.zeros(3), np.zeros(6), np.zeros(6))
    with pytest.raises(UnreachablePoseError, match="out of reach"):
        controller.step(0.0, far, Reference(np.zeros(3), np.zeros(3), np.zeros(3)))


def test_a_nan_measurement_gives_nan_torques_as_the_python_law():
    """NaN stays NaN through sat (numpy's minimum and maximum keep it; the C's comparisons too)."""
    cls = CONTROLLERS["ftsmc"]
    fast, python = cls(cls.Settings(), PlantParams(), 1e-3), cls(cls.Settings(), PlantParams(), 1e-3)
    python.law = None
    _, meas, ref = next(_path(PlantParams(), 1, 1e-3))
    meas = Measurement(meas.z, np.array([np.nan, 0.0, 0.0]), meas.q, meas.dq)
    tau_fast, tau_python = fast.step(0.0, meas, ref), python.step(0.0, meas, ref)
    assert np.isnan(tau_python).any()
    assert_array_equal(tau_fast, tau_python)


def test_the_controllers_library_compiles_without_a_warning(tmp_path):
    """-Wall -Wextra (the library's CFLAGS) with -Werror: both kernels and the model sources they link."""
    from dualarm.controllers.native_library import SOURCES
    from dualarm_fmu.native_build import MODEL_SOURCES, NATIVE_DIR, compile_shared

    warnings = compile_shared([*SOURCES, *MODEL_SOURCES], tmp_path / "controllers.so", include_dirs=[NATIVE_DIR],
                              flags=["-Werror", "-pedantic"])
    assert warnings.strip() == ""
