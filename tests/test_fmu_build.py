"""Building the FMU (both backends): fmpy's validator, the model description's conformance points, rebuild only on
change or damage, reproducible bytes, the README table."""

from __future__ import annotations

import ctypes
import json
import re
import shutil
import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from dualarm_plant import Plant, PlantConfig, flat
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from fmpy.validation import validate_fmu

from dualarm_fmu import model_description
from dualarm.cli import main
from dualarm_fmu.build import (NATIVE_SOURCES, build_fmu, built_source_sha256, fmu_problem, fmu_sha256,
                               source_sha256, variables_markdown)

README = Path(__file__).parents[1] / "fmu" / "README.md"


def test_fmpy_validator_finds_no_problem(any_fmu):
    assert validate_fmu(str(any_fmu[1])) == [], "fmpy.validation.validate_fmu"


def test_fmpy_validate_command_finds_no_problem(any_fmu):
    proc = subprocess.run([str(Path(sys.executable).with_name("fmpy")), "validate", str(any_fmu[1])],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr


def test_model_description_has_every_variable_with_unit_description_and_default(any_fmu):
    md = read_model_description(str(any_fmu[1]), validate=True)
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    variables = {v.name: v for v in md.modelVariables}
    defaults = flat.flatten(PlantConfig())
    expected = {**{s.name: ("parameter", s) for s in flat.PARAMETERS},
                **{s.name: ("input", s) for sig in flat.INPUTS for s in sig.scalars()},
                **{s.name: ("output", s) for sig in flat.OUTPUTS for s in sig.scalars()}}
    assert set(variables) == set(expected)
    for name, (causality, scalar) in expected.items():
        v = variables[name]
        assert v.causality == causality, name
        assert (v.unit or "") == scalar.unit and v.description == scalar.description, name
        assert f"[{scalar.unit or '1'}]" in v.description, name
        if causality == "parameter":
            assert float(v.start) == defaults[name], f"{name}: start value is the PlantConfig default"
        if causality == "output":   # computed from the parameters at initialization: calculated, no start
            assert v.initial == "calculated" and v.start is None, name
    assert {u.name for u in md.unitDefinitions} == {s.unit for _, s in expected.values() if s.unit}


def test_readme_variables_table_is_current():
    text = README.read_text()
    found = re.search(r"<!-- variables:begin -->\n(.*?)<!-- variables:end -->", text, re.S)
    assert found, "fmu/README.md lost its variables markers"
    assert found.group(1) == variables_markdown(), (
        "fmu/README.md's variables table is stale; replace it with dualarm_fmu.build.variables_markdown()")


def test_build_is_skipped_when_unchanged_and_reproducible_when_forced(any_fmu, tmp_path):
    backend, fmu_path = any_fmu
    out = tmp_path / "DualArmPlant.fmu"
    shutil.copyfile(fmu_path, out)
    before, mtime = fmu_sha256(out), out.stat().st_mtime_ns
    assert build_fmu(out, backend=backend) == out and out.stat().st_mtime_ns == mtime, "unchanged: no rebuild"
    build_fmu(out, force=True, backend=backend)
    assert out.stat().st_mtime_ns != mtime and fmu_sha256(out) == before, "a rebuild gives the same bytes"
    with zipfile.ZipFile(out) as z:
        info = json.loads(z.read("resources/dualarm_build.json"))
        assert info["source_sha256"] == source_sha256(backend=backend) and info["backend"] == backend
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    assert read_model_description(str(out)).guid == model_description.guid(info["source_sha256"])


def test_damaged_fmu_is_found_and_rebuilt(fmu_path, tmp_path):
    out = tmp_path / "DualArmPlant.fmu"
    data = bytearray(fmu_path.read_bytes())
    with zipfile.ZipFile(fmu_path) as z:
        member = z.getinfo("binaries/linux64/DualArmPlant.so")
    data[member.header_offset + 30 + len(member.filename) + 100] ^= 0xFF   # inside the compressed library
    out.write_bytes(bytes(data))
    assert "fails its CRC check" in (fmu_problem(out) or "") or "not a readable zip" in (fmu_problem(out) or "")
    assert built_source_sha256(out) == source_sha256(), "the build record itself is intact"
    build_fmu(out, backend="native")
    assert fmu_problem(out) is None and fmu_sha256(out) == fmu_sha256(fmu_path), "rebuilt, same bytes"
    out.write_bytes(b"not a zip")
    assert "not a readable zip" in fmu_problem(out)
    assert fmu_problem(tmp_path / "none.fmu") == "missing"


def test_native_fmu_contents(fmu_path, tmp_path):
    with zipfile.ZipFile(fmu_path) as z:
        names = set(z.namelist())
        z.extractall(tmp_path)
    md = read_model_description(str(fmu_path))
    assert not md.coSimulation.needsExecutionTool
    listed = [f for f in re.findall(r'<File name="([^"]+)"', (tmp_path / "modelDescription.xml").read_text())]
    assert listed == [*NATIVE_SOURCES] * 2, "each interface (model exchange, co-simulation) lists the sources"
    assert all(f"sources/{f}" in names for f in listed)
    library = tmp_path / "binaries" / "linux64" / "DualArmPlant.so"
    ldd = subprocess.run(["ldd", str(library)], capture_output=True, text=True, check=True).stdout
    needed = {line.split()[0] for line in ldd.splitlines() if "=>" in line}
    assert needed <= {"libc.so.6", "libm.so.6"}, ldd
    exported = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True, text=True,
                              check=True).stdout.split()[2::3]
    assert exported and all(name.startswith("fmi2") for name in exported), "only the FMI API is exported"


