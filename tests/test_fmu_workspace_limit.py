"""The default experiment runs out of the box, and leaving the workspace ends every host's run in bounded time.

- With no inputs set the inputs' start values are the default pose's holding torques
  (``dualarm_plant.flat.input_starts``): ``fmpy simulate DualArmPlant.fmu`` (fmpy's command line, a subprocess)
  runs the DefaultExperiment to its stop time, 3 s, with the object where it started.
- With open-loop zero torques the object falls and the arms leave their workspace at t = 0.405 s: the FMU
  discards that step with fmi2Terminated true and says why once. fmpy's command line and ``simulate_fmu``
  stop there (their loop asks fmi2Terminated after a discard) and exit normally with the rows up to that time,
  no duplicate time stamps; libcosim stops (``simulate_until`` is false, "Step not complete").
- The ecos command line ignores every status of fmi2DoStep: it calls on to its stop time. The next fmi2DoStep is
  an fmi2Error (stepFailed allows none), logged once, and from then on the FMU's outputs are NaN: its CSV has no
  frozen numbers past the end. With no inputs the held object drifts off its unstable equilibrium (round-off
  growing) and leaves the workspace at about 7.9 s, which the 10 s run shows.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from dualarm_plant import flat
from fmpy import simulate_fmu
from test_fmu_hosts import _ecos_executable

from dualarm.fmi import PlantFMU

H = 1e-3
OUTPUT_NAMES = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]
INPUT_NAMES = [s.name for sig in flat.INPUTS for s in sig.scalars()]
ZERO_TORQUES = {f"tau[{k}]": 0.0 for k in range(1, 7)}
#: fmpy's command line as installed beside this interpreter (a venv's bin/), else through its package
FMPY = [shutil.which("fmpy", path=os.path.dirname(sys.executable)) or sys.executable,
        *([] if shutil.which("fmpy", path=os.path.dirname(sys.executable)) else ["-m", "fmpy"])]
END = (0.40, 0.41)   # where the zero-torque run leaves the workspace, s


def _fmpy_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*FMPY, *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def _rows(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        header, *rows = list(csv.reader(f))
    return [h.strip() for h in header], np.array([[float(v) for v in row] for row in rows])


def test_fmpy_simulate_runs_the_default_experiment_with_the_object_held(fmu_path, tmp_path):
    proc = _fmpy_cli(["simulate", str(fmu_path), "--output-file", "out.csv"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "DISCARD" not in proc.stdout + proc.stderr and "ERROR" not in proc.stdout + proc.stderr
    header, table = _rows(tmp_path / "out.csv")
    assert table[0, 0] == 0.0 and table[-1, 0] == 3.0, "runs to the DefaultExperiment's stop time"
    z = table[:, [header.index(f"z[{k}]") for k in (1, 2, 3)]]
    assert np.abs(z - [0.54, 1.4, 0.0]).max() < 1e-6, "the object is held where it started"


def test_fmpy_simulate_stops_where_the_plant_leaves_its_workspace(fmu_path, tmp_path):
    zeros = [word for name in ZERO_TORQUES for word in (name, "0")]
    proc = _fmpy_cli(["simulate", str(fmu_path), "--start-values", *zeros, "--output-file", "out.csv"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    log = proc.stdout + proc.stderr
    assert log.count("leaves its workspace") == 1 and log.count("[DISCARD]") == 1, log[-2000:]
    assert "UnreachablePoseError" in log and len(log) < 5000
    header, table = _rows(tmp_path / "out.csv")
    assert END[0] < table[-1, 0] < END[1] and _increasing(table[:, 0])
    assert np.all(np.isfinite(table))


def _increasing(times: np.ndarray) -> bool:
    """Time stamps increase, but for fmpy's last row: at the end it records fmi2LastSuccessfulTime once more
    (``recorder.sample(time, force=True)``)."""
    steps = np.diff(times)
    return bool(np.all(steps[:-1] > 0) and steps[-1] >= 0)


def _simulate_fmu(fmu_path, **kwargs):
    messages = []

    def logger(env, name, status, category, message):
        messages.append(message.decode())

    result = simulate_fmu(str(fmu_path), stop_time=3.0, output_interval=H, output=OUTPUT_NAMES, logger=logger,
                          **kwargs)
    return result, messages


def test_simulate_fmu_stops_where_the_plant_leaves_its_workspace(fmu_path):
    """With zero torques as start values, and as a replayed input table (the issue's 510 158 rows)."""
    times = np.arange(3001) * H
    table = np.array([(t, *([0.0] * 12)) for t in times], dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    for kwargs in ({"start_values": ZERO_TORQUES}, {"input": table}):
        result, messages = _simulate_fmu(fmu_path, **kwargs)
        assert END[0] < result["time"][-1] < END[1], kwargs.keys()
        assert len(result) < 420 and _increasing(result["time"]), "no repeated time stamps"
        assert sum("leaves its workspace" in m for m in messages) == 1, messages[-5:]


def test_libcosim_stops_where_the_plant_leaves_its_workspace(fmu_path):
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(1_000_000)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path), instance_name="plant"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator)
    assert manipulator.slave_real_values(index, [refs[n] for n in ZERO_TORQUES], list(ZERO_TORQUES.values()))
    assert not execution.simulate_until(3_000_000_000), "libcosim stops at the refused step"
    assert END[0] < execution.status().current_time / 1e9 < END[1]
    assert "Step not complete" in get_last_error_message()


def test_ecos_command_line_reads_nan_not_frozen_outputs_past_the_end(fmu_path, tmp_path):
    """ecos goes on to its stop time whatever fmi2DoStep returns: up to the end its CSV is PlantFMU's (six
    decimals), after it NaN; the reason is in its log once."""
    ecos = _ecos_executable("ecos", tmp_path)
    stop = 10.0
    proc = subprocess.run([str(ecos), "simulate", "--path", str(fmu_path), "--stopTime", str(stop), "--stepSize",
                           str(H), "--noParallel", "-l", "debug"], cwd=tmp_path, capture_output=True, text=True,
                          env={"LD_LIBRARY_PATH": os.path.join(sys.prefix, "lib")}, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    log = proc.stdout + proc.stderr
    assert log.count("leaves its workspace") == 1 and log.count("must not be called") == 2, log[-3000:]
    (path,) = tmp_path.glob("*.csv")
    header, *lines = path.read_text().splitlines()
    names = header.split(", ")                             # names such as grasp_points[1,2] hold a comma
    table = np.array([[float(v) for v in line.split(", ")] for line in lines])
    got = np.column_stack([table[:, names.index(f"instance::{n}[REAL]")] for n in OUTPUT_NAMES])
    ended = np.isnan(got).all(axis=1)
    first_nan = int(np.argmax(ended))
    assert ended.any() and ended[first_nan:].all() and not np.isnan(got[:first_nan]).any()
    rows, starts = [], np.array(flat.input_starts())
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        rows.append(fmu.read())
        with pytest.raises(Exception):
            for k in range(int(stop / H)):
                fmu.step(k * H, H, starts[:6], starts[6:])
                rows.append(fmu.read())
    reference = np.array(rows)
    assert 7.0 < (len(reference) - 1) * H < 9.0, "the held object drifts out of the workspace"
    assert abs(first_nan - len(reference)) <= 1, (first_nan, len(reference))
    n = min(first_nan, len(reference))
    assert np.ptp(reference[:n, 2]) > 0.5, "the object moves before the end"
    np.testing.assert_allclose(got[:n], reference[:n], rtol=0, atol=5.000001e-7)
