"""The torque check of a finished run: a sampled-data limit cycle, or a physically absurd torque.

A loop past its stability limit whose growth is stopped by a saturation (the sliding-mode terms'
boundary layers) or by a bounded adaptation does not diverge: it sits in a limit cycle, often a
period-2 alternation of the torques at the Nyquist frequency (FTSMC past its period), sometimes a
slower self-excited oscillation (the paper's NN-FTSMC past its gain limit: 30-70 Hz). A controller
that rejects a high-frequency disturbance moves its torques too, but at the disturbance's
frequencies and with about its amplitude. The check tells the two apart by asking how much of the
torques' motion the disturbance does not explain, measured against what the arms need.

Criterion, over the whole run after ``divergence.start_transient`` (weights from zero, a reaching
phase), for the joint torques ``tau_k`` and the disturbance ``tau_d,k`` (K, 6) on the control grid:

1. windows of :data:`WINDOW` s every :data:`HOP` s (the last one ends at the run's end);
2. in each, per joint, the torque and the disturbance minus their least-squares quadratic in time (the
   path's and other slow trends), Hann-windowed; power spectra ``P_tau(f)``, ``P_d(f)`` summed over the
   joints;
3. the excess ``sum over f >= LOW_FREQUENCY of max(0, P_tau(f) - G^2 P_d(f))``, as an RMS torque per
   joint (N m): torque motion above the path's frequencies beyond :data:`DISTURBANCE_GAIN` (G) times
   the disturbance at the same frequency (a rejecting loop amplifies a disturbance at most by its
   resonance; G = 3 holds for every smooth run of the labelled set);
4. a window is in a limit cycle when its excess exceeds ``divergence.limit_cycle_amplitude`` x the
   run's torque need (:mod:`dualarm.torque_need`: the plant's inverse dynamics along the path plus
   the disturbance's peak). Runs of such windows are the limit cycles: the run is ``oscillating``; the
   cause names their stretches (window centres), the frequency of the largest excess (and "period-2
   alternation" when most of it lies above half the Nyquist frequency), its amplitude and the peak torque.
   A stretch whose every window holds at least :data:`SPIKE_SHARE` of its torques' second-difference energy
   in :data:`SPIKE_SAMPLES` of its samples is a torque spike (an impulse, e.g. a plant passing near a
   singular pose), not a limit cycle: it is recorded as a spike;
5. whatever the spectra say, a torque after the start transient above ``divergence.max_torque_factor``
   x the need is physically absurd: such a run is never ``ok`` (``diverged`` if no limit cycle was
   found).

Nothing here is an absolute torque: amplitudes are fractions of the run's own need, the disturbance
allowance a ratio; :data:`WINDOW`, :data:`HOP` and :data:`LOW_FREQUENCY` are times and a frequency of
the paths (a quintic segment of 0.5 s or longer has no torque content above 15 Hz worth the name).
``limit_cycle_amplitude`` (0.17) is the geometric mean of the largest excess of a smooth run and the
smallest of an oscillating one on the tuning half of the labelled set; G, the window and the band
were fixed while the criterion was designed, and G >= 2 gives the tuning half the same separation
(``dualarm bench oscillation``, :mod:`dualarm.benchmarks.oscillation`, which prints the confusion
tables on both halves). A run too short for one window after the start transient gets the torque
check only. An oscillation is found once its excess reaches the limit: a slowly growing one later than
the eye sees it, and one whose frequencies the disturbance also has (G x its power) not at all.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .torque_need import TorqueNeed

#: s, length of one analysis window (5 Hz frequency resolution).
WINDOW = 0.2
#: s, step between windows (the limit cycles' stretches are resolved to it).
HOP = 0.05
#: Hz, the lowest frequency counted: below it the quadratic trend removal and the paths' content live.
LOW_FREQUENCY = 15.0
#: How far the torque may exceed the disturbance at one frequency and still be its rejection.
DISTURBANCE_GAIN = 3.0
#: A stretch is a spike when every window of it holds this share of its second-difference energy in
#: its SPIKE_SAMPLES most energetic samples (an impulse: ~1; the limit cycles seen while designing the check:
#: at most 0.27 in their least concentrated window; a steady alternation 0.05).
SPIKE_SHARE = 0.9
#: The share of a window's samples the spike test looks at (10 ms of a 0.2 s window).
SPIKE_SAMPLES = 0.05
#: N m, the need below which a run is taken to need this much (a run with no gravity, motion or disturbance).
MIN_NEED = 1e-6
#: Windows analysed together (bounds the working memory on long runs: 256 x window x 6 floats x 4).
CHUNK = 256


@dataclass(frozen=True)
class WindowExcess:
    """The excess of every window of a run.

    Attributes
    ----------
    t : (M,) s, the windows' centres
    rms : (M,) N m, the excess as an RMS torque per joint
    frequency : (M,) Hz, the frequency of the largest excess in each window (NaN where there is none)
    high_share : (M,) the share of each window's excess above half the Nyquist frequency
    concentration : (M,) the share of each window's torque second-difference energy in its
        :data:`SPIKE_SAMPLES` most energetic samples (1 for an impulse)
    """

    t: np.ndarray
    rms: np.ndarray
    frequency: np.ndarray
    high_share: np.ndarray
    concentration: np.ndarray


def window_excess(t: np.ndarray, tau: np.ndarray, tau_d: np.ndarray, start: float,
                  gain: float = DISTURBANCE_GAIN) -> WindowExcess:
    """Steps 1-3 of the criterion on torques ``tau`` and disturbance ``tau_d`` (K, 6), N m, at instants
    ``t`` (K,) s (a uniform grid), over windows that start at ``start`` s or later; ``gain``: the disturbance
    allowance G."""
    empty = WindowExcess(*(np.empty(0) for _ in range(5)))
    if len(t) < 2:
        return empty
    h = float(t[1] - t[0])
    n = int(round(WINDOW / h))
    first = int(np.searchsorted(t, start - 1e-9 * h))
    if n < 8 or len(t) - n < first:
        return empty
    hop = max(1, int(round(HOP / h)))
    starts = list(range(first, len(t) - n + 1, hop))
    if starts[-1] != len(t) - n:
        starts.append(len(t) - n)                      # the run's end is always looked at
    starts = np.array(starts)
    basis, _ = np.linalg.qr(np.vander(np.linspace(-1.0, 1.0, n), 3))   # (n, 3): 1, t, t^2 orthonormalised
    hann = np.hanning(n)
    freq = np.fft.rfftfreq(n, h)
    band = freq >= LOW_FREQUENCY
    weight = np.where((freq == 0.0) | ((n % 2 == 0) & (np.arange(len(freq)) == len(freq) - 1)), 1.0, 2.0)
    scale = 1.0 / (tau.shape[1] * n * float(hann @ hann))
    high = freq >= 0.25 / h
    top = max(1, int(SPIKE_SAMPLES * (n - 2)))
    rms, peak_f, share, concentration = [], [], [], []
    for chunk in np.array_split(starts, max(1, -(-len(starts) // CHUNK))):
        index = chunk[:, None] + np.arange(n)[None, :]             # (m, n)

        def power(x: np.ndarray) -> np.ndarray:
            x = x[index]                                          # (m, n, 6)
            x = x - np.einsum("nk,mkj->mnj", basis, np.einsum("nk,mnj->mkj", basis, x))
            return np.sum(np.abs(np.fft.rfft(hann[None, :, None] * x, axis=1)) ** 2, axis=2)    # (m, F)

        excess = np.where(band, np.maximum(0.0, power(tau) - gain ** 2 * power(tau_d)), 0.0) * weight
        total = excess.sum(axis=1)
        rms.append(np.sqrt(total * scale))
        peak_f.append(np.where(total > 0.0, freq[np.argmax(excess, axis=1)], np.nan))
        x = tau[index]
        d2 = np.sum(np.square(x[:, 2:] - 2.0 * x[:, 1:-1] + x[:, :-2]), axis=2)       # (m, n - 2)
        energy = d2.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            share.append(np.where(total > 0.0, excess[:, high].sum(axis=1) / total, 0.0))
            concentration.append(np.where(energy > 0.0, np.sort(d2, axis=1)[:, -top:].sum(axis=1) / energy, 0.0))
    return WindowExcess(t=t[starts] + 0.5 * (n - 1) * h, rms=np.concatenate(rms), frequency=np.concatenate(peak_f),
                        high_share=np.concatenate(share), concentration=np.concatenate(concentration))


@dataclass(frozen=True)
class TorqueCheck:
    """The verdict of :func:`check` on one finished run.

    Attributes
    ----------
    status : "ok", "oscillating" (a limit cycle) or "diverged" (a physically absurd torque, no limit cycle)
    cause : one line for metrics.json's ``error`` (None when ok)
    onset : s, the first limit cycle's start (window centre), or the first absurd torque; None when ok
    limit_cycles : ((t0, t1), ...) s, the stretches of windows in a limit cycle (window centres)
    spikes : ((t0, t1), ...) s, the stretches whose excess is a torque spike, not a limit cycle
    largest_excess : the largest window excess over the need outside the spikes (the criterion's number; 0
        without windows)
    peak_ratio : the largest |tau| after the start transient over the need (NaN if no sample is left)
    need : N m, the run's torque need
    """

    status: str
    cause: str | None
    onset: float | None
    limit_cycles: tuple[tuple[float, float], ...] = field(default=())
    spikes: tuple[tuple[float, float], ...] = field(default=())
    largest_excess: float = 0.0
    peak_ratio: float = float("nan")
    need: float = float("nan")

    def as_json(self) -> dict:
        """``metrics.json``'s ``torque_check`` entry of a controller."""
        return {"limit_cycles": [[round(a, 6), round(b, 6)] for a, b in self.limit_cycles],
                "spikes": [[round(a, 6), round(b, 6)] for a, b in self.spikes],
                "largest_excess": float(f"{self.largest_excess:.4g}"), "peak_torque_ratio": float(f"{self.peak_ratio:.4g}"),
                "torque_need": float(f"{self.need:.4g}")}


