"""The compiled DOP853 integrator (tether_ocp.integrators.runge_kutta): against closed forms, the
independent reference, the SUNDIALS integrators, and its error handling.

Closed form: the harmonic oscillator y'' = -w^2 y, y = cos(w t), with outputs between
step ends, which exercises the order-7 continuous extension; the error must shrink with
rtol like a method of order 8 whose global error is proportional to the tolerance.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import tether_ocp
from tether_ocp.dynamics.base import Scaling
from tether_ocp.integrators.base import IntegrationError, IntegratorSettings
from tether_ocp.integrators.integration import Stepper
from tether_ocp.integrators.runge_kutta import Tableau, dop853, dop853_event, transition_step_limit

from test_physics import SCENARIO_DIR, reference_for, scenario, tension_error


OMEGA = 1.3  # rad/s


def oscillator_rhs() -> ca.Function:
    """y'' = -w^2 y as rhs(t, (y, y'), w)."""
    t, y, p = ca.SX.sym("t"), ca.SX.sym("y", 2), ca.SX.sym("p", 1)
    return ca.Function("rhs", [t, y, p], [ca.vertcat(y[1], -p[0] ** 2 * y[0])])


def oscillator_error(integrator, rtol: float) -> float:
    """Max error against (cos w t, -w sin w t) over 12 periods, outputs every 0.37 s
    (between the steps: the dense output)."""
    span, dt = 60.0, 0.37
    outputs = int(span / dt)
    times = dt * np.arange(1, outputs + 1)
    times[-1] = span
    y = integrator(np.array([1.0, 0.0]), np.array([OMEGA]), rtol, 0.0, dt, outputs, span)
    exact = np.column_stack([np.cos(OMEGA * times), -OMEGA * np.sin(OMEGA * times)])
    return float(np.max(np.abs(y - exact)))


def _oscillator():
    rhs = oscillator_rhs()
    return dop853(dop853_event(rhs), rhs, 10**6)


def test_tableau_is_consistent():
    """Row sums of a are the nodes c; the weights b, and the error weights' sums, are 1 and
    0 (order conditions of order 1)."""
    tab = Tableau.dop853()
    assert np.max(np.abs(tab.a.sum(axis=1) - tab.c)) < 1e-14
    assert abs(tab.b.sum() - 1) < 1e-14
    assert abs(tab.e5.sum()) < 1e-14 and abs(tab.e3.sum()) < 1e-14


def test_oscillator_against_the_closed_form():
    integrator = _oscillator()  # steps of ~0.5-3 s
    errors, steps = {}, {}
    for rtol in (1e-8, 1e-10, 1e-12):
        errors[rtol] = oscillator_error(integrator, rtol)
        steps[rtol] = integrator.stats()["nsteps"]
    print(f"\noscillator, 12 periods: max error {errors}, steps {steps}")
    assert errors[1e-12] <= 1e-10
    for loose, tight in ((1e-8, 1e-10), (1e-10, 1e-12)):
        assert 10 <= errors[loose] / errors[tight] <= 1000  # ~ proportional to rtol
        assert 1.5 <= steps[tight] / steps[loose] <= 2.5  # 100^(1/8) = 1.78 for order 8


def test_fig05_against_the_reference():
    """fig05 (tumbling tether) over 3 orbits with dop853 at rtol 1e-13 against the
    independent DOP853 reference (tests/reference.py): tension within 1e-8 of the peak,
    and closer than the default IDAS run."""
    sc = scenario("fig05_beta20_alphadot", {"propagation": {"duration_orbits": 3.0}})
    fast = tether_ocp.simulate(sc.updated({"propagation": {"integrator": "dop853",
                                                            "rtol": 1e-13}}))
    ref = reference_for(sc, fast.t_s)
    error = tension_error(fast, ref)
    idas_error = tension_error(
        tether_ocp.simulate(sc.updated({"propagation": {"integrator": "idas"}})), ref)
    print(f"\nfig05 3 orbits: dop853 1e-13 tension error {error:.1e} ({fast.steps} steps), "
          f"idas default {idas_error:.1e}")
    assert error <= 1e-8
    assert error < idas_error


def test_fig05_conserves_energy_and_momentum_over_12_hours():
    sc = scenario("fig05_beta20_alphadot", {"propagation": {
        "duration_s": 43200.0, "integrator": "dop853", "rtol": 1e-13}})
    summary = tether_ocp.simulate(sc).summary()
    print(f"\nfig05 12 h dop853: energy drift {summary['energy_rel_drift']:.1e}, momentum "
          f"{summary['angular_momentum_rel_drift']:.1e}, length {summary['length_error_max_m']:.1e} m")
    assert summary["energy_rel_drift"] < 1e-11
    assert summary["angular_momentum_rel_drift"] < 1e-11
    assert summary["length_error_max_m"] < 1e-7


def test_slack_time_agrees_with_idas():
    sc = tether_ocp.load_scenario(SCENARIO_DIR / "slack_retrograde_alphadot.toml")
    t_idas = tether_ocp.simulate(sc).slack_t_s
    t_fast = tether_ocp.simulate(sc.updated({"propagation": {"integrator": "dop853"}})).slack_t_s
    print(f"\nslack at {t_idas:.7f} s (idas), {t_fast:.7f} s (dop853)")
    assert abs(t_fast - t_idas) < 1e-5


def test_stepper_outputs_match_a_grid_run():
    """Stepper (t0, h, K outputs) and the grid integrator give the same states."""
    sc = scenario("fig04_alpha20", {"propagation": {"integrator": "dop853",
                                                     "duration_s": 600.0}})
    model, p, x0 = tether_ocp.prepare(sc)
    settings = IntegratorSettings("dop853", 1e-12)
    scaling = Scaling.at_initial_state(model, x0, p)
    stepper = Stepper(model, settings, scaling, outputs=6)
    stretch = stepper.outputs(x0, p, 0.0, 600.0)
    grid = tether_ocp.simulate(sc.updated({"propagation": {"rtol": 1e-12, "output_step_s": 100.0}}))
    r1 = np.asarray(model.to_satellites(0.0, stretch.T, p))[0:3].T
    assert np.max(np.abs(r1 - grid.r1_m[1:])) < 1e-6


def test_a_step_that_is_not_a_double_is_still_a_uniform_grid():
    """k * 0.1 s is not k times the double nearest 0.1 s: 40 000 s of 0.1 s outputs differ
    from a uniform grid by 7e-11 of the step, rounding, not an irregular grid."""
    sc = scenario("fig03_baseline_400km", {"propagation": {
        "integrator": "dop853", "duration_s": 4000.0, "output_step_s": 0.1}})
    trajectory = tether_ocp.simulate(sc)
    assert len(trajectory.t_s) == 40001 and trajectory.t_s[-1] == pytest.approx(4000.0)
    assert np.ptp(trajectory.tension_N) < 1e-9 * trajectory.tension_N[0]  # at equilibrium


def test_no_derivatives_through_dop853():
    sc = scenario("fig03_baseline_400km")
    model, p, x0 = tether_ocp.prepare(sc)
    stepper = Stepper(model, IntegratorSettings("dop853"), Scaling.at_initial_state(model, x0, p))
    with pytest.raises(ValueError, match="use integrator 'idas' or 'cvodes'"):
        stepper.symbolic(ca.MX.sym("x", 12), ca.MX(p), 0.0, 10.0)


def test_attempt_budget_is_a_clear_error():
    sc = scenario("fig03_baseline_400km")
    model, p, x0 = tether_ocp.prepare(sc)
    settings = IntegratorSettings("dop853", 1e-13, max_num_steps=1)  # 100 attempts in all
    stepper = Stepper(model, settings, Scaling.at_initial_state(model, x0, p))
    with pytest.raises(IntegrationError, match="dop853: more than 100 step attempts"):
        stepper(x0, p, 0.0, 86400.0)


def test_rejected_last_step_shrinks():
    """A step cut short to land on the end and rejected must shrink. y' = 0 until 2.5 s
    lets the steps grow 10x each; the one clipped to t = 3 s then meets y' = sin(40 t)
    and is far too long. Exact: y(3) = (cos 100 - cos 120) / 40."""
    t, y, p = ca.SX.sym("t"), ca.SX.sym("y", 1), ca.SX.sym("p", 1)
    rhs = ca.Function("rhs", [t, y, p], [ca.if_else(t < 2.5, 0, ca.sin(p[0] * t))])
    integrator = dop853(dop853_event(rhs), rhs, 10**5)
    end = integrator(np.array([0.0]), np.array([40.0]), 1e-12, 0.0, 3.0, 1, 3.0)[-1, 0]
    stats = integrator.stats()
    print(f"\nclipped and rejected: {stats}, error {end - (np.cos(100) - np.cos(120)) / 40:.1e}")
    assert stats["n_rejected"] >= 1
    assert abs(end - (np.cos(100.0) - np.cos(120.0)) / 40) <= 1e-9


def _ramp_oscillator_errors(with_kinks: bool, rtol: float = 1e-12) -> np.ndarray:
    """y'' + y = max(t - t_k, 0), y(0) = 1, y'(0) = 0 over 10 s for 23 kink times t_k in
    [1.1, 3.3]: the errors at 10 s against y = cos t + s - sin s, s = t - t_k."""
    t, y, p = ca.SX.sym("t"), ca.SX.sym("y", 2), ca.SX.sym("p", 1)
    rhs = ca.Function("rhs", [t, y, p], [ca.vertcat(y[1], -y[0] + ca.fmax(t - p[0], 0))])
    kinks = ca.Function("kinks", [t, y, p], [t - p[0]]) if with_kinks else None
    integrator = dop853(dop853_event(rhs, None, kinks), rhs, 10**6)
    errors = []
    for kink in np.linspace(1.1, 3.3, 23):
        end = integrator(np.array([1.0, 0.0]), np.array([kink]), rtol, 0.0, 10.0, 1, 10.0)[-1]
        s = 10.0 - kink
        exact = np.array([np.cos(10.0) + s - np.sin(s), -np.sin(10.0) + 1 - np.cos(s)])
        errors.append(np.max(np.abs(end - exact)))
    return np.array(errors)


def test_a_kink_is_stepped_onto():
    """A kink in the acceleration (its slope jumps at t_k) is invisible to the 8th-order
    error estimate: a step across it is accepted with an error that the step size control
    never sees. Told where the kink is, dop853 ends a step just past it, and the error is
    that of a smooth run (the same oscillator without a kink before 10 s: 1.4e-12 at rtol
    1e-12). Measured over the 23 kink times: 2.2e-12-2.4e-12 told, up to 2.9e-10 not."""
    told, untold = _ramp_oscillator_errors(True), _ramp_oscillator_errors(False)
    print(f"\nkink at 23 times: told max {told.max():.1e}, not told max {untold.max():.1e}")
    assert told.max() <= 5e-12


def test_a_narrow_feature_is_not_leapt():
    """A feature narrower than a step (here a Gaussian bump of width w = 0.01 s in a
    decoupled y3' on an oscillator stepping ~0.5-3 s) can fall between the stages of a step,
    which then neither integrates nor sees it. With its transition argument (t - t_c) / w
    the steps near it are limited (transition_step_limit) and the bump's integral
    w sqrt(pi) comes out right. Over 21 bump times in [5, 15] s at rtol 1e-12: max error
    1.6e-11 limited, 5.6e-10 not."""
    t, y, p = ca.SX.sym("t"), ca.SX.sym("y", 3), ca.SX.sym("p", 2)
    x = (t - p[0]) / p[1]
    rhs = ca.Function("rhs", [t, y, p], [ca.vertcat(y[1], -y[0], ca.exp(-x**2))])
    limit = ca.Function("limit", [t, y, p], [transition_step_limit(x, 1 / p[1])])
    errors = {}
    for name, guard in (("limited", limit), ("not limited", None)):
        integrator = dop853(dop853_event(rhs, guard), rhs, 10**6)
        errors[name] = max(
            abs(integrator(np.array([1.0, 0.0, 0.0]), np.array([centre, 0.01]), 1e-12, 0.0,
                           20.0, 1, 20.0)[-1, 2] - 0.01 * np.sqrt(np.pi))
            for centre in np.linspace(5.0, 15.0, 21))
    print(f"\nbump at 21 times: max error {errors}")
    assert errors["limited"] <= 5e-11