def test_model_structure_is_truthful(fmu_path, tmp_path):
    """Outputs and derivatives depend on the states and inputs the model description says (moving each state
    and input of a model exchange instance changes only the outputs that declare it); initial unknowns list
    their parameters and, for ddz, F and Fz, the inputs (held at the start time)."""
    md = read_model_description(str(fmu_path))
    variables = md.modelVariables
    assert [u.variable.name for u in md.outputs] == [v.name for v in variables if v.causality == "output"]
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in [*md.outputs, *md.derivatives]}
    assert declared["z[1]"] == {"z[1]"} and declared["q[4]"] == {"z[1]", "z[2]", "z[3]"}
    model = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu_path), str(tmp_path / "me")),
                      modelIdentifier=md.modelExchange.modelIdentifier, instanceName="structure")
    model.instantiate()
    model.setupExperiment(startTime=0.0)
    model.enterInitializationMode()
    model.exitInitializationMode()
    model.newDiscreteStates()
    model.enterContinuousTimeMode()
    refs = {v.name: v.valueReference for v in variables}
    unknowns = list(declared)
    states = [u.variable.derivative.name for u in md.derivatives]
    x0 = np.array([model.getReal([refs[n]])[0] for n in states])
    inputs = [v.name for v in variables if v.causality == "input"]
    u0 = model.getReal([refs[n] for n in inputs])
    base = np.array(model.getReal([refs[n] for n in unknowns]))
    for known in [*states, *inputs]:
        if known in states:
            x = x0.copy()
            x[states.index(known)] += 1e-4
            model.setContinuousStates((ctypes.c_double * 6)(*x), 6)
        else:
            model.setReal([refs[known]], [u0[inputs.index(known)] + 0.1])
        moved = np.array(model.getReal([refs[n] for n in unknowns]))
        for name, a, b in zip(unknowns, base, moved):
            assert a == b or known in declared[name], f"{name} moves with {known}, which it does not declare"
        model.setContinuousStates((ctypes.c_double * 6)(*x0), 6)
        model.setReal([refs[n] for n in inputs], u0)
    model.terminate()
    model.freeInstance()
    initial = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert initial["z[1]"] == {"z0[1]"} and initial["dz[3]"] == {"dz0[3]"}
    assert {"link_masses[2,3]", "gravity", "dz0[3]"} <= initial["ddz[2]"]
    assert "object_size[2]" not in initial["ddz[2]"] and "integrator_step" not in initial["F[1]"]
    assert "object_size[1]" in initial["ddz[2]"], "the point contact's L"
    assert initial["q[1]"] >= {"link_lengths[1,1]", "bases[1,1]", "z0[3]", "q0[1]"}
    assert "bases[2,1]" not in initial["q[1]"] and "q0[2]" not in initial["q[1]"]
    assert {"bases[1,1]", "bases[2,1]"} <= initial["condition"]
    ranges = {v.name: (v.min, v.max) for v in variables if v.causality == "parameter"}
    assert ranges["link_masses[1,1]"] == ("5e-324", None) and ranges["elbows[1]"] == ("-1.0", "1.0")
    assert ranges["max_condition"] == ("1.0000000000000002", None) and ranges["bases[1,1]"] == (None, None)
    assert ranges["grasp"] == ("0.0", "1.0") and ranges["point_contact_E"] == ("-1.0", "1.0")
    assert ranges["gravity"] == ("0.0", None)
    inputs = {s.name for sig in flat.INPUTS for s in sig.scalars()}
    assert initial["ddz[1]"] >= inputs and initial["F[4]"] >= inputs and initial["Fz[2]"] >= inputs
    assert not initial["z[1]"] & inputs and not initial["condition"] & inputs, "only ddz, F, Fz follow the inputs"


