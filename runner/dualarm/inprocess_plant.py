"""The plant FMU's physics in this process, behind :class:`dualarm.fmi.PlantFMU`'s interface.

:class:`InProcessPlant` drives ``dualarm_plant.Plant`` the way the FMU slave does: parameters by
FMU name through ``dualarm_plant.flat.unflatten`` (names not given keep their defaults, as after
``fmi2Reset``), torques held over each step, stepped and read through the float entry points the
slave uses (``Plant.step_floats``, ``Plant.output_floats``: outputs in ``flat.OUTPUTS`` order).
``dualarm.experiment.simulate`` takes either; this one needs no FMU build
and no FMI calls (quick research loops, the controller tests). Given the same inputs its outputs
are bit-identical to the FMU's (``tests/test_inprocess_plant.py``).

Errors are the native FMU's: an unknown parameter name is a ``ValueError``; a configuration the plant
refuses is an ``FMUError`` from ``fmi2ExitInitializationMode`` (status 3, outputs NaN); a step the plant
refuses is an ``FMUError`` from ``fmi2DoStep`` with status 2 (discard), the state kept. After either, every
later step is refused with status 3 from ``fmi2SetReal`` (the FMU's state table allows no input in the error
and stepFailed states) until the next ``initialize``. As in the FMU, the torques held at t = 0 (they set the
outputs ddz, F and Fz there) are the inputs' start values, ``flat.input_starts()``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping

import numpy as np
from dualarm_plant import Plant, PlantError, flat

from dualarm.fmi import FMUError, PlantFMU

_PARAMETER_NAMES = frozenset(s.name for s in flat.PARAMETERS)


class InProcessPlant:
    """``dualarm_plant.Plant`` with ``PlantFMU``'s methods: ``initialize``, ``step``, ``read``, ``close``.

    Attributes
    ----------
    OUTPUTS : dict[str, slice]
        ``PlantFMU.OUTPUTS``: slices of ``read()``'s array, ``z, dz, ddz, q, dq, F, Fz, condition``.
    messages : list[str]
        One ``"[status] category: message"`` line per refused initialization or step.
    """

    OUTPUTS: dict[str, slice] = PlantFMU.OUTPUTS

    def __init__(self) -> None:
        self.messages: list[str] = []
        self._plant: Plant | None = None
        self._failure: str | None = "initialize was not called"   # why steps are refused, else None

    def initialize(self, parameters: Mapping[str, float] = {}, start_time: float = 0.0,
                   inputs: np.ndarray | None = None) -> None:
        """A new plant from ``parameters`` (FMU names of ``dualarm_plant.flat``; the rest at their defaults),
        holding ``inputs`` (tau and tau_d, (12,), N m; default ``flat.input_starts()``) at the start time.

        Raises
        ------
        ValueError
            If a parameter name is not one of the FMU's (nothing changes then).
        FMUError
            ``fmi2ExitInitializationMode``, status 3, if the plant refuses the parameters (a value
            out of its range, an unreachable or singular initial pose).
        """
        unknown = sorted(set(parameters) - _PARAMETER_NAMES)
        if unknown:
            raise ValueError(f"unknown FMU parameters {unknown}; known: {sorted(_PARAMETER_NAMES)}")
        self._plant = None
        self._failure = None
        try:
            plant = Plant(flat.unflatten(parameters))
            starts = np.array(flat.input_starts() if inputs is None else inputs, dtype=float).reshape(12)
            plant.set_state(replace(plant.get_state(), t=float(start_time), tau=starts[:6], tau_d=starts[6:]))
            self._plant = plant
        except (ValueError, PlantError) as exc:
            self._failure = flat.initialization_failed(start_time, exc)
            raise self._error("fmi2ExitInitializationMode", 3, start_time, "[error] ", self._failure) from None

    def step(self, t: float, h: float, tau: np.ndarray, tau_d: np.ndarray) -> None:
        """Advance from ``t`` by ``h`` s with tau (6,) and tau_d (6,), N m, held.

        Raises
        ------
        FMUError
            ``fmi2DoStep``, status 2 (discard), if the plant refused the step (non-finite input,
            bad step size, singular or unreachable pose), the state unchanged; ``fmi2SetReal``, status 3
            (error), if there is no initialized plant or a step was refused before.
        """
        if self._plant is None or self._failure is not None:
            raise self._error("fmi2SetReal", 3, t, "[error] ", flat.step_refused(t, self._failure))
        try:
            self._plant.step_floats(np.asarray(tau, dtype=float).tolist(), np.asarray(tau_d, dtype=float).tolist(), h)
        except (ValueError, PlantError) as exc:
            self._failure = flat.step_discarded(t, h, exc)
            raise self._error("fmi2DoStep", 2, t, "[discard] ", self._failure) from None

    def read(self) -> np.ndarray:
        """All outputs, (31,), slice with ``OUTPUTS``; NaN until a successful ``initialize``."""
        if self._plant is None:
            return np.full(flat.OUTPUT_SIZE, np.nan)
        return np.array(self._plant.output_floats())

    def close(self) -> None:
        """Drop the plant (``read`` gives NaN and ``step`` is refused until the next ``initialize``)."""
        self._plant = None
        self._failure = "closed"

    def _error(self, function: str, status: int, time: float, label: str, message: str) -> FMUError:
        line = f"{label}plant: {message}"
        self.messages.append(line)
        return FMUError(function, status, time, [line])

    def __enter__(self) -> "InProcessPlant":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
