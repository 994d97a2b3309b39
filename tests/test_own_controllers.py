"""A user's own controller: a module beside the experiment file, found from any folder, its source part of a
batch run's id and of versions.json; the example under examples/ runs; the JSON Schema takes module:Class."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dualarm.cli import main
from dualarm.config import ConfigError, load_experiment, validate
from dualarm.controllers.user_code import MAX_CODE_FILES, import_from, module_code

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "own_controller"
DUALARM = Path(sys.executable).with_name("dualarm")
#: The shortest run that says something: 50 control periods, nothing drawn.
QUICK = {"timing": {"duration": 0.04, "control_period": 0.8e-3, "plant_step": 0.8e-3},
         "outputs": {"plots": [], "animation": False, "stability": False}}


def _dualarm(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """The ``dualarm`` command as a user runs it: another process, another working directory, no PYTHONPATH."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([str(DUALARM), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _experiment(folder: Path, module: str, extra: dict | None = None) -> Path:
    """An experiment file in ``folder`` naming ``module:PIDComputedTorque`` (the example's class, copied there)."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(EXAMPLE / "my_controllers.py", folder / f"{module}.py")
    path = folder / "exp.yaml"
    path.write_text(yaml.safe_dump({"name": "own", **QUICK, "disturbance": {"kind": "none"},
                                    "controllers": [{"name": "pid", "type": f"{module}:PIDComputedTorque"}],
                                    "baseline": None, **(extra or {})}))
    return path


def test_a_module_beside_the_experiment_file_validates_from_another_folder(tmp_path):
    path = _experiment(tmp_path / "study", "my_controllers")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    done = _dualarm("validate", str(path), cwd=elsewhere)
    assert done.returncode == 0 and done.stdout.strip() == f"{path}: ok", done.stderr
    path.write_text(path.read_text().replace("PIDComputedTorque", "PIDComputedTorq"))
    done = _dualarm("validate", str(path), cwd=elsewhere)
    assert done.returncode == 2
    assert (f"{path}: controllers[0].type: expected" in done.stderr and "has no 'PIDComputedTorq'" in done.stderr
            and '(did you mean "PIDComputedTorque"?)' in done.stderr), done.stderr


def test_a_batch_reruns_after_the_user_edits_the_controller_module(tmp_path):
    """batch, batch again (skipped), edit the module, batch again: the edited code runs, versions.json says so."""
    path = _experiment(tmp_path / "study", "my_controllers")
    module = tmp_path / "study" / "my_controllers.py"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "batch"

    def batch(*flags: str) -> dict:
        done = _dualarm("batch", str(path), "--out", str(out), "--jobs", "1", "--json", *flags, cwd=elsewhere)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout.strip().splitlines()[-1])

    first = batch()
    assert (first["ran"], first["ok"]) == (1, 1), first
    listed = batch("--dry-run")["list"]
    assert [run["state"] for run in listed] == ["ok"], "unchanged code: the same run id, finished, would be skipped"
    edit = ("self.integral += e * self.period", "self.integral += 0.5 * e * self.period")   # the config is unchanged
    assert edit[0] in module.read_text()
    module.write_text(module.read_text().replace(*edit))
    edited = batch()
    assert (edited["ran"], edited["skipped"]) == (1, 0), edited
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 2, "the edited code's run is a run of its own, the first one is kept"
    recorded = {json.loads((r / "versions.json").read_text())["controller_code"]["my_controllers"]["sha256"]
                for r in runs}
    assert len(recorded) == 2
    now = json.loads(max(runs, key=lambda r: (r / "batch.json").stat().st_mtime).joinpath("versions.json")
                     .read_text())["controller_code"]["my_controllers"]
    assert now["path"] == str(module.resolve())
    assert now["files"] == {"my_controllers.py": hashlib.sha256(module.read_bytes()).hexdigest()}


def test_the_example_controller_runs_from_another_folder(tmp_path, use_fmu, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    code = main(["run", str(EXAMPLE / "pid.yaml"), "--out", str(out), "--set", "timing.duration=0.3",
                 "--set", "outputs.plots=[]", "--set", "outputs.stability=false"])
    assert code == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())["controllers"]
    assert metrics["pid"]["status"] == "ok" and metrics["pid"]["rmse"]["x"] < 1e-3, metrics["pid"]
    assert (out / "timeseries" / "pid.csv").read_text().splitlines()[0].count("integral_e") == 3
    code_record = json.loads((out / "versions.json").read_text())["controller_code"]
    example = EXAMPLE / "my_controllers.py"
    assert code_record["my_controllers"]["path"] == str(example.resolve())
    assert code_record["my_controllers"]["files"] == {"my_controllers.py":
                                                      hashlib.sha256(example.read_bytes()).hexdigest()}


def test_two_modules_of_one_name_in_one_process_are_an_error_naming_both(tmp_path):
    name = "twin_module_i15"
    first, second = _experiment(tmp_path / "a", name), _experiment(tmp_path / "b", name)
    load_experiment(first)
    with pytest.raises(ConfigError) as err:
        load_experiment(second)
    text = str(err.value)
    assert (f"{second}: controllers[0].type" in text and f"already loaded from {(tmp_path / 'a' / name).resolve()}.py"
            in text and f"{(tmp_path / 'b' / name).resolve()}.py cannot be imported" in text), text
    assert str(tmp_path / "a") not in sys.path and str(tmp_path / "b") not in sys.path, "sys.path is left as it was"


def test_a_package_module_is_hashed_with_every_file_of_its_package(tmp_path):
    package = tmp_path / "pkg_i15_hash"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "__init__.py").write_text("")
    (package / "sub" / "law.py").write_text("GAIN = 1\n")
    (package / "weights.txt").write_text("1 2 3\n")
    (package / "sub" / "__pycache__").mkdir()
    (package / "sub" / "__pycache__" / "law.cpython-311.pyc").write_bytes(b"\0")
    import_from("pkg_i15_hash.sub.law", [tmp_path])
    record = module_code("pkg_i15_hash.sub.law")
    assert record["path"] == str(package.resolve())
    assert sorted(record["files"]) == ["__init__.py", "sub/__init__.py", "sub/law.py", "weights.txt"]
    assert record["files"]["sub/law.py"] == hashlib.sha256(b"GAIN = 1\n").hexdigest()
    assert MAX_CODE_FILES >= 1000


def test_a_config_with_a_user_controller_pickles_with_its_folder(tmp_path):
    """A batch worker unpickles the config before it knows any folder: the spec carries its module's."""
    path = _experiment(tmp_path / "p", "pickled_module_i15")
    config = load_experiment(path)
    spec = config.controllers[0]
    function, args = spec.__reduce__()
    assert args[:3] == ("pid", "pickled_module_i15:PIDComputedTorque", str((tmp_path / "p").resolve()))
    again = pickle.loads(pickle.dumps(config))
    assert again == config and again.controllers[0].settings == spec.settings


