"""Experiment files: every config error names file, key path, expected and found; all listed at once; exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from dualarm.cli import main
from dualarm.config import (ConfigError, ExperimentConfig, apply_overrides, json_schema, load_experiment, load_raw,
                            parse_key, validate)
from dualarm_plant import ClosedChain, PlantParams

TWO_CONTROLLERS = [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}]


def write(tmp_path: Path, content: dict | str, name: str = "exp.yaml") -> Path:
    path = tmp_path / name
    path.write_text(content if isinstance(content, str) else yaml.safe_dump(content, sort_keys=False))
    return path


def base(**extra) -> dict:
    return {"name": "t", "controllers": [dict(c) for c in TWO_CONTROLLERS], **extra}


def run_cli(tmp_path: Path, path: Path, *sets: str) -> tuple[int, Path]:
    """``dualarm run`` with --out inside tmp_path; returns the exit code and the out dir."""
    out = tmp_path / "out"
    args = ["run", str(path), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    return main(args), out


def assert_errors(capsys, code: int, out: Path, *expected: tuple[str, str, str]) -> list[str]:
    """Exit code 2, no output directory, and for each (key path, expected, found) one error line with all three."""
    assert code == 2, "config errors exit with code 2"
    assert not out.exists(), "a config error must not create the output directory"
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    for key, exp, got in expected:
        match = [line for line in lines if f": {key}: " in line]
        assert match, f"no error for {key!r} in {lines}"
        assert any("exp.yaml" in m and exp in m and f"got {got}" in m for m in match), \
            f"error for {key!r} should name the file, {exp!r} and {got!r}: {match}"
    return lines


def test_defaults_are_the_fmu_defaults_and_every_plant_parameter_is_a_key():
    config = validate(base(), "x.yaml")
    assert config.nominal_params() == PlantParams(), "plant defaults = PlantParams() (the FMU's defaults)"
    assert set(PlantParams.__dataclass_fields__) <= set(type(config.plant).model_fields), \
        "every PlantParams field must be overridable in the plant section"
    np.testing.assert_allclose(np.array(config.plant_config().params.link_masses),
                               1.3 * np.array(PlantParams().link_masses), rtol=1e-15,
                               err_msg="the FMU's plant gets 1.3 x the nominal link masses")
    assert config.controllers[0].settings == type(config.controllers[0].settings)(), "controller defaults"


def test_resolved_config_round_trips(tmp_path):
    config = validate(base(plant={"object_mass": 2.0}), "x.yaml")
    dumped = config.model_dump(mode="json")
    assert dumped["controllers"][1]["name"] == "nn_ftsmc" and "rbf" in dumped["controllers"][1], \
        "controllers dump flat: {name, type, ...settings}"
    again = validate(yaml.safe_load(yaml.safe_dump(dumped)), "config.yaml")
    assert again == config, "config.yaml re-validates to the same config"


def test_all_errors_at_once_unknown_key_wrong_type_wrong_length(tmp_path, capsys):
    path = write(tmp_path, base(colour="red", timing={"duration": "long"},
                                plant={"link_lengths": [[1.0, 0.8], [1.0, 0.8, 0.6]]}))
    code, out = run_cli(tmp_path, path)
    lines = assert_errors(capsys, code, out,
                          ("colour", "unknown key", '"red"'),
                          ("timing.duration", "expected a positive number", '"long"'),
                          ("plant.link_lengths", "expected 2 lists (arm 1, arm 2) of 3 positive numbers",
                           "[[1.0, 0.8], [1.0, 0.8, 0.6]]"))
    assert len(lines) == 3, f"exactly the three errors, once each: {lines}"
    assert "expected one of: name, description" in next(l for l in lines if ": colour: " in l), \
        "an unknown key lists the allowed keys"


def test_controller_errors_wrong_length_unknown_type_duplicate_name(tmp_path, capsys):
    path = write(tmp_path, {"name": "t", "controllers": [
        {"name": "a", "type": "ftsmc", "gamma": [300, 600]},
        {"name": "a", "type": "ftsmc"},
        {"name": "b", "type": "pid_magic"},
        {"name": "c", "type": "nn_ftsmc", "rbf": {"nodes": "many", "widht": 3}}]})
    code, out = run_cli(tmp_path, path)
    assert_errors(capsys, code, out,
                  ("controllers[0].gamma", "expected 3 items", "[300, 600]"),
                  ("controllers[1].name", "expected a name not used by another controller", '"a"'),
                  ("controllers[2].type", "expected one of", '"pid_magic"'),
                  ("controllers[3].rbf.nodes", "expected an integer", '"many"'),
                  ("controllers[3].rbf.widht", "unknown key", "3"))


def test_bad_set_path_and_malformed_override(tmp_path, capsys):
    path = write(tmp_path, base())
    code, out = run_cli(tmp_path, path, "controllers.5.K2=3", "name.sub=1", "timing.duration", "controllers.nope.K2=1")
    lines = assert_errors(capsys, code, out,
                          ("controllers", "expected an index 0..1 or a name (ftsmc, nn_ftsmc)", "5"),
                          ("name", "expected a mapping or list to descend into", '"t"'),
                          ("(override)", "expected KEY=VALUE", '"timing.duration"'),
                          ("controllers", "expected an index 0..1", '"nope"'))
    assert all("(--set " in line for line in lines), f"override errors say which --set: {lines}"


def test_unknown_key_through_set_is_an_error_listed_with_the_files_errors(tmp_path, capsys):
    path = write(tmp_path, base(seed=[1]))
    code, out = run_cli(tmp_path, path, "timing.duraton=1.0", "controllers.7.K1=1")
    lines = assert_errors(capsys, code, out, ("timing.duraton", "unknown key", "1.0"),
                          ("seed", "expected an integer", "[1]"),
                          ("controllers", "expected an index 0..1", "7"))
    assert len(lines) == 3, lines


def test_unreachable_waypoint(tmp_path, capsys):
    path = write(tmp_path, base(trajectory={"waypoints": [[0.54, 1.4, 0.0], [3.5, 1.9, 0.3]], "durations": [2.0]},
                                outputs={"animaton": False}))
    code, out = run_cli(tmp_path, path)
    assert_errors(capsys, code, out,
                  ("trajectory.waypoints[1]", "expected a pose both arms can reach", "[3.5, 1.9, 0.3]"),
                  ("outputs.animaton", "unknown key", "false"))


def test_path_through_singular_pose(tmp_path, capsys):
    # Both waypoints are well-conditioned (condition ~ 10-15), but the straight path between them
    # passes close to an elbow singularity of arm 1 (condition in the hundreds mid-way).
    a, b = [1.105, 0.759, 0.424], [0.393, 0.607, 0.005]
    chain = ClosedChain(PlantParams())
    for z in (a, b):
        assert chain.terms(np.array(z), np.zeros(3)).condition() < 30, "waypoints themselves are regular"
    path = write(tmp_path, base(trajectory={"waypoints": [a, b], "durations": [2.0]},
                                plant={"max_condition": 100.0}))
    code, out = run_cli(tmp_path, path)
    assert_errors(capsys, code, out, ("trajectory", "expected a path clear of singular poses", "condition"))
    assert main(["validate", str(path), "--set", "plant.max_condition=1e4"]) == 0, \
        "the same path passes with a looser bound (the check is the bound, not the waypoints)"


def test_sweep_block_refused_by_run_but_valid_for_validate(tmp_path, capsys):
    path = write(tmp_path, base(sweep={"grid": {"timing.control_period": [0.8e-3, 0.9e-3]}}))
    code, out = run_cli(tmp_path, path)
    lines = assert_errors(capsys, code, out, ("sweep", "expected no sweep block", "{"))
    assert "dualarm batch" in lines[0], "the error points to dualarm batch"
    assert main(["validate", str(path)]) == 0, "validate (and the batch) accept a sweep block"


def test_validate_lists_every_file(tmp_path, capsys):
    good = write(tmp_path, base(), "good.yaml")
    bad = write(tmp_path, base(seed="abc"), "bad.yaml")
    assert main(["validate", str(good), str(bad)]) == 2, "any bad file -> exit 2"
    captured = capsys.readouterr()
    assert f"{good}: ok" in captured.out
    assert f"{bad}: seed: expected an integer, got \"abc\"" in captured.err


def test_yaml_errors_and_duplicate_keys(tmp_path):
    dup = write(tmp_path, "name: a\nname: b\ncontrollers: []\n", "dup.yaml")
    with pytest.raises(ConfigError, match=r"dup\.yaml: line 2: expected valid YAML, got duplicate key 'name'"):
        load_raw(dup)
    with pytest.raises(ConfigError, match=r"missing\.yaml: expected a readable experiment file"):
        load_raw(tmp_path / "missing.yaml")


def test_overrides_are_yaml_scalars_never_evaluated():
    raw = base()
    out = apply_overrides(raw, ["controllers.1.K2=[1, 2, 3, 4, 5, 6]", "controllers[0].exponent=1.5",
                                "seed=7", "controllers.nn_ftsmc.rbf.normalised=true", "description=__import__('os')",
                                "timing.control_period=1e-3"], "x.yaml")
    assert raw["controllers"][1] == {"name": "nn_ftsmc", "type": "nn_ftsmc"}, "the input is not modified"
    assert out["controllers"][1]["K2"] == [1, 2, 3, 4, 5, 6]
    assert out["controllers"][0]["exponent"] == 1.5 and out["seed"] == 7
    assert out["controllers"][1]["rbf"] == {"normalised": True}, "missing mappings are created"
    assert out["description"] == "__import__('os')", "a value is a string, never code"
    assert out["timing"]["control_period"] == 1e-3, "1e-3 is read as YAML 1.2 reads it: a float, not a string"
    config = validate(out, "x.yaml")
    assert config.timing.control_period == 1e-3
    assert config.controllers[1].settings.rbf.normalised is True
    assert parse_key("controllers[1].rbf.width") == ["controllers", 1, "rbf", "width"]


def test_uncertainty_per_parameter_and_seeded_random():
    cfg = validate(base(uncertainty={"mass_factor": 1.0, "factors": {"object_mass": 2.0}}), "x.yaml")
    assert cfg.plant_config().params.object_mass == 2.0 and cfg.plant_config().params.link_masses == \
        PlantParams().link_masses
    rand = base(seed=3, uncertainty={"mass_factor": 1.0, "random": {"low": 0.9, "high": 1.1}})
    a, b = validate(rand, "x.yaml").plant_config().params, validate(rand, "x.yaml").plant_config().params
    assert a == b, "seeded draws repeat"
    ratio = a.object_mass / PlantParams().object_mass
    assert 0.9 <= ratio <= 1.1 and ratio != 1.0
    assert validate({**rand, "seed": 4}, "x.yaml").plant_config().params != a, "another seed, other draws"
    with pytest.raises(ConfigError, match=r"x\.yaml: seed: expected an integer seed for uncertainty.random"):
        validate({**rand, "seed": None}, "x.yaml")


def test_ablation_errors_are_found_up_front():
    raw = base(ablations=[{"name": "p", "set": {"timing.control_period": 0.9e-3}},
                          {"name": "bad", "set": {"controllers.1.rbf.nodes": "x", "controllers.9.K1": 1}}])
    with pytest.raises(ConfigError) as info:
        validate(raw, "x.yaml")
    text = "\n".join(info.value.errors)
    assert "ablations[1] (bad): controllers[1].rbf.nodes: expected an integer" in text
    assert "ablations[1] (bad): set: controllers: expected an index 0..1 or a name (ftsmc, nn_ftsmc), got 9" in text
    assert len(info.value.errors) == 2, info.value.errors


def test_baseline_must_name_a_controller():
    with pytest.raises(ConfigError, match=r"x\.yaml: baseline: expected the name of a controller"):
        validate(base(baseline="pid"), "x.yaml")
    assert validate({"name": "t", "controllers": [{"name": "ct", "type": "computed_torque"}]},
                    "x.yaml").baseline_name is None, "default baseline absent: no improvement %"


def test_experiment_files_in_the_repository_validate():
    root = Path(__file__).resolve().parents[1] / "experiments"
    for name, controllers in (("paper_table1.yaml", ["ftsmc", "nn_ftsmc", "ftsmc_integral"]),
                              ("authors_code.yaml", ["ftsmc", "nn_ftsmc"])):
        config = load_experiment(root / name)
        assert isinstance(config, ExperimentConfig) and config.sweep is None
        assert [c.name for c in config.controllers] == controllers


def test_schema_command_prints_json_schema(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == json_schema()
    assert schema["additionalProperties"] is False, "unknown top-level keys are errors for editors too"
    titles = {v["title"] for v in schema["$defs"]["ControllerSpec"]["oneOf"]}
    assert {"ftsmc", "nn_ftsmc", "computed_torque"} <= titles


def test_scalable_fields_are_the_plant_packages():
    import typing

    from dualarm.config import Scalable
    from dualarm_plant import params
    assert set(typing.get_args(Scalable)) == params._SCALABLE, "uncertainty factors name what PlantParams can scale"
