"""The plant FMU in FMI hosts other than PlantFMU: ecospy in process (both backends), ecos' ``proxyfmu``
process (native FMU: no Python there), fmpy's ``simulate_fmu`` (both), and the ``fmu-manipulation-toolbox``
checkers (both). libcosim has its own file (test_fmu_libcosim.py); the ecos command line (in an empty
environment) is in test_fmu_workspace_limit.py, with every host at the workspace limit.

Each simulating host is given the same inputs and communication points as a ``PlantFMU`` run of the same
FMU: same arithmetic in the same library, so the outputs must agree bit for bit (the ecos command line
only writes six decimals). ecospy's library links against libtbb.so.12, which the ``tbb`` wheel (test
extra) provides; the wheel's executables lack their execute bit, so the tests run copies.
"""

from __future__ import annotations

import ctypes
import logging
import os
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from dualarm_plant import flat
from fmpy import simulate_fmu

from dualarm.fmi import PlantFMU

H = 1e-3
STEPS = 200
INPUT_NAMES = [s.name for sig in flat.INPUTS for s in sig.scalars()]
OUTPUT_NAMES = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]


def _inputs(k: int, hold: np.ndarray) -> np.ndarray:
    """tau and tau_d (12,) held over step k: the holding torque plus sinusoids, so that the chain moves."""
    t = k * H
    tau = hold + 0.8 * np.sin(2 * np.pi * 1.5 * t + np.arange(6))
    tau_d = 0.3 * np.cos(2 * np.pi * 2.0 * t + 0.5 * np.arange(6))
    return np.concatenate([tau, tau_d])


def _reference(fmu_path, hold: np.ndarray, times: np.ndarray, steps: np.ndarray | None = None,
               first_inputs_at_start: bool = False) -> np.ndarray:
    """PlantFMU's outputs (len(times), 31) at the communication points ``times`` (row 0: after initialization),
    stepping by ``steps`` (default: the differences of ``times``); with ``first_inputs_at_start``, the first
    step's inputs are set in initialization mode (as simulate_fmu sets the table's first row)."""
    steps = np.diff(times) if steps is None else steps
    rows = []
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize(inputs=_inputs(0, hold) if first_inputs_at_start else None)
        rows.append(fmu.read())
        for k in range(len(times) - 1):
            u = _inputs(k, hold)
            fmu.step(times[k], steps[k], u[:6], u[6:])
            rows.append(fmu.read())
    reference = np.array(rows)
    z = PlantFMU.OUTPUTS["z"]
    assert np.ptp(reference[:, z], axis=0).max() > 1e-4, "the object should move during the comparison"
    return reference


