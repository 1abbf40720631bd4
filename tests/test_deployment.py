"""The optimal deployment: the [deployment] table, IPOPT on the collocation NLP from the
built-in start, the re-simulation that verifies it, the baselines, infeasible settings
and the deploy verb."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.cli import EXIT_ERROR, EXIT_OK, EXIT_VIOLATED, main
from tether_ocp.deployment.baselines import constant_deceleration, evaluate_baselines
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.deployment.solve import SolverOptions
from tether_ocp.deployment.transcription import Transcription
from tether_ocp.deployment.verification import TRAJECTORY_COLUMNS

SCENARIOS = Path(__file__).parents[1] / "scenarios"
EXAMPLE = {  # the issue's [deployment] section, exactly
    "initial_length_m": 0.5, "ejection_speed_m_s": 0.05, "final_length_m": 10.0,
    "max_rate_m_s": 0.05, "max_accel_m_s2": 1e-3, "max_jerk_m_s3": 2e-4,
    "tension_margin_N": 2e-5, "final_alpha_max_deg": 2.0, "final_beta_max_deg": 2.0,
    "final_rate_max_rad_s": 1e-4, "objective": "min-time", "intervals": 80,
}
SUMMARY_KEYS = {"t_f_s", "tension_min_N", "final_alpha_deg", "final_beta_deg",
                "final_alpha_dot_rad_s", "final_beta_dot_rad_s", "ipopt_status", "iterations",
                "solve_s", "verified_tension_min_N", "verified"}


@pytest.fixture(scope="module")
def deploy_10m():
    return tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml")


@pytest.fixture(scope="module")
def optimum(deploy_10m):
    return tether_ocp.optimize_deployment(deploy_10m)


# --------------------------------------------------------------------------- the scenarios


@pytest.mark.parametrize("name", ["deploy_10m", "deploy_10m_perturbed"])
def test_shipped_deployment_scenarios_have_the_example_values(name):
    scenario = tether_ocp.load_scenario(SCENARIOS / f"{name}.toml")
    assert scenario.raw["deployment"] == EXAMPLE
    assert (scenario.satellites.m1_kg, scenario.satellites.m2_kg) == (15.0, 5.0)
    assert scenario.orbit.semi_major_axis_m == pytest.approx(6378136.3 + 400e3, rel=1e-15)
    assert scenario.orbit.eccentricity == 0 and scenario.orbit.epoch.isoformat() == "2004-08-16T00:00:00"
    assert math.degrees(scenario.orbit.inclination_rad) == pytest.approx(51.0)
    assert scenario.forces.perturbed == (name == "deploy_10m_perturbed")
    if scenario.forces.perturbed:
        forces = scenario.forces
        assert (forces.gravity, forces.third_body, forces.srp, forces.drag) == (
            "GGM01C", ("sun", "moon"), True, "harris-priester")
    # min-time needs no duration: the horizon defaults to 3 orbits
    assert "duration_s" not in scenario.raw["propagation"]
    assert scenario.propagation.duration_s == pytest.approx(3 * 5553.6, rel=1e-4)


def _deployment_error(deploy_10m, changes) -> str:
    with pytest.raises(tether_ocp.ScenarioError) as info:
        deploy_10m.updated(changes)
    assert "\n" not in str(info.value)
    return str(info.value)


@pytest.mark.parametrize("changes, message", [
    ({"deployment": {"ejection_speed_m_s": 0.06}},
     "[deployment] ejection_speed_m_s = 0.06: exceeds [deployment] max_rate_m_s = 0.05"),
    ({"deployment": {"initial_length_m": 12.0}},
     "[deployment] initial_length_m = 12.0: must be below the final length (10 m)"),
    ({"deployment": {"final_length_m": 12.0}},
     "[deployment] final_length_m = 12.0: must equal [tether] length_m (10 m)"),
    ({"deployment": {"objective": "min-effort"}},
     "missing key [propagation] duration_s or [propagation] duration_orbits: give exactly one "
     "(a min-effort [deployment] fixes t_f at the duration)"),
    ({"deployment": {"objective": "fastest"}}, 'must be one of "min-time", "min-effort"'),
    ({"deployment": {"intervals": 2}}, "[deployment] intervals = 2: must be >= 4"),
    ({"deployment": {"tension_margin_N": 0.0}}, "[deployment] tension_margin_N = 0.0: must be > 0"),
    ({"deployment": {"final_alpha_max_deg": 95.0}}, "must be in (0, 90]"),
    ({"deployment": {"spool": 1.0}}, "unknown key [deployment] spool"),
])
def test_bad_deployment_tables_are_one_line_errors(deploy_10m, changes, message):
    assert message in _deployment_error(deploy_10m, changes)


def test_a_deployment_needs_every_required_key(tmp_path):
    text = (SCENARIOS / "deploy_10m.toml").read_text().replace("max_jerk_m_s3 = 2e-4\n", "")
    (tmp_path / "d.toml").write_text(text)
    with pytest.raises(tether_ocp.ScenarioError, match=r"missing required key \[deployment\] "
                                                         r"max_jerk_m_s3"):
        tether_ocp.load_scenario(tmp_path / "d.toml")


def test_final_length_defaults_to_the_tether_and_vice_versa(tmp_path):
    text = (SCENARIOS / "deploy_10m.toml").read_text()
    for old in ("final_length_m = 10.0          # default: [tether] length_m (must agree if "
                "both given)\n", "length_m = 10.0\n\n[orbit]"):
        (tmp_path / "d.toml").write_text(text.replace(old, "" if "final" in old else "\n[orbit]"))
        scenario = tether_ocp.load_scenario(tmp_path / "d.toml")
        assert scenario.deployment.final_length_m == scenario.tether.length_m == 10.0


# --------------------------------------------------------------------------- the optimum


def test_deploy_10m_solves_from_the_built_in_start(optimum):
    summary = optimum.summary()
    print(f"t_f {summary['t_f_s']:.2f} s, {summary['iterations']} IPOPT iterations, "
          f"{summary['solve_s']:.1f} s (not a benchmark: benchmarks/deployment.py)")
    assert [a.ipopt_status for a in optimum.attempts] == ["Solve_Succeeded"]
    assert SUMMARY_KEYS <= set(summary)
    assert summary["ipopt_status"] == "Solve_Succeeded"
    # no deployment is faster than the rate limit allows, and the tether must swing back
    assert 190.0 < summary["t_f_s"] < 0.5 * 5553.6


def test_the_resimulated_optimum_meets_every_bound(optimum):
    """The knots propagated again with IDAS: the continuous minimum tension, the final
    libration and rates, the spool limits, and the tension against the optimiser's."""
    s, summary = optimum.problem.settings, optimum.summary()
    print(json.dumps({k: summary[k] for k in summary if k.startswith(("verified", "tension",
                                                                        "final", "length",
                                                                        "rate", "accel",
                                                                        "jerk"))}))
    assert optimum.status == "verified" and summary["verified"] and not summary["violations"]
    assert summary["verified_tension_min_N"] >= s.tension_margin_N * (1 - 1e-3)
    trajectory = optimum.verification.run.trajectory
    assert summary["verified_tension_min_N"] <= trajectory.tension_N.min()
    assert abs(summary["verified_final_alpha_deg"]) <= 2.0 * (1 + 1e-9)
    assert abs(summary["verified_final_beta_deg"]) <= 2.0
    assert abs(summary["verified_final_alpha_dot_rad_s"]) <= 1e-4
    assert abs(summary["verified_final_beta_dot_rad_s"]) <= 1e-4
    assert summary["tension_difference_rel"] < 1e-3
    assert summary["length_max_m"] <= s.final_length_m * (1 + 1e-3)
    assert summary["rate_max_m_s"] <= s.max_rate_m_s * (1 + 1e-3)
    assert summary["accel_max_m_s2"] <= s.max_accel_m_s2 * (1 + 1e-3)
    assert summary["jerk_max_m_s3"] <= s.max_jerk_m_s3 * (1 + 1e-3)
    # the optimiser's own final state agrees with the re-simulation's
    assert abs(summary["final_alpha_deg"] - summary["verified_final_alpha_deg"]) < 1e-3
    assert trajectory.t_s[-1] == pytest.approx(summary["t_f_s"], rel=1e-12)


