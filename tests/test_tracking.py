"""TVLQR tracking of an optimal deployment: the sampled model's Jacobians, the Riccati
cost-to-go against the flown closed loop, the nominal flight against IDAS, and an
ejection error the open loop cannot absorb."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.deployment.tracking import design_law, fly
from tether_ocp.scenario import TrackingWeights
from tether_ocp.deployment.transcription import Transcription
from tether_ocp.deployment.verification import propagate_profile

SCENARIOS = Path(__file__).parents[1] / "scenarios"
CONTROL_STEP_S = 2.0


@pytest.fixture(scope="module")
def coarse():
    """deploy_10m's optimum on 20 intervals (not refined) and its TVLQR law."""
    result = tether_ocp.optimize_deployment(
        tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml"), Transcription(intervals=20),
        verify_optimum=False)
    assert result.status == "solved"
    law = design_law(result.problem, result.profile, result.solution.t_f_s, CONTROL_STEP_S)
    return result, law


def test_the_step_jacobians_are_the_finite_differences_of_the_step(coarse):
    _, law = coarse
    step = law.step
    for k in (0, len(law.gains) // 2, len(law.gains) - 1):
        z, t = law.reference[k], law.times_s[k]
        h_step = law.times_s[k + 1] - t
        _, phi, gamma = step.jacobians(z, 0.0, t, h_step)
        for j in (2, 7, 12, 13, 14):  # a position, d, L, L', L''
            h = 1e-6
            plus = step.map(z + h * np.eye(15)[j], 0.0, t, h_step).full().ravel()
            minus = step.map(z - h * np.eye(15)[j], 0.0, t, h_step).full().ravel()
            np.testing.assert_allclose(phi.full()[:, j], (plus - minus) / (2 * h),
                                       atol=2e-5)
        h = 1e-6  # m/s^3, against the 2e-4 limit
        difference = (step.map(z, h, t, h_step) - step.map(z, -h, t, h_step)).full().ravel()
        np.testing.assert_allclose(gamma.full().ravel(), difference / (2 * h),
                                   rtol=1e-5, atol=1e-6 * np.abs(gamma.full()).max())


def test_the_flown_cost_is_the_riccati_cost_to_go(coarse):
    """For a small start error dz0, the unsaturated closed loop's cost is dz0' P_0 dz0 to
    first order in dz0: its relative error shrinks in proportion to the error's size."""
    result, law = coarse
    direction = np.zeros(15)
    direction[9:12] = np.cross(law.reference[0][6:9], [0.0, 0.0, 1.0])  # an alpha' error
    direction /= np.linalg.norm(direction)
    errors = []
    for size in (1e-4, 2e-4):
        dz = size * direction
        flown = fly(law, law.step, (law.reference[0] + dz) * law.step.scale, result.problem,
                    saturate=False)
        predicted = float(dz @ law.cost_to_go[0] @ dz)
        errors.append(flown.cost / predicted - 1)
    assert abs(errors[0]) < 1e-3
    assert errors[1] == pytest.approx(2 * errors[0], rel=0.1)


def test_without_errors_the_closed_loop_flies_the_optimum(coarse):
    """No error, no correction: the sampled loop's CVODES steps against IDAS flying the
    same knots."""
    result, law = coarse
    flown = fly(law, law.step, law.reference[0] * law.step.scale, result.problem)
    jerk_limit = result.problem.settings.max_jerk_m_s3  # the start's scaling round-off
    assert np.abs(flown.correction).max() <= 1e-12 * jerk_limit
    idas = propagate_profile(result.problem, result.profile, result.solution.t_f_s,
                             CONTROL_STEP_S).trajectory
    common = np.searchsorted(flown.times_s, idas.t_s).clip(max=flown.times_s.size - 1)
    close = np.isclose(flown.times_s[common], idas.t_s, rtol=0, atol=1e-9)
    assert close.sum() > 0.9 * idas.t_s.size and idas.t_s[close][-1] > flown.times_s[-1] - 2.0
    np.testing.assert_allclose(np.degrees(flown.tracked[common[close], 0]),
                               idas.alpha_deg[close], rtol=0, atol=1e-3)
    peak = np.abs(idas.tension_N).max()
    assert np.abs(flown.tension_N[common[close]] - idas.tension_N[close]).max() <= 1e-6 * peak


def test_bad_weights_are_refused():
    with pytest.raises(ValueError, match="r = 0: must be a finite number > 0"):
        TrackingWeights(r=0)
    with pytest.raises(ValueError, match="q_alpha = -1: must be a finite number >= 0"):
        TrackingWeights(q_alpha=-1)


@pytest.mark.slow
@pytest.mark.parametrize("factor", [1.02, 0.98])
def test_the_closed_loop_absorbs_an_ejection_error_the_open_loop_cannot(factor):
    """deploy_10m ejected 2 % fast or slow: flown open loop the optimum ends 11 deg off
    the vertical; tracked, within 0.03 deg of the optimum's own final alpha (which rides
    the 2 deg bound), its rate within the bound and the tether taut throughout."""
    result = tether_ocp.optimize_deployment(
        tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml"))
    problem, s = result.problem, result.problem.settings
    law = design_law(problem, result.profile, result.solution.t_f_s, 1.0)
    rate = s.initial_rate_m_s * factor
    start = np.concatenate([problem.dynamics.initial_state(s.initial_length_m, rate),
                            [s.initial_length_m, rate, law.reference[0][14] * law.step.scale[14]]])
    open_loop = fly(law, law.step, start, problem, feedback=False)
    closed = fly(law, law.step, start, problem)
    nominal = fly(law, law.step, law.reference[0] * law.step.scale, problem)
    print(np.degrees([open_loop.tracked[-1, 0], closed.tracked[-1, 0], nominal.tracked[-1, 0]]),
          closed.tension_N.min())
    assert abs(math.degrees(open_loop.tracked[-1, 0] - nominal.tracked[-1, 0])) > 9.0
    assert abs(math.degrees(closed.tracked[-1, 0] - nominal.tracked[-1, 0])) <= 0.03
    assert abs(closed.tracked[-1, 2]) <= s.final_rate_max_rad_s
    assert closed.tension_N.min() > 0.95 * s.tension_margin_N


def test_unconstrained_the_predictive_law_is_the_tvlqr_law(coarse):
    """Bellman's principle on the same discrete model: over a horizon closed by the Riccati
    cost-to-go, with no limit binding (the margin relaxed, instants where the reference's
    jerk, rate and acceleration stay below half their limits over the horizon), the first
    re-optimised correction of a small alpha' error (1e-3 of the state scale) is the TVLQR
    law's, to 1 % of the largest of them (IPOPT's tolerance and the nonlinear tracked
    quantities make the rest)."""
    from tether_ocp.deployment.predictive import PredictiveLaw
    from tether_ocp.deployment.problem import DeploymentProblem

    result, law = coarse
    s = result.problem.settings
    relaxed = DeploymentProblem.from_scenario(result.problem.scenario.updated(
        {"deployment": {"tension_margin_N": 1e-9}}))
    predictive = PredictiveLaw(law, relaxed, TrackingWeights(), 10 * CONTROL_STEP_S,
                               CONTROL_STEP_S)
    reference, steps = law.reference, predictive.steps
    jerk = law.reference_jerk
    direction = np.zeros(15)
    direction[9:12] = np.cross(reference[0][6:9], [0.0, 0.0, 1.0])
    direction /= np.linalg.norm(direction)
    instants = [k for k in range(0, law.gains.shape[0] - steps, 60)
                if np.all(np.abs(jerk[k:k + steps]) < 0.5 * s.max_jerk_m_s3)
                and np.all(np.abs(reference[k:k + steps + 1, 13:15]) < 0.5)]
    assert len(instants) >= 8
    pairs = []
    for k in instants:
        seen = reference[k] + 1e-3 * direction
        tension = law.step.tracked(law.times_s[k], seen)[1]
        pairs.append([predictive.correction(k, seen, tension, s.max_jerk_m_s3),
                      law.correction(k, seen, tension, s.max_jerk_m_s3)])
    pairs = np.array(pairs)
    assert predictive.record.fallbacks == 0 and len(predictive.record.times_s) == len(instants)
    np.testing.assert_allclose(pairs[:, 0], pairs[:, 1], rtol=0,
                               atol=1e-2 * np.abs(pairs[:, 1]).max())


def test_an_elastic_truth_flies_as_the_elastic_propagation(coarse, tmp_path, compiling,
                                                           monkeypatch):
    """The truth map on an elastic line (0.5 mm Dyneema, EA = 2e4 N, zeta = 0.05: its
    mode's period 0.061 s at 0.5 m, 10 RK4 substeps each) flown open loop against
    tether_ocp.simulate of the same line and knots (its own integrator at rtol 1e-12) over
    the first 300 s, the line's shortest: the tension at the instants to 1e-6 of its peak,
    alpha to 1e-8 deg. The line rings
    where the jerk jumps, so the rigid line's tension is 5e-4 of the peak away. The flight
    is compiled (as a sweep flies it), the propagation interpreted."""
    from tether_ocp.deployment.dynamics import DeploymentDynamics
    from tether_ocp.deployment.tracking import SpoolStep

    result, law = coarse
    problem, s = result.problem, result.problem.settings
    line = {"model": "elastic", "stiffness_N": 2e4, "damping_ratio": 0.05}
    truth_scenario = problem.scenario.updated({"tether": line})
    dynamics = DeploymentDynamics(truth_scenario, "scenario")
    truth = SpoolStep(dynamics, problem, result.profile, CONTROL_STEP_S)
    assert truth.substeps == 329  # 2 s over a tenth of the 0.0608 s period
    flown = fly(law, truth, law.start(dynamics, s.initial_length_m, s.initial_rate_m_s),
                problem, feedback=False)
    rigid = fly(law, law.step, law.reference[0] * law.step.scale, problem, feedback=False)
    monkeypatch.setenv("TETHER_OCP_COMPILE", "0")
    result.profile.to_csv(tmp_path / "knots.csv")
    raw = {table: values for table, values in truth_scenario.raw.items()
           if table not in ("deployment", "control", "uncertainty")}
    raw["tether"] = {**line, "profile": str(tmp_path / "knots.csv")}
    raw["propagation"] = {"duration_s": 300.0, "output_step_s": CONTROL_STEP_S, "rtol": 1e-12}
    propagated = tether_ocp.simulate(tether_ocp.scenario_from_dict(raw, "<elastic>"))
    common = np.searchsorted(flown.times_s, propagated.t_s).clip(max=flown.times_s.size - 1)
    close = np.isclose(flown.times_s[common], propagated.t_s, rtol=0, atol=1e-9)
    assert close.sum() > 0.9 * propagated.t_s.size
    peak = propagated.tension_N.max()
    assert np.abs(flown.tension_N[common[close]] - propagated.tension_N[close]).max() <= 1e-6 * peak
    np.testing.assert_allclose(np.degrees(flown.tracked[common[close], 0]),
                               propagated.alpha_deg[close], rtol=0, atol=1e-8)
    early = flown.times_s <= 300.0
    assert np.abs(rigid.tension_N - flown.tension_N)[early].max() > 1e-4 * peak
