"""The FMU slave ``DualArmPlant``: a pythonfmu shell that declares the variables and calls ``Plant``.

No physics here. Inside an FMU this file is the module ``dualarm_plant_slave_<tag>`` and drives
the copy of the plant package shipped next to it, ``dualarm_plant_<tag>`` (tag: a hash of the
sources, see :mod:`dualarm_fmu.build`), so two builds, or an FMU and the installed project,
never share a module. Imported under any other name it drives the installed ``dualarm_plant``.

Nothing here raises into pythonfmu (an exception becomes ``fmi2Fatal`` and destroys the Python
instance): a step that the plant refuses returns False (``fmi2Discard``) with a log message, and
a configuration the plant refuses at ``exitInitializationMode`` is logged with status
``fmi2Error`` (pythonfmu returns OK from that call whatever it does) and every later ``doStep``
is discarded until ``fmi2Reset``.
"""

from __future__ import annotations

import importlib
import json
import traceback
from dataclasses import replace
from typing import Any

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

MODULE_PREFIX = "dualarm_plant_slave_"
PACKAGE_PREFIX = "dualarm_plant_"
#: Largest serialized FMU state accepted by fmi2DeSerializeFMUstate (bytes): this slave writes about 5 KB.
MAX_STATE_BYTES = 1 << 20


def plant_package_name(module_name: str) -> str:
    """The plant package that the slave module ``module_name`` drives."""
    if module_name.startswith(MODULE_PREFIX):
        return PACKAGE_PREFIX + module_name[len(MODULE_PREFIX):]
    return "dualarm_plant"


_plant = importlib.import_module(plant_package_name(__name__))
_flat = importlib.import_module(_plant.__name__ + ".flat")

_INPUTS = [s for signal in _flat.INPUTS for s in signal.scalars()]
_OUTPUTS = [s for signal in _flat.OUTPUTS for s in signal.scalars()]
_PARAMETERS = list(_flat.PARAMETERS)
# Value references: inputs, then outputs, then parameters.
_IN = slice(0, len(_INPUTS))
_TAU = slice(0, 6)
_TAU_D = slice(6, 12)
_OUT = slice(_IN.stop, _IN.stop + len(_OUTPUTS))
_PAR = slice(_OUT.stop, _OUT.stop + len(_PARAMETERS))
_PARAMETER_NAMES = [s.name for s in _PARAMETERS]
_IN_REFS = list(range(_IN.start, _IN.stop))      # what a host sets every step (fast path)
_OUT_REFS = list(range(_OUT.start, _OUT.stop))   # what a host reads every step (fast path)
_STATE_FORMAT = __name__ + "/state-1"


def _start_values() -> np.ndarray:
    """Start value of every variable: the holding torques (inputs), the default plant's outputs, default
    parameters."""
    values = np.zeros(_PAR.stop)
    values[_IN] = _flat.input_starts()
    values[_PAR] = [_flat.flatten(_plant.PlantConfig())[name] for name in _PARAMETER_NAMES]
    values[_OUT] = _plant.Plant(_plant.PlantConfig()).output_floats()
    return values


START_VALUES = _start_values()  # by value reference; dualarm_fmu.build writes them to the model description exactly