def test_the_knots_are_the_optimisers_cubics(optimum):
    """The quintic Hermite pieces through the mesh values reproduce the piecewise-cubic
    L(t) of the constant-jerk intervals, to the accuracy IPOPT meets their continuity
    (1e-9 of each column's scale: L_f, the rate and acceleration limits)."""
    history, s = optimum.optimiser_history, optimum.problem.settings
    difference = np.abs(np.column_stack(optimum.profile.evaluate(history["t_s"]))
                        - history["profile"])
    print(f"knots vs cubics: {difference.max(axis=0)} (m, m/s, m/s^2)")
    assert np.all(difference <= 1e-9 * np.array([s.final_length_m, s.max_rate_m_s,
                                                  s.max_accel_m_s2]))
    low, high = optimum.profile.derivative_range(3)
    np.testing.assert_allclose(sorted([low, high]), [optimum.solution.jerk.min(),
                                                     optimum.solution.jerk.max()], atol=1e-12)


def test_the_full_model_follows_the_planar_reduced_form(optimum):
    """DESIGN.md's planar form (circular orbit, beta = 0): T / m_red = L (n + alpha')^2 +
    n^2 L (3 cos^2 alpha - 1) - L'', to the size of the neglected terms (L/r ~ 1e-6); its
    libration equation as the tether's angular momentum balance; and while the tether is
    paid out fast, L^2 (n + alpha') stays near L0^2 n."""
    problem, run = optimum.problem, optimum.verification.run
    m1, m2 = problem.scenario.satellites.m1_kg, problem.scenario.satellites.m2_kg
    n = problem.dynamics.mean_motion_rad_s
    alpha, _, alpha_dot, _ = run.libration.T
    length, _, accel = run.profile.evaluate(run.trajectory.t_s)
    planar = m1 * m2 / (m1 + m2) * (length * (n + alpha_dot)**2
                                    + n**2 * length * (3 * np.cos(alpha)**2 - 1) - accel)
    error = np.max(np.abs(planar - run.trajectory.tension_N)) / run.trajectory.tension_N.max()
    print(f"planar reduced form vs the full model: {error:.2e} of the peak tension")
    assert error < 1e-6  # measured 2.8e-8
    # the planar libration equation as a balance of the tether's angular momentum per unit
    # reduced mass: d/dt [L^2 (n + alpha')] = -3 n^2 L^2 sin(alpha) cos(alpha)
    t = run.trajectory.t_s
    momentum = length**2 * (n + alpha_dot)
    torque = -3 * n**2 * length**2 * np.sin(alpha) * np.cos(alpha)
    gained = np.concatenate([[0.0], np.cumsum(0.5 * (torque[1:] + torque[:-1]) * np.diff(t))])
    balance = np.max(np.abs(momentum - momentum[0] - gained)) / np.max(np.abs(momentum))
    first = t <= 20.0  # 0.5 m to 1.5 m: fast against the orbit, the momentum is kept
    kept = np.max(np.abs(momentum[first] / momentum[0] - 1))
    print(f"momentum balance {balance:.2e}; change over the first 20 s {kept:.2e}")
    assert balance < 1e-4
    assert kept < 1e-2


