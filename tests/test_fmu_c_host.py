"""A non-Python host: a small C program loads the FMU with LD_PRELOAD, PYTHONHOME and PYTHONPATH (fmu/README.md)."""

from __future__ import annotations

import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import fmpy
import numpy as np
import pytest
from dualarm_plant import Plant, PlantConfig, flat
from fmpy import extract, read_model_description

H = 1e-3
STEPS = 25

_HOST = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    fprintf(stderr, "log %d: %s\n", (int)status, message);
}

/* argv: library, resource URI, GUID; stdin: steps h, n_in, vr_in..., u..., n_out, vr_out... */
int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)dlsym(lib, "fmi2SetReal");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)dlsym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    int steps, n_in, n_out;
    double h;
    fmi2ValueReference vr_in[64], vr_out[64];
    double u[64], y[64];
    if (scanf("%d %lf %d", &steps, &h, &n_in) != 3) return 3;
    for (int i = 0; i < n_in; i++) if (scanf("%u", &vr_in[i]) != 1) return 3;
    for (int i = 0; i < n_in; i++) if (scanf("%lf", &u[i]) != 1) return 3;
    if (scanf("%d", &n_out) != 1) return 3;
    for (int i = 0; i < n_out; i++) if (scanf("%u", &vr_out[i]) != 1) return 3;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2True);
    if (!c) return 4;
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || enter(c) || leave(c)) return 5;
    for (int k = 0; k < steps; k++) {
        if (set_real(c, vr_in, n_in, u) || do_step(c, k * h, h, fmi2True)) return 6;
    }
    if (get_real(c, vr_out, n_out, y)) return 7;
    for (int i = 0; i < n_out; i++) printf("%.17g\n", y[i]);
    terminate(c);
    free_instance(c);
    return 0;
}
"""


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler")
    folder = tmp_path_factory.mktemp("c_host")
    (folder / "host.c").write_text(_HOST)
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([compiler, "-O1", "-I", str(include), str(folder / "host.c"), "-o", str(folder / "host"), "-ldl"],
                   check=True, capture_output=True)
    return folder / "host"


def _run(host: Path, fmu_path: Path, tmp_path: Path, tau: np.ndarray, env: dict[str, str]):
    md = read_model_description(str(fmu_path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = Path(extract(str(fmu_path), unzipdir=str(tmp_path / "unzipped")))
    library = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    inputs = [s.name for sig in flat.INPUTS for s in sig.scalars()]
    outputs = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]
    u = [repr(float(x)) for x in [*tau, *np.zeros(6)]]
    stdin = " ".join(map(str, [STEPS, repr(H), len(inputs), *(refs[n] for n in inputs), *u,
                               len(outputs), *(refs[n] for n in outputs)]))
    return subprocess.run([str(host), str(library), (unzipped / "resources").as_uri(), md.guid], input=stdin,
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)


def test_c_host_runs_the_fmu_with_libpython_preloaded(host, fmu_path, tmp_path, holding_torque):
    libpython = Path(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY"))
    env = {"LD_PRELOAD": str(libpython), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": ":".join(site.getsitepackages()), "PATH": "/usr/bin:/bin"}
    proc = _run(host, fmu_path, tmp_path, holding_torque + 0.5, env)
    assert proc.returncode == 0, proc.stderr
    got = np.array([float(line) for line in proc.stdout.split()])
    plant = Plant(PlantConfig())
    for _ in range(STEPS):
        plant.step(holding_torque + 0.5, np.zeros(6), H)
    expected = flat.output_values(plant.outputs())
    np.testing.assert_array_equal(got, expected, err_msg="outputs through the C host vs the in-process plant")


def test_c_host_without_libpython_fails_as_documented(host, fmu_path, tmp_path, holding_torque):
    proc = _run(host, fmu_path, tmp_path, holding_torque, {"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 2 and "undefined symbol" in proc.stderr, proc.stderr