def _stretches(flagged: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) window indices of each run of consecutive flagged windows."""
    out, begin = [], None
    for i, f in enumerate(flagged):
        if f and begin is None:
            begin = i
        if begin is not None and (not f or i == len(flagged) - 1):
            out.append((begin, i if f else i - 1))
            begin = None
    return out


def check(t: np.ndarray, tau: np.ndarray, tau_d: np.ndarray, need: TorqueNeed, start_transient: float,
          limit_cycle_amplitude: float, max_torque_factor: float) -> TorqueCheck:
    """The torque check of a run that finished inside its error bound.

    Parameters
    ----------
    t : (K,) s, the control instants (uniform)
    tau : (K, 6) N m, the torque applied from each
    tau_d : (K, 6) N m, the disturbance at each
    need : the run's :class:`~dualarm.torque_need.TorqueNeed`
    start_transient : s from ``t[0]`` that are not looked at
    limit_cycle_amplitude : a window is in a limit cycle when its excess passes this x ``need.total``
    max_torque_factor : a torque past this x ``need.total`` after the start transient is absurd
    """
    scale = max(need.total, MIN_NEED)
    start = float(t[0]) + start_transient if len(t) else 0.0
    w = window_excess(t, tau, tau_d, start)
    ratio = w.rms / scale
    flagged = ratio > limit_cycle_amplitude
    late = t >= start - 1e-9 * (t[1] - t[0] if len(t) > 1 else 1.0)
    peak = float(np.max(np.abs(tau[late]))) if late.any() else float("nan")
    peak_ratio = peak / scale
    absurd = peak_ratio > max_torque_factor
    peak_text = f"peak |tau| {peak:.3g} N m = {peak_ratio:.3g} x the need {need.describe()}"
    stretches = _stretches(flagged)
    spike = [bool(np.all(w.concentration[a : b + 1] >= SPIKE_SHARE)) for a, b in stretches]
    spikes = tuple((float(w.t[a]), float(w.t[b])) for (a, b), s in zip(stretches, spike) if s)
    in_spike = np.zeros_like(flagged)
    for (a, b), s in zip(stretches, spike):
        in_spike[a : b + 1] = s
    cyclic = flagged & ~in_spike
    rest = ratio[~in_spike]
    base = dict(largest_excess=float(rest.max()) if len(rest) else 0.0, peak_ratio=peak_ratio, need=scale,
                spikes=spikes)
    if cyclic.any():
        cycles = tuple((float(w.t[a]), float(w.t[b])) for (a, b), s in zip(stretches, spike) if not s)
        k = int(np.argmax(np.where(cyclic, ratio, -np.inf)))
        f_nyquist = 0.5 / float(t[1] - t[0])
        kind = (f"period-2 alternation (largest excess at {w.frequency[k]:.4g} Hz, Nyquist {f_nyquist:.4g} Hz)"
                if w.high_share[k] > 0.5 else f"oscillation at {w.frequency[k]:.4g} Hz (Nyquist {f_nyquist:.4g} Hz)")
        spans = ", ".join(f"{a:.3g}-{b:.3g} s" for a, b in cycles[:5]) + (", ..." if len(cycles) > 5 else "")
        return TorqueCheck(status="oscillating", onset=cycles[0][0], limit_cycles=cycles, **base, cause=(
            f"torque limit cycle, {kind}, at {spans}: torque motion not explained by the disturbance up to "
            f"{w.rms[k]:.3g} N m RMS = {ratio[k]:.3g} x the need (limit {limit_cycle_amplitude:g}); {peak_text}"))
    if absurd:
        first = float(t[late][np.argmax(np.max(np.abs(tau[late]), axis=1) > max_torque_factor * scale)])
        kind = f" (a spike at {spikes[0][0]:.3g}-{spikes[0][1]:.3g} s)" if spikes else ""
        return TorqueCheck(status="diverged", onset=first, **base, cause=(
            f"physically absurd torque from t = {first:.4g} s{kind}: {peak_text} (limit {max_torque_factor:g} x)"))
    return TorqueCheck(status="ok", cause=None, onset=None, **base)
