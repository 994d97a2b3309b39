"""How much of a run's timeseries is kept on disk and in :class:`dualarm.api.Run`: ``outputs.timeseries``.

The setting is one of

- ``full``: every control step (the default of ``dualarm run`` and of :func:`dualarm.run`);
- ``every N steps`` (N >= 1, ``every 1 step`` is ``full``): rows k = 0, N, 2N, ... of the control grid,
  plus the run's last row, so the kept table still starts at t = 0 and ends at the run's ``t_end``;
- ``none``: no timeseries (no ``timeseries/`` folder, so no plots and no animation; the metrics are
  unchanged, they are always computed from every step).

A batch's runs default to :data:`BATCH_DEFAULT` when their file does not set it (a 0.8 ms period kept
every 8 ms: plots still readable, a tenth of the storage).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import numpy as np

FULL, NONE = "full", "none"
#: ``outputs.timeseries`` of a batch's runs when their file does not set it.
BATCH_DEFAULT = "every 10 steps"
#: The largest N of ``every N steps`` (the most control periods of a run, ``dualarm.config.limits.MAX_STEPS``).
MAX_STRIDE = 2_000_000
EXPECTED = f'"full", "none" or "every N steps" (1 <= N <= {MAX_STRIDE})'
_EVERY = re.compile(r"every ([0-9]{1,7}) steps?")
#: JSON Schema of the setting.
JSON_SCHEMA = {"anyOf": [{"enum": [FULL, NONE]}, {"type": "string", "pattern": "^every [0-9]{1,7} steps?$"}]}


def parse(value: Any) -> str:
    """The canonical setting of ``value``: "full", "none" or "every N steps" (N >= 2).

    Raises
    ------
    ValueError
        If ``value`` is none of :data:`EXPECTED`.
    """
    if value in (FULL, NONE):
        return value
    match = _EVERY.fullmatch(value) if isinstance(value, str) else None
    if match is None or not 1 <= int(match.group(1)) <= MAX_STRIDE:
        raise ValueError(EXPECTED)
    n = int(match.group(1))
    return FULL if n == 1 else f"every {n} steps"


def stride(setting: str) -> int | None:
    """Steps between kept rows of a (canonical) setting: 1 for full, N for every N steps, None for none."""
    if setting == NONE:
        return None
    return 1 if setting == FULL else int(parse(setting).split()[1])


def kept_rows(n: int, step: int) -> np.ndarray:
    """Indices of the rows kept of a table of ``n`` rows every ``step`` rows: 0, step, 2 step, ... and n - 1.

    Shape (m,), increasing; empty when ``n`` is 0.
    """
    rows = np.arange(0, n, step)
    if n and rows[-1] != n - 1:
        rows = np.append(rows, n - 1)
    return rows


def with_default(raw: Mapping[str, Any], setting: str) -> dict[str, Any]:
    """``raw`` (an experiment file's mapping) with ``outputs.timeseries`` set to ``setting`` if it sets none.

    A file whose ``outputs`` is not a mapping is returned unchanged (validation reports it).
    """
    outputs = raw.get("outputs", {})
    if not isinstance(outputs, Mapping) or "timeseries" in outputs:
        return dict(raw)
    return {**raw, "outputs": {**outputs, "timeseries": setting}}
