"""The protocol of the C host ``tests/c_host/fmu_host.c`` (what it reads on stdin, what it prints) and an FMU
unpacked for it: shared by the host tests on this machine (test_fmu_c_host.py) and on the cross-built
binaries (test_fmu_platforms.py)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest
from dualarm_plant import flat
from fmpy import extract, read_model_description

SOURCE = Path(__file__).parent / "c_host" / "fmu_host.c"


def compile_host(source: Path, out: Path, include: Path | None = None) -> Path:
    """A C host (``source``, one file with the FMI headers in ``include``, default the FMI 2.0 ones fmpy ships)
    compiled by this machine's compiler, warnings as errors; the test is skipped where there is no compiler."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler")
    include = include or Path(fmpy.__file__).parent / "c-code"
    proc = subprocess.run([compiler, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O1", "-Wall", "-Wextra", "-Werror",
                           "-I", str(include), str(source), "-o", str(out), "-ldl", "-lm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


class Unpacked:
    """An FMU extracted once: the library of one ``binaries/`` folder, its GUID, resources folder and value
    references."""

    def __init__(self, fmu_path: Path, folder: Path, platform: str = "linux64", suffix: str = ".so") -> None:
        md = read_model_description(str(fmu_path))
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self.root = Path(extract(str(fmu_path), unzipdir=str(folder)))
        self.library = self.root / "binaries" / platform / f"{md.coSimulation.modelIdentifier}{suffix}"
        self.guid = md.guid
        self.resources = self.root / "resources"


def host_stdin(fmu: Unpacked, tau: np.ndarray, steps: int, h: float) -> str:
    """The host's input: ``steps`` steps of ``h`` s with joint torques ``tau`` (6,) N m, no disturbance."""
    inputs = [s.name for sig in flat.INPUTS for s in sig.scalars()]
    outputs = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]
    u = [repr(float(x)) for x in [*tau, *np.zeros(6)]]
    return " ".join(map(str, [steps, repr(h), len(inputs), *(fmu.refs[n] for n in inputs), *u, len(outputs),
                              *(fmu.refs[n] for n in outputs), fmu.refs["gravity"]]))


def host_numbers(proc: subprocess.CompletedProcess) -> np.ndarray:
    """The numbers a host run printed, after checking that it exited 0."""
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-2000:]}"
    return np.array([float(line) for line in proc.stdout.split()])
