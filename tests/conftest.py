"""Shared fixtures: the plant FMU, built once per test session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from dualarm_plant import ClosedChain, PlantConfig

from dualarm.fmu_build import build_fmu


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The DualArmPlant FMU built from the current sources into a session temp dir."""
    return build_fmu(tmp_path_factory.mktemp("fmu") / "DualArmPlant.fmu")


@pytest.fixture(scope="session")
def holding_torque() -> np.ndarray:
    """Joint torques (6,), N m, that hold the default plant at rest at its start pose (A^T (tau - G) = g_z)."""
    config = PlantConfig()
    chain = ClosedChain(config.params)
    terms = chain.terms(np.array(config.initial.z), np.zeros(3))
    A = terms.A.reshape(6, 3)
    return terms.G.reshape(6) + A @ np.linalg.solve(A.T @ A, chain.body.g_z)
