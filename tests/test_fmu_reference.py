"""The FMU follows an independent closed-chain model (MuJoCo + KKT, tests/mujoco_reference.py) over 1 s.

Inputs are held over each 10 ms communication step in both models; the FMU integrates with its
default RK4 at 1 ms, the reference with DOP853 at 1e-12. Issue 2 asks for 1e-6 m over 1 s.
Measured here: at most 6e-12 m and 1e-11 rad, which is the RK4 error at 1 ms (fmu/README.md);
the tests assert 1e-9 (m for x, y; rad for theta and q), 100 times that, so they catch any
difference in the physics long before the issue's bound would.
"""

from __future__ import annotations

import numpy as np
import pytest
from dualarm_plant import PlantConfig
from mujoco_reference import simulate_reference

from dualarm.fmi import PlantFMU

T_GRID = np.arange(101) * 0.01  # s: 1 s, 10 ms communication steps


def _authors_disturbance(t: float) -> np.ndarray:
    """The authors' Fig. 2 disturbance per arm, joints 1..3, N m (docs/math.md)."""
    d1 = 2 * np.cos(5 * t) - np.sin(8.1 * t) - np.sin(2.5 * t) * np.cos(3.5 * t) - np.sin(10.5 * t + 3)
    d2 = np.cos(8 * t) ** 2 + np.sin(4.5 * t - 2) + 3 * np.sin(7 * t) * np.cos(2 * t) * np.sin(t) - np.cos(6.5 * t)
    d3 = 0.2 * (np.sin(4 * t) - np.cos(3.2 * t) + np.sin(7 * t + 5))
    return 0.3 * np.array([d1, d2, d3, d1, d2, d3])


def _profiles(hold: np.ndarray):
    rng = np.random.default_rng(20261213)
    amplitude, frequency, phase = rng.uniform(0.2, 1.0, 6), rng.uniform(0.5, 3.0, 6), rng.uniform(0, 2 * np.pi, 6)
    steps = rng.uniform(-0.8, 0.8, (len(T_GRID), 6))
    return {
        "sinusoids": (lambda t: hold + amplitude * np.sin(2 * np.pi * frequency * t + phase),
                      lambda t: 0.2 * np.cos(2 * np.pi * 2.0 * t + phase)),
        "authors_disturbance": (lambda t: hold, _authors_disturbance),
        "random_steps": (lambda t: hold + steps[int(round(t / 0.01))], lambda t: np.zeros(6)),
    }


@pytest.mark.parametrize("profile", ["sinusoids", "authors_disturbance", "random_steps"])
def test_fmu_follows_the_mujoco_closed_chain(fmu_path, holding_torque, profile):
    tau_fn, tau_d_fn = _profiles(holding_torque)[profile]
    config = PlantConfig()
    ref = simulate_reference(tau_fn, tau_d_fn, T_GRID, np.array(config.initial.z), np.array(config.initial.dz))
    z, q = [], []
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        out = fmu.read()
        z.append(out[PlantFMU.OUTPUTS["z"]])
        q.append(out[PlantFMU.OUTPUTS["q"]])
        for t0, t1 in zip(T_GRID[:-1], T_GRID[1:]):
            fmu.step(t0, t1 - t0, tau_fn(t0), tau_d_fn(t0))
            out = fmu.read()
            z.append(out[PlantFMU.OUTPUTS["z"]])
            q.append(out[PlantFMU.OUTPUTS["q"]])
    z, q = np.array(z), np.array(q)
    assert np.ptp(ref.z[:, :2], axis=0).max() > 5e-3, "the profile should move the object"
    assert ref.max_residual < 1e-9, "the reference keeps its grasp constraints"
    np.testing.assert_allclose(z, ref.z, rtol=0, atol=1e-9, err_msg=f"{profile}: FMU z vs MuJoCo reference")
    np.testing.assert_allclose(q, ref.q, rtol=0, atol=1e-9, err_msg=f"{profile}: FMU q vs MuJoCo reference")
