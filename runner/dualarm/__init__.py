"""dualarm: experiments on a dual-arm closed-chain plant FMU with FTSMC and NN-FTSMC controllers.

The Python API (``dualarm.api``, README "Python API"): :func:`load_experiment`, :func:`run` -> :class:`Run`,
:func:`open_run`, :func:`open_batch`. They are imported on first use, so ``import dualarm`` (and the
command line) stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = ["Run", "__version__", "load_experiment", "open_batch", "open_run", "run"]
_API = ("Run", "load_experiment", "open_batch", "open_run", "run")

if TYPE_CHECKING:
    from dualarm.api import Run, load_experiment, open_batch, open_run, run


def __getattr__(name: str) -> Any:
    if name in _API:
        from dualarm import api

        return getattr(api, name)
    raise AttributeError(f"module 'dualarm' has no attribute {name!r}")
