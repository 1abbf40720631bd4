"""The [control] table and the closed loop of `tether-ocp deploy --closed-loop`: the
optimum designed on point-mass gravity, tracked while the scenario's own forces fly it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tether_ocp
from tether_ocp.cli import EXIT_ERROR, main
from tether_ocp.scenario.types import Control, TrackingWeights

SCENARIOS = Path(__file__).parents[1] / "scenarios"


@pytest.fixture(scope="module")
def deploy_10m():
    return tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml")


def test_control_defaults(deploy_10m):
    assert deploy_10m.control == Control("tvlqr", 1.0, TrackingWeights(), "point-mass", "margin")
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
    ({"q_libration": 1.0}, "[control] q_libration"),
])
def test_bad_control_values_are_one_line_errors(deploy_10m, changes, message):
    with pytest.raises(tether_ocp.ScenarioError) as caught:
        deploy_10m.updated({"control": changes})
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_a_flight_file_needs_the_closed_loop(capsys, tmp_path):
    status = main(["deploy", str(SCENARIOS / "deploy_10m.toml"), "--flight",
                   str(tmp_path / "flight.csv")])
    assert status == EXIT_ERROR
    assert capsys.readouterr().err.strip() == "tether-ocp: error: --flight needs --closed-loop"


@pytest.mark.slow
def test_the_closed_loop_pulls_a_perturbed_flight_back_towards_the_design(tmp_path, capsys):
    """deploy_10m designed on point-mass gravity and flown with every force: open loop it
    ends 2.3 deg beyond the design's final alpha and below the margin; tracked, within
    0.9 deg and the tension higher throughout."""
    flight = tmp_path / "flight.csv"
    status = main(["deploy", str(SCENARIOS / "deploy_10m_perturbed.toml"), "--closed-loop",
                   "--flight", str(flight), "--summary"])
    summary = json.loads(capsys.readouterr().out)
    design = summary["design"]["verified_final_alpha_deg"]
    open_loop, closed = summary["open_loop"], summary["closed_loop"]
    print(design, open_loop, closed)
    assert summary["design"]["status"] == "verified" and summary["design_forces"] == "point-mass"
    assert abs(open_loop["final_alpha_deg"] - design) > 2.0
    assert abs(closed["final_alpha_deg"] - design) < 0.5 * abs(open_loop["final_alpha_deg"] - design)
    assert closed["tension_min_N"] > open_loop["tension_min_N"]
    assert status == (0 if closed["success"] else 4)
    header = flight.read_text().splitlines()[0]
    assert header.startswith("t_s,length_m,length_rate_m_s,length_accel_m_s2,tension_N")
