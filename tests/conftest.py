"""Shared fixtures: the plant FMU, built once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from dualarm.fmu_build import build_fmu


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The DualArmPlant FMU built from the current sources into a session temp dir."""
    return build_fmu(tmp_path_factory.mktemp("fmu") / "DualArmPlant.fmu")
