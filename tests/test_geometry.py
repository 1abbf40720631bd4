"""Orbit elements, the local frame and the libration angles."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tether_ocp.libration import libration_angles, libration_state, tether_vector
from tether_ocp.orbit import elements_to_state


def test_elements_to_state_matches_vallado_example_2_6():
    """Vallado, Fundamentals of Astrodynamics (4th ed.), Example 2-6 (COE2RV)."""
    gm = 3.986004418e14
    semi_latus, e = 11067.790e3, 0.83285
    r, v = elements_to_state(semi_latus / (1 - e**2), e,
                             *np.radians([87.87, 227.89, 53.38, 92.335]), gm)
    np.testing.assert_allclose(np.asarray(r).ravel() / 1e3, [6525.368, 6861.532, 6449.119],
                               atol=1e-3)
    np.testing.assert_allclose(np.asarray(v).ravel() / 1e3, [4.902279, 5.533140, -1.975710],
                               atol=1e-6)


def test_circular_orbit_speed_and_energy():
    gm, a = 3.986004415e14, 6778136.3
    r, v = (np.asarray(x).ravel() for x in elements_to_state(a, 0.0, 0.9, 0.3, 0.0, 1.1, gm))
    assert np.linalg.norm(r) == pytest.approx(a, rel=1e-15)
    assert np.linalg.norm(v) == pytest.approx(np.sqrt(gm / a), rel=1e-15)
    assert np.dot(r, v) == pytest.approx(0.0, abs=1e-6)


def _frame_state():
    r, v = elements_to_state(6778136.3, 0.01, 0.9, 0.3, 0.2, 1.1, 3.986004415e14)
    return r, v


@pytest.mark.parametrize("alpha_deg, beta_deg", [
    (0, 0), (20, 0), (0, 20), (179.5, -30), (-179.5, 45), (180, 10), (-90, -89), (45, 90),
])
def test_angles_round_trip(alpha_deg, beta_deg):
    """d built from (alpha, beta) gives back the angles in (-180, 180] x [-90, 90]."""
    r, v = _frame_state()
    d, _ = tether_vector(r, v, ca.DM.zeros(3), 10.0, 0.0, np.radians(alpha_deg),
                         np.radians(beta_deg), 0.0, 0.0)
    alpha, beta = libration_angles(np.asarray(r).T, np.asarray(v).T, np.asarray(d).T)
    assert beta[0] == pytest.approx(beta_deg, abs=1e-12)
    if abs(beta_deg) < 90:  # alpha is undefined on the orbit normal
        expected = 180.0 if alpha_deg == -180 else alpha_deg
        assert alpha[0] == pytest.approx(expected, abs=1e-12)
        assert -180 < alpha[0] <= 180


def test_equilibrium_tether_is_radial_with_m2_above():
    r, v = _frame_state()
    d, d_dot = tether_vector(r, v, ca.DM.zeros(3), 10.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    r, d, d_dot = (np.asarray(x).ravel() for x in (r, d, d_dot))
    np.testing.assert_allclose(d, 10.0 * r / np.linalg.norm(r), rtol=1e-15, atol=1e-14)
    omega = np.cross(r, np.asarray(v).ravel()) / np.dot(r, r)
    np.testing.assert_allclose(d_dot, np.cross(omega, d), rtol=1e-13, atol=1e-16)


def test_rates_match_finite_differences_of_the_angles():
    """d' = L e'(relative) + omega x d: the relative part is the angles' time derivative."""
    r, v = _frame_state()
    rates = (0.004, -0.003)
    alpha, beta, h = 0.3, 0.2, 1e-6

    def d_of(a, b):
        return np.asarray(tether_vector(r, v, ca.DM.zeros(3), 10.0, 0.0, a, b, 0, 0)[0]).ravel()

    fd = (d_of(alpha + h * rates[0], beta + h * rates[1])
          - d_of(alpha - h * rates[0], beta - h * rates[1])) / (2 * h)
    _, d_dot = tether_vector(r, v, ca.DM.zeros(3), 10.0, 0.0, alpha, beta, *rates)
    _, d_dot_frame = tether_vector(r, v, ca.DM.zeros(3), 10.0, 0.0, alpha, beta, 0, 0)
    np.testing.assert_allclose(np.asarray(d_dot - d_dot_frame).ravel(), fd, atol=1e-10)


def test_length_rate_points_along_the_tether():
    r, v = _frame_state()
    d, d_dot = tether_vector(r, v, ca.DM.zeros(3), 10.0, 0.2, 0.3, 0.1, 0.0, 0.0)
    d, d_dot = np.asarray(d).ravel(), np.asarray(d_dot).ravel()
    assert np.dot(d, d_dot) / 10.0 == pytest.approx(0.2, rel=1e-13)


@pytest.mark.parametrize("angles", [
    (0.3, 0.2, 0.004, -0.003), (-2.5, -1.2, 1e-4, 2e-4), (3.0, 0.0, -0.001, 0.0), (0, 0, 0, 0),
])
def test_libration_state_inverts_tether_vector(angles):
    """The angles and their rates relative to the frame back from (d, d'), with a moving
    length and an out-of-plane acceleration turning the frame."""
    r, v = _frame_state()
    a_cm = ca.DM([1e-3, -2e-3, 5e-3])
    d, d_dot = tether_vector(r, v, a_cm, 7.0, 0.03, *angles)
    recovered = [float(x) for x in libration_state(r, v, a_cm, d, d_dot)]
    np.testing.assert_allclose(recovered, angles, rtol=0, atol=1e-15)
