"""Per-controller figures of merit (the paper's Table 1 and a few more) from recorded signals.

- RMSE of x, y, theta over the run: ``sqrt(mean_k e_k^2)`` per axis (the paper's Table 1 metric)
- max abs error per axis
- RMS torque: ``sqrt(mean over samples and the 6 joints of tau^2)``, N m
- RMS internal force: ``sqrt(mean over samples and both contacts of f_x^2 + f_y^2)`` of the
  internal (squeeze) wrench ``(I - E^+ E) F``, N (moments left out: other unit)
- the same RMSE and max abs error over a time window ``[t0, t1]`` (default from 1 s to the end:
  after the reaching phase of a run that starts off the path)
- improvement % of a controller over the baseline: ``100 (rmse_base - rmse) / rmse_base`` per axis
  (the paper's last column: (0.0564 - 0.0177) / 0.0564 = 68.6 %)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from dualarm_plant import Grasp, PlantParams, grasp_matrix, grasp_pseudoinverse, internal_wrench, point_maps

AXES = ("x", "y", "theta")


def _per_axis(values: np.ndarray) -> dict[str, float]:
    return {axis: float(v) for axis, v in zip(AXES, values)}


def rmse(e: np.ndarray) -> dict[str, float]:
    """RMS tracking error per axis.

    Parameters
    ----------
    e : ndarray, shape (N, 3), (m, m, rad)
        ``z_d - z`` at the grid times.

    Returns
    -------
    dict with keys x, y (m), theta (rad)
    """
    return _per_axis(np.sqrt(np.mean(np.square(e), axis=0)))


def max_abs_error(e: np.ndarray) -> dict[str, float]:
    """Largest ``|z_d - z|`` per axis; ``e`` (N, 3) as in :func:`rmse`."""
    return _per_axis(np.max(np.abs(e), axis=0))


def rms_torque(tau: np.ndarray) -> float:
    """RMS of all joint torques, N m; ``tau`` (N, 6)."""
    return float(np.sqrt(np.mean(np.square(tau))))


def internal_wrenches(theta: np.ndarray, F: np.ndarray, params: PlantParams) -> np.ndarray:
    """Internal (squeeze) part ``(I - E^+ E) F`` of the contact wrenches at each sample.

    Parameters
    ----------
    theta : ndarray, shape (N,), rad
        Object angle (sets the grasp matrix E through the lever arms ``R(theta) r_i``).
    F : ndarray, shape (N, 6), (N, N, N m) per arm
        Contact wrenches on the object.
    params : PlantParams
        Grasp geometry (the nominal one: it is the controller's and the report's E).

    Returns
    -------
    F_int : ndarray, shape (N, 6)
        NaN for the point-contact grasp: its E depends on the hands' offsets Y_i (its joint angles), which
        theta alone does not give, so the figure is absent rather than computed with the rigid grasp's E.
    """
    if params.point_contact:
        return np.full(np.shape(F), np.nan)
    E = grasp_matrix(point_maps(Grasp(params).lever_arms(theta)))      # (N, 3, 6)
    return internal_wrench(E, grasp_pseudoinverse(E), F)


def rms_internal_force(F_int: np.ndarray) -> float:
    """RMS internal contact force per contact, N, from ``F_int`` (N, 6) (moments ignored)."""
    forces = F_int.reshape(-1, 2, 3)[:, :, :2]
    return float(np.sqrt(np.mean(np.sum(np.square(forces), axis=2))))


def improvement_pct(baseline: Mapping[str, float], other: Mapping[str, float]) -> dict[str, float]:
    """``100 (baseline - other) / baseline`` per axis (positive: ``other`` is better), %."""
    return {axis: 100.0 * (baseline[axis] - other[axis]) / baseline[axis] for axis in AXES}


def controller_metrics(e: np.ndarray, tau: np.ndarray, F_int: np.ndarray) -> dict[str, object]:
    """The metrics of one run (whatever part of it was simulated).

    Parameters
    ----------
    e : (N, 3)  tracking errors; tau : (N, 6) N m; F_int : (N, 6) internal wrenches
    """
    return {"rmse": rmse(e), "max_abs_error": max_abs_error(e), "rms_torque": rms_torque(tau),
            "rms_internal_force": rms_internal_force(F_int)}


def window_metrics(t: np.ndarray, e: np.ndarray, window: tuple[float, float | None]) -> dict[str, object]:
    """RMSE and max abs error over the samples with ``t0 <= t <= t1``.

    Parameters
    ----------
    t : (N,) s;  e : (N, 3) tracking errors (m, m, rad) at those times
    window : (t0, t1) s; t1 None: to the last sample

    Returns
    -------
    ``{"t": [t0, t1], "rmse": {x, y, theta}, "max_abs_error": {...}}`` with t1 the last sample in the
    window; values None if no sample falls in it (a run shorter than t0, or stopped before)
    """
    t0, t1 = window
    inside = (t >= t0 - 1e-12) & (t <= (np.inf if t1 is None else t1 + 1e-12))
    if not inside.any():
        return {"t": [t0, t1], "rmse": dict.fromkeys(AXES), "max_abs_error": dict.fromkeys(AXES)}
    return {"t": [t0, float(t[inside][-1])], "rmse": rmse(e[inside]), "max_abs_error": max_abs_error(e[inside])}


def improvements(controllers: Mapping[str, Mapping], baseline: str | None,
                 window: bool = False) -> dict[str, dict[str, float] | None]:
    """Improvement % of every controller but the baseline (over the whole run, or over the metrics
    window with ``window=True``); None where either run is not ok or has no samples in the window."""
    if baseline is None or baseline not in controllers:
        return {}
    base = controllers[baseline]
    out: dict[str, dict[str, float] | None] = {}
    for name, m in controllers.items():
        if name == baseline:
            continue
        ok = base["status"] == "ok" and m["status"] == "ok"
        b, o = (base["window"]["rmse"], m["window"]["rmse"]) if window else (base["rmse"], m["rmse"])
        ok = ok and None not in (*b.values(), *o.values())
        out[name] = improvement_pct(b, o) if ok else None
    return out