def test_the_optimum_meets_the_final_bounds_where_constant_deceleration_does_not(optimum):
    """Both baselines over the horizon (3 orbits), the figures printed for the note."""
    baselines = evaluate_baselines(optimum.problem)
    for baseline in baselines:
        print(json.dumps(baseline.summary()))
    decelerated, rupp = baselines
    margin = optimum.problem.settings.tension_margin_N
    profile = constant_deceleration(optimum.problem)
    assert profile.derivative_range(2)[0] >= -optimum.problem.settings.max_accel_m_s2
    assert decelerated.tension_min_N > margin  # braking keeps it taut ...
    assert decelerated.bounds_met_t_s is None  # ... but it never settles
    assert decelerated.summary()["alpha_max_deg"] > 20.0
    assert rupp.tension_min_N > margin and rupp.run is not None
    assert optimum.verification.run.within_final_bounds(optimum.problem)[-1]


def test_baselines_that_cannot_be_flown_say_why(deploy_10m):
    """Without an ejection speed there is nothing to decelerate, and Rupp's law commands a
    negative tension at t = 0 (L far short of L_c, at rest)."""
    problem = DeploymentProblem.from_scenario(deploy_10m.updated(
        {"deployment": {"ejection_speed_m_s": 0.0}, "propagation": {"duration_s": 600.0}}))
    messages = [baseline.message for baseline in evaluate_baselines(problem)]
    assert messages == ["constant deceleration: no ejection speed: nothing to decelerate",
                        "Rupp tension law: the tether is slack from t = 0"]


