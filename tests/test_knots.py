"""Knot length profiles: the quintic pieces (against scipy), the file rules, and propagation
of a prescribed deployment (eq 19 on the states, the integrators against each other)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BPoly

import tether_ocp
from reference import tidal_difference
from tether_ocp.constants import GM_EARTH_M3_S2
from tether_ocp.dynamics.knots import PROFILE_COLUMNS, KnotProfile, ProfileError, read_profile
from tether_ocp.dynamics.base import Scaling
from tether_ocp.integrators.base import IntegratorSettings
from tether_ocp.integrators.integration import GridIntegrator
from tether_ocp.simulation import output_grid
from tether_ocp.tension import tension_series

SCENARIOS = Path(__file__).parents[1] / "scenarios"
HEADER = ",".join(PROFILE_COLUMNS)


def _random_knots(seed: int = 1, count: int = 9):
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(5.0, 50.0, count - 1))])
    return (t, rng.uniform(1.0, 10.0, count), rng.uniform(-0.05, 0.05, count),
            rng.uniform(-1e-3, 1e-3, count))


def _slow_deployment() -> KnotProfile:
    """2 m to 10 m over 6000 s along a smoothstep, with wiggles between the end knots
    (so the pieces are not one polynomial): slow enough that the tension stays up."""
    t = np.linspace(0.0, 6000.0, 13)
    s = t / t[-1]
    length = 2 + 8 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    length[1:-1] += 0.05 * np.sin(np.arange(11))
    rate = 8 * (30 * s**2 - 60 * s**3 + 30 * s**4) / t[-1]
    accel = 8 * (60 * s - 180 * s**2 + 120 * s**3) / t[-1] ** 2
    return KnotProfile(t, length, rate, accel)


def test_pieces_are_scipys_quintic_hermite_and_constant_after_the_last_knot():
    t, length, rate, accel = knots = _random_knots()
    profile = KnotProfile(*knots)
    reference = BPoly.from_derivatives(t, np.column_stack([length, rate, accel]))
    times = np.linspace(0.0, t[-1], 4001)
    for ours, order in zip(profile.evaluate(times), range(3)):
        expected = reference.derivative(order)(times) if order else reference(times)
        np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    after = profile.evaluate([t[-1] + 1e-9, t[-1] + 1e4])
    np.testing.assert_array_equal(np.column_stack(after), [[length[-1], 0, 0]] * 2)
    # the exact ranges agree with dense sampling of scipy's polynomial (the jerk jumps at
    # knots, where sampling sees one side only)
    for order in range(4):
        low, high = profile.derivative_range(order)
        sampled = reference.derivative(order)(times) if order else reference(times)
        assert low <= sampled.min() + 1e-15 and high >= sampled.max() - 1e-15
        assert sampled.min() - low <= 0.05 * np.ptp(sampled)


def test_csv_round_trip_is_exact(tmp_path):
    profile = KnotProfile(*_random_knots(seed=3))
    profile.to_csv(tmp_path / "p.csv")
    assert (tmp_path / "p.csv").read_text().splitlines()[0] == HEADER
    np.testing.assert_array_equal(read_profile(tmp_path / "p.csv").knots, profile.knots)


def test_columns_may_come_in_any_order_with_comments(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("# a comment\nlength_accel_m_s2,t_s,length_rate_m_s,length_m\n"
                    "0,0,0.01,1\n\n0,100,0,2\n")
    np.testing.assert_array_equal(read_profile(path).knots, [[0, 1, 0.01, 0], [100, 2, 0, 0]])


@pytest.mark.parametrize("text, message", [
    ("t_s,length_m,length_rate_m_s\n0,1,0\n", "expected exactly " + HEADER),
    (f"{HEADER},extra\n0,1,0,0,0\n", "expected exactly"),
    (f"{HEADER}\n0,1,0,0\n", "at least two knots"),
    (f"{HEADER}\n0,1,0,0\n0,2,0,0\n", "knot 2 (t_s = 0) is not after knot 1"),
    (f"{HEADER}\n0,1,0,0\n10,2,0,0\n5,3,0,0\n", "must increase"),
    (f"{HEADER}\n1,1,0,0\n10,2,0,0\n", "first knot must be at t_s = 0"),
    (f"{HEADER}\n0,1,0,0\n10,-2,0,0\n", "length_m at knot 2 is -2: must be > 0"),
    (f"{HEADER}\n0,1,0,0\n10,0,0,0\n", "length_m at knot 2 is 0: must be > 0"),
    (f"{HEADER}\n0,1,-1,0\n100,1,0,0\n", "dips to L ="),
    (f"{HEADER}\n0,1,0,0\n10,abc,0,0\n", "row 3, column length_m: 'abc' is not a number"),
    (f"{HEADER}\n0,1,0,0\n10,nan,0,0\n", "length_m at knot 2 is not a finite number"),
    (f"{HEADER}\n0,1,0,0\n10,2,0\n", "row 3 has 3 values"),
    ("", "the file is empty"),
])
def test_bad_profile_files_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(ProfileError) as info:
        read_profile(path)
    assert message in str(info.value) and "\n" not in str(info.value)


# --------------------------------------------------------------------------- scenarios


def _scenario_with(tmp_path, profile_line: str, length_line: str = "", duration: float = 600.0):
    text = (SCENARIOS / "fig03_baseline_400km.toml").read_text()
    text = text.replace("length_m = 10.0", length_line + "\n" + profile_line)
    text = text.replace("duration_orbits = 3", f"duration_s = {duration}")
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def test_profile_path_is_relative_to_the_scenario_and_length_is_its_final(tmp_path):
    (tmp_path / "profiles").mkdir()
    KnotProfile([0, 300], [2, 10], [0.01, 0], [0, 0]).to_csv(tmp_path / "profiles" / "p.csv")
    scenario = tether_ocp.load_scenario(
        _scenario_with(tmp_path, 'profile = "profiles/p.csv"'))
    assert scenario.tether.length_m == 10.0 and scenario.tether.profile.end_s == 300
    agreeing = _scenario_with(tmp_path, 'profile = "profiles/p.csv"', "length_m = 10.0")
    assert tether_ocp.load_scenario(agreeing).tether.length_m == 10.0


@pytest.mark.parametrize("profile_line, length_line, knots, message", [
    ('profile = "missing.csv"', "", None, "cannot read"),
    ('profile = "p.csv"', "length_m = 12.0",
     ([0, 300], [2, 10], [0.01, 0], [0, 0]),
     "[tether] length_m = 12.0: must equal the final length of [tether] profile (10 m)"),
    ('profile = "p.csv"', "", ([0, 300], [2, 10], [0.01, 0.01], [0, 0]),
     "the last knot (t_s = 300) has length_rate_m_s or length_accel_m_s2 != 0"),
    ('profile = "p.csv"', "", ([0, 300], [2, 2], [-0.1, 0], [0, 0]), "dips to L ="),
    ('profile = "p.csv"', "", ([0, 300], [2, 10], [200, 0], [0, 0]),  # overshoots to 11.9 km
     "its length reaches 11855.5 m, which must be <= 0.001 of the perigee radius"),
])
def test_profile_rules_in_scenarios(tmp_path, profile_line, length_line, knots, message):
    if knots is not None:
        (tmp_path / "p.csv").write_text(
            HEADER + "\n" + "\n".join(",".join(map(str, row)) for row in zip(*knots)))
    with pytest.raises(tether_ocp.ScenarioError) as info:
        tether_ocp.load_scenario(_scenario_with(tmp_path, profile_line, length_line))
    text = str(info.value)
    assert message in text and "case.toml: [tether]" in text and "\n" not in text


def test_a_moving_last_knot_is_fine_if_the_run_ends_before_it(tmp_path):
    KnotProfile([0, 3000], [2, 10], [0.01, 0.01], [0, 0]).to_csv(tmp_path / "p.csv")
    scenario = tether_ocp.load_scenario(_scenario_with(tmp_path, 'profile = "p.csv"'))
    assert scenario.propagation.duration_s < scenario.tether.profile.end_s


def test_without_length_or_profile_the_tether_is_refused(tmp_path):
    with pytest.raises(tether_ocp.ScenarioError, match=r"missing required key \[tether\] length_m"):
        tether_ocp.load_scenario(_scenario_with(tmp_path, ""))


# --------------------------------------------------------------------------- propagation


@pytest.fixture(scope="module")
def slow_deployment(tmp_path_factory):
    path = tmp_path_factory.mktemp("profile") / "slow.csv"
    _slow_deployment().to_csv(path)
    return tether_ocp.load_scenario(SCENARIOS / "fig03_baseline_400km.toml").updated(
        {"tether": {"profile": str(path)},
         "propagation": {"duration_s": 7000.0, "output_step_s": 10.0}})


def _integrate(scenario, method: str):
    """States (relative layout, no cancellation in d) and tension on the output grid."""
    model, p, x0 = tether_ocp.prepare(scenario)
    grid = output_grid(scenario.propagation.duration_s, scenario.propagation.output_step_s)
    settings = IntegratorSettings(method, scenario.propagation.rtol)
    states = GridIntegrator(model, settings, grid, Scaling.at_initial_state(model, x0, p))(x0, p)
    return grid, states, tension_series(model, grid, states, p)


def test_prescribed_profile_tension_is_eq19_on_the_states(slow_deployment):
    """A slow deployment 2 m -> 10 m: the simulated tension is the paper's eq 19 evaluated
    on the states with scipy's L, L', L'' and an independent gravity difference (to 1e-9),
    |d| follows scipy's quintic pieces (1e-9 m with IDAS and dop853), and the integrators
    agree."""
    profile = slow_deployment.tether.profile
    reference = BPoly.from_derivatives(profile.knots[:, 0], profile.knots[:, 1:])
    m1, m2 = slow_deployment.satellites.m1_kg, slow_deployment.satellites.m2_kg
    mu = m2 / (m1 + m2)
    runs = {method: _integrate(slow_deployment, method) for method in ("idas", "cvodes", "dop853")}
    for method, (t, states, tension) in runs.items():
        inside = np.minimum(t, profile.end_s)
        moving = t <= profile.end_s
        length, rate, accel = (np.where(moving, reference.derivative(k)(inside) if k else
                                        reference(inside), profile.final_length_m if k == 0 else 0)
                               for k in range(3))
        r_cm, d, d_dot = states[:, 0:3], states[:, 6:9], states[:, 9:12]
        gravity = np.array([tidal_difference(GM_EARTH_M3_S2, r, dk, mu) for r, dk in zip(r_cm, d)])
        eq19 = (m1 + m2) * mu * (1 - mu) / length * (
            np.sum(d_dot**2, axis=1) + np.sum(d * gravity, axis=1) - rate**2 - length * accel)
        tension_error = np.max(np.abs(tension - eq19) / eq19)
        length_error = np.max(np.abs(np.linalg.norm(d, axis=1) - length))
        print(f"{method}: tension vs eq 19 {tension_error:.2e}, |d| vs quintic {length_error:.2e} m")
        # the index-reduced ODE lets |d| drift (CVODES-Adams' error walk reaches ~8e-9 m);
        # off |d| = L the model's tension is eq 19 times L^2/|d|^2
        assert length_error < (1e-9 if method != "cvodes" else 1e-8)
        assert tension_error < 1e-9 + 2 * length_error / length.min()
        assert tension.min() > 2e-5  # taut throughout: the profile is slow
    _, reference_states, reference_tension = runs["dop853"]
    for method in ("idas", "cvodes"):
        _, states, tension = runs[method]
        spread = np.max(np.abs(tension - reference_tension)) / reference_tension.max()
        print(f"{method} vs dop853: tension {spread:.2e} of peak")
        assert spread < 1e-8
        assert np.max(np.abs(states[:, 6:9] - reference_states[:, 6:9])) < 1e-8


def test_state_correction_holds_the_profile(slow_deployment):
    """The mass-metric correction puts the state back on |d| = L(t), d.d' = L L' to
    round-off at each correction (every 100 s) while L moves."""
    corrected = tether_ocp.simulate(slow_deployment.updated(
        {"propagation": {"state_correction": "mass", "correction_interval_s": 100.0}}))
    at = corrected.corrections["newton_iterations"] > 0
    assert at.sum() == 70
    assert np.max(np.abs(corrected.length_error_m[at])) < 1e-13
    assert np.max(np.abs(corrected.rate_error_m_s[at])) < 1e-16
    assert 0 < corrected.summary()["length_error_before_correction_max_m"] < 1e-10
    assert corrected.summary()["correction_newton_iters_max"] <= 3


def test_taylor_refuses_a_knot_profile(slow_deployment):
    with pytest.raises(tether_ocp.ScenarioError, match="a knot length profile"):
        tether_ocp.simulate(slow_deployment.updated({"propagation": {"integrator": "taylor"}}))
