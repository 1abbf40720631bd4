"""The satellites' gravity difference a(r2) - a(r1) and the tension, against 50-digit
arithmetic (``decimal``), for a 10 m tether at 400 km.

The difference is ~1e-6 of either acceleration; formed by subtraction in doubles it loses
~1e-10 relative (one rounding unit of 8.7 m/s^2 against ~1e-5 m/s^2). The package forms the
central term's difference without cancellation (``tidal_difference``), so d'' and the
tension must agree with exact arithmetic to a few rounding units.
"""

from __future__ import annotations

from decimal import Decimal, getcontext

import casadi as ca
import numpy as np
import pytest

import tether_ocp
from tether_ocp.forces.point_mass import tidal_difference

from test_physics import scenario

getcontext().prec = 50


def _exact_difference(gm, r_cm, d, mu):
    """a(r2) - a(r1), -gm r/|r|^3, in 50-digit decimals from the doubles given."""
    gm, mu = Decimal(gm), Decimal(mu)
    r_cm, d = [Decimal(float(c)) for c in r_cm], [Decimal(float(c)) for c in d]
    r1 = [c - mu * e for c, e in zip(r_cm, d)]
    r2 = [c + (1 - mu) * e for c, e in zip(r_cm, d)]

    def accel(r):
        cube = sum(c * c for c in r).sqrt() ** 3
        return [-gm * c / cube for c in r]

    return [b - a for a, b in zip(accel(r1), accel(r2))]


def _states(n: int):
    """n states of the fig05 tumbling tether (10 m, r ~ 6.78e6 m) in random directions."""
    rng = np.random.default_rng(5)
    r_cm = rng.normal(size=(n, 3))
    r_cm *= 6.778e6 / np.linalg.norm(r_cm, axis=1, keepdims=True)
    d = rng.normal(size=(n, 3))
    d *= 10.0 / np.linalg.norm(d, axis=1, keepdims=True)
    return r_cm, d


@pytest.mark.parametrize("mu", [0.5, 0.3, 0.9])
def test_tidal_difference_matches_exact_arithmetic(mu):
    gm = 3.986004415e14
    worst = 0.0
    for r_cm, d in zip(*_states(40)):
        got = np.asarray(tidal_difference(gm, ca.DM(r_cm), ca.DM(d), mu)).ravel()
        exact = np.array([float(c) for c in _exact_difference(gm, r_cm, d, mu)])
        worst = max(worst, np.linalg.norm(got - exact) / np.linalg.norm(exact))
    print(f"\nmu = {mu}: tidal difference vs 50 digits, max relative error {worst:.1e}")
    assert worst <= 5e-15


def test_model_tension_matches_exact_arithmetic():
    """Paper eq 15 with constant L, T = (d'.d' + d.(a2 - a1)) / (|d|^2/L (1/m1 + 1/m2))
    (|d| = L to 1e-10 at the states taken from the run's satellite positions), point mass,
    evaluated by the model and in 50 digits at the fig05 states along a run."""
    sc = scenario("fig05_beta20_alphadot", {"propagation": {"duration_s": 3000.0}})
    model, p, _ = tether_ocp.prepare(sc)
    trajectory = tether_ocp.simulate(sc)
    m1, m2, length = sc.satellites.m1_kg, sc.satellites.m2_kg, sc.tether.length_m
    mu = m2 / (m1 + m2)
    gm = float(np.asarray(p).ravel()[model.params.names.index("gm_m3_s2")])
    assert model.layout == "relative"
    worst = 0.0
    for k in range(0, len(trajectory.t_s), 5):
        r1, v1, r2, v2 = (trajectory.r1_m[k], trajectory.v1_m_s[k], trajectory.r2_m[k],
                          trajectory.v2_m_s[k])
        r_cm, d, d_dot = (1 - mu) * r1 + mu * r2, r2 - r1, v2 - v1
        x = np.concatenate((r_cm, (1 - mu) * v1 + mu * v2, d, d_dot))
        delta = _exact_difference(gm, r_cm, d, mu)
        dd = [Decimal(float(c)) for c in d]
        ww = [Decimal(float(c)) for c in d_dot]
        inverse_masses = 1 / Decimal(m1) + 1 / Decimal(m2)
        exact = ((sum(w * w for w in ww) + sum(a * b for a, b in zip(dd, delta)))
                 / (sum(c * c for c in dd) / Decimal(length) * inverse_masses))
        got = float(model.tension(trajectory.t_s[k], x, p))
        worst = max(worst, abs(got - float(exact)) / float(exact))
    print(f"\nfig05: model tension vs 50 digits, max relative error {worst:.1e}")
    assert worst <= 1e-14
