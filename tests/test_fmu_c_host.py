"""Non-Python hosts: a plain C program (tests/c_host/fmu_host.c) compiled here loads the FMU and runs it.

The native FMU runs with an empty environment (``env -i``) and agrees with fmpy bit for bit in every
scenario: one instance, two independent instances, reset, a state round trip (in memory and through
serialisation into another instance), 1000 instantiate/free cycles without growth, dlclose and
reload, logging off; each exits 0. The resource URI forms of FMI 2.0 all work (the FMU reads no
resources). The pythonfmu FMU needs libpython preloaded and PYTHONHOME and PYTHONPATH set (fmu/README.md).
"""

from __future__ import annotations

import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from fmu_host_io import SOURCE, Unpacked, compile_host, host_numbers, host_stdin

from dualarm.fmi import PlantFMU

H = 1e-3
STEPS = 40


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host(SOURCE, tmp_path_factory.mktemp("c_host") / "fmu_host")


@pytest.fixture(scope="module")
def native(fmu_path, tmp_path_factory) -> Unpacked:
    return Unpacked(fmu_path, tmp_path_factory.mktemp("native"))


def _run(host: Path, fmu: Unpacked, scenario: str, tau: np.ndarray, uri: str | None = None, env_i: bool = True,
         env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    uri = fmu.resources.as_uri() if uri is None else uri
    prefix = ["env", "-i"] if env_i else []
    return subprocess.run([*prefix, str(host), str(fmu.library), fmu.guid, uri, scenario],
                          input=host_stdin(fmu, tau, STEPS, H), env=env, capture_output=True, text=True, timeout=300)


def _fmpy(fmu_path: Path, tau: np.ndarray, steps: int, parameters: dict[str, float] | None = None) -> np.ndarray:
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize(parameters or {})
        for k in range(steps):
            fmu.step(k * H, H, tau, np.zeros(6))
        return fmu.read()


def test_native_fmu_in_an_empty_environment_agrees_with_fmpy(host, native, fmu_path, holding_torque):
    tau = holding_torque + 0.5
    got = host_numbers(_run(host, native, "step", tau))
    np.testing.assert_array_equal(got, _fmpy(fmu_path, tau, STEPS), err_msg="C host (env -i) vs fmpy")


@pytest.mark.parametrize("form", ["file:///", "file:/", "file://localhost/", "NULL"])
def test_every_resource_uri_form_is_accepted(host, native, fmu_path, holding_torque, form):
    uri = "NULL" if form == "NULL" else form + native.resources.as_posix().lstrip("/")
    got = host_numbers(_run(host, native, "step", holding_torque, uri=uri))
    np.testing.assert_array_equal(got, _fmpy(fmu_path, holding_torque, STEPS))


def test_two_instances_are_independent(host, native, fmu_path, holding_torque):
    tau = holding_torque + 0.5
    got = host_numbers(_run(host, native, "two", tau)).reshape(2, -1)
    np.testing.assert_array_equal(got[0], _fmpy(fmu_path, tau, STEPS), err_msg="instance a (gravity 9.81)")
    np.testing.assert_array_equal(got[1], _fmpy(fmu_path, tau, STEPS, {"gravity": 3.0}), err_msg="b (gravity 3)")
    assert not np.array_equal(got[0], got[1])


@pytest.mark.parametrize("scenario", ["reset", "state", "reload"])
def test_reset_state_round_trip_and_reload_continue_bit_identically(host, native, fmu_path, holding_torque,
                                                                     scenario):
    tau = holding_torque + 0.5
    got = host_numbers(_run(host, native, scenario, tau))
    np.testing.assert_array_equal(got, _fmpy(fmu_path, tau, STEPS), err_msg=scenario)


def test_thousand_instantiate_free_cycles_do_not_grow(host, native, holding_torque):
    """Resident memory after cycle 1000 against after cycle 100 (allocator warm): no per-cycle growth.

    The bound, 64 kB over 900 cycles (71 bytes a cycle), is far below one leaked Instance (about
    3.5 kB) per cycle; the pythonfmu FMU grew by about 34 kB a cycle."""
    after_100, after_1000 = host_numbers(_run(host, native, "cycles", holding_torque))
    assert after_100 > 0 and after_1000 - after_100 <= 64, (after_100, after_1000)


def test_errors_reach_the_logger_with_logging_off(host, native, holding_torque):
    ok, discard, error = host_numbers(_run(host, native, "nolog", holding_torque))
    assert (ok, discard, error) == (0, 1, 1), "debug messages stay quiet; the discard and the GUID error do not"


@pytest.fixture(scope="module")
def python_fmu(python_fmu_path, tmp_path_factory) -> Unpacked:
    return Unpacked(python_fmu_path, tmp_path_factory.mktemp("python"))


def test_python_fmu_runs_with_libpython_preloaded(host, python_fmu, python_fmu_path, holding_torque):
    """Its outputs agree; the process may then abort at exit in pythonfmu's interpreter teardown ("free():
    corrupted unsorted chunks", SIGABRT, seen here): a known pythonfmu fault, the reason the native FMU exists."""
    libpython = Path(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY"))
    env = {"LD_PRELOAD": str(libpython), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": ":".join(site.getsitepackages()), "PATH": "/usr/bin:/bin"}
    tau = holding_torque + 0.5
    proc = _run(host, python_fmu, "step", tau, env_i=False, env=env)
    assert proc.returncode in (0, -6), proc.stderr
    got = np.array([float(line) for line in proc.stdout.split()])
    np.testing.assert_array_equal(got, _fmpy(python_fmu_path, tau, STEPS), err_msg="C host vs fmpy, pythonfmu FMU")


def test_python_fmu_without_libpython_fails_as_documented(host, python_fmu, holding_torque):
    proc = _run(host, python_fmu, "step", holding_torque)
    assert proc.returncode == 4 and "undefined symbol" in proc.stderr, proc.stderr


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
@pytest.mark.parametrize("scenario", ["two", "state", "reset", "nolog"])
def test_native_fmu_is_clean_under_valgrind(host, native, holding_torque, scenario):
    """No invalid read or write, no use of uninitialised memory, nothing definitely lost."""
    valgrind = ["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite", "-q"]
    uri = native.resources.as_uri()
    proc = subprocess.run([shutil.which("valgrind"), *valgrind[1:], str(host), str(native.library), native.guid, uri,
                           scenario], input=host_stdin(native, holding_torque, STEPS, H), env={}, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
