"""The torque check (dualarm.oscillation) on synthetic torques, and the torque need it is measured against."""

import numpy as np
import pytest

from dualarm.config import validate
from dualarm.oscillation import WINDOW, check, window_excess
from dualarm.torque_need import TorqueNeed, path_torque, torque_need
from dualarm.trajectory import QuinticPath
from dualarm_plant import ClosedChain

H = 1e-3
T = np.arange(0.0, 3.0, H)
NEED = TorqueNeed(path=30.0, disturbance=0.0)
#: A smooth torque like a run's: a held gravity load, a path-like swing, a slow disturbance answered.
SMOOTH = (20.0 + 10.0 * np.tanh(T - 1.5) + 3.0 * np.sin(2 * np.pi * 1.5 * T))[:, None] * np.linspace(0.5, 1.0, 6)
ZERO = np.zeros_like(SMOOTH)


def _check(tau, tau_d=ZERO, need=NEED, t=T):
    return check(t, tau, tau_d, need, start_transient=0.5, limit_cycle_amplitude=0.05, max_torque_factor=10.0)


def test_smooth_torques_are_ok_with_a_small_excess():
    found = _check(SMOOTH)
    assert found.status == "ok" and found.cause is None and found.limit_cycles == ()
    assert found.largest_excess < 1e-3                      # 50 x below the limit
    assert found.peak_ratio == pytest.approx(np.abs(SMOOTH[T >= 0.5]).max() / 30.0)


def test_excess_is_an_rms_torque_per_joint():
    """A 100 Hz sine of amplitude a on every joint (no disturbance) has excess a / sqrt(2); an alternation
    +-a at the Nyquist frequency has excess a."""
    a = 0.7
    w = window_excess(T, a * np.sin(2 * np.pi * 100.0 * T)[:, None] * np.ones(6), ZERO, 0.5)
    assert np.median(w.rms) == pytest.approx(a / np.sqrt(2), rel=0.02)
    assert np.median(w.frequency) == pytest.approx(100.0)
    w = window_excess(T, a * (-1.0) ** np.arange(len(T))[:, None] * np.ones(6), ZERO, 0.5)
    assert np.median(w.rms) == pytest.approx(a, rel=0.02) and np.all(w.high_share > 0.99)


def test_period_two_alternation_from_mid_run_is_a_limit_cycle_with_its_onset():
    cycle = SMOOTH + np.where(T >= 1.2, 2.0 * (-1.0) ** np.arange(len(T)), 0.0)[:, None]
    found = _check(cycle)
    assert found.status == "oscillating" and "period-2 alternation" in found.cause
    (start, end), = found.limit_cycles
    assert 1.2 - WINDOW / 2 <= start <= 1.2 + WINDOW / 2 and end == pytest.approx(T[-1] - (WINDOW - H) / 2, abs=H)
    assert found.onset == start


def test_limit_cycle_that_stops_is_reported_with_both_ends():
    """A 45 Hz oscillation between 1.0 and 1.6 s only (the kind the paper's NN-FTSMC shows past its gain)."""
    burst = np.where((T >= 1.0) & (T < 1.6), 8.0 * np.sin(2 * np.pi * 45.0 * T), 0.0)[:, None]
    found = _check(SMOOTH + burst)
    assert found.status == "oscillating" and "oscillation at 45 Hz" in found.cause
    (start, end), = found.limit_cycles
    assert 0.9 <= start <= 1.1 and 1.5 <= end <= 1.7


def test_torque_that_rejects_a_disturbance_is_not_a_limit_cycle():
    """The same 60 Hz torque ripple is the rejection of a 60 Hz disturbance when the disturbance has it, and
    a limit cycle when it does not."""
    ripple = 3.0 * np.sin(2 * np.pi * 60.0 * T)[:, None] * np.ones(6)      # RMS 2.1 N m = 0.07 x the need
    assert _check(SMOOTH - ripple, tau_d=ripple).status == "ok"
    assert _check(SMOOTH - 2.0 * ripple, tau_d=ripple).status == "ok"          # amplified, within G = 3
    assert _check(SMOOTH - ripple).status == "oscillating"


def test_the_start_transient_is_not_looked_at():
    early = np.where(T < 0.4, 5.0 * (-1.0) ** np.arange(len(T)), 0.0)[:, None]
    assert _check(SMOOTH + early).status == "ok"


def test_absurd_torque_is_never_ok():
    """A smooth squeeze drifting to 40 x the need is 'diverged' (physically absurd), with its time."""
    drift = SMOOTH + 600.0 * (1.0 + np.tanh((T - 1.5) / 0.3))[:, None]
    found = _check(drift)
    assert found.status == "diverged" and "physically absurd" in found.cause
    assert found.onset == T[np.argmax(np.abs(drift).max(axis=1) > 300.0)]     # |tau| passes 10 x 30 N m there
    assert found.peak_ratio > 10.0 and found.limit_cycles == ()