def test_calculated_outputs_follow_the_parameters_in_initialization_mode(any_fmu):
    fmu_path = any_fmu[1]
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu_path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path)), modelIdentifier="DualArmPlant")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([refs["z0[1]"]], [0.56])
    assert fmu.getReal([refs["z[1]"]]) == [0.56], "z in initialization mode follows z0"
    fmu.exitInitializationMode()
    plant = Plant(flat.unflatten({"z0[1]": 0.56}))   # with the inputs' start values held, as in the FMU
    starts = np.array(flat.input_starts())
    plant.set_state(replace(plant.get_state(), tau=starts[:6], tau_d=starts[6:]))
    expected = plant.output_floats()
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    np.testing.assert_array_equal(fmu.getReal(outputs), expected, err_msg="outputs after initialization")
    fmu.terminate()
    fmu.freeInstance()


def test_build_fmu_command(fmu_path, tmp_path, capsys):
    out = tmp_path / "sub" / "X.fmu"
    assert main(["build-fmu", "--out", str(out)]) == 0
    assert f"{out} (built; backend native; sha256 {fmu_sha256(out)})" in capsys.readouterr().out
    assert main(["build-fmu", "--out", str(out)]) == 0
    assert "(up to date; backend native;" in capsys.readouterr().out
    assert validate_fmu(str(out)) == []


def test_build_fmu_without_a_compiler_says_what_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    assert main(["build-fmu", "--out", str(tmp_path / "X.fmu"), "--backend", "native"]) == 1
    err = capsys.readouterr().err
    assert "no C compiler" in err and "apt-get install gcc" in err and "--backend python" in err
    assert not (tmp_path / "X.fmu").exists()


def test_without_a_compiler_the_python_backend_is_used_with_one_warning(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    out = build_fmu(tmp_path / "X.fmu")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler" in err[0] and "Python FMU backend" in err[0], err
    assert json.loads(zipfile.ZipFile(out).read("resources/dualarm_build.json"))["backend"] == "python"


def test_concurrent_builds_take_turns_and_agree(tmp_path):
    """Two builds of one path at once (batch workers, two shells): one builds, the other waits and finds it."""
    from concurrent.futures import ThreadPoolExecutor
    out = tmp_path / "C.fmu"
    with ThreadPoolExecutor(2) as pool:
        paths = list(pool.map(lambda _: build_fmu(out, backend="native"), range(2)))
    assert paths == [out, out] and fmu_problem(out) is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["C.fmu"], "no partial files left, the lock file removed"
