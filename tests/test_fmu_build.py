"""Building the FMU: fmpy's validator, units and descriptions, rebuild only on change, the README table."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
from dualarm_plant import Plant, PlantConfig, flat
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from dualarm.cli import main
from dualarm.fmu_build import build_fmu, fmu_sha256, source_sha256, variables_markdown

README = Path(__file__).parents[1] / "fmu" / "README.md"


def test_fmpy_validator_finds_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == [], "fmpy.validation.validate_fmu"


def test_fmpy_validate_command_finds_no_problem(fmu_path):
    proc = subprocess.run([str(Path(sys.executable).with_name("fmpy")), "validate", str(fmu_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr


def test_model_description_has_every_variable_with_unit_description_and_default(fmu_path):
    md = read_model_description(str(fmu_path), validate=True)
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
        if causality == "output":
            assert v.initial == "exact", name
    initial = flat.output_values(Plant(PlantConfig()).outputs())
    starts = [float(variables[s.name].start) for sig in flat.OUTPUTS for s in sig.scalars()]
    np.testing.assert_array_equal(starts, initial, err_msg="output start values vs the default plant at t = 0")
    assert {u.name for u in md.unitDefinitions} == {s.unit for _, s in expected.values() if s.unit}


def test_readme_variables_table_is_current():
    text = README.read_text()
    found = re.search(r"<!-- variables:begin -->\n(.*?)<!-- variables:end -->", text, re.S)
    assert found, "fmu/README.md lost its variables markers"
    assert found.group(1) == variables_markdown(), (
        "fmu/README.md's variables table is stale; replace it with dualarm.fmu_build.variables_markdown()")


def test_build_is_skipped_when_sources_are_unchanged_and_redone_when_forced(fmu_path, tmp_path):
    out = tmp_path / "DualArmPlant.fmu"
    shutil.copyfile(fmu_path, out)
    before = fmu_sha256(out)
    assert build_fmu(out) == out and fmu_sha256(out) == before, "unchanged sources must not rebuild"
    build_fmu(out, force=True)
    assert fmu_sha256(out) != before, "force=True rebuilds (new GUID and timestamp)"
    with zipfile.ZipFile(out) as z:
        assert json.loads(z.read("resources/dualarm_build.json"))["source_sha256"] == source_sha256()


def test_build_fmu_command(fmu_path, tmp_path, capsys):
    out = tmp_path / "sub" / "X.fmu"
    assert main(["build-fmu", "--out", str(out)]) == 0
    assert f"{out} (built; sha256 {fmu_sha256(out)})" in capsys.readouterr().out
    assert main(["build-fmu", "--out", str(out)]) == 0
    assert "(up to date;" in capsys.readouterr().out
    assert validate_fmu(str(out)) == []
