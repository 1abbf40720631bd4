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
    "final_rate_max_rad_s": 1e-4, "objective": "min-time", "intervals": 40,
    "final_rate_m_s": 0.0, "max_intervals": 1000,  # the defaults, filled in
}
CONVERGED_T_F_S = 1447.4
"""deploy_10m's min-time t_f, converged over 80 to 640 intervals by an independent
optimiser."""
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
    ({"deployment": {"max_tension_N": -1e-3}}, "[deployment] max_tension_N = -0.001: must be > 0"),
    ({"deployment": {"max_tension_N": 1e-5}},
     "[deployment] max_tension_N = 1e-05: must be above tension_margin_N = 2e-05"),
    ({"deployment": {"final_rate_m_s": -0.01}},
     "[deployment] final_rate_m_s = -0.01: must be >= 0 for a deployment"),
    ({"deployment": {"min_length_m": 0.4, "max_length_m": 0.4}},
     "[deployment] min_length_m = 0.4: must be below max_length_m = 0.4"),
    ({"deployment": {"max_length_m": 9.0}},
     "[deployment] max_length_m = 9.0: must be >= the longer of initial_length_m and "
     "final_length_m (10 m)"),
    ({"deployment": {"initial_length_m": 12.0}},
     "[deployment] ejection_speed_m_s = 0.05: names a deployment's L'(0), and this is a "
     "retrieval: give initial_rate_m_s"),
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
    print(f"t_f {summary['t_f_s']:.3f} s after {len(summary['refinements'])} solves "
          f"(not a benchmark: benchmarks/deployment.py)")
    assert all(a.ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
               for a in optimum.attempts)
    assert SUMMARY_KEYS <= set(summary)
    assert summary["initial_intervals"] == 40 and summary["intervals"] > 40
    # no deployment is faster than the rate limit allows, and the tether must swing back
    assert 190.0 < summary["t_f_s"] < 0.5 * 5553.6


def test_the_refinement_converges_to_the_optimum(optimum):
    """The refinement's record: each solve's mesh, t_f, miss and IPOPT status; it ends
    once t_f moved by <= 1e-4 between the last two meshes, on a verified optimum within
    2e-3 of the independent converged t_f."""
    refinements = optimum.summary()["refinements"]
    for record in refinements:
        print(json.dumps(record))
    assert len(refinements) == len(optimum.refinements) >= 2
    assert {"intervals", "t_f_s", "worst_violation_rel", "ipopt_status"} <= set(refinements[0])
    sizes = [record["intervals"] for record in refinements]
    assert sizes[0] == 40 and sizes == sorted(sizes) and sizes[-1] <= 1000
    assert refinements[-1]["worst_violation_rel"] == 0.0
    assert abs(refinements[-1]["t_f_s"] / refinements[-2]["t_f_s"] - 1) <= 1e-4
    assert abs(optimum.solution.t_f_s / CONVERGED_T_F_S - 1) <= 2e-3


def test_the_resimulated_optimum_meets_every_bound(optimum):
    """The knots propagated again with IDAS: the continuous minimum tension at or above
    the margin exactly, the final libration and rates and the spool limits within 1e-9,
    and the tension against the optimiser's."""
    s, summary = optimum.problem.settings, optimum.summary()
    print(json.dumps({k: summary[k] for k in summary if k.startswith(("verified", "tension",
                                                                        "final", "length",
                                                                        "rate", "accel",
                                                                        "jerk"))}))
    assert optimum.status == "verified" and summary["verified"] and not summary["violations"]
    assert summary["verified_tension_min_N"] >= s.tension_margin_N
    trajectory = optimum.verification.run.trajectory
    assert summary["verified_tension_min_N"] <= trajectory.tension_N.min()
    slack = 1 + 1e-9
    assert abs(summary["verified_final_alpha_deg"]) <= 2.0 * slack
    assert abs(summary["verified_final_beta_deg"]) <= 2.0 * slack
    assert abs(summary["verified_final_alpha_dot_rad_s"]) <= 1e-4 * slack
    assert abs(summary["verified_final_beta_dot_rad_s"]) <= 1e-4 * slack
    assert summary["tension_difference_rel"] < 1e-6
    assert summary["length_max_m"] <= s.max_length_m * slack
    assert summary["length_min_m"] >= s.min_length_m / slack
    assert summary["rate_max_m_s"] <= s.max_rate_m_s * slack
    assert summary["accel_max_m_s2"] <= s.max_accel_m_s2 * slack
    assert summary["jerk_max_m_s3"] <= s.max_jerk_m_s3 * slack
    # the optimiser's own final state agrees with the re-simulation's
    assert abs(summary["final_alpha_deg"] - summary["verified_final_alpha_deg"]) < 1e-6
    assert trajectory.t_s[-1] == pytest.approx(summary["t_f_s"], rel=1e-12)


