"""``dualarm bench stability``: the stability predictor (:mod:`dualarm.stability`) against simulation.

For each case (an experiment file with overrides, and one of its controllers) the predictor gives the
largest stable control period ``max_period_s``; the controller is then simulated (the loop of
``dualarm run`` against the in-process plant, the FMU's physics) at 0.9x and 1.1x that period, the
config's ``plant_step`` kept (the plant's RK4 rule the predictor models). The prediction holds when
the run at 0.9x is ``ok`` and the run at 1.1x is ``diverged`` or ``oscillating``.

The cases: FTSMC and the paper's NN-FTSMC in ``experiments/paper_table1.yaml`` as it is, with the
plant's mass factor 1.0 instead of 1.3, and with 1.6 (the limits move in opposite directions for the
two controllers there); and the three controllers of ``experiments/stability_map.yaml`` (boundary
layers 1.0) at mass factor 1.0 with the disturbance x 5, on the path. Each simulation runs its file's
3 s against the in-process plant; about 15 s in all.
"""

from __future__ import annotations

from pathlib import Path

from ..config import load_experiment
from ..experiment import simulate
from ..inprocess_plant import InProcessPlant
from ..stability import predict

#: The repository's experiment files the cases start from.
EXPERIMENTS = Path(__file__).resolve().parents[3] / "experiments"
_PAPER = ("paper_table1.yaml", ("ftsmc", "nn_ftsmc"))
#: (setting label, experiment file, overrides, controllers checked).
SETTINGS: tuple[tuple[str, str, tuple[str, ...], tuple[str, ...]], ...] = (
    ("paper_table1", _PAPER[0], (), _PAPER[1]),
    ("paper_table1, mass factor 1.0", _PAPER[0], ("uncertainty.mass_factor=1.0",), _PAPER[1]),
    ("paper_table1, mass factor 1.6", _PAPER[0], ("uncertainty.mass_factor=1.6",), _PAPER[1]),
    ("stability_map, mass factor 1.0, disturbance x 5", "stability_map.yaml",
     ("uncertainty.mass_factor=1.0", "disturbance.scale=5.0"), ("ftsmc", "nn_ftsmc", "nn_ftsmc_robust")),
)
#: Periods simulated, as factors of the predicted largest stable period.
BELOW, ABOVE = 0.9, 1.1


def _status_at(file: Path, overrides: tuple[str, ...], name: str, period: float) -> str:
    """The simulated status of controller ``name`` at control ``period`` (s)."""
    config = load_experiment(file, [*overrides, f"timing.control_period={period!r}"])
    spec = next(s for s in config.controllers if s.name == name)
    return simulate(InProcessPlant(), spec, config).metrics["status"]


def check_case(file: Path, overrides: tuple[str, ...], name: str) -> dict:
    """Predict and simulate one controller ``name`` of ``file`` with ``overrides``.

    Returns
    -------
    dict
        predicted_max_period_ms (None if the predictor found none), status_below / status_above (the
        simulated statuses at 0.9x / 1.1x, None without a prediction) and holds (bool).
    """
    config = load_experiment(file, list(overrides))
    spec = next(s for s in config.controllers if s.name == name)
    limit = predict(config, spec).max_period_s
    if limit is None:
        return {"predicted_max_period_ms": None, "status_below": None, "status_above": None, "holds": False}
    below, above = (_status_at(file, overrides, name, f * limit) for f in (BELOW, ABOVE))
    return {"predicted_max_period_ms": round(limit * 1e3, 4), "status_below": below, "status_above": above,
            "holds": below == "ok" and above in ("diverged", "oscillating")}


def measure() -> dict:
    """Every case of :data:`SETTINGS`, and ``holds``: how many of them agree with the prediction."""
    result: dict = {}
    for label, file, overrides, names in SETTINGS:
        for name in names:
            result[f"{label}: {name}"] = check_case(EXPERIMENTS / file, overrides, name)
    held = sum(c["holds"] for c in result.values())
    result["holds"] = f"{held} of {len(result)}"
    return result