def test_torque_spike_is_not_a_limit_cycle_but_an_absurd_one_is_not_ok():
    """A 3-step impulse (a plant passing near a singular pose) puts broadband power in the windows around it:
    recorded as a spike, not a limit cycle; ok when small, diverged (physically absurd) when it passes
    10 x the need."""
    impulse = np.zeros_like(SMOOTH)
    impulse[1500:1503] = [[100.0], [-200.0], [100.0]]
    small = _check(SMOOTH + impulse)
    assert small.status == "ok" and small.limit_cycles == () and len(small.spikes) == 1
    assert small.spikes[0][0] <= 1.5 <= small.spikes[0][1] and small.largest_excess < 1e-3
    large = _check(SMOOTH + 100.0 * impulse)
    assert large.status == "diverged" and "a spike at" in large.cause and large.limit_cycles == ()
    cycle = _check(SMOOTH + 100.0 * impulse + np.where(T >= 2.0, 2.0 * (-1.0) ** np.arange(len(T)), 0.0)[:, None])
    assert cycle.status == "oscillating" and cycle.limit_cycles[0][0] > 1.8     # the alternation, not the spike


def test_run_shorter_than_one_window_gets_the_torque_check_only():
    t = np.arange(0.0, 0.6, H)
    tau = SMOOTH[: len(t)] + 5.0 * (-1.0) ** np.arange(len(t))[:, None]
    assert _check(tau, ZERO[: len(t)], t=t).status == "ok"
    assert _check(tau * 100.0, ZERO[: len(t)], t=t).status == "diverged"


def test_torque_need_is_the_inverse_dynamics_peak_plus_the_disturbance():
    config = validate({"name": "t", "controllers": [{"name": "f", "type": "ftsmc"}]}, source="test")
    chain = ClosedChain(config.plant_config().params)
    path = QuinticPath(config.trajectory)
    tau_d = np.full((10, 6), -2.5)
    need = torque_need(config.plant_config(), path, config.timing.duration, tau_d)
    t = np.linspace(0.0, path.duration, 2001)
    z, dz, ddz = path.evaluate(t)
    dense = max(np.abs(path_torque(chain, z[i], dz[i], ddz[i])).max() for i in range(0, len(t), 4))
    assert need.path == pytest.approx(dense, rel=2e-3) and need.disturbance == 2.5
    assert need.total == pytest.approx(need.path + 2.5)
    at_rest = path_torque(chain, z[0], np.zeros(3), np.zeros(3))
    assert need.path >= np.abs(at_rest).max()                                 # holding the object at the start


# ----------------------------------------------------------------------------- the labelled set
#: Cheap cases of the labelled set (about 4 s through the FMU in all), one or more of each main kind:
#: issue 14's mid-run limit cycle and its 60 Hz ripple and noise counter-examples among them.
CHEAP_CASES = ("issue_out_and_back_1.65ms", "ftsmc_layers_0.1_1ms", "map_ftsmc_2ms_mass_1.6",
               "issue_ripple_1.5Hz_60Hz_1.35ms", "issue_noise_50Hz_seed1", "heavy_object")


def test_labelled_set_loads_and_every_case_is_a_valid_experiment():
    from dualarm.benchmarks.oscillation import load_cases

    cases = load_cases()
    assert len(cases) >= 60 and {c.split for c in cases} == {"tuning", "held_out"}
    assert {c.label for c in cases} == {"smooth", "oscillating"}
    for case in cases:
        config = case.config()
        assert case.controller in [s.name for s in config.controllers], case.name
    assert set(CHEAP_CASES) <= {c.name for c in cases}


def test_cheap_labelled_cases_get_their_labels(fmu_path):
    from dualarm.benchmarks.oscillation import load_cases, measure, run_case
    from dualarm.fmi import PlantFMU

    cases = [c for c in load_cases() if c.name in CHEAP_CASES]
    with PlantFMU(fmu_path) as fmu:
        results = [run_case(c, fmu) for c in cases]
    for r in results:
        assert r.verdict == r.case.label, (r.case.name, r.cause)
        assert r.status == ("ok" if r.case.label == "smooth" else "oscillating"), r.case.name
    cycle = next(r for r in results if r.case.name == "issue_out_and_back_1.65ms")
    (start, end), = cycle.limit_cycles                       # mid-run: it starts and it stops
    assert 2.0 < start < 3.5 and 7.0 < end < 8.5 and cycle.peak_ratio > 1e3
    summary = measure(results=results)
    assert summary["absurd_not_ok"].split(" of ")[0] == summary["absurd_not_ok"].split(" of ")[1]
    assert summary["wrong"] == []