def test_the_knots_are_the_optimisers_quintics(optimum):
    """The profile flown (the knots' quintic Hermite pieces) is the optimiser's own, to
    round-off: its pieces are those quintics."""
    history, s = optimum.optimiser_history, optimum.problem.settings
    difference = np.abs(np.column_stack(optimum.profile.evaluate(history["t_s"]))
                        - history["profile"])
    print(f"knots vs the optimiser's quintics: {difference.max(axis=0)} (m, m/s, m/s^2)")
    assert np.all(difference <= 1e-12 * np.array([s.final_length_m, s.max_rate_m_s,
                                                   s.max_accel_m_s2]))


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
    (_, decelerated), (_, rupp) = [(b.name, b) for b in baselines]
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
                                     "0.05 m/s to 10 m at 0 m/s within t_f = 150.0 s")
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


def test_deploy_verb_exits_4_when_the_refinement_is_capped(capsys):
    """Eight intervals (~180 s each) cannot resolve the optimum: its re-simulation breaks
    a bound the optimiser believes it meets; with max_intervals = 8 the refinement may not
    split, and says so."""
    status = main(["deploy", str(SCENARIOS / "deploy_10m.toml"), "--summary",
                   "--set", "deployment.intervals=8", "--set", "deployment.max_intervals=8"])
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert status == EXIT_VIOLATED and summary["status"] == "max_intervals"
    assert summary["ipopt_status"] == "Solve_Succeeded" and not summary["verified"]
    print(summary["violations"])
    assert summary["violations"] and summary["refinements"][-1]["worst_violation_rel"] > 0
    assert "max_intervals = 8" in captured.err and "\n" not in summary["message"]