class DualArmPlant(Fmi2Slave):
    """Two planar 3R arms carrying one object (rigid grasp or point contacts); inputs held between
    communication points."""

    author = "dualarm project"
    description = ("Dual-arm plant: two planar 3R arms holding one object by rigid grasps or point contacts (grasp), "
                   "fixed-step RK4 between communication points")
    version = "1"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=3.0, step_size=1e-3)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # Values as lists of Python floats, one per group, in value-reference order: setReal of all
        # inputs keeps the list it is given and getReal of all outputs returns _outputs as it is,
        # so a step makes no array (pythonfmu passes and takes lists, the plant steps on floats).
        self._inputs = START_VALUES[_IN].tolist()
        self._outputs = START_VALUES[_OUT].tolist()
        self._parameters = START_VALUES[_PAR].tolist()
        self._plant = None          # Plant after a successful exitInitializationMode
        self._failure = None        # why exitInitializationMode failed, else None
        self._initialized = False   # exitInitializationMode was called
        self._start_time = 0.0
        for s in _INPUTS:
            self.register_variable(Real(s.name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous, description=s.description))
        for s in _OUTPUTS:
            self.register_variable(Real(s.name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                        variability=Fmi2Variability.continuous, description=s.description))
        for s in _PARAMETERS:
            self.register_variable(Real(s.name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=s.description))

    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None, debug=None) -> None:
        """Queue a log message; '%' is doubled (FMI log messages are printf formats)."""
        super().log(msg.replace("%", "%%"), status, category)

    # -- values: inputs, outputs and parameters, each one list of floats ------------------------

    def _all_values(self) -> np.ndarray:
        """Every variable's value by value reference (a new array)."""
        return np.array(self._inputs + self._outputs + self._parameters)

    def get_real(self, vrs: list[int]) -> list[float]:
        if not self._initialized and any(_OUT.start <= vr < _OUT.stop for vr in vrs):
            self._outputs = self._calculated_outputs()   # outputs are "calculated" from the parameters
        if vrs == _OUT_REFS:
            return self._outputs
        try:
            return self._all_values()[vrs].tolist()
        except Exception as exc:  # an unknown value reference: never raise into pythonfmu
            self.log(f"getReal: {exc!r}; returning NaN", Fmi2Status.error)
            return [float("nan")] * len(vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if vrs == _IN_REFS:
            self._inputs = values  # a new list of floats from pythonfmu on every call: ours to keep
            return
        try:
            for vr, value in zip(vrs, values):
                if 0 <= vr < _IN.stop:
                    self._inputs[vr] = float(value)
                elif _PAR.start <= vr < _PAR.stop and not self._initialized:
                    self._parameters[vr - _PAR.start] = float(value)
                elif vr in self.vars:
                    what = "an output" if _OUT.start <= vr < _OUT.stop else "a fixed parameter after initialization"
                    self.log(f"setReal: {self.vars[vr].name} is {what} and cannot be set; ignored", Fmi2Status.error)
                else:
                    self.log(f"setReal: no variable has value reference {vr}; ignored", Fmi2Status.error)
        except Exception as exc:
            self.log(f"setReal: {exc!r}; ignored", Fmi2Status.error)

    def _calculated_outputs(self) -> list[float]:
        """The outputs the current parameters give at initialization (NaN, logged, if they are refused)."""
        try:
            return self._initial_plant().output_floats()
        except (ValueError, _plant.PlantError) as exc:
            self.log(f"getReal: outputs cannot be calculated from the parameters: {type(exc).__name__}: {exc}",
                     Fmi2Status.error)
            return [float("nan")] * len(_OUTPUTS)

    def _initial_plant(self):
        """The plant of the current parameters at t = 0 with the current inputs held (they set ddz, F, Fz)."""
        plant = _plant.Plant(_flat.unflatten(dict(zip(_PARAMETER_NAMES, self._parameters))))
        plant.set_state(replace(plant.get_state(), tau=np.array(self._inputs[_TAU]),
                                tau_d=np.array(self._inputs[_TAU_D])))
        return plant

    # -- life cycle ------------------------------------------------------------------------------

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._start_time = float(start_time)

    def exit_initialization_mode(self) -> None:
        self._initialized = True
        try:
            self._plant = self._initial_plant()
        except (ValueError, _plant.PlantError) as exc:
            self._failure = _flat.initialization_failed(self._start_time, exc)
            self._outputs = [float("nan")] * len(_OUTPUTS)
            self.log(self._failure + " (fmi2Reset, then set valid parameters)", Fmi2Status.error)
        except Exception:
            self._failure = f"initialization at t = {self._start_time:.9g} s failed: internal error"
            self._outputs = [float("nan")] * len(_OUTPUTS)
            self.log(self._failure + "\n" + traceback.format_exc(), Fmi2Status.error)
        else:
            self._outputs = self._plant.output_floats()

    def do_step(self, current_time: float, step_size: float) -> bool:
        plant = self._plant
        if plant is None:
            reason = self._failure or "exitInitializationMode was not called"
            self.log(_flat.step_refused(current_time, reason), Fmi2Status.discard)
            return False
        inputs = self._inputs
        try:
            plant.step_floats(inputs[_TAU], inputs[_TAU_D], step_size)  # new lists: the plant keeps them
        except (ValueError, _plant.PlantError) as exc:
            self.log(_flat.step_discarded(current_time, step_size, exc), Fmi2Status.discard)
            return False
        except Exception:
            self.log(f"doStep from t = {current_time:.9g} s discarded, state kept: internal error\n"
                     + traceback.format_exc(), Fmi2Status.discard)
            return False
        self._outputs = plant.output_floats()
        return True

    # -- FMU state: the whole internal state, copied; serialised as JSON (floats round-trip) ----

    def _get_fmu_state(self) -> dict[str, Any]:
        return {"format": _STATE_FORMAT, "values": self._all_values(),
                "plant": None if self._plant is None else self._plant.get_state(),
                "failure": self._failure, "initialized": self._initialized, "start_time": self._start_time}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            if state.get("format") != _STATE_FORMAT:
                raise ValueError(state.get("error")
                                 or f"not a state of this FMU build (format {state.get('format')!r})")
            values = np.array(state["values"], dtype=float)
            if values.shape != START_VALUES.shape:
                raise ValueError(f"{values.size} values, this FMU has {START_VALUES.size} variables")
            plant = None
            if state["plant"] is not None:
                same_config = self._plant is not None and values[_PAR].tolist() == self._parameters
                plant = self._plant if same_config else _plant.Plant(
                    _flat.unflatten(dict(zip(_PARAMETER_NAMES, values[_PAR].tolist()))))
                plant.set_state(state["plant"])
            self._inputs = values[_IN].tolist()
            self._outputs = values[_OUT].tolist()
            self._parameters = values[_PAR].tolist()
            self._plant = plant
            self._failure = state["failure"]
            self._initialized = bool(state["initialized"])
            self._start_time = float(state["start_time"])
        except Exception as exc:
            self.log(f"setFMUstate failed, state unchanged: {exc!r}", Fmi2Status.error)

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        plant = state["plant"]
        doc = {**state, "values": state["values"].tolist(),
               "plant": None if plant is None else {"t": plant.t, "x": plant.x.tolist(),
                                                    "tau": plant.tau.tolist(), "tau_d": plant.tau_d.tolist()}}
        return json.dumps(doc).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        try:
            if len(data) > MAX_STATE_BYTES:
                raise ValueError(f"{len(data)} bytes, at most {MAX_STATE_BYTES} expected")
            doc = json.loads(data.decode("utf-8"))   # nesting too deep: a RecursionError, logged like any other
            plant = doc["plant"]
            if plant is not None:
                doc["plant"] = _plant.PlantState(t=float(plant["t"]), x=np.array(plant["x"], dtype=float),
                                                 tau=np.array(plant["tau"], dtype=float),
                                                 tau_d=np.array(plant["tau_d"], dtype=float))
            doc["values"] = np.array(doc["values"], dtype=float)
            return doc
        except Exception as exc:  # handed to _set_fmu_state, which logs it
            return {"error": f"cannot deserialize the FMU state: {exc!r}"}
