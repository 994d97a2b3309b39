"""Fake batch sessions for tests/test_batch_runs.py: they write a run directory without simulating.

In a module of their own (not the test file) so that a spawned worker, which imports the module
of its session factory, imports only this light module and not the test file's pandas and pytest.

The fake writes a run directory like ``run_experiment`` does (temp dir + rename) with metrics that
are a known function of the config. Behaviour by ``disturbance.scale``: 5 -> a controller diverges
(status diverged), 7 -> the run raises, 9 -> the worker process dies (``os._exit``), 11 -> the worker
sends SIGTERM to its parent (the batch) and finishes its run, 13 -> a controller oscillates.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path

from dualarm.experiment import run_status
from dualarm.results import atomic_run_dir

NN_RATIO = 0.4     # the fake NN-FTSMC's RMSE / FTSMC's: improvement 60 %

#: A stand-in FMU source hash and a two-controller experiment that the fakes run in no time.
FMU_SHA = "0" * 64
BASE = {"name": "fake",
        "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
        "timing": {"duration": 0.05}, "outputs": {"animation": False}}


@dataclass
class FakeResult:
    out_dir: Path
    metrics: dict
    failed: bool
    errors: list[str] = field(default_factory=list)

    @property
    def status(self) -> str:
        return run_status(m["status"] for m in self.metrics["controllers"].values())


def fake_rmse(config) -> dict[str, float]:
    """FTSMC's RMSE in the fake: proportional to the mass factor, varying with the seed."""
    base = 1e-5 * config.uncertainty.mass_factor * (1.0 + (config.seed or 0) % 97 / 100.0)
    return {"x": base, "y": 2 * base, "theta": 3 * base}


class FakeSession:
    """A session that writes metrics.json and versions.json and never simulates."""

    def __init__(self, fmu_path: Path) -> None:
        self.fmu_sha256 = hashlib.sha256(Path(fmu_path).read_bytes()).hexdigest()
        self.runs = 0

    def run(self, config, out_dir: Path) -> FakeResult:
        scale = config.disturbance.scale
        if scale == 7:
            raise RuntimeError("fake run raised")
        if scale == 9:
            os._exit(3)
        if scale == 11:
            os.kill(multiprocessing.parent_process().pid, signal.SIGTERM)   # the batch, not the fork server
        self.runs += 1
        ref = fake_rmse(config)
        diverged = scale == 5
        nn_status = "diverged" if diverged else "oscillating" if scale == 13 else "ok"
        controllers = {
            "ftsmc": {"status": "ok", "error": None, "t_end": config.timing.duration, "rmse": ref,
                      "max_abs_error": {k: 2 * v for k, v in ref.items()}, "rms_torque": 1.0, "rms_internal_force": 2.0},
            "nn_ftsmc": {"status": nn_status, "error": "fake divergence" if diverged else None,
                         "t_end": config.timing.duration, "rmse": {k: NN_RATIO * v for k, v in ref.items()},
                         "max_abs_error": {k: v for k, v in ref.items()}, "rms_torque": 1.5, "rms_internal_force": 2.5},
        }
        metrics = {"baseline": "ftsmc", "controllers": controllers,
                   "improvement_pct": {"nn_ftsmc": {k: 100 * (1 - NN_RATIO) for k in ref}}, "ablations": []}
        with atomic_run_dir(out_dir) as tmp:      # as run_experiment writes: a worker stopped mid-write leaves no name taken
            (tmp / "metrics.json").write_text(json.dumps(metrics))
            (tmp / "versions.json").write_text(json.dumps({"fmu_sha256": self.fmu_sha256, "worker_runs": self.runs}))
        return FakeResult(out_dir, metrics, nn_status != "ok", [] if nn_status == "ok" else [f"nn_ftsmc: {nn_status} in the fake"])

    def close(self) -> None:
        pass


class BrokenSession:
    """A session whose FMU cannot be loaded."""

    def __init__(self, fmu_path: Path) -> None:
        raise OSError(f"cannot load {fmu_path.name}")
