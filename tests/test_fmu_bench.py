"""``dualarm bench plant --json`` prints one JSON line with the agreed keys (figures are not asserted)."""

from __future__ import annotations

import json
import shutil

from dualarm.benchmarks import plant
from dualarm.cli import main


def test_bench_plant_json_line(fmu_path, tmp_path, capsys, monkeypatch):
    shutil.copyfile(fmu_path, tmp_path / "DualArmPlant.fmu")
    real = plant.measure
    monkeypatch.setattr(plant, "measure", lambda: real(blocks=5, block=5, fmu_path=tmp_path / "DualArmPlant.fmu"))
    assert main(["bench", "plant", "--json"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    assert {"plant_step_us", "fmu_step_us", "fmu_overhead"} <= set(result)
    assert result["plant_step_us"] > 0 and result["fmu_step_us"] > 0
    assert abs(result["fmu_overhead"] - (result["fmu_step_us"] / result["plant_step_us"] - 1)) < 1e-3
