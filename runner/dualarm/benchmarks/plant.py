"""``dualarm bench plant``: µs per 1 ms plant step, in-process, through each FMU backend, and from C.

- ``plant_step_us``: the numpy reference, ``Plant.step`` then ``Plant.outputs()`` (the FMUs compute their
  outputs every step because their host reads them, so the in-process side includes them);
  ``plant_step_without_outputs_us`` is ``Plant.step`` alone, ``plant_step_floats_us`` the float entry
  points ``Plant.step_floats`` + ``Plant.output_floats`` (what the pythonfmu slave runs).
- ``python_fmu_step_us``: the pythonfmu FMU through ``PlantFMU.step`` (all inputs in one ``fmi2SetReal``,
  then ``fmi2DoStep``) plus ``PlantFMU.read`` (all outputs in one ``fmi2GetReal``), fmpy's ``FMU2Slave``;
  ``python_fmu_overhead = python_fmu_step_us / plant_step_us - 1``.
- ``native_fmpy_step_us``: the native FMU the same way (target <= 15).
- ``native_step_us``: the native FMU from C, ``fmi2SetReal`` + ``fmi2DoStep`` + ``fmi2GetReal`` timed in a
  C loop (``fmu_loop.c``, compiled on first use; target <= 3).
- ``point_contact_plant_step_us``, ``point_contact_native_fmpy_step_us``: the same as ``plant_step_us`` and
  ``native_fmpy_step_us`` with the point-contact grasp (``grasp = 1``: 12 states, a 6x3 least squares).

Time is this process's CPU time (other processes on a shared machine do not count). The Python-side
figures are medians over interleaved blocks of ``block`` steps, so that cache and frequency effects hit
every side alike; each block follows a block of another copy of the code, so all pay the switch (10-15
µs of cold caches, measured). The chain is held at rest (g = 0, zero torques): a step's cost does not
depend on the state.
"""

from __future__ import annotations

import ctypes
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from dualarm_plant import Plant, flat
from fmpy import read_model_description

from ..fmi import PlantFMU
from dualarm_fmu.archive import extract
from dualarm_fmu.build import build_fmu, load_fmu
from dualarm_fmu.native_build import cache_dir, cached_library, sources_sha256

H = 1e-3
PARAMETERS = {"gravity": 0.0}
CONTACT_PARAMETERS = {**PARAMETERS, "grasp": 1.0}
C_LOOP = Path(__file__).with_name("fmu_loop.c")


def native_c_step_us(fmu_path: Path, steps: int = 20000, repeats: int = 5) -> float:
    """Median µs per step of the native FMU driven from C (set inputs, doStep, get outputs)."""
    import fmpy

    include = Path(fmpy.__file__).parent / "c-code"
    library, _ = cached_library(cache_dir() / "native" / f"fmu_loop-{sources_sha256([C_LOOP])[:16]}.so", [C_LOOP],
                                include_dirs=[include])
    bench = ctypes.CDLL(str(library)).da_bench_fmu
    vrs = ctypes.c_uint * 31
    bench.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_double, vrs, vrs, ctypes.c_uint]
    bench.restype = ctypes.c_double
    with tempfile.TemporaryDirectory(prefix="dualarm_bench_") as tmp:
        extract(load_fmu(fmu_path).archive, Path(tmp))     # checked, as PlantFMU loads it
        md = read_model_description(tmp)
        refs = {v.name: v.valueReference for v in md.modelVariables}
        vr_in = vrs(*(refs[s.name] for sig in flat.INPUTS for s in sig.scalars()))
        vr_out = vrs(*(refs[s.name] for sig in flat.OUTPUTS for s in sig.scalars()))
        so = str(Path(tmp) / "binaries" / "linux64" / "DualArmPlant.so").encode()
        times = [bench(so, md.guid.encode(), steps, H, vr_in, vr_out, refs["gravity"]) for _ in range(repeats)]
    if min(times) < 0:
        raise RuntimeError(f"the C loop failed (code {min(times)})")
    return statistics.median(times)


def measure(blocks: int = 150, block: int = 20, c_steps: int = 20000) -> dict:
    """Median µs per 1 ms step of every variant (the FMUs built on demand in the cache).

    Returns
    -------
    dict
        ``plant_step_us``, ``plant_step_without_outputs_us``, ``plant_step_floats_us``, ``python_fmu_step_us``,
        ``python_fmu_overhead``, ``native_fmpy_step_us``, ``native_step_us``, ``native_speed_up``
        (``plant_step_us / native_fmpy_step_us``), ``point_contact_plant_step_us``,
        ``point_contact_native_fmpy_step_us``.
    """
    plant = Plant(flat.unflatten(PARAMETERS))
    contact = Plant(flat.unflatten(CONTACT_PARAMETERS))
    tau = np.zeros(6)
    tau_d = np.zeros(6)
    tau_floats = tau.tolist()
    tau_d_floats = tau_d.tolist()
    clock = time.process_time_ns
    native_path = build_fmu(backend="native")
    samples: dict[str, list[int]] = {k: [] for k in ("python_fmu", "plant", "floats", "bare", "native", "contact",
                                                     "native_contact")}
    with PlantFMU(build_fmu(backend="python")) as python_fmu, PlantFMU(native_path) as native, \
            PlantFMU(native_path, "contact") as native_contact:
        python_fmu.initialize(PARAMETERS)
        native.initialize(PARAMETERS)
        native_contact.initialize(CONTACT_PARAMETERS)
        for b in range(blocks):
            t0 = clock()
            for k in range(b * block, (b + 1) * block):
                python_fmu.step(k * H, H, tau, tau_d)
                python_fmu.read()
            t1 = clock()
            for _ in range(block):
                plant.step(tau, tau_d, H)
                plant.outputs()
            t2 = clock()
            for k in range(b * block, (b + 1) * block):
                native.step(k * H, H, tau, tau_d)
                native.read()
            t3 = clock()
            for _ in range(block):
                plant.step_floats(tau_floats, tau_d_floats, H)
                plant.output_floats()
            t4 = clock()
            for _ in range(block):
                plant.step(tau, tau_d, H)
            t5 = clock()
            for _ in range(block):
                contact.step(tau, tau_d, H)
                contact.outputs()
            t6 = clock()
            for k in range(b * block, (b + 1) * block):
                native_contact.step(k * H, H, tau, tau_d)
                native_contact.read()
            t7 = clock()
            for key, ns in zip(samples, (t1 - t0, t2 - t1, t4 - t3, t5 - t4, t3 - t2, t6 - t5, t7 - t6)):
                samples[key].append(ns)
    us = {key: statistics.median(values) / block * 1e-3 for key, values in samples.items()}
    return {"plant_step_us": round(us["plant"], 2), "plant_step_without_outputs_us": round(us["bare"], 2),
            "plant_step_floats_us": round(us["floats"], 2), "python_fmu_step_us": round(us["python_fmu"], 2),
            "python_fmu_overhead": round(us["python_fmu"] / us["plant"] - 1.0, 4),
            "native_fmpy_step_us": round(us["native"], 2),
            "native_step_us": round(native_c_step_us(native_path, c_steps), 3),
            "native_speed_up": round(us["plant"] / us["native"], 1),
            "point_contact_plant_step_us": round(us["contact"], 2),
            "point_contact_native_fmpy_step_us": round(us["native_contact"], 2)}