def test_the_json_schema_takes_module_class_types_and_every_shipped_file():
    jsonschema = pytest.importorskip("jsonschema")
    from dualarm.config import json_schema, load_composed

    validator = jsonschema.Draft202012Validator(json_schema())
    files = sorted((ROOT / "experiments").glob("*.yaml")) + sorted((ROOT / "examples").glob("*/*.yaml"))
    assert len(files) >= 12 and EXAMPLE / "pid.yaml" in files
    for path in files:
        errors = [f"{list(e.path)}: {e.message}" for e in validator.iter_errors(load_composed(path).raw)]
        assert not errors, f"{path}: {errors[:3]}"
    raw = load_composed(EXAMPLE / "pid.yaml").raw
    assert not validator.is_valid({**raw, "controllers": [{"name": "p", "type": "my controllers:PID"}]})
    assert not validator.is_valid({**raw, "nmae": "x"}), "an unknown key is refused"


@pytest.mark.parametrize("text, value", [("1.0e4", 1.0e4), ("1e-3", 1e-3), ("2E5", 2e5), ("+1.5e+2", 150.0),
                                         ("1.0e-3", 1e-3), (".5e1", 5.0)])
def test_yaml_11_exponents_are_floats_to_validate_and_to_the_schema(tmp_path, text, value):
    """PyYAML's YAML 1.1 rules read 1.0e4 as a string: the loader reads it as YAML 1.2 does, so validate
    and the schema see the same number; a quoted "1e-3" is a string to both."""
    jsonschema = pytest.importorskip("jsonschema")
    from dualarm.config import json_schema, load_raw

    path = tmp_path / "q.yaml"
    path.write_text(f"name: q\ncontrollers: [{{name: ftsmc, type: ftsmc}}]\ntiming: {{duration: {text}}}\n"
                    f"plant: {{max_condition: {text}}}\n")
    raw = load_raw(path)
    assert raw["timing"]["duration"] == value and isinstance(raw["timing"]["duration"], float)
    schema = json_schema()
    quoted = {**raw, "plant": {"max_condition": text}}
    assert jsonschema.Draft202012Validator(schema).is_valid({**raw, "timing": {"duration": 1.0}})
    assert not jsonschema.Draft202012Validator(schema).is_valid(quoted)
    with pytest.raises(ConfigError, match=r"q\.yaml: plant\.max_condition: expected a positive number, got "
                                          + f'"{text.replace("+", "[+]").replace(".", "[.]")}"'):
        validate(quoted, "q.yaml")


def test_the_readmes_controller_steps():
    """The README's controller (section "Controllers of your own") as printed: one step on the default plant at
    rest on the path gives finite torques and no commanded acceleration."""
    import numpy as np

    from dualarm.controllers import Measurement, Reference
    from dualarm_plant import ClosedChain, PlantParams

    text = (ROOT / "README.md").read_text()
    section = text[text.index("### Controllers of your own"):]
    code = section[section.index("```python\n") + 10:section.index("```\n", section.index("```python"))]
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    cls = namespace["PDComputedTorque"]
    params = PlantParams()
    ctrl = cls(cls.Settings(), params, 0.8e-3)
    ctrl.reset()
    z = np.array([0.54, 1.4, 0.0])
    q = ClosedChain(params).configuration(z).reshape(6)
    zero = np.zeros(3)
    tau = ctrl.step(0.0, Measurement(z, zero, q, np.zeros(6)), Reference(z, zero, zero))
    assert tau.shape == (6,) and np.all(np.isfinite(tau))
    np.testing.assert_allclose(ctrl.diagnostics(), zero, atol=0, err_msg="no error, no commanded acceleration")
