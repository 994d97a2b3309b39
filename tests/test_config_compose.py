"""Composition and overrides: ``extends:`` chains, ``dualarm show``, ``--set`` on sweep keys, renamed
controllers, "did you mean"."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from dualarm.batch.sweep import expand_files
from dualarm.cli import main
from dualarm.config import ConfigError, load_composed, load_experiment
from dualarm.config.extends import MAX_CHAIN, merge

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "paper_table1.yaml"
SWEEP = ROOT / "experiments" / "sweep_uncertainty.yaml"


def _write(path: Path, data: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data))
    return path


def test_merge_merges_mappings_at_every_depth_and_replaces_lists():
    base = {"a": {"b": {"c": 1, "d": 2}, "l": [1, 2, 3]}, "x": 1}
    out = merge(base, {"a": {"b": {"d": 5}, "l": [9]}, "y": None})
    assert out == {"a": {"b": {"c": 1, "d": 5}, "l": [9]}, "x": 1, "y": None}
    assert base["a"]["b"]["d"] == 2, "the base is not modified"


def test_a_chain_of_extends_relative_to_each_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)          # relative paths are the files', not the working directory's
    _write(tmp_path / "base" / "plant.yaml", {"extends": str(PAPER), "timing": {"duration": 0.5}})
    child = _write(tmp_path / "study" / "mine.yaml",
                   {"extends": "../base/plant.yaml", "name": "mine", "ablations": [],
                    "controllers": [{"name": "ftsmc", "type": "ftsmc", "K2": [6, 6, 6, 6, 6, 6]}],
                    "uncertainty": {"mass_factor": 1.5}})
    composed = load_composed(child)
    assert composed.files == (child, child.parent / "../base/plant.yaml",
                              tmp_path / "base" / str(PAPER))
    assert composed.source == f"{child} (extends {tmp_path / 'base' / 'plant.yaml'}, {PAPER})", "'..' folded away"
    config = load_experiment(child, ["timing.control_period=0.001"])
    paper = load_experiment(PAPER)
    assert config.name == "mine" and config.timing.duration == 0.5 and config.timing.control_period == 0.001
    assert [c.name for c in config.controllers] == ["ftsmc"], "a list replaces the one it extends"
    assert config.uncertainty.mass_factor == 1.5
    assert config.disturbance == paper.disturbance and config.trajectory == paper.trajectory, "the rest is inherited"
    assert config.controllers[0].settings.K2 == (6,) * 6
    assert config.controllers[0].settings.K3 == paper.controllers[0].settings.K3, "settings the child left out"


def test_an_error_in_a_composed_file_names_every_file(tmp_path):
    base = _write(tmp_path / "base.yaml", {"name": "b", "controllers": [{"name": "f", "type": "ftsmc"}],
                                           "timing": {"duraton": 1}})
    child = _write(tmp_path / "child.yaml", {"extends": "base.yaml", "baseline": None})
    with pytest.raises(ConfigError) as err:
        load_experiment(child)
    assert err.value.errors == [f"{child} (extends {base}): timing.duraton: unknown key (expected one of: duration, "
                                f'control_period, plant_step), got 1 (did you mean "duration"?)']


def test_cycles_long_chains_and_missing_files_are_refused_naming_the_files(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    _write(a, {"extends": "b.yaml"})
    _write(b, {"extends": "a.yaml"})
    with pytest.raises(ConfigError) as err:
        load_composed(a)
    assert err.value.errors == [f"{b}: extends: expected a file not already in the chain, got a cycle: "
                                f"{a} -> {b} -> {tmp_path / 'a.yaml'}"]
    _write(a, {"extends": "a.yaml"})
    with pytest.raises(ConfigError, match="got a cycle"):
        load_composed(a)
    for i in range(MAX_CHAIN + 1):
        _write(tmp_path / f"c{i}.yaml", {"extends": f"c{i + 1}.yaml"} if i < MAX_CHAIN else {"name": "end"})
    load_composed(tmp_path / "c1.yaml")       # MAX_CHAIN files: allowed
    with pytest.raises(ConfigError) as err:
        load_composed(tmp_path / "c0.yaml")
    (line,) = err.value.errors
    assert line.startswith(f"{tmp_path / f'c{MAX_CHAIN - 1}.yaml'}: extends: expected at most {MAX_CHAIN} files in "
                           f"a chain of extends (the limit), got more: {tmp_path / 'c0.yaml'} -> "), line
    _write(a, {"extends": "nowhere.yaml"})
    with pytest.raises(ConfigError) as err:
        load_composed(a)
    assert err.value.errors == [f"{a}: extends: {tmp_path / 'nowhere.yaml'}: expected a readable experiment file, "
                                f"got No such file or directory"]
    _write(a, {"extends": ["b.yaml"]})
    with pytest.raises(ConfigError, match=r"a\.yaml: extends: expected the path of another experiment file"):
        load_composed(a)


def test_show_prints_the_resolved_experiment_and_it_validates_again(tmp_path, capsys):
    child = _write(tmp_path / "s.yaml", {"extends": str(PAPER), "name": "shown"})
    assert main(["show", str(child), "--set", "timing.duration=0.5", "--set", "ablations=[]"]) == 0
    text = capsys.readouterr().out
    shown = yaml.safe_load(text)
    assert shown["name"] == "shown" and shown["timing"]["duration"] == 0.5 and "extends" not in shown
    assert "  link_lengths: [[1.0, 0.8, 0.6], [1.0, 0.8, 0.6]]\n" in text, "lists of numbers on one line"
    again = _write(tmp_path / "again.yaml", shown)
    assert load_experiment(again) == load_experiment(child, ["timing.duration=0.5", "ablations=[]"])
    assert main(["show", str(child), "--set", "timing.duraton=1"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "timing.duraton: unknown key" in captured.err


def test_set_reaches_sweep_grid_zip_and_case_keys():
    runs = expand_files([SWEEP], ["sweep.grid.uncertainty.mass_factor=[1.0, 1.3]", "sweep.seeds=2"])
    assert [(r.params, r.seed is not None) for r in runs][:2] == [({"uncertainty.mass_factor": 1.0}, True),
                                                                  ({"uncertainty.mass_factor": 1.3}, True)]
    assert len(runs) == 4
    runs = expand_files([SWEEP], ["sweep.grid.disturbance.scale=[0, 2]", "sweep.seeds=1"])
    assert len(runs) == 7 * 2 and set(runs[0].params) == {"uncertainty.mass_factor", "disturbance.scale"}
    runs = expand_files([SWEEP], ["sweep.grid={}", "sweep.seeds=1",
                                  "sweep.zip=[{disturbance.scale: [0, 1]}]", "sweep.zip.0.uncertainty.mass_factor=[1, 2]"])
    assert [r.params for r in runs] == [{"disturbance.scale": 0, "uncertainty.mass_factor": 1},
                                        {"disturbance.scale": 1, "uncertainty.mass_factor": 2}]
    with pytest.raises(ConfigError) as err:
        expand_files([SWEEP], ["sweep.grid.mass_factor=[1, 2]", "sweep.seeds=1", "sweep.grid.uncertainty.mass_factor=[1]"])
    assert all('(did you mean "uncertainty.mass_factor"?)' in e for e in err.value.errors), err.value.errors


def test_renaming_a_controller_by_set_renames_what_refers_to_it():
    config = load_experiment(PAPER, ["controllers.ftsmc.name=fb"])
    assert config.baseline == "fb" and config.baseline_name == "fb"
    assert config.paper_controllers["ftsmc"] == "fb"
    renamed = [ab.set for ab in config.ablations if any(k.startswith("controllers.fb.") for k in ab.set)]
    assert renamed, "an ablation's key addressing ftsmc by name now addresses fb"
    with pytest.raises(ConfigError) as err:
        load_experiment(PAPER, ["controllers.ftsmc.name=f b"])
    assert err.value.errors == [f"{PAPER}: controllers[0].name: expected a name of letters, digits, '_', '.', '-' "
                                f'(starting with a letter or digit), got "f b"'], "one error, not three"
    with pytest.raises(ConfigError) as err:
        load_experiment(PAPER, ["baseline=nn_ftsmcc"])
    assert err.value.errors == [f"{PAPER}: baseline: expected the name of a controller (ftsmc, nn_ftsmc, "
                                f'ftsmc_integral) or null, got "nn_ftsmcc" (did you mean "nn_ftsmc"?)']


def test_did_you_mean_for_types_names_and_keys():
    with pytest.raises(ConfigError) as err:
        load_experiment(PAPER, ["controllers.0.type=ftsmcc", "controllers.nn_ftmsc.K2=1", "plant.link_mass=1"])
    text = "\n".join(err.value.errors)
    assert 'got "ftsmcc" (did you mean "ftsmc"' in text
    assert 'got "nn_ftmsc" (did you mean "nn_ftsmc"' in text
    assert 'plant.link_mass: unknown key' in text and '(did you mean "link_masses"' in text


def test_the_shipped_extends_example_sweeps_paper_table1():
    example = ROOT / "examples" / "extends" / "paper_mass_sweep.yaml"
    runs = expand_files([example])
    assert [r.params for r in runs] == [{"uncertainty.mass_factor": f} for f in (1.0, 1.3, 1.6)]
    paper = load_experiment(PAPER)
    assert runs[0].config.controllers == paper.controllers and runs[0].config.ablations == ()
    assert runs[0].config.outputs.stability == paper.outputs.stability and runs[0].config.name == "paper_mass_sweep"


def test_a_string_that_reads_as_a_number_is_quoted_when_written(tmp_path):
    """config.yaml (and dualarm show) quote "1e3": the loader reads an unquoted 1e3 as a float (YAML 1.2)."""
    from dualarm.config import load_raw
    from dualarm.results import write_config

    path = write_config(tmp_path / "config.yaml", {"name": "1e3", "description": "2.5E-3", "seed": 1e-3})
    assert load_raw(path) == {"name": "1e3", "description": "2.5E-3", "seed": 1e-3}
    assert yaml.safe_load(path.read_text()) == load_raw(path), "PyYAML's own loader reads the same"


def test_a_sweep_error_shared_by_runs_is_listed_once():
    with pytest.raises(ConfigError) as err:
        expand_files([SWEEP], ["sweep.grid.mass_factor=[1, 2]", "sweep.seeds=1"])
    assert len(err.value.errors) == 2, err.value.errors     # "got 1" and "got 2", each once for 7 mass factors
    assert err.value.errors[0].endswith('got 1 (did you mean "uncertainty.mass_factor"?) (also runs 2, 4, 6, 8, '
                                        '10, 12)'), err.value.errors