# --------------------------------------------------------------------------- infeasible


def test_an_unreachable_margin_is_one_sentence(deploy_10m):
    result = tether_ocp.optimize_deployment(deploy_10m.updated(
        {"deployment": {"tension_margin_N": 1e-2}}))
    assert result.status == "infeasible" and not result.solved and result.profile is None
    assert result.message == (
        "IPOPT not run: the tension margin 0.01 N cannot be met at t = 0: the hardest braking "
        "the spool allows (L'' = -0.001 m/s^2) gives 0.00376 N")
    assert result.summary()["verified"] is False


def test_ipopt_reports_a_horizon_too_short_for_the_spool(deploy_10m):
    """min-effort over 150 s: no profile within the rate limit covers 9.5 m in 150 s."""
    result = tether_ocp.optimize_deployment(deploy_10m.updated(
        {"deployment": {"objective": "min-effort", "intervals": 8},
         "propagation": {"duration_s": 150.0}}))
    print(result.message)
    assert result.status == "infeasible"
    assert [a.ipopt_status for a in result.attempts] == ["Infeasible_Problem_Detected"] * 2
    assert result.message.startswith("IPOPT Infeasible_Problem_Detected from 2 starts: the "
                                     "spool limits could not take the tether from 0.5 m at "
                                     "0.05 m/s to rest at 10 m within t_f = 150.0 s")
    assert "\n" not in result.message


def test_solver_options_are_checked(deploy_10m):
    """Declared options are typed and checked; IPOPT's own, passed through, are checked by
    IPOPT: an unknown name is an error, never silently dropped."""
    with pytest.raises(ValueError, match="set them as SolverOptions fields"):
        SolverOptions(ipopt={"max_iter": 5})
    with pytest.raises(ValueError, match="No such IPOPT option: bogus_option"):
        tether_ocp.optimize_deployment(deploy_10m, Transcription(intervals=4),
                                       SolverOptions(ipopt={"bogus_option": 1}))


def test_a_scenario_without_deployment_is_refused():
    with pytest.raises(tether_ocp.ScenarioError, match=r"no \[deployment\] table"):
        DeploymentProblem.from_scenario(
            tether_ocp.load_scenario(SCENARIOS / "fig03_baseline_400km.toml"))


# --------------------------------------------------------------------------- the verb


