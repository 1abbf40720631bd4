"""The compiled Taylor integrator (tether_ocp.integrators.taylor): its coefficient recurrences against
CasADi's own differentiation, the harmonic oscillator, the tethered pair against the
independent reference, and the refusal of models it cannot expand."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import tether_ocp
from tether_ocp.integrators.taylor import taylor, taylor_coefficients, taylor_event, taylor_order

from test_physics import reference_for, scenario, tension_error
from test_runge_kutta import oscillator_error, oscillator_rhs


def _derivatives(f, t, y, p, order):
    """d^k y / dt^k along y' = f(t, y, p), k = 0..order, by repeated symbolic
    differentiation (Lie derivatives): g_(k+1) = dg_k/dy f + dg_k/dt."""
    terms = [y]
    for _ in range(order):
        g = terms[-1]
        terms.append(ca.jtimes(g, y, f) + ca.jacobian(g, t))
    return terms


def test_recurrences_match_repeated_differentiation():
    """Every supported operation, on t- and y-dependent values and on a parameter."""
    t, y, p = ca.SX.sym("t"), ca.SX.sym("y", 3), ca.SX.sym("p", 2)
    u = y[0] * y[1] - y[2] / (1.5 + y[0] ** 2) + ca.sqrt(2 + y[1] ** 2) * p[0]
    f = ca.vertcat(
        ca.exp(-0.3 * y[0]) * ca.sin(0.7 * t) - y[1] ** 3 / p[1],
        ca.cos(y[2] + t) + 1 / (3 + y[0] * y[0]) - 2 * y[1],
        u - (1.0 + y[2] ** 2) ** 1.5 * 0.1 - y[1],
    )
    rhs = ca.Function("rhs", [t, y, p], [f])
    order = 6
    C = taylor_coefficients(rhs, order)
    exact = ca.Function("d", [t, y, p], _derivatives(f, t, y, p, order))
    point = (0.4, np.array([0.3, -0.8, 0.5]), np.array([1.2, 2.0]))
    got = np.asarray(C(*point))
    for k, dk in enumerate(exact(*point)):
        expected = np.asarray(dk).ravel() / math.factorial(k)
        assert np.allclose(got[:, k], expected, rtol=1e-12, atol=1e-14), (k, got[:, k], expected)


def test_order_follows_jorba_and_zou():
    assert [taylor_order(r) for r in (1e-8, 1e-13, 1e-15, 1e-16)] == [11, 16, 19, 20]


def test_oscillator_against_the_closed_form():
    """y'' = -w^2 y over 12 periods, outputs between the steps (the dense output)."""
    rhs = oscillator_rhs()
    errors = {}
    for rtol in (1e-10, 1e-14):
        order = taylor_order(rtol)
        errors[rtol] = oscillator_error(taylor(taylor_event(rhs, order), order, 10**6), rtol)
    print(f"\noscillator, 12 periods: max error {errors}")
    assert errors[1e-10] <= 1e-8 and errors[1e-14] <= 1e-12


def test_fig05_against_the_reference():
    """fig05 over 3 orbits at rtol 1e-15 against tests/reference.py: within 1e-9 of the
    peak tension (the reference's own agreement with dop853 at 1e-15 is ~2e-11)."""
    sc = scenario("fig05_beta20_alphadot", {"propagation": {"duration_orbits": 3.0}})
    run = tether_ocp.simulate(sc.updated({"propagation": {"integrator": "taylor",
                                                           "rtol": 1e-15}}))
    error = tension_error(run, reference_for(sc, run.t_s))
    summary = run.summary()
    print(f"\nfig05 3 orbits, taylor 1e-15: tension error {error:.1e}, {run.steps} steps, "
          f"energy drift {summary['energy_rel_drift']:.1e}")
    assert error <= 1e-9
    assert summary["energy_rel_drift"] < 1e-12


def test_perturbed_models_are_refused_with_the_reason():
    sc = scenario("fig07_perturbed_baseline", {"propagation": {"integrator": "taylor",
                                                                "duration_s": 60.0}})
    with pytest.raises(tether_ocp.ScenarioError,
                       match=r"fig07_perturbed_baseline.toml: \[propagation\] integrator = "
                             r"'taylor': needs a smooth right-hand side; this model uses "
                             r".*if_else_zero.*; use 'dop853'"):
        tether_ocp.simulate(sc)
