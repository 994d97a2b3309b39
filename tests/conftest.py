"""Shared fixtures: the plant FMUs, built once per test session, and a private cache folder."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from dualarm_plant import ClosedChain, PlantConfig

# Every build and compiled library of this session goes to a fresh cache, never the user's.
os.environ["DUALARM_CACHE_DIR"] = tempfile.mkdtemp(prefix="dualarm_test_cache_")

from dualarm_fmu.build import build_fmu  # noqa: E402  (after the cache is set)


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The default (native) DualArmPlant FMU built from the current sources into a session temp dir."""
    return build_fmu(tmp_path_factory.mktemp("fmu") / "DualArmPlant.fmu", backend="native")


@pytest.fixture(scope="session")
def fmu3_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FMI 3.0 DualArmPlant FMU (native, this machine's binary) built once."""
    return build_fmu(tmp_path_factory.mktemp("fmu3") / "DualArmPlant-fmi3.fmu", fmi=3)


@pytest.fixture(scope="session")
def python_fmu_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The pythonfmu backend's FMU, built once."""
    return build_fmu(tmp_path_factory.mktemp("fmu_python") / "DualArmPlant.fmu", backend="python")


@pytest.fixture(scope="session", params=["native", "python"])
def any_fmu(request: pytest.FixtureRequest) -> tuple[str, Path]:
    """(backend, path) for each FMU backend: tests that hold for both run twice."""
    name = "fmu_path" if request.param == "native" else "python_fmu_path"
    return request.param, request.getfixturevalue(name)


@pytest.fixture()
def use_fmu(monkeypatch: pytest.MonkeyPatch, fmu_path: Path) -> Path:
    """``dualarm run`` uses the session's FMU instead of building its own."""
    monkeypatch.setattr("dualarm.experiment.build_fmu", lambda fmi=2: fmu_path)
    return fmu_path


@pytest.fixture(scope="session")
def holding_torque() -> np.ndarray:
    """Joint torques (6,), N m, that hold the default plant at rest at its start pose (A^T (tau - G) = g_z)."""
    config = PlantConfig()
    chain = ClosedChain(config.params)
    terms = chain.terms(np.array(config.initial.z), np.zeros(3))
    A = terms.A.reshape(6, 3)
    return terms.G.reshape(6) + A @ np.linalg.solve(A.T @ A, chain.body.g_z)


@pytest.fixture
def fake_fmu(tmp_path: Path) -> Path:
    """A file that stands for an FMU where the batch's fake sessions never open it (carried as bytes)."""
    path = tmp_path / "fake.fmu"
    path.write_bytes(b"not an fmu, carried as bytes " * 100)
    return path