def test_deploy_verb_writes_the_exact_columns_and_a_replayable_profile(tmp_path, capsys):
    """A coarse mesh (20 intervals) through the CLI: the table, the knots, the summary, and
    the knots run again through `tether-ocp run` give the same final libration."""
    path = SCENARIOS / "deploy_10m.toml"
    out, knots = tmp_path / "traj.csv", tmp_path / "profile.csv"
    status = main(["deploy", str(path), "--out", str(out), "--profile", str(knots),
                   "--summary", "--set", "deployment.intervals=20"])
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert SUMMARY_KEYS <= set(summary)
    assert status == (EXIT_OK if summary["verified"] else EXIT_VIOLATED)
    with open(out, newline="") as handle:
        assert next(csv.reader(handle)) == list(TRAJECTORY_COLUMNS)
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table[-1, 0] == pytest.approx(summary["t_f_s"], rel=1e-12)
    assert table[-1, TRAJECTORY_COLUMNS.index("alpha_deg")] == pytest.approx(
        summary["verified_final_alpha_deg"], rel=1e-12)
    profile = tether_ocp.read_profile(knots)
    assert profile.end_s == pytest.approx(summary["t_f_s"], rel=1e-15)
    replay = main(["run", str(path), "--summary", "--set", f'tether.profile="{knots}"',
                   "--set", f"propagation.duration_s={summary['t_f_s']!r}",
                   "--set", f"propagation.output_step_s={summary['t_f_s'] / 160!r}"])
    replayed = json.loads(capsys.readouterr().out)
    assert replay == EXIT_OK
    assert replayed["tension_min_N"] == pytest.approx(summary["verified_tension_min_N"],
                                                      rel=1e-6)


def test_deploy_verb_exits_4_when_the_resimulation_breaks_a_bound(capsys):
    """Eight intervals (~900 s each) cannot resolve the libration: the optimiser believes
    it ends within 2 deg, the re-simulation finds ~11 deg, and says so."""
    status = main(["deploy", str(SCENARIOS / "deploy_10m.toml"), "--summary",
                   "--set", "deployment.intervals=8"])
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert status == EXIT_VIOLATED and summary["status"] == "violated"
    assert summary["ipopt_status"] == "Solve_Succeeded" and not summary["verified"]
    assert any(v.startswith("final alpha is") for v in summary["violations"])
    assert abs(summary["final_alpha_deg"]) <= 2.0 < abs(summary["verified_final_alpha_deg"])
    assert "the re-simulation breaks a bound" in captured.err


def test_deploy_verb_infeasible_is_one_line_and_exit_1(capsys):
    status = main(["deploy", str(SCENARIOS / "deploy_10m.toml"),
                   "--set", "deployment.tension_margin_N=1e-2"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == EXIT_ERROR
    assert lines[-1].startswith("tether-ocp: error: IPOPT not run: the tension margin")


# --------------------------------------------------------------------------- studies


@pytest.mark.slow
def test_mesh_refinement_moves_t_f_by_less_than_one_percent(deploy_10m):
    """intervals 80, 160, 320: t_f converges (each change smaller than the last) and moves
    by less than 1 % in all."""
    t_f = []
    for intervals in (80, 160, 320):
        result = tether_ocp.optimize_deployment(
            deploy_10m, Transcription(intervals=intervals))
        assert result.status == "verified"
        t_f.append(result.solution.t_f_s)
        print(f"intervals {intervals}: t_f = {t_f[-1]:.3f} s, minimum tension "
              f"{result.summary()['verified_tension_min_N']:.6e} N")
    changes = np.abs(np.diff(t_f))
    assert changes[1] < changes[0]
    assert abs(t_f[-1] - t_f[0]) < 0.01 * t_f[0]


@pytest.mark.slow
def test_perturbed_deployment_is_verified_with_every_force():
    result = tether_ocp.optimize_deployment(
        tether_ocp.load_scenario(SCENARIOS / "deploy_10m_perturbed.toml"))
    print(result.message)
    assert result.status == "verified"
