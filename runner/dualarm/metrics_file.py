"""``metrics.json`` read back with its shape checked (``dualarm report``, the batch store and summary).

The shape is what :func:`dualarm.experiment.run_experiment` writes: ``baseline``, per controller
``status``, ``error``, ``t_end`` (s), ``rmse`` and ``max_abs_error`` per axis (m, m, rad),
``rms_torque`` (N m), ``rms_internal_force`` (N); ``improvement_pct`` per controller (or null);
``ablations`` (name, set, per-controller status and rmse). Numbers may be null (a broken run);
keys added by newer versions are kept. A file of another shape is a :class:`RunDirError` naming the
key path, what was expected and what was found.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, ValidationError

from dualarm.config.loading import FileProblem, load_record
from dualarm.results import RunDirError

Number = Optional[Union[StrictFloat, StrictInt]]
#: Characters of a wrong value shown in a message.
SHOWN_CHARS = 60


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow")


class AxesValues(_Open):
    x: Number
    y: Number
    theta: Number


class ControllerMetrics(_Open):
    status: str
    error: Optional[str] = None
    t_end: Number
    rmse: AxesValues
    max_abs_error: AxesValues
    rms_torque: Number
    rms_internal_force: Number


class AblationController(_Open):
    status: str
    rmse: AxesValues


class AblationMetrics(_Open):
    name: str
    set: dict = {}
    controllers: dict[str, AblationController]


class RunMetrics(_Open):
    baseline: Optional[str]
    controllers: dict[str, ControllerMetrics] = Field(min_length=1)
    improvement_pct: dict[str, Optional[AxesValues]] = {}
    ablations: list[AblationMetrics] = []


def _key_path(data: object, loc: tuple) -> str:
    """The dotted key path of a pydantic error location in ``data`` (its union-branch tags dropped)."""
    parts, node = [], data
    for part in loc:
        if isinstance(node, dict):
            parts.append(str(part))
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int):
            parts.append(str(part))
            node = node[part] if part < len(node) else None
        else:
            break
    return ".".join(parts) or "(top level)"


def _message(path: Path, data: object, error: dict) -> str:
    where = _key_path(data, error["loc"])
    if error["type"] == "missing":
        return f"{path}: {where}: required, missing"
    found = repr(error.get("input"))
    if len(found) > SHOWN_CHARS:
        found = found[:SHOWN_CHARS] + "..."
    return f"{path}: {where}: {error['msg'].lower()}, got {found}"


def read_metrics(path: Path) -> dict:
    """The contents of a ``metrics.json``, checked.

    Raises
    ------
    RunDirError
        The file is missing, not JSON within the record bounds (:func:`dualarm.config.loading.load_record`),
        or not of the shape above (the first wrong key named).
    """
    path = Path(path)
    try:
        data = load_record(path)
    except FileProblem as exc:
        if exc.missing:
            raise RunDirError(f"{path.parent} is not a run folder: missing {path.name}") from None
        raise RunDirError(str(exc)) from None
    try:
        RunMetrics.model_validate(data)
    except ValidationError as exc:
        raise RunDirError(_message(path, data, exc.errors()[0])) from None
    return data
