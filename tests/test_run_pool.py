"""dualarm run's job on worker processes gives the run folder that one process gives."""

import json
from pathlib import Path

from dualarm.config import load_experiment
from dualarm.experiment import run_experiment

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper_table1.yaml"


def test_workers_and_one_process_write_the_same_results(tmp_path, fmu_path):
    # one ablation that repeats the main run for ftsmc (its inputs are equal: run once) and changes nn_ftsmc
    config = load_experiment(PAPER, ["timing.duration=0.03", "outputs.plots=[x, object_wrench]",
                                     "outputs.stability=false",
                                     "ablations=[{name: g, set: {controllers.nn_ftsmc.Gamma: 100.0}}]"])
    alone = run_experiment(config, tmp_path / "one", fmu_path=fmu_path, jobs=1)
    pooled = run_experiment(config, tmp_path / "two", fmu_path=fmu_path, jobs=2)
    for result in (alone, pooled):
        result.metrics.pop("wall_time_s")
    assert json.dumps(alone.metrics, sort_keys=True) == json.dumps(pooled.metrics, sort_keys=True)
    for name in ("ftsmc", "nn_ftsmc", "ftsmc_integral"):
        assert (tmp_path / "one" / "timeseries" / f"{name}.csv").read_bytes() == \
            (tmp_path / "two" / "timeseries" / f"{name}.csv").read_bytes(), name
    one, two = (sorted(p.relative_to(d).as_posix() for p in d.rglob("*")) for d in (tmp_path / "one", tmp_path / "two"))
    assert one == two and "plots/fig6_object_wrench.png" in one and "animation.gif" in one
    assert alone.metrics["networks"].keys() == {"nn_ftsmc"}, "the network analysis comes back from the worker"
    # versions.json: the FMU the workers loaded, the model library, provenance and run key as one process records
    made = [json.loads((tmp_path / d / "versions.json").read_text()) for d in ("one", "two")]
    for versions in made:
        assert versions.pop("time") and versions["run_key"] and versions["fmu_sha256"] != "unknown"
    assert made[0] == made[1]
    assert alone.versions["fmu_sha256"] == pooled.versions["fmu_sha256"] == made[1]["fmu_sha256"]