def test_deploy_verb_infeasible_is_one_line_and_exit_1(capsys):
    status = main(["deploy", str(SCENARIOS / "deploy_10m.toml"),
                   "--set", "deployment.tension_margin_N=1e-2"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == EXIT_ERROR
    assert lines[-1].startswith("tether-ocp: error: IPOPT not run: the tension margin")


# --------------------------------------------------------------------------- studies


@pytest.mark.slow
def test_the_refinement_from_another_mesh_converges_to_the_same_t_f(deploy_10m):
    """Started from 80 intervals instead of 40, the refinement ends verified within 2e-3
    of the converged t_f too."""
    result = tether_ocp.optimize_deployment(deploy_10m, Transcription(intervals=80))
    print(result.message)
    assert result.status == "verified"
    assert abs(result.solution.t_f_s / CONVERGED_T_F_S - 1) <= 2e-3


ACCEPTANCE = {  # other masses, lengths and orbits, and a small margin
    "heavy_20m_600km": {"satellites": {"m1_kg": 40.0, "m2_kg": 8.0},
                        "tether": {"length_m": 20.0},
                        "orbit": {"altitude_km": 600.0, "inclination_deg": 97.8},
                        "deployment": {"final_length_m": 20.0, "ejection_speed_m_s": 0.04,
                                       "tension_margin_N": 3e-5, "max_rate_m_s": 0.06}},
    "small_margin_350km": {"satellites": {"m1_kg": 10.0, "m2_kg": 2.0},
                           "orbit": {"altitude_km": 350.0},
                           "deployment": {"tension_margin_N": 1e-6,
                                          "ejection_speed_m_s": 0.03}},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ACCEPTANCE))
def test_other_deployments_are_verified_with_the_margin_held_exactly(deploy_10m, name):
    result = tether_ocp.optimize_deployment(deploy_10m.updated(ACCEPTANCE[name]))
    summary = result.summary()
    print(result.message)
    assert result.status == "verified" and not summary["violations"]
    assert summary["verified_tension_min_N"] >= result.problem.settings.tension_margin_N


@pytest.mark.slow
def test_damp_libration_10m_is_verified():
    """A 20 deg libration of the 10 m tether damped within 2 deg and 1e-4 rad/s by the
    length alone, kept within 8 to 12 m."""
    result = tether_ocp.optimize_deployment(
        tether_ocp.load_scenario(SCENARIOS / "damp_libration_10m.toml"))
    summary = result.summary()
    print(result.message)
    assert result.problem.settings.manoeuvre == "damping"
    assert result.status == "verified"
    assert summary["verified_tension_min_N"] >= 2e-5
    assert 8.0 / (1 + 1e-9) <= summary["length_min_m"] < 10.0 < summary["length_max_m"] \
        <= 12.0 * (1 + 1e-9)
    assert abs(summary["verified_final_alpha_deg"]) <= 2.0 * (1 + 1e-9)


@pytest.mark.slow
def test_retrieve_10m_is_verified_where_the_baselines_spin_up():
    """10 m to 0.5 m over two orbits, from and to rest, with 5 uN kept throughout and the
    final libration within its bounds; reeling in at the rate limit, or by Rupp's law in
    reverse, the line never comes back within those bounds."""
    result = tether_ocp.optimize_deployment(
        tether_ocp.load_scenario(SCENARIOS / "retrieve_10m.toml"))
    summary = result.summary()
    print(result.message)
    assert result.problem.settings.manoeuvre == "retrieval"
    assert result.status == "verified" and not summary["violations"]
    assert summary["verified_tension_min_N"] >= 5e-6
    assert summary["length_min_m"] == pytest.approx(0.5, rel=1e-9)
    assert summary["length_max_m"] <= 10.0 * (1 + 1e-9)
    assert abs(summary["verified_final_alpha_deg"]) <= 2.0 * (1 + 1e-9)
    assert abs(summary["verified_final_alpha_dot_rad_s"]) <= 1e-4 * (1 + 1e-9)
    # the free cubic between the end conditions has the least effort of any profile
    assert 1.0 <= summary["refinements"][-1]["objective"] < 1.1
    baselines = evaluate_baselines(result.problem)
    assert [b.name for b in baselines] == ["constant rate", "Rupp tension law in reverse"]
    assert all("never meets the final libration bounds" in b.message for b in baselines)


def test_the_retrieval_start_reels_in_at_a_rate_proportional_to_the_length():
    """log L is the smoothstep from log L0 to log L_f: L'/L = log(L_f/L0) 30 s^2 (1 - s)^2 / t_f
    with s = t / t_f, from and to rest."""
    from tether_ocp.deployment.guess import logarithmic_smoothstep
    problem = DeploymentProblem.from_scenario(
        tether_ocp.load_scenario(SCENARIOS / "retrieve_10m.toml"))
    t_f = problem.horizon_s
    t, length, rate, accel = logarithmic_smoothstep(problem, t_f).knots.T
    s = t / t_f
    assert (t[0], t[-1], length[0], length[-1]) == pytest.approx((0.0, t_f, 10.0, 0.5), rel=1e-12)
    np.testing.assert_allclose(rate / length, math.log(0.05) * 30 * s**2 * (1 - s)**2 / t_f,
                               rtol=1e-12, atol=1e-15)  # of a peak 5e-4 1/s
    np.testing.assert_allclose(accel, np.gradient(rate, t, edge_order=2), atol=2e-9)
    assert abs(rate[0]) <= 1e-15 and abs(rate[-1]) <= 1e-15 and np.all(np.diff(length) < 0)


@pytest.mark.parametrize("rates", [(0.0, 0.0), (-2e-3, 0.0), (-1e-3, -5e-4)])
def test_the_effort_unit_is_the_rms_acceleration_of_the_free_cubic(rates):
    """The cubic from (L0, L'(0)) to (L_f, L'(t_f)), solved for and its L''^2 integrated."""
    problem = DeploymentProblem.from_scenario(
        tether_ocp.load_scenario(SCENARIOS / "retrieve_10m.toml").updated(
            {"deployment": {"initial_rate_m_s": rates[0], "final_rate_m_s": rates[1]}}))
    s, t_f = problem.settings, problem.horizon_s
    cubic = np.polynomial.Polynomial(np.linalg.solve(
        [[1, 0, 0, 0], [0, 1, 0, 0], [1, t_f, t_f**2, t_f**3], [0, 1, 2 * t_f, 3 * t_f**2]],
        [s.initial_length_m, rates[0], s.final_length_m, rates[1]]))
    square = (cubic.deriv(2) ** 2).integ()
    mean_square = (square(t_f) - square(0.0)) / t_f
    assert problem.effort_scale_m_s2 == pytest.approx(math.sqrt(mean_square), rel=1e-8)


RETRIEVE_10M_INFEASIBLE = {
    "a horizon too short for the rate limit": (
        {"deployment": {"intervals": 8}, "propagation": {"duration_s": 150.0}},
        "the spool limits could not take the tether from 10 m at 0 m/s to 0.5 m at 0 m/s "
        "within t_f = 150.0 s (", ""),
    # on the vertical at rest the 10 m line holds 3 m_red n^2 L0 = 144 uN: below 100 uN
    # only by paying out, beyond the 10 m the length is kept within
    "a ceiling below the starting tension": (
        {"deployment": {"intervals": 8, "max_tension_N": 1e-4}},
        "the spool limits could not take the tether from 10 m at 0 m/s to 0.5 m at 0 m/s "
        "within t_f = 11107.2 s (length limit violated by ",
        ", with the tension at its ceiling 0.0001 N"),
}


@pytest.mark.parametrize("name", sorted(RETRIEVE_10M_INFEASIBLE))
def test_an_infeasible_retrieval_is_detected_by_ipopt_and_named(name):
    changes, start, end = RETRIEVE_10M_INFEASIBLE[name]
    result = tether_ocp.optimize_deployment(
        tether_ocp.load_scenario(SCENARIOS / "retrieve_10m.toml").updated(changes))
    print(result.message)
    assert result.status == "infeasible" and result.profile is None
    assert [a.ipopt_status for a in result.attempts] == ["Infeasible_Problem_Detected"] * 2
    assert result.message.startswith("IPOPT Infeasible_Problem_Detected from 2 starts: " + start)
    assert result.message.endswith(end) and "\n" not in result.message


def test_a_retrieval_to_rest_below_the_margin_is_one_sentence(tmp_path):
    """Docked at rest at 0.5 m, the line holds only the gravity-gradient tension
    3 m_red n^2 L_f = 7.2 uN (7.7 uN with the final libration rates): no retrieval keeps
    20 uN to the end."""
    text = (SCENARIOS / "deploy_10m.toml").read_text()
    for old, new in (("initial_length_m = 0.5", "initial_length_m = 10.0"),
                     ("ejection_speed_m_s = 0.05", "initial_rate_m_s = 0.0"),
                     ("final_length_m = 10.0", "final_length_m = 0.5"),
                     ("length_m = 10.0\n\n[orbit]", "length_m = 0.5\n\n[orbit]")):
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "retrieve.toml").write_text(text)
    result = tether_ocp.optimize_deployment(tether_ocp.load_scenario(tmp_path / "retrieve.toml"))
    print(result.message)
    assert result.status == "infeasible" and result.problem.settings.manoeuvre == "retrieval"
    assert result.message.startswith("IPOPT not run: the tension margin 2e-05 N cannot be "
                                     "met at t_f: at L_f = 0.5 m")
    assert "7.66e-06 N" in result.message and "\n" not in result.message


@pytest.mark.slow
def test_perturbed_deployment_is_verified_with_every_force():
    result = tether_ocp.optimize_deployment(
        tether_ocp.load_scenario(SCENARIOS / "deploy_10m_perturbed.toml"))
    print(result.message)
    assert result.status == "verified"
