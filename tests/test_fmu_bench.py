"""``dualarm bench plant --json`` prints one JSON line with the agreed keys (figures are not asserted)."""

from __future__ import annotations

import json

from dualarm.benchmarks import plant
from dualarm.cli import main


def test_bench_plant_json_line(fmu_path, python_fmu_path, capsys, monkeypatch):
    real = plant.measure
    monkeypatch.setattr(plant, "measure", lambda: real(blocks=5, block=5, c_steps=200))
    assert main(["bench", "plant", "--json"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    assert {"plant_step_us", "python_fmu_step_us", "python_fmu_overhead", "native_fmpy_step_us",
            "native_step_us", "native_speed_up", "point_contact_plant_step_us",
            "point_contact_native_fmpy_step_us"} <= set(result)
    assert all(result[k] > 0 for k in ("plant_step_us", "python_fmu_step_us", "native_fmpy_step_us", "native_step_us"))
    assert abs(result["python_fmu_overhead"] - (result["python_fmu_step_us"] / result["plant_step_us"] - 1)) < 1e-2
