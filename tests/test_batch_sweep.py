"""Sweep expansion: grid sizes, ranges, zipped keys, Monte Carlo seeds, and the errors of bad sweeps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from dualarm.batch.store import run_id
from dualarm.batch.sweep import derive_seeds, expand_files, expand_raw, range_values, sweep_points
from dualarm.config import ConfigError

BASE = {"name": "sweep_test",
        "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
        "timing": {"duration": 0.05}, "outputs": {"animation": False}}


def test_ranges_by_num_and_by_step_include_both_ends():
    assert_allclose(range_values({"start": 1.0, "stop": 1.6, "num": 7}), [1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6],
                    rtol=0, atol=1e-15, err_msg="linspace of 7 points from 1.0 to 1.6")
    assert_allclose(range_values({"start": 0, "stop": 10, "step": 2.5}), [0, 2.5, 5, 7.5, 10],
                    rtol=0, atol=0, err_msg="start + k*step, stop on the grid is included")
    # 0.1 is not exact in binary: 0 + 3*0.1 = 0.30000000000000004 > 0.3 must still count as the end point
    assert len(range_values({"start": 0, "stop": 0.3, "step": 0.1})) == 4
    assert range_values({"start": 0, "stop": 1, "step": 0.4}) == [0.0, 0.4, 0.8]
    assert range_values([3, "a", [1, 2]]) == [3, "a", [1, 2]]


def test_grid_is_the_product_and_zip_groups_vary_together():
    sweep = {"grid": {"a": [1, 2, 3], "b": {"start": 0, "stop": 1, "num": 2}},
             "zip": [{"c": [10, 20], "d": ["x", "y"]}]}
    points = sweep_points(sweep)
    assert len(points) == 3 * 2 * 2
    assert {(p["c"], p["d"]) for p in points} == {(10, "x"), (20, "y")}, "zipped keys change together"
    assert len({tuple(sorted(p.items())) for p in points}) == len(points), "every point distinct"
    assert sweep_points({}) == [{}]


def test_seeds_are_reproducible_distinct_and_from_seedsequence():
    seeds = derive_seeds(7, 10)
    assert seeds == derive_seeds(7, 10), "same entropy, same seeds"
    assert len(set(seeds)) == 10
    assert seeds != derive_seeds(8, 10)
    expected = [int(c.generate_state(1, dtype=np.uint32)[0]) for c in np.random.SeedSequence(7).spawn(10)]
    assert seeds == expected
    assert derive_seeds(None, 3) == derive_seeds(0, 3), "a file without seed uses entropy 0"


def test_expansion_writes_values_and_seeds_into_each_resolved_config():
    raw = dict(BASE, seed=11, sweep={"grid": {"uncertainty.mass_factor": [1.0, 1.3]},
                                     "zip": [{"disturbance.scale": [0.0, 2.0], "controllers.nn_ftsmc.K3": [[40, 40, 40], [60, 60, 60]]}],
                                     "seeds": 2})
    runs = expand_raw(raw, Path("s.yaml"))
    assert len(runs) == 2 * 2 * 2
    seeds = derive_seeds(11, 2)
    for run in runs:
        cfg = run.config
        assert cfg.sweep is None, "an expanded run has no sweep block"
        assert cfg.seed == run.seed and run.seed in seeds
        assert cfg.uncertainty.mass_factor == run.params["uncertainty.mass_factor"]
        assert cfg.disturbance.scale == run.params["disturbance.scale"]
        nn = next(c for c in cfg.controllers if c.name == "nn_ftsmc")
        assert list(nn.settings.K3) == run.params["controllers.nn_ftsmc.K3"]
    # common random numbers: each grid point gets the same seeds
    by_point = {}
    for run in runs:
        by_point.setdefault(tuple(sorted((k, str(v)) for k, v in run.params.items())), []).append(run.seed)
    assert all(v == seeds for v in by_point.values())
    assert [r.seed for r in runs[:4]] == [seeds[0]] * 4, "seed-major: the whole grid with the first seed first"
    ids = {run_id(r.config, "f" * 64) for r in runs}
    assert len(ids) == len(runs), "distinct configs get distinct run ids"
    assert run_id(runs[0].config, "f" * 64) != run_id(runs[0].config, "e" * 64), "the FMU hash is in the id"
    again = expand_raw(raw, Path("s.yaml"))
    assert [run_id(r.config, "f" * 64) for r in again] == [run_id(r.config, "f" * 64) for r in runs]


def test_file_without_sweep_is_one_run(tmp_path):
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(BASE))
    runs = expand_files([path], ["timing.duration=0.04"])
    assert len(runs) == 1 and runs[0].params == {} and runs[0].seed is None
    assert runs[0].config.timing.duration == 0.04, "--set applies before expansion"


def test_every_error_of_every_file_is_listed(tmp_path):
    bad_key = tmp_path / "bad_key.yaml"
    bad_key.write_text(yaml.safe_dump(dict(BASE, sweep={"grid": {"controllers.nope.K3": [[1, 1, 1]]}})))
    bad_value = tmp_path / "bad_value.yaml"
    bad_value.write_text(yaml.safe_dump(dict(BASE, sweep={"grid": {"uncertainty.mass_factor": [1.0, -1.0]}})))
    bad_zip = tmp_path / "bad_zip.yaml"
    bad_zip.write_text(yaml.safe_dump(dict(BASE, sweep={"zip": [{"a": [1, 2], "b": [1]}]})))
    with pytest.raises(ConfigError) as info:
        expand_files([bad_key, bad_value, bad_zip])
    errors = info.value.errors
    assert any(str(bad_key) in e and "nope" in e for e in errors), errors
    assert any(str(bad_value) in e and "mass_factor" in e and "-1.0" in e for e in errors), errors
    assert any(str(bad_zip) in e and "zip" in e for e in errors), errors
    assert not any("mass_factor=1.0," in e for e in errors), "the valid run of bad_value is not an error"


def test_path_check_is_per_geometry_across_a_sweep():
    # runs 0 and 2 share the default geometry, run 1 has shorter plant links: only run 1 fails,
    # so the path check's memo tells geometries apart and is reused for an equal one
    sweep = {"grid": {"uncertainty.factors.link_lengths": [1.0, 0.7, 1.0], "uncertainty.mass_factor": [1.0, 1.5]}}
    with pytest.raises(ConfigError) as info:
        expand_raw(dict(BASE, sweep=sweep), Path("g.yaml"))
    errors = info.value.errors
    assert errors and all("link_lengths=0.7," in e and "(plant geometry)" in e for e in errors), errors
    assert {e.split("]: ")[0] for e in errors} == {"g.yaml [run 2: uncertainty.factors.link_lengths=0.7, "
                                                    "uncertainty.mass_factor=1.0"}
    assert all(e.endswith(" (also run 3)") for e in errors), "run 3's same errors are named, not repeated"
    assert any("trajectory.waypoints[0]: expected a pose both arms can reach (plant geometry)" in e
               for e in errors), errors


def test_cases_are_named_conditions_one_run_each():
    cases = [{"name": "heavy", "set": {"uncertainty.factors": {"object_mass": 3.0}}},
             {"name": "noise", "set": {"seed": 5, "disturbance": {"kind": "noise"}}},
             {"name": "plain", "set": {}}]
    raw = dict(BASE, seed=11, sweep={"cases": cases, "grid": {"disturbance.scale": [1.0, 2.0]}})
    runs = expand_raw(raw, Path("s.yaml"))
    assert len(runs) == 3 * 2
    assert [r.params["case"] for r in runs] == ["heavy", "heavy", "noise", "noise", "plain", "plain"]
    by_case = {r.params["case"]: r.config for r in runs}
    assert by_case["heavy"].uncertainty.factors == {"object_mass": 3.0}
    assert by_case["noise"].disturbance.kind == "noise" and by_case["plain"].disturbance.kind == "authors"
    assert by_case["noise"].disturbance.scale in (1.0, 2.0), "the grid applies on top of the case"
    assert by_case["noise"].seed == 5 and by_case["plain"].seed == 11, "a case that sets the seed fixes it"
    assert [r.seed for r in runs if r.params["case"] == "noise"] == [5, 5]


def test_bad_cases_are_config_errors_naming_the_case():
    raw = dict(BASE, sweep={"cases": [{"name": "a", "set": {}}, {"name": "a", "set": {}}]})
    with pytest.raises(ConfigError, match="cases with distinct names, got a more than once"):
        expand_raw(raw, Path("s.yaml"))
    raw = dict(BASE, sweep={"cases": [{"name": "bad", "set": {"controllers.9.K1": 1, "name": "x"}}]})
    with pytest.raises(ConfigError) as info:
        expand_raw(raw, Path("s.yaml"))
    text = "\n".join(info.value.errors)
    assert "sweep.cases (bad): set: controllers: expected an index 0..1" in text and "sweep.cases (bad): set.name: expected a key" in text
