"""The [control] table and the closed loop of `tether-ocp deploy --closed-loop`: the
optimum designed on point-mass gravity, tracked while the scenario's own forces fly it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.cli import EXIT_ERROR, main
from tether_ocp.scenario.types import Control, MeasurementNoise, TrackingWeights

SCENARIOS = Path(__file__).parents[1] / "scenarios"


@pytest.fixture(scope="module")
def deploy_10m():
    return tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml")


def test_control_defaults(deploy_10m):
    assert deploy_10m.control == Control("tvlqr", 1.0, TrackingWeights(), "point-mass", "margin",
                                         0.5, 1.5, MeasurementNoise(), 20.0)
    noisy = deploy_10m.updated({"control": {"noise_length_m": 1e-3, "noise_tension_N": 1e-6}})
    assert noisy.control.noise == MeasurementNoise(length_m=1e-3, tension_N=1e-6)
    tuned = deploy_10m.updated({"control": {"r": 10.0, "q_alpha": 4.0, "control_step_s": 0.5}})
    assert tuned.control.weights == TrackingWeights(r=10.0, q_alpha=4.0)
    assert tuned.control.control_step_s == 0.5


@pytest.mark.parametrize("changes, message", [
    ({"control_step_s": 0.0}, "[control] control_step_s = 0.0: must be > 0"),
    ({"law": "pid"}, '[control] law = "pid": must be one of "tvlqr"'),
    ({"r": 0.0}, "[control] r = 0.0: must be > 0"),
    ({"q_alpha": -1.0}, "[control] q_alpha = -1.0: must be >= 0"),
    ({"design_forces": "J2"}, '[control] design_forces = "J2": must be one of "point-mass", '
                              '"scenario"'),
    ({"success_margin": "slack"}, '[control] success_margin = "slack": must be one of '
                                  '"margin", "taut"'),
    ({"reference_bounds_share": 0.0}, "[control] reference_bounds_share = 0.0: must be in "
                                      "(0, 1]"),
    ({"reference_margin_factor": 0.9}, "[control] reference_margin_factor = 0.9: must be >= 1"),
    ({"q_libration": 1.0}, "[control] q_libration"),
    ({"noise_tension_N": -1e-6}, "[control] noise_tension_N = -1e-06: must be >= 0"),
    ({"law": "nmpc", "horizon_s": 0.5}, "[control] horizon_s = 0.5: must be at least "
                                        "control_step_s (1.0 s)"),
])
def test_bad_control_values_are_one_line_errors(deploy_10m, changes, message):
    with pytest.raises(tether_ocp.ScenarioError) as caught:
        deploy_10m.updated({"control": changes})
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_the_sensors_add_their_noise_to_what_they_measure_and_nothing_else():
    """Each measured state's noise has its key's standard deviation (20 000 draws: within
    3 % of it), the orbit and the commanded L'' are seen exactly, and a seed repeats."""
    from tether_ocp.deployment.measurement import Sensors

    noise = MeasurementNoise(length_m=1e-3, length_rate_m_s=2e-4, tension_N=1e-6,
                             baseline_m=0.02, baseline_rate_m_s=5e-4)
    scale = np.linspace(1.0, 3.0, 15)
    z = np.linspace(-1.0, 1.0, 15)
    sensors = Sensors(noise, scale, np.random.SeedSequence(5))
    draws = [sensors.measure(z, 3e-5) for _ in range(20_000)]
    seen = np.array([d[0] for d in draws]) - z
    tension = np.array([d[1] for d in draws]) - 3e-5
    assert np.all(seen[:, :6] == 0) and np.all(seen[:, 14] == 0)
    expected = np.array([0.02] * 3 + [5e-4] * 3 + [1e-3, 2e-4]) / scale[6:14]
    np.testing.assert_allclose(seen[:, 6:14].std(axis=0), expected, rtol=0.03)
    assert tension.std() == pytest.approx(1e-6, rel=0.03)
    again = Sensors(noise, scale, np.random.SeedSequence(5)).measure(z, 3e-5)
    np.testing.assert_array_equal(again[0], draws[0][0])


def test_a_flight_file_needs_the_closed_loop(capsys, tmp_path):
    status = main(["deploy", str(SCENARIOS / "deploy_10m.toml"), "--flight",
                   str(tmp_path / "flight.csv")])
    assert status == EXIT_ERROR
    assert capsys.readouterr().err.strip() == "tether-ocp: error: --flight needs --closed-loop"


def test_the_reference_is_designed_inside_the_judged_bounds(deploy_10m):
    from tether_ocp.deployment.closed_loop import design_scenario

    perturbed = tether_ocp.load_scenario(SCENARIOS / "deploy_10m_perturbed.toml")
    design = design_scenario(perturbed.updated({"control": {"reference_bounds_share": 0.25}}))
    d, judged = design.deployment, perturbed.deployment
    assert (d.final_alpha_max_rad, d.final_beta_max_rad, d.final_rate_max_rad_s) == \
        pytest.approx((0.25 * judged.final_alpha_max_rad, 0.25 * judged.final_beta_max_rad,
                       0.25 * judged.final_rate_max_rad_s), rel=1e-15)
    assert d.tension_margin_N == pytest.approx(1.5 * judged.tension_margin_N, rel=1e-15)
    assert design.forces.gravity == "point-mass" and not design.forces.perturbed
    kept = design_scenario(perturbed.updated({"control": {"design_forces": "scenario"}}))
    assert kept.forces == perturbed.forces


@pytest.mark.slow
def test_the_closed_loop_succeeds_with_every_force_where_the_open_loop_fails(tmp_path, capsys):
    """deploy_10m's reference designed on point-mass gravity inside its bounds (half the
    final bounds, 1.5 times the margin) and flown with every force: open loop it ends
    beyond the 2 deg bound; tracked, inside it with the margin kept."""
    flight = tmp_path / "flight.csv"
    status = main(["deploy", str(SCENARIOS / "deploy_10m_perturbed.toml"), "--closed-loop",
                   "--flight", str(flight), "--summary"])
    summary = json.loads(capsys.readouterr().out)
    open_loop, closed = summary["open_loop"], summary["closed_loop"]
    print(open_loop, closed)
    assert summary["design"]["status"] == "verified" and summary["design_forces"] == "point-mass"
    assert not open_loop["success"] and abs(open_loop["final_alpha_deg"]) > 2.0
    assert closed["success"] and abs(closed["final_alpha_deg"]) <= 2.0
    assert closed["tension_min_N"] >= 2e-5
    assert status == 0
    header = flight.read_text().splitlines()[0]
    assert header.startswith("t_s,length_m,length_rate_m_s,length_accel_m_s2,tension_N")


@pytest.mark.slow
def test_the_predictive_law_flies_the_closed_loop_scenario(capsys):
    """deploy_10m_closed_loop (every force, 1 mm and 1 uN of noise) with law = "nmpc": one
    IPOPT re-solve per step, nearly none falling back to TVLQR, the flight within every
    bound. The re-solve times are in the summary (reported, not asserted)."""
    status = main(["deploy", str(SCENARIOS / "deploy_10m_closed_loop.toml"), "--closed-loop",
                   "--set", "control.law=nmpc", "--summary"])
    summary = json.loads(capsys.readouterr().out)
    nmpc, closed = summary["nmpc"], summary["closed_loop"]
    print(nmpc, closed)
    assert status == 0 and summary["law"] == "nmpc" and nmpc["horizon_s"] == 20.0
    assert nmpc["solves"] == summary["instants"] - 1
    assert nmpc["fallbacks"] <= 0.01 * nmpc["solves"]
    assert closed["success"] and closed["tension_min_N"] >= 2e-5
    assert np.isfinite(nmpc["solve_mean_s"]) and isinstance(nmpc["real_time"], bool)