def test_fmpy_simulate_fmu_gives_plant_fmu_outputs(any_fmu, holding_torque):
    """fmpy's own simulation loop, inputs as a table of steps (each value held over its period)."""
    fmu_path = any_fmu[1]
    times = np.arange(STEPS + 1) * H                       # simulate_fmu's points: start + n * interval
    rows = []
    for k in range(STEPS):                                 # u_k on [t_k, t_k+1]: the value at t_k after the event
        u = _inputs(k, holding_torque)
        rows += [(times[k], *u), (times[k + 1], *u)]
    table = np.array(rows, dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    result = simulate_fmu(str(fmu_path), start_time=0.0, stop_time=times[-1], output_interval=H, input=table,
                          output=OUTPUT_NAMES)
    np.testing.assert_array_equal(result["time"], times)
    got = np.column_stack([result[n] for n in OUTPUT_NAMES])
    np.testing.assert_array_equal(got, _reference(fmu_path, holding_torque, times, first_inputs_at_start=True),
                                  err_msg="simulate_fmu vs PlantFMU, all outputs")


def _ecospy():
    """ecospy, with its library's one dependency outside the wheel (libtbb.so.12) loaded from the ``tbb`` wheel."""
    tbb = os.path.join(sys.prefix, "lib", "libtbb.so.12")
    if os.path.exists(tbb):
        ctypes.CDLL(tbb, mode=ctypes.RTLD_GLOBAL)
    import ecospy
    return ecospy


def _ecos_outputs(uri: str, hold: np.ndarray) -> np.ndarray:
    """All outputs (STEPS + 1, 31) of the model at ``uri`` stepped by ecospy at H with ``_inputs``."""
    ecospy = _ecospy()
    ecospy.EcosLib.set_log_level("warn")
    rows = []
    with ecospy.EcosSimulationStructure() as structure:
        structure.add_model("plant", uri)
        with ecospy.EcosSimulation(structure=structure, step_size=H) as sim:
            sim.init()
            rows.append([sim.get_real(f"plant::{n}") for n in OUTPUT_NAMES])
            for k in range(STEPS):
                for name, value in zip(INPUT_NAMES, _inputs(k, hold).tolist()):
                    sim.set_real(f"plant::{name}", value)
                assert sim.step() == pytest.approx((k + 1) * H, rel=0, abs=1e-12)
                rows.append([sim.get_real(f"plant::{n}") for n in OUTPUT_NAMES])
            sim.terminate()
    return np.array(rows)


def test_ecospy_in_process_gives_plant_fmu_outputs(any_fmu, holding_torque):
    fmu_path = any_fmu[1]
    got = _ecos_outputs(str(fmu_path), holding_torque)
    # ecos steps by its fixed step size H (not by differences of communication points); PlantFMU is given the same
    reference = _reference(fmu_path, holding_torque, np.arange(STEPS + 1) * H, steps=np.full(STEPS, H))
    np.testing.assert_array_equal(got, reference, err_msg="ecospy vs PlantFMU, all outputs")


def test_ecospy_proxy_process_runs_the_native_fmu(fmu_path, holding_torque, tmp_path, monkeypatch):
    """ecos' ``proxyfmu`` runs the FMU in a process of its own (C++, no Python in it): the native FMU needs
    nothing there. The wheel ships the executable without its execute bit, so a copy with it goes first on
    PATH (where ecos looks for it). The proxy writes ``logs/plant.txt`` into the working directory: tmp_path."""
    _ecos_executable("proxyfmu", tmp_path)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.chdir(tmp_path)
    got = _ecos_outputs(f"proxyfmu://localhost?file={fmu_path}", holding_torque)
    reference = _reference(fmu_path, holding_torque, np.arange(STEPS + 1) * H, steps=np.full(STEPS, H))
    np.testing.assert_array_equal(got, reference, err_msg="ecospy's proxyfmu vs PlantFMU, all outputs")


def _ecos_executable(name: str, folder: Path) -> Path:
    """A copy of ecospy's executable ``name`` in ``folder`` with its execute bit (the wheel ships it without)."""
    exe = folder / name
    shutil.copyfile(Path(_ecospy().__file__).parent / "binaries" / name, exe)
    exe.chmod(0o755)
    return exe


def _check(path, caplog) -> tuple[list, list[str]]:
    """Run every checker of fmu-manipulation-toolbox on the FMU, as ``fmutool -input PATH -check`` does.

    Returns the checker objects and the messages they logged at error level (what makes ``-check`` fail).
    """
    from fmu_manipulation_toolbox.checker import get_checkers
    from fmu_manipulation_toolbox.operations import FMU

    caplog.clear()
    checkers = [checker() for checker in get_checkers()]
    with caplog.at_level(logging.INFO, logger="fmu_manipulation_toolbox"):
        with FMU(str(path)) as fmu:
            for checker in checkers:
                fmu.apply_operation(checker, None)
    return checkers, [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]


def test_fmu_manipulation_toolbox_checker_reports_nothing(any_fmu, caplog):
    fmu_path = any_fmu[1]
    checkers, errors = _check(fmu_path, caplog)
    assert errors == []
    assert {type(c).__name__ for c in checkers} >= {"OperationGenericCheck", "OperationSemanticCheck"}
    generic = next(c for c in checkers if type(c).__name__ == "OperationGenericCheck")
    assert generic.compliant_with_version == "2.0", "the XSD check did not pass"


def test_the_checker_would_report_a_broken_model_description(any_fmu, tmp_path, caplog):
    """Control: the same FMU with two variables of one name (``tau_d[1]`` renamed ``tau[1]``) is reported."""
    fmu_path = any_fmu[1]
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(fmu_path) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                assert data.count(b'name="tau_d[1]"') == 1
                data = data.replace(b'name="tau_d[1]"', b'name="tau[1]"')
            dst.writestr(item, data)
    _, errors = _check(broken, caplog)
    assert any("tau[1]" in e for e in errors), errors
