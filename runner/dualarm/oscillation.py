"""The oscillation criterion: a run that stays inside the error bound but sits in a sampled-data limit cycle.

A loop past its stability limit whose growth is stopped by a saturation (the sliding-mode terms'
boundary layers) or by a bounded adaptation does not diverge: it chatters, with torques that
alternate from one control step to the next. The criterion looks at the joint torques ``tau_k``
(N m) over the run's last ``window`` seconds:

    r = sqrt(mean over those steps and the 6 joints of (tau_{k+1} - 2 tau_k + tau_{k-1})^2)

and calls the run ``oscillating`` when ``r`` exceeds ``threshold``. A smooth torque has a second
difference of about ``h^2 |tau''|``: measured on smooth runs of the stability map (0.5-2 ms, mass
factors 1-2, the authors' disturbance x 1 and x 5) r stays below 0.002 N m; the limit cycles
measured (FTSMC with layers 0.1 at 1 ms, NN-FTSMC past its period or gain limit) give 0.7 to
1e5 N m. The default threshold, 0.1 N m, sits between them with a factor of about 7 on either side.

The first ``window`` seconds of a run are never looked at (the start transient: weights from zero,
a reaching phase), so a run shorter than two windows is not checked. The onset reported is the start of the last stretch of the run in which the same RMS over a
sliding window of ``ONSET_WINDOW`` seconds stays above the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: s, the sliding window the onset time is found with.
ONSET_WINDOW = 0.05


@dataclass(frozen=True)
class Oscillation:
    """A detected limit cycle: ``rms`` (N m) over the last window, its ``onset`` (s) and a one-line ``cause``."""

    rms: float
    onset: float
    cause: str


def second_difference_rms(tau: np.ndarray) -> float:
    """RMS of the second difference of torques ``tau`` (K, 6) over all joints, N m (NaN below 3 rows)."""
    if len(tau) < 3:
        return float("nan")
    d2 = tau[2:] - 2.0 * tau[1:-1] + tau[:-2]
    return float(np.sqrt(np.mean(np.square(d2))))


def detect(t: np.ndarray, tau: np.ndarray, window: float, threshold: float) -> Oscillation | None:
    """The oscillation of a finished run, or None if its torques are smooth.

    Parameters
    ----------
    t : (K,) s, the control instants
    tau : (K, 6) N m, the torque applied from each
    window : s, the stretch at the end of the run the criterion is evaluated on (from ``t[0] + window`` at the
        earliest)
    threshold : N m, largest RMS second difference of a smooth run
    """
    last = t >= max(t[-1] - window, t[0] + window)      # never the start transient: runs < 2 windows pass
    rms = second_difference_rms(tau[last])
    if not rms > threshold:
        return None
    h = float(t[1] - t[0])
    d2 = np.square(tau[2:] - 2.0 * tau[1:-1] + tau[:-2]).mean(axis=1)
    n = max(1, int(round(ONSET_WINDOW / h)))
    sliding = np.sqrt(np.convolve(d2, np.ones(n) / n, mode="valid"))     # window i covers d2[i : i + n]
    below = np.flatnonzero(sliding <= threshold)
    first = int(below[-1]) + 1 if below.size else 0
    onset = float(t[min(first + n, len(t) - 1)]) if below.size else float(t[1])
    return Oscillation(rms=rms, onset=onset, cause=(
        f"torque limit cycle: RMS second difference of the torques {rms:.3g} N m over the last {window:g} s "
        f"(threshold {threshold:g} N m), from t = {onset:.4g} s"))
