"""The controllers' nominal model: the plant model's terms and products, from the plant's C kernel.

:func:`nominal_chain` gives a :class:`dualarm.native_model.NativeChain` (the C of
``dualarm_fmu/native/dualarm_model.c`` and ``point_contact.c`` that the native FMU runs), or, when no C
compiler is available, the Python :class:`dualarm_plant.ClosedChain` (rigid grasp) or
:class:`dualarm_plant.PointContactChain` (``params.grasp == "point_contact"``: the authors' composite
model) with a one-line warning. All offer what the controllers call, with the same shapes and units:
``terms(z, dz, q)`` (q, the measured joint angles, used by the point contact only), ``joint_rates(terms, y)``,
``reference_torques(terms, dz_r, ddz_r)``, ``contact_torques(terms, F_z)`` (each (2, 3), N m or rad/s)
and ``body`` (the nominal object). The C mirrors the Python's float code operation by operation, so the
two agree to round-off (bit for bit here; ``tests/test_nominal_model.py``). The C ``terms`` is an opaque
state, not a :class:`dualarm_plant.ChainTerms`: only the products use it.
"""

from __future__ import annotations

import warnings
from functools import lru_cache

from dualarm_plant import ClosedChain, PlantParams, PointContactChain

from dualarm_fmu.native_build import NativeBuildError
from ..native_model import NativeChain, library


@lru_cache(maxsize=1)
def native_available() -> bool:
    """Whether the C model can be compiled and loaded here (warned once, with the reason, when not)."""
    try:
        library()                                     # compiles the library into the cache if needed
    except NativeBuildError as exc:
        first_line = str(exc).splitlines()[0]
        warnings.warn(f"controllers use the Python nominal model (slower): {first_line}", RuntimeWarning,
                      stacklevel=3)
        return False
    return True


def nominal_chain(params: PlantParams) -> NativeChain | ClosedChain | PointContactChain:
    """The nominal model of ``params`` (its grasp's) for a controller: the C one, or the Python one without a
    compiler."""
    if native_available():
        return NativeChain(params)
    return PointContactChain(params) if params.point_contact else ClosedChain(params)
