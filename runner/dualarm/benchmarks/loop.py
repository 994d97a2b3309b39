"""``dualarm bench loop``: the paper experiment's closed loops through the default FMU, per control step.

For each main controller of ``experiments/paper_table1.yaml`` (not the ablations), the wall time of
:func:`dualarm.experiment.simulate` (the whole of it: controller set-up, the time loop, scoring)
through one open :class:`dualarm.fmi.PlantFMU` of ``build_fmu()``'s FMU, the grid shared as
``dualarm run`` shares it. ``us_per_step`` is that time over the run's K control periods (K FMU steps,
K + 1 controller calls), so that ``us_per_step * real_time_factor`` is the control period;
``real_time_factor`` is simulated seconds (K periods) over wall seconds. The runs are
repeated, the controllers interleaved (so that load from other processes hits both alike); every
figure is given as the median and the best of the repeats (on a shared machine the best is the
steadier one), with the 1-minute load average before and after. ``cpu_us_per_step`` is the same with
this process's CPU time instead of wall time: what an unloaded core would give (other processes on
a busy machine stretch the wall time, not this).

``parts_cpu_us`` splits the CPU time per step: ``fmu`` is the FMU alone (``PlantFMU.step`` and
``read``) replaying the run's torques, ``controller`` the controller alone (a fresh one, ``step`` and
``diagnostics``) replaying the run's measurements and references, both from the run's own timeseries
(so the same arithmetic as in the loop); ``loop`` is the rest of ``simulate`` (the time loop's own work,
set-up and scoring).
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path
from typing import Any


from ..config import ControllerSpec, ExperimentConfig, load_experiment
from ..experiment import ControllerRun, _Grid, simulate
from ..fmi import PlantFMU
from ..replay import columns, recorded_inputs
from dualarm_fmu.build import build_fmu, build_info

PAPER_TABLE1 = Path(__file__).resolve().parents[3] / "experiments" / "paper_table1.yaml"


def measure(repeats: int = 5, experiment: Path = PAPER_TABLE1) -> dict[str, Any]:
    """Time ``simulate`` for each controller of ``experiment``, ``repeats`` times each.

    Parameters
    ----------
    repeats : runs per controller (at least 1)
    experiment : the experiment file (default: the repository's ``experiments/paper_table1.yaml``)

    Returns
    -------
    dict
        ``{"controllers": {name: {"us_per_step": {"median", "min"}, "real_time_factor": {"median", "max"},
        "cpu_us_per_step": {"median", "min"}, "parts_cpu_us": {"fmu", "controller", "loop"}, "status"}}, "steps", "simulated_s", "control_period_s",
        "repeats", "fmu", "fmu_backend", "load_average_1min": {"before", "after"}}``; ``status`` is the
        run's (a diverged run stops early, and its figures then cover fewer steps).

    Raises
    ------
    ValueError
        If ``repeats`` < 1.
    FileNotFoundError
        If the experiment file does not exist (e.g. an installed package without the repository).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    if not Path(experiment).is_file():
        raise FileNotFoundError(f"{experiment}: no such experiment file (bench loop runs the repository's "
                                "experiments/paper_table1.yaml)")
    config = load_experiment(experiment)
    grid = _Grid.of(config)
    steps = config.timing.steps
    simulated = steps * config.timing.control_period
    fmu_path = build_fmu()
    load_before = os.getloadavg()[0]
    walls: dict[str, list[float]] = {spec.name: [] for spec in config.controllers}
    cpus: dict[str, list[float]] = {spec.name: [] for spec in config.controllers}
    fmu_cpus: dict[str, list[float]] = {spec.name: [] for spec in config.controllers}
    controller_cpus: dict[str, list[float]] = {spec.name: [] for spec in config.controllers}
    status: dict[str, str] = {}
    with PlantFMU(fmu_path) as fmu:
        for _ in range(repeats):
            for spec in config.controllers:
                start, start_cpu = time.perf_counter(), time.process_time()
                run = simulate(fmu, spec, config, grid)
                walls[spec.name].append(time.perf_counter() - start)
                cpus[spec.name].append(time.process_time() - start_cpu)
                status[spec.name] = run.metrics["status"]
                fmu_cpus[spec.name].append(_fmu_alone(fmu, run, config, grid))
                controller_cpus[spec.name].append(_controller_alone(spec, run, config))
    controllers = {}
    for name, seconds in walls.items():
        controllers[name] = {
            "us_per_step": _per_step(seconds, steps),
            "real_time_factor": {"median": round(simulated / statistics.median(seconds), 2),
                                 "max": round(simulated / min(seconds), 2)},
            "cpu_us_per_step": _per_step(cpus[name], steps),
            "parts_cpu_us": _parts(cpus[name], fmu_cpus[name], controller_cpus[name], steps),
            "status": status[name]}
    return {"controllers": controllers, "steps": steps, "simulated_s": simulated,
            "control_period_s": config.timing.control_period, "repeats": repeats, "fmu": str(fmu_path),
            "fmu_backend": (build_info(fmu_path) or {}).get("backend", "unknown"),
            "load_average_1min": {"before": round(load_before, 2), "after": round(os.getloadavg()[0], 2)}}


def _per_step(seconds: list[float], steps: int) -> dict[str, float]:
    """Median and minimum of run times (s) as µs per step."""
    return {"median": round(statistics.median(seconds) / steps * 1e6, 2), "min": round(min(seconds) / steps * 1e6, 2)}


def _parts(total: list[float], fmu: list[float], controller: list[float], steps: int) -> dict[str, float]:
    """Median CPU µs per step of the FMU, the controller and the rest (the loop) of ``simulate``."""
    fmu_us, controller_us = statistics.median(fmu) / steps * 1e6, statistics.median(controller) / steps * 1e6
    return {"fmu": round(fmu_us, 2), "controller": round(controller_us, 2),
            "loop": round(statistics.median(total) / steps * 1e6 - fmu_us - controller_us, 2)}


def _fmu_alone(fmu: PlantFMU, run: ControllerRun, config: ExperimentConfig, grid: _Grid) -> float:
    """CPU seconds of the FMU's part of a run: initialize, then every step and read with the run's torques."""
    tau, h = columns(run.header, run.data, "tau", 6), config.timing.control_period
    times = grid.t.tolist()
    start = time.process_time()
    fmu.initialize(grid.parameters)
    fmu.read()
    for k in range(len(tau) - 1):
        fmu.step(times[k], h, tau[k], grid.tau_d[k])
        fmu.read()
    return time.process_time() - start


def _controller_alone(spec: ControllerSpec, run: ControllerRun, config: ExperimentConfig) -> float:
    """CPU seconds of the controller's part of a run: a fresh controller stepped through the run's measurements."""
    times, measurements, references = recorded_inputs(config, run.header, run.data)
    start = time.process_time()
    controller = spec.cls(spec.settings, config.nominal_params(), config.timing.control_period)
    controller.reset()
    for k in range(len(times)):
        controller.step(times[k], measurements[k], references[k])
        controller.diagnostics()
    return time.process_time() - start
