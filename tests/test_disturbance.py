"""Disturbance signals: the authors' formulas, sinusoids, seeded band-limited noise."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydantic import ValidationError

from dualarm.disturbance import DisturbanceSettings, make_disturbance


def test_authors_signals_follow_the_printed_formulas_on_both_arms():
    t = np.array([0.0, 0.37, 1.0, 2.5])
    d1 = 2 * np.cos(5 * t) - np.sin(8.1 * t) - np.sin(2.5 * t) * np.cos(3.5 * t) - np.sin(10.5 * t + 3)
    d2 = np.cos(8 * t) ** 2 + np.sin(4.5 * t - 2) + 3 * np.sin(7 * t) * np.cos(2 * t) * np.sin(t) - np.cos(6.5 * t)
    d3 = 0.2 * (np.sin(4 * t) - np.cos(3.2 * t) + np.sin(7 * t + 5))
    tau_d = make_disturbance(DisturbanceSettings(kind="authors", scale=5.0)).evaluate(t)
    assert tau_d.shape == (4, 6)
    expected = 5.0 * np.stack([d1, d2, d3, d1, d2, d3], axis=1)
    assert_allclose(tau_d, expected, rtol=1e-14, atol=1e-14, err_msg="authors' d1, d2, d3 x 5 on both arms")


def test_none_is_zero():
    assert_allclose(make_disturbance(DisturbanceSettings(kind="none")).evaluate(np.linspace(0, 3, 7)),
                    np.zeros((7, 6)), err_msg="kind none")


def test_sinusoids_on_chosen_joints():
    settings = DisturbanceSettings(kind="sinusoids", scale=2.0, sinusoids=[
        {"amplitude": 1.5, "frequency": 2.0, "phase": 0.3, "joints": [2, 5]},
        {"amplitude": 0.7, "frequency": 0.0, "phase": np.pi / 2, "joints": [1]},   # a constant 0.7
    ])
    t = np.linspace(0.0, 1.0, 11)
    tau_d = make_disturbance(settings).evaluate(t)
    expected = np.zeros((11, 6))
    expected[:, [1, 4]] = 3.0 * np.sin(4 * np.pi * t + 0.3)[:, None]
    expected[:, 0] = 1.4
    assert_allclose(tau_d, expected, atol=1e-14, err_msg="two sinusoids x scale 2")


def test_noise_is_seeded_band_limited_and_has_the_requested_rms():
    settings = DisturbanceSettings(kind="noise", noise={"rms": 0.8, "cutoff": 5.0, "components": 64})
    # components at k * 5/64 Hz: the signal repeats every 64/5 = 12.8 s; 2048 samples over one period
    t = np.arange(2048) * (12.8 / 2048)
    a = make_disturbance(settings, seed=7).evaluate(t)
    assert_allclose(a, make_disturbance(settings, seed=7).evaluate(t), rtol=0, atol=0, err_msg="same seed")
    assert np.max(np.abs(a - make_disturbance(settings, seed=8).evaluate(t))) > 0.1, "different seeds must differ"
    # over a whole period the sampled sinusoids are orthogonal, so the mean square is exact
    assert_allclose(np.sqrt(np.mean(a**2, axis=0)), 0.8, rtol=1e-10, err_msg="RMS per joint")
    spectrum = np.abs(np.fft.rfft(a, axis=0))
    freqs = np.fft.rfftfreq(len(t), d=t[1])
    assert np.max(spectrum[freqs > 5.0 + 1e-9]) < 1e-9 * np.max(spectrum), "energy above the cutoff"


def test_seed_from_settings_and_random_phase():
    with pytest.raises(ValueError, match="needs a seed"):
        make_disturbance(DisturbanceSettings(kind="noise"))
    t = np.linspace(0.0, 2.0, 50)
    seeded = DisturbanceSettings(kind="noise", seed=3)
    assert_allclose(make_disturbance(seeded).evaluate(t), make_disturbance(seeded, seed=3).evaluate(t),
                    atol=0, err_msg="settings.seed is used when the caller gives none")
    plain = make_disturbance(DisturbanceSettings(kind="authors"), seed=1).evaluate(t)
    shifted = DisturbanceSettings(kind="authors", random_phase=True)
    a, b = make_disturbance(shifted, seed=1).evaluate(t), make_disturbance(shifted, seed=2).evaluate(t)
    assert np.max(np.abs(a - plain)) > 0.1 and np.max(np.abs(a - b)) > 0.1, "random_phase must move the signal"


def test_settings_reject_bad_input():
    with pytest.raises(ValidationError, match="extra"):
        DisturbanceSettings(kind="authors", amplitude=3)
    with pytest.raises(ValidationError, match="kind"):
        DisturbanceSettings(kind="gusts")
    with pytest.raises(ValidationError, match="at least one entry"):
        DisturbanceSettings(kind="sinusoids")
    with pytest.raises(ValidationError, match="less than or equal to 6"):
        DisturbanceSettings(kind="sinusoids", sinusoids=[{"amplitude": 1, "frequency": 1, "joints": [7]}])


def test_paper_fig2_is_5_5_and_10_times_the_authors_signals_on_both_arms():
    t = np.linspace(0.0, 3.0, 31)
    authors = make_disturbance(DisturbanceSettings(kind="authors", scale=2.0)).evaluate(t)
    fig2 = make_disturbance(DisturbanceSettings(kind="paper_fig2", scale=2.0)).evaluate(t)
    assert_allclose(fig2, authors * np.array([5.0, 5.0, 10.0, 5.0, 5.0, 10.0]), rtol=1e-15, atol=0,
                    err_msg="paper_fig2 = (5 d1, 5 d2, 10 d3) x scale")
