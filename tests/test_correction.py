"""State correction (paper eqs 20-32): optimality, invariants, long-run effect, derivatives."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import tether_ocp
from tether_ocp.correction import (CorrectionError, CorrectionInfo, StateCorrection,
                                   propagate_corrected)
from tether_ocp.dynamics.base import Scaling
from tether_ocp.integrators.base import IntegratorSettings
from tether_ocp.integrators.integration import Stepper
from tether_ocp.simulation import _propagate_with_correction, output_grid
from tether_ocp.trajectory import Trajectory

SCENARIOS = Path(__file__).parents[1] / "scenarios"
FIG10 = tether_ocp.load_scenario(SCENARIOS / "fig10_state_correction.toml")


def _setup(scenario=FIG10):
    model, p, x0 = tether_ocp.prepare(scenario)
    return model, p, x0, Scaling.at_initial_state(model, x0, p)


def _perturbed(model, p, x0, length_factor=1 + 1e-6, rate_offset=1e-7):
    y = np.asarray(model.to_relative(0.0, x0, p)).ravel().copy()
    y[6:9] *= length_factor
    y[9:12] += rate_offset
    return np.asarray(model.from_relative(y, p)).ravel()


def _satellite_weights(metric, model, p, x):
    s = np.asarray(model.to_satellites(0.0, x, p)).ravel()
    if metric == "mass":
        return np.repeat([p[0], p[0], p[1], p[1]], 3)
    return np.repeat([1 / np.dot(s[i:i + 3], s[i:i + 3]) for i in (0, 3, 6, 9)], 3)


@pytest.mark.parametrize("metric", ["mass", "paper"])
@pytest.mark.parametrize("layout", ["relative", "satellites"])
def test_correction_satisfies_the_optimality_conditions(metric, layout):
    """Independent check with hand-written gradients (numpy): at s* = s + ds the constraints
    hold and W ds lies in the span of grad f1, grad f2 (the KKT conditions, eqs 26-27)."""
    scenario = FIG10.updated({"propagation": {"layout": layout}})
    model, p, x0, scaling = _setup(scenario)
    x = _perturbed(model, p, x0)
    x_new, info = StateCorrection(model, metric, scaling)(x, 0.0, p)
    ds = np.asarray(model.to_satellites(0.0, info.dx, p)).ravel()
    y_new = np.asarray(model.to_relative(0.0, x_new, p)).ravel()
    d, d_dot = y_new[6:9], y_new[9:12]
    grad_length = np.concatenate([-2 * d, np.zeros(3), 2 * d, np.zeros(3)])
    grad_rate = np.concatenate([-d_dot, -d, d_dot, d])
    w_ds = _satellite_weights(metric, model, p, x) * ds
    jac = np.column_stack([grad_length, grad_rate])
    lam, *_ = np.linalg.lstsq(jac, w_ds, rcond=None)
    assert np.linalg.norm(w_ds - jac @ lam) < 1e-7 * np.linalg.norm(w_ds)
    errors = [abs(float(e)) for e in model.invariant_errors(0.0, x_new, p)]
    assert max(errors) < (1e-14 if layout == "relative" else 1e-8)
    assert np.linalg.norm(d) - 10.0 == pytest.approx(0.0, abs=errors[0] + 1e-15)
    assert info.iterations <= 3


def test_mass_metric_keeps_the_centre_of_mass_and_paper_moves_it():
    """mass: r_cm, v_cm untouched; paper: r_cm moves by (m1 - m2)/(2 m) of the tether change."""
    model, p, x0, scaling = _setup()
    x = _perturbed(model, p, x0)
    shifts = {}
    for metric in ("mass", "paper"):
        _, info = StateCorrection(model, metric, scaling)(x, 0.0, p)
        dy = np.asarray(model.to_relative(0.0, info.dx, p)).ravel()
        shifts[metric] = (np.linalg.norm(dy[0:3]), np.linalg.norm(dy[3:6]),
                          np.linalg.norm(dy[6:9]))
    print("centre-of-mass shift (m, m/s) and tether change (m):", shifts)
    assert shifts["mass"][0] < 1e-9 * shifts["mass"][2] and shifts["mass"][1] < 1e-20
    assert shifts["paper"][0] == pytest.approx(0.25 * shifts["paper"][2], rel=1e-4)


def test_non_convergence_is_a_clear_error():
    model, p, x0, scaling = _setup()
    y = np.asarray(model.to_relative(0.0, x0, p)).ravel().copy()
    y[6:9] *= 1e-9  # the tether collapsed to a point: no nearby state satisfies |d| = L
    x = np.asarray(model.from_relative(y, p)).ravel()
    with pytest.raises(CorrectionError, match=r"did not converge at t = 12\.000 s.*state = \["):
        StateCorrection(model, "mass", scaling)(x, 12.0, p)


@pytest.fixture(scope="module")
def fig10_runs():
    runs = {metric: tether_ocp.simulate(FIG10.updated({"propagation": {"state_correction": metric}}))
            for metric in ("off", "paper", "mass")}
    for metric, run in runs.items():
        s = run.summary()
        print(f"fig10 12 h, {metric:5s}: length error {s['length_error_max_m']:.2e} m (before "
              f"corrections {s['length_error_before_correction_max_m']}), rate error "
              f"{s['constraint_rate_error_max_m_s']:.2e} m/s, energy drift "
              f"{s['energy_rel_drift']:.2e}, Newton max {s['correction_newton_iters_max']}, "
              f"wall {s['wall_s']:.3f} s")
    return runs


@pytest.mark.parametrize("metric", ["paper", "mass"])
def test_fig10_correction_holds_the_length(fig10_runs, metric):
    """Paper Fig. 10: 12 h at the same tolerance; the drift between corrections counts too.

    The paper claims an order of magnitude. Both figures are round-off draws at IDAS's
    3e-13: over 16 starts (alpha_dot moved by k ulps) on both libm paths (glibc with and
    without its FMA code) the uncorrected 12-h drift spans 5.1e-9 to 3.7e-8 m (median
    2.0e-8; the scenario's own start is the lowest), the drift between corrections
    0.86e-10 to 1.27e-10 m: ratios 45 to 412. Asserted: the paper's factor 10."""
    without, corrected = fig10_runs["off"].summary(), fig10_runs[metric].summary()
    worst = max(corrected["length_error_max_m"], corrected["length_error_before_correction_max_m"])
    assert worst < 1e-9
    assert without["length_error_max_m"] >= 10 * worst
    worst_rate = max(corrected["constraint_rate_error_max_m_s"],
                     corrected["rate_error_before_correction_max_m_s"])
    assert worst_rate < 1e-11
    assert corrected["correction_newton_iters_max"] <= 3


def test_fig10_centre_of_mass_shift_per_correction(fig10_runs):
    mass = fig10_runs["mass"].corrections["cm_shift_m"]
    paper = fig10_runs["paper"].corrections["cm_shift_m"]
    print(f"largest centre-of-mass shift per correction: mass {mass.max():.2e} m, "
          f"paper {paper.max():.2e} m")
    assert mass.max() < 1e-9
    assert paper.max() > 1e6 * mass.max()


@pytest.mark.parametrize("metric", ["paper", "mass"])
def test_fig10_correction_does_not_worsen_the_energy(fig10_runs, metric):
    """The corrections' own energy changes are round-off; the energy drift equals that of the
    same stretch-by-stretch integration without corrections (restarts cost accuracy, the
    projection does not)."""
    corrected = fig10_runs[metric]
    energy0 = abs(corrected.energy_J[0])
    own = np.sum(np.abs(corrected.corrections["energy_change_J"])) / energy0
    model, p, x0, scaling = _setup()
    grid = output_grid(FIG10.propagation.duration_s, FIG10.propagation.output_step_s)

    def identity(x, t, p):
        return x, CorrectionInfo(0, 0.0, np.zeros(12))

    one_output = {1: Stepper(model, IntegratorSettings(rtol=FIG10.propagation.rtol), scaling)}
    states, _, _ = _propagate_with_correction(model, one_output, identity, x0, p, grid, 1)
    restarts_only = Trajectory.from_states(
        model, p, grid, states, scenario=FIG10,
        advance=Stepper(model, IntegratorSettings(rtol=FIG10.propagation.rtol), scaling),
        slack_t_s=None, stopped_at_slack=False,
        steps=0, wall_s=0.0, build_s=0.0).summary()["energy_rel_drift"]
    drift = corrected.summary()["energy_rel_drift"]
    print(f"{metric}: energy drift {drift:.3e}, same restarts without correction "
          f"{restarts_only:.3e}, summed energy change by the corrections {own:.1e}")
    assert own < 1e-3 * restarts_only
    assert drift <= 1.1 * restarts_only
    assert drift < 1e-9


def test_derivative_through_the_corrected_propagation():
    """d(final tether vector)/d(initial alpha) by CasADi AD vs central finite differences."""
    scenario = FIG10.updated({"propagation": {"duration_s": 120.0, "output_step_s": 20.0}})
    model, p, x0, scaling = _setup(scenario)
    stepper = Stepper(model, IntegratorSettings(rtol=scenario.propagation.rtol), scaling)
    correction = StateCorrection(model, "paper", scaling)
    lib = scenario.libration
    alpha = ca.MX.sym("alpha")
    x = tether_ocp.initial_state(scenario, model, p,
                                 (alpha, lib.beta_rad, lib.alpha_dot_rad_s, lib.beta_dot_rad_s))
    x = propagate_corrected(stepper.symbolic, correction.symbolic, x, p,
                            output_grid(120.0, 20.0))[-1]
    d_final = ca.Function("d_final", [alpha], [model.to_relative(0.0, x, p)[6:9]])
    d_alpha = ca.Function("dd_dalpha", [alpha], [ca.jacobian(d_final(alpha), alpha)])
    a0, h = 0.2, 1e-4
    ad = np.asarray(d_alpha(a0)).ravel()
    fd = (np.asarray(d_final(a0 + h)).ravel() - np.asarray(d_final(a0 - h)).ravel()) / (2 * h)
    print("AD", ad, "FD", fd)
    assert np.linalg.norm(ad - fd) <= 1e-5 * np.linalg.norm(fd)
