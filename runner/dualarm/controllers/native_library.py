"""The controllers' C kernels as one shared library in the per-user cache: ``native/rbf_step.c`` (an RBF
network's step, :mod:`.rbf_native`) and ``native/ftsmc_law.c`` (the FTSMC law, :mod:`.ftsmc_native`), linked
with the plant model's C (``dualarm_fmu/native/dualarm_model.c``, ``point_contact.c``) that the law evaluates.

Built on first use as the plant's model library is (:func:`dualarm_fmu.native_build.cached_library`: keyed by
the sources and flags, its sha256 recorded beside it and checked before it is loaded, rebuilt when damaged);
without a C compiler :func:`controllers_library` returns None, with a one-line warning, and the controllers stay
in Python and numpy.
"""

from __future__ import annotations

import ctypes
import warnings
from functools import lru_cache
from pathlib import Path

from dualarm_fmu.native_build import (CFLAGS, MODEL_HEADERS, MODEL_SOURCES, NATIVE_DIR, NativeBuildError,
                                      cache_dir, cached_library, sources_sha256)

SOURCES = (Path(__file__).parent / "native" / "rbf_step.c", Path(__file__).parent / "native" / "ftsmc_law.c")


def library_path() -> Path:
    """The library in the cache, compiled on first use and checked against its build record (rebuilt when
    damaged). Raises NativeBuildError without a compiler."""
    digest = sources_sha256([*SOURCES, *MODEL_SOURCES, *MODEL_HEADERS], " ".join(CFLAGS).encode())
    return cached_library(cache_dir() / "native" / f"dualarm_controllers-{digest[:16]}.so",
                          [*SOURCES, *MODEL_SOURCES], include_dirs=[NATIVE_DIR])[0]


@lru_cache(maxsize=1)
def controllers_library() -> ctypes.CDLL | None:
    """The loaded library (its functions' ``argtypes`` unset: callers pass ctypes objects made once), or None
    without a C compiler (warned once)."""
    try:
        return ctypes.CDLL(str(library_path()))
    except NativeBuildError as exc:
        warnings.warn(f"controllers run in Python and numpy (slower): {str(exc).splitlines()[0]}", RuntimeWarning,
                      stacklevel=3)
        return None
