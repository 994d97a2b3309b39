"""``dualarm bench plant``: µs per 1 ms plant step in-process and through the FMU, and the FMU's overhead.

In-process: ``Plant.step`` then ``Plant.outputs()``. The plant computes its outputs lazily, while
the FMU computes them every step because its host reads them, so both sides include them and the
overhead is the FMU's; ``Plant.step`` alone is reported too, and ``Plant.step_floats`` then
``Plant.output_floats`` (the physics on Python floats, no array at either end: what the slave
runs inside the FMU). Through the FMU: ``PlantFMU.step`` (all inputs in one ``fmi2SetReal``, then
``fmi2DoStep``) plus ``PlantFMU.read`` (all outputs in one ``fmi2GetReal``), i.e. fmpy's
``FMU2Slave`` functions. Time is this process's CPU time (other processes on a shared machine do
not count), over blocks of ``block`` steps, interleaved so that cache and frequency effects hit
both alike; the figures are medians over the blocks.

The FMU runs its own copy of the plant package, and the first steps after a switch between the
two copies run on cold caches (10-15 µs a switch, either way, measured with blocks in random
order). The blocks go FMU, in-process with outputs, floats, bare step: each of the two compared
blocks follows a block of the other copy, so both pay the switch.

The chain is held at rest (g = 0, zero torques): a step's cost does not depend on the state.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np
from dualarm_plant import Plant, flat

from ..fmi import PlantFMU
from ..fmu_build import DEFAULT_OUT, build_fmu

H = 1e-3
PARAMETERS = {"gravity": 0.0}


def measure(blocks: int = 150, block: int = 20, fmu_path: Path = DEFAULT_OUT) -> dict:
    """Median µs per 1 ms step, in-process and through the FMU (built on demand at ``fmu_path``).

    Returns
    -------
    dict
        ``{"plant_step_us", "fmu_step_us", "fmu_overhead", "plant_step_without_outputs_us",
        "plant_step_floats_us"}``; ``fmu_overhead`` is ``fmu_step_us / plant_step_us - 1`` (0.2
        means 20 % slower).
    """
    plant = Plant(flat.unflatten(PARAMETERS))
    tau = np.zeros(6)
    tau_d = np.zeros(6)
    tau_floats = tau.tolist()
    tau_d_floats = tau_d.tolist()
    clock = time.process_time_ns
    plant_ns, fmu_ns, bare_ns, floats_ns = [], [], [], []
    with PlantFMU(build_fmu(fmu_path)) as fmu:
        fmu.initialize(PARAMETERS)
        for b in range(blocks):
            t0 = clock()
            for k in range(b * block, (b + 1) * block):
                fmu.step(k * H, H, tau, tau_d)
                fmu.read()
            t1 = clock()
            for _ in range(block):
                plant.step(tau, tau_d, H)
                plant.outputs()
            t2 = clock()
            for _ in range(block):
                plant.step_floats(tau_floats, tau_d_floats, H)
                plant.output_floats()
            t3 = clock()
            for _ in range(block):
                plant.step(tau, tau_d, H)
            t4 = clock()
            fmu_ns.append(t1 - t0)
            plant_ns.append(t2 - t1)
            floats_ns.append(t3 - t2)
            bare_ns.append(t4 - t3)
    plant_step = statistics.median(plant_ns) / block * 1e-3
    fmu_step = statistics.median(fmu_ns) / block * 1e-3
    return {"plant_step_us": round(plant_step, 2), "fmu_step_us": round(fmu_step, 2),
            "fmu_overhead": round(fmu_step / plant_step - 1.0, 4),
            "plant_step_without_outputs_us": round(statistics.median(bare_ns) / block * 1e-3, 2),
            "plant_step_floats_us": round(statistics.median(floats_ns) / block * 1e-3, 2)}
