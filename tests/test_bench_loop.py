"""``dualarm bench loop --json`` prints one JSON line per the issue's keys (figures are not asserted)."""

from __future__ import annotations

import json

import pytest
import yaml

from dualarm.benchmarks import loop
from dualarm.cli import main


def _short_paper(tmp_path):
    """The paper experiment cut to 0.1 s (a bench run of 3 s per controller is too long for a test)."""
    raw = yaml.safe_load(loop.PAPER_TABLE1.read_text())
    raw["timing"]["duration"] = 0.1
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_bench_loop_json_line(fmu_path, tmp_path, capsys, monkeypatch):
    short = _short_paper(tmp_path)
    real = loop.measure
    monkeypatch.setattr(loop, "build_fmu", lambda: fmu_path)
    monkeypatch.setattr(loop, "measure", lambda: real(repeats=2, experiment=short))
    assert main(["bench", "loop", "--json"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    assert set(result["controllers"]) == {"ftsmc", "nn_ftsmc", "ftsmc_integral"}   # the main controllers, no ablation
    steps = result["steps"]
    assert steps == 125 and result["simulated_s"] == pytest.approx(0.1)
    assert result["fmu_backend"] == "native"                          # the default FMU (fmu_path)
    for figures in result["controllers"].values():
        assert figures["status"] == "ok"
        us, rtf = figures["us_per_step"], figures["real_time_factor"]
        assert 0 < us["min"] <= us["median"] and rtf["median"] <= rtf["max"]
        assert 0 < figures["cpu_us_per_step"]["min"] <= figures["cpu_us_per_step"]["median"]
        parts = figures["parts_cpu_us"]
        assert set(parts) == {"fmu", "controller", "loop"} and parts["fmu"] > 0 and parts["controller"] > 0
        assert sum(parts.values()) == pytest.approx(figures["cpu_us_per_step"]["median"], abs=0.05)
        # us_per_step * real_time_factor is the control period (0.8 ms), up to the rounding of both
        assert us["median"] * 1e-6 * rtf["median"] == pytest.approx(0.8e-3, rel=1e-2)


def test_bench_loop_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="repeats must be at least 1"):
        loop.measure(repeats=0)
    with pytest.raises(FileNotFoundError, match="no such experiment file"):
        loop.measure(experiment=tmp_path / "missing.yaml")
