"""The controller interface, its inputs, and the registry that names controllers in experiment files.

A user adds a controller by writing one subclass of :class:`Controller` (with its own pydantic
``Settings``) and naming it in YAML, either by a registered name or as ``"package.module:ClassName"``::

    # my_controllers.py (beside the experiment file, or installed)
    import numpy as np
    from dualarm.controllers import Controller, ControllerSettings

    class ConstantTorque(Controller):
        class Settings(ControllerSettings):
            torque: float = 0.0           # N m on every joint
        signals = {}

        def step(self, t, meas, ref):
            return np.full(6, self.settings.torque)

    # experiment.yaml
    controllers:
      - {name: mine, type: "my_controllers:ConstantTorque", torque: 0.5}

The experiment file's folder is searched first for the module (:mod:`.user_code`), from any working directory.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from dualarm_plant import PlantParams

from ..suggest import did_you_mean
from .user_code import import_from


@dataclass(slots=True)
class Measurement:
    """What the controller sees of the plant at one control instant (a new one each step; not frozen, which
    would make it 8x dearer to build, a few µs of every step).

    Attributes
    ----------
    z : (3,), (m, m, rad)  object pose
    dz : (3,), (m/s, m/s, rad/s)
    q : (6,), rad  joint angles, arm 1 joints 1..3 then arm 2
    dq : (6,), rad/s
    """

    z: np.ndarray
    dz: np.ndarray
    q: np.ndarray
    dq: np.ndarray


@dataclass(slots=True)
class Reference:
    """The desired object motion at one control instant: ``z_d`` (3,), ``dz_d`` (3,), ``ddz_d`` (3,) (a new one
    each step, as :class:`Measurement`)."""

    z_d: np.ndarray
    dz_d: np.ndarray
    ddz_d: np.ndarray


class ControllerSettings(BaseModel):
    """Base of every controller's settings: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Controller:
    """A discrete-time controller stepped once per control period.

    Subclasses set ``Settings`` (a :class:`ControllerSettings` subclass) and ``signals``
    (name -> size of each recorded diagnostic, in the order of :meth:`diagnostics`).

    Parameters
    ----------
    settings : Settings
    nominal : PlantParams
        The controller's belief about the plant (the model it is designed on).
    period : float, s
        Control period; the torque is held by the plant over it.
    """

    Settings: ClassVar[type[ControllerSettings]] = ControllerSettings
    signals: ClassVar[dict[str, int]] = {}

    def __init__(self, settings: ControllerSettings, nominal: PlantParams, period: float) -> None:
        if not isinstance(settings, self.Settings):
            raise TypeError(f"{type(self).__name__} needs {self.Settings.__name__}, got {type(settings).__name__}")
        if not period > 0.0:
            raise ValueError(f"control period must be positive, got {period!r} s")
        self.settings = settings
        self.nominal = nominal
        self.period = float(period)
        self._diagnostics = np.zeros(sum(self.signals.values()))

    def reset(self) -> None:
        """Forget all internal state (adaptive weights, last diagnostics)."""
        self._diagnostics[:] = 0.0

    def step(self, t: float, meas: Measurement, ref: Reference) -> np.ndarray:
        """Joint torques tau (6,), N m, to hold over ``[t, t + period)``."""
        raise NotImplementedError

    def diagnostics(self) -> np.ndarray:
        """The last step's signals, flat, in ``signals`` order (a copy)."""
        return self._diagnostics.copy()


#: Registered controllers by the name used in experiment files.
CONTROLLERS: dict[str, type[Controller]] = {}


def register(name: str):
    """Class decorator: make a controller available under ``name`` in experiment files."""
    def add(cls: type[Controller]) -> type[Controller]:
        CONTROLLERS[name] = cls
        return cls
    return add


def controller_class(type_name: str, folders: Sequence[Path | str] = ()) -> type[Controller]:
    """The controller class for a registered name or ``"package.module:ClassName"``.

    ``folders`` (the experiment file's folder, then those of the files it extends) are searched first for
    the module (:func:`dualarm.controllers.user_code.import_from`). Importing the module runs its code, like
    Hydra's ``_target_``: every exception it raises, and a ``SystemExit``, becomes the ValueError below (a
    ``KeyboardInterrupt`` still interrupts).

    Raises
    ------
    ValueError
        If the name is not registered (the message suggests the closest names), the module cannot be
        imported (whatever it raised) or has no such class, or the class is not a :class:`Controller`.
    """
    if ":" not in type_name:
        try:
            return CONTROLLERS[type_name]
        except KeyError:
            raise ValueError(f"unknown controller type {type_name!r}{did_you_mean(type_name, CONTROLLERS)}"
                             ) from None
    module_name, _, class_name = type_name.partition(":")
    try:
        module = import_from(module_name, folders)
    except (Exception, SystemExit) as exc:   # the module's own code ran and failed (or exited): a config error
        where = f"; looked first in {', '.join(str(f) for f in folders)}" if folders else ""
        raise ValueError(f"cannot load controller {type_name!r}: importing {module_name!r} raised "
                         f"{type(exc).__name__}: {exc}{where}") from None
    try:
        cls = getattr(module, class_name)
    except AttributeError:
        classes = [n for n, v in vars(module).items() if isinstance(v, type) and issubclass(v, Controller)
                   and v is not Controller]
        raise ValueError(f"cannot load controller {type_name!r}: {module_name} has no {class_name!r}"
                         f"{did_you_mean(class_name, classes)}") from None
    except (Exception, SystemExit) as exc:   # a module-level __getattr__ runs code too
        raise ValueError(f"cannot load controller {type_name!r}: {type(exc).__name__}: {exc}") from None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ValueError(f"{type_name!r} is not a subclass of dualarm.controllers.Controller")
    return cls

