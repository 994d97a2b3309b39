"""Reference paths for the object: quintic rest-to-rest segments through waypoints.

Each segment from waypoint ``w_k`` to ``w_{k+1}`` over duration ``T_k`` follows
``z_d = w_k + Delta (10 u^3 - 15 u^4 + 6 u^5)`` with ``u = (t - t_k) / T_k``, so the
velocity and acceleration are zero at every waypoint. Before the start the path
holds the first waypoint, after the end the last. The default is the paper's path,
``(0.54 m, 1.4 m, 0 rad) -> (1.2 m, 1.9 m, 0.349 rad)`` in ``T_f = 2.0592 s``.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

Pose = tuple[float, float, float]
PositiveSeconds = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]


class TrajectorySettings(BaseModel):
    """Waypoints of the object pose and the duration of each segment between them.

    Attributes
    ----------
    waypoints : list of (x m, y m, theta rad), at least 2
    durations : list of s, one per segment (``len(waypoints) - 1``), each > 0
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    waypoints: list[Pose] = Field(default=[(0.54, 1.4, 0.0), (1.2, 1.9, 0.349)], min_length=2)
    durations: list[PositiveSeconds] = Field(default=[2.0592], min_length=1)

    @model_validator(mode="after")
    def _one_duration_per_segment(self) -> "TrajectorySettings":
        if len(self.durations) != len(self.waypoints) - 1:
            raise ValueError(f"expected {len(self.waypoints) - 1} durations (one per segment between "
                             f"{len(self.waypoints)} waypoints), got {len(self.durations)}")
        return self


class QuinticPath:
    """The reference ``z_d(t)`` and its first two derivatives.

    Parameters
    ----------
    settings : TrajectorySettings
    """

    def __init__(self, settings: TrajectorySettings | None = None) -> None:
        self.settings = settings if settings is not None else TrajectorySettings()
        self._points = np.array(self.settings.waypoints, dtype=float)          # (K+1, 3)
        self._durations = np.array(self.settings.durations, dtype=float)       # (K,)
        self._starts = np.concatenate([[0.0], np.cumsum(self._durations)])     # (K+1,)

    @property
    def duration(self) -> float:
        """Time at which the last waypoint is reached, s."""
        return float(self._starts[-1])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference pose, velocity and acceleration at times t.

        Parameters
        ----------
        t : ndarray, shape (N,) or scalar, s

        Returns
        -------
        z_d : ndarray, shape (N, 3), (m, m, rad)
        dz_d : ndarray, shape (N, 3), (m/s, m/s, rad/s)
        ddz_d : ndarray, shape (N, 3), (m/s^2, m/s^2, rad/s^2)
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self._durations) - 1)
        T = self._durations[k]
        u = np.clip((t - self._starts[k]) / T, 0.0, 1.0)[:, None]
        delta = self._points[k + 1] - self._points[k]                          # (N, 3)
        shape = u**3 * (10.0 + u * (-15.0 + 6.0 * u))
        dshape = u**2 * (30.0 + u * (-60.0 + 30.0 * u)) / T[:, None]
        ddshape = u * (60.0 + u * (-180.0 + 120.0 * u)) / (T**2)[:, None]
        return self._points[k] + delta * shape, delta * dshape, delta * ddshape
