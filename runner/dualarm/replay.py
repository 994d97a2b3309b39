"""A recorded run's controller inputs, to step a controller through them again (replay).

A controller's ``step`` is deterministic given its inputs, so a fresh controller stepped on a run's recorded
measurements and references repeats the run's torques (and ends with its weights): ``dualarm.network_analysis``
replays a run for the final weights, ``dualarm bench loop`` for the controller's own CPU time.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .config import ExperimentConfig
from .controllers import Measurement, Reference
from .trajectory import QuinticPath


def columns(header: Sequence[str], data: np.ndarray, name: str, size: int) -> np.ndarray:
    """Columns ``name[1..size]`` of a timeseries table, (rows, size), contiguous."""
    first = list(header).index(f"{name}[1]")
    return np.ascontiguousarray(data[:, first:first + size])


def recorded_inputs(config: ExperimentConfig, header: Sequence[str], data: np.ndarray,
                    rows: int | None = None) -> tuple[list[float], list[Measurement], list[Reference]]:
    """The times (s), measurements and references of a run's first ``rows`` control steps (all by default): the
    recorded ``z, dz, q, dq`` and the config's path at the recorded times (what the run's grid held)."""
    rows = len(data) if rows is None else rows
    t = data[:rows, list(header).index("t")]
    z, dz, q, dq = (columns(header, data[:rows], n, m) for n, m in (("z", 3), ("dz", 3), ("q", 6), ("dq", 6)))
    z_d, dz_d, ddz_d = QuinticPath(config.trajectory).evaluate(t)
    return (t.tolist(), [Measurement(z[k], dz[k], q[k], dq[k]) for k in range(rows)],
            [Reference(z_d[k], dz_d[k], ddz_d[k]) for k in range(rows)])
