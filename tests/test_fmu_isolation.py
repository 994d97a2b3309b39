"""The pythonfmu FMU is self-contained: it runs where this project is not importable, and builds never shadow each
other. (The native FMU needs no Python at all: tests/test_fmu_c_host.py.)"""

from __future__ import annotations

import json
import shutil
import site
import subprocess
import sys
from pathlib import Path

import dualarm
import dualarm_fmu
import dualarm_plant
import numpy as np
import pytest
from dualarm_plant import InitialState, Plant, PlantConfig, flat

from dualarm.fmi import PlantFMU
from dualarm_fmu.build import PLANT_DIR, build_fmu, built_source_sha256, source_sha256

H = 1e-3
STEPS = 30

# Runs under ``python -S`` with PYTHONPATH = the venv's site-packages only: no .pth hooks, so
# the editable install of this project is invisible. Steps the FMU with fmpy, prints JSON.
_CHILD = r"""
import importlib.util, json, sys
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

found = {name: importlib.util.find_spec(name) is not None for name in ("dualarm_plant", "dualarm_fmu", "dualarm")}
path, tau, steps, h = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
md = read_model_description(path)
refs = {v.name: v.valueReference for v in md.modelVariables}
inputs = [f"tau[{k}]" for k in range(1, 7)] + [f"tau_d[{k}]" for k in range(1, 7)]
outputs = [v.name for v in md.modelVariables if v.causality == "output"]
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="DualArmPlant", instanceName="child")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
for k in range(steps):
    fmu.setReal([refs[n] for n in inputs], tau + [0.0] * 6)
    fmu.doStep(k * h, h)
values = fmu.getReal([refs[n] for n in outputs])
fmu.terminate()
fmu.freeInstance()
plant_modules = sorted(m for m in sys.modules if m.startswith("dualarm_plant"))
print(json.dumps({"found": found, "outputs": dict(zip(outputs, values)), "modules": plant_modules}))
"""


def _plant_outputs(config: PlantConfig, tau: np.ndarray, steps: int) -> np.ndarray:
    plant = Plant(config)
    for _ in range(steps):
        plant.step(tau, np.zeros(6), H)
    return np.array(flat.output_values(plant.outputs()))


def test_fmu_runs_where_this_project_is_not_importable(python_fmu_path, holding_torque, tmp_path):
    fmu_path = python_fmu_path
    tau = holding_torque + 1.0
    env = {"PYTHONPATH": ":".join(site.getsitepackages()), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-S", "-c", _CHILD, str(fmu_path), json.dumps(tau.tolist()), str(STEPS),
                           repr(H)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.splitlines()[-1])
    assert result["found"] == {"dualarm_plant": False, "dualarm_fmu": False, "dualarm": False}, "the project leaked into the child"
    tag = built_source_sha256(fmu_path)[:16]
    assert result["modules"][0] == f"dualarm_plant_{tag}" and f"dualarm_plant_slave_{tag}" in result["modules"]
    names = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]
    got = np.array([result["outputs"][n] for n in names])
    np.testing.assert_array_equal(got, _plant_outputs(PlantConfig(), tau, STEPS),
                                  err_msg="FMU in a bare interpreter vs the in-process plant (same code)")


def test_two_builds_in_one_process_each_run_their_own_source(python_fmu_path, holding_torque, tmp_path):
    """Build B from a copy of the plant whose default start pose is moved by 2 cm in x."""
    plant_copy = tmp_path / "dualarm_plant"
    shutil.copytree(PLANT_DIR, plant_copy, ignore=shutil.ignore_patterns("__pycache__"))
    params = plant_copy / "params.py"
    text = params.read_text()
    old = "z: Triple = (0.54, 1.4, 0.0)"
    assert text.count(old) == 1, "the default start pose moved in params.py; update this test"
    params.write_text(text.replace(old, "z: Triple = (0.56, 1.4, 0.0)"))
    fmu_path = python_fmu_path
    other = build_fmu(tmp_path / "B.fmu", plant_dir=plant_copy, backend="python")
    assert built_source_sha256(other) == source_sha256(plant_copy, "python") != built_source_sha256(fmu_path)

    config_b = PlantConfig(initial=InitialState(z=(0.56, 1.4, 0.0)))
    with PlantFMU(fmu_path, "a") as a, PlantFMU(other, "b") as b:
        a.initialize()
        b.initialize()
        for k in range(STEPS):
            a.step(k * H, H, holding_torque, np.zeros(6))
            b.step(k * H, H, holding_torque, np.zeros(6))
        got_a, got_b = a.read(), b.read()
    np.testing.assert_array_equal(got_a, _plant_outputs(PlantConfig(), holding_torque, STEPS),
                                  err_msg="build A (project sources) vs the in-process plant")
    np.testing.assert_array_equal(got_b, _plant_outputs(config_b, holding_torque, STEPS),
                                  err_msg="build B (start x = 0.56 m) vs the in-process plant with that start")
    assert InitialState().z == (0.54, 1.4, 0.0), "loading build B changed the installed package"
    slaves = sorted(m for m in sys.modules if m.startswith("dualarm_plant_slave_"))
    assert len(slaves) >= 2 and all(sys.modules[m].__file__ != sys.modules[slaves[0]].__file__ for m in slaves[1:])



_INSTALLED_CHILD = r"""
import importlib.util, json, sys
from pathlib import Path
import dualarm, dualarm_fmu, dualarm_plant
from dualarm.fmi import PlantFMU
from dualarm_fmu.build import build_fmu
out = build_fmu(Path(sys.argv[1]), backend=sys.argv[3])
with PlantFMU(out) as fmu:
    fmu.initialize()
    fmu.step(0.0, 1e-3, json.loads(sys.argv[2]), [0.0] * 6)
    z = fmu.read()[PlantFMU.OUTPUTS["z"]].tolist()
print(json.dumps({"dualarm": dualarm.__file__, "dualarm_fmu": dualarm_fmu.__file__,
                  "dualarm_plant": dualarm_plant.__file__, "z": z}))
"""


@pytest.mark.parametrize("backend", ["native", "python"])
def test_build_and_run_from_a_plain_install(holding_torque, tmp_path, backend):
    """Packages copied into a site folder (what a non-editable install does), no source tree, no .pth:
    the package data (the C sources) travel with it."""
    site_dir = tmp_path / "site"
    ignore = shutil.ignore_patterns("__pycache__")
    for package in (dualarm_plant, dualarm_fmu, dualarm):
        shutil.copytree(Path(package.__file__).parent, site_dir / package.__name__, ignore=ignore)
    env = {"PYTHONPATH": ":".join([str(site_dir), *site.getsitepackages()]), "PATH": "/usr/bin:/bin",
           "HOME": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-S", "-c", _INSTALLED_CHILD, str(tmp_path / "out" / "P.fmu"),
                           json.dumps(holding_torque.tolist()), backend], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.splitlines()[-1])
    assert all(result[name].startswith(str(site_dir)) for name in ("dualarm", "dualarm_fmu", "dualarm_plant"))
    plant = Plant(PlantConfig())
    plant.step(holding_torque, np.zeros(6), H)
    np.testing.assert_array_equal(result["z"], plant.outputs().z,
                                  err_msg="z after one step, FMU built from a plain install")
