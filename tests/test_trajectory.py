"""The quintic reference path against the paper's printed polynomials and its own derivatives."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydantic import ValidationError

from dualarm.trajectory import QuinticPath, TrajectorySettings

# The paper's printed polynomials (section 4): per axis, the constant and the t^3, t^4, t^5
# coefficients, and the number of decimals each coefficient is printed with.
PRINTED = {
    "x": (0.54, (0.756, -0.5508, 0.107), (3, 4, 3)),
    "y": (1.4, (0.5728, -0.4173, 0.0811), (4, 4, 4)),
    "theta": (0.0, (0.3999, -0.2913, 0.0566), (4, 4, 4)),
}


def _printed(t):
    return np.stack([c0 + c[0] * t**3 + c[1] * t**4 + c[2] * t**5 for c0, c, _ in PRINTED.values()], axis=1)


def _rounding_bound(t):
    """Largest error the printed rounding allows: half a unit of each coefficient's last digit, times t^k."""
    return np.stack([sum(0.5 * 10.0**-d * t**k for d, k in zip(digits, (3, 4, 5)))
                     for _, _, digits in PRINTED.values()], axis=1)


# To every printed digit the polynomials are the quintic for T = 2.059 s and theta_f = pi/9 (20 deg);
# with the text's T_f = 2.0592 s and theta_f = 0.349 rad five of the nine coefficients miss their last
# digit (y's t^3: 0.57263 vs 0.5728), a path difference of at most 1.1 mm / 0.76 mrad.
PRINTED_PATH = TrajectorySettings(waypoints=[(0.54, 1.4, 0.0), (1.2, 1.9, math.pi / 9)], durations=[2.059])


def test_quintic_path_equals_printed_polynomials_within_their_rounding():
    path = QuinticPath(PRINTED_PATH)
    t = np.linspace(0.0, path.duration, 2001)
    z_d, _, _ = path.evaluate(t)
    err = np.abs(z_d - _printed(t))
    assert np.all(err <= _rounding_bound(t) + 1e-12), (
        f"path departs from the printed polynomials by more than their rounding: "
        f"worst excess {np.max(err - _rounding_bound(t))}")


def test_printed_coefficients_are_the_quintic_rest_to_rest_shape():
    path = QuinticPath(PRINTED_PATH)
    t = np.linspace(0.0, 2.059, 200)
    z_d, _, _ = path.evaluate(t)
    for axis, (name, (c0, printed, digits)) in enumerate(PRINTED.items()):
        coeffs = np.polyfit(t, z_d[:, axis], 5)[::-1]          # c0 .. c5
        assert_allclose(coeffs[[0, 1, 2]], [c0, 0.0, 0.0], atol=1e-9, err_msg=f"{name}: c0, c1, c2")
        half_unit = 0.5 * 10.0 ** -np.array(digits)
        assert np.all(np.abs(coeffs[3:] - printed) <= half_unit + 1e-9), (
            f"{name}: fitted {coeffs[3:]} vs printed {printed} (half unit {half_unit})")


def test_default_is_the_papers_text():
    path = QuinticPath()
    assert path.duration == 2.0592
    z_d, dz_d, _ = path.evaluate(np.array([0.0, 2.0592, 3.0]))
    assert_allclose(z_d, [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349], [1.2, 1.9, 0.349]], atol=1e-15,
                    err_msg="start, end and hold of the default path")


def test_derivatives_match_finite_differences():
    settings = TrajectorySettings(waypoints=[(0.54, 1.4, 0.0), (1.2, 1.9, 0.349), (0.9, 1.6, -0.2)],
                                  durations=[2.0592, 1.5])
    path = QuinticPath(settings)
    h = 1e-5
    t = np.linspace(0.01, path.duration - 0.01, 301)
    z_d, dz_d, ddz_d = path.evaluate(t)
    zp, dzp, _ = path.evaluate(t + h)
    zm, dzm, _ = path.evaluate(t - h)
    # central differences: truncation h^2 |z'''| / 6 ~ 1e-10, rounding eps |z| / h ~ 1e-10
    assert_allclose((zp - zm) / (2 * h), dz_d, atol=1e-8, err_msg="dz_d vs central difference of z_d")
    assert_allclose((dzp - dzm) / (2 * h), ddz_d, atol=1e-7, err_msg="ddz_d vs central difference of dz_d")


def test_rest_at_waypoints_and_hold_outside():
    settings = TrajectorySettings(waypoints=[(0.54, 1.4, 0.0), (1.2, 1.9, 0.349), (0.9, 1.6, -0.2)],
                                  durations=[2.0, 1.0])
    path = QuinticPath(settings)
    assert path.duration == 3.0
    z_d, dz_d, ddz_d = path.evaluate(np.array([-1.0, 0.0, 2.0, 3.0, 10.0]))
    assert_allclose(z_d, [[0.54, 1.4, 0.0], [0.54, 1.4, 0.0], [1.2, 1.9, 0.349], [0.9, 1.6, -0.2],
                          [0.9, 1.6, -0.2]], atol=1e-15, err_msg="poses at and beyond the waypoints")
    assert_allclose(dz_d, 0.0, atol=1e-15, err_msg="velocity at rest points")
    assert_allclose(ddz_d, 0.0, atol=1e-15, err_msg="acceleration at rest points")


def test_settings_reject_bad_input():
    with pytest.raises(ValidationError, match="extra"):
        TrajectorySettings(waypoints=[(0, 0, 0), (1, 1, 1)], durations=[1.0], speed=2)
    with pytest.raises(ValidationError, match="expected 2 durations"):
        TrajectorySettings(waypoints=[(0, 0, 0), (1, 1, 1), (2, 2, 2)], durations=[1.0])
    with pytest.raises(ValidationError, match="greater than 0"):
        TrajectorySettings(waypoints=[(0, 0, 0), (1, 1, 1)], durations=[0.0])
