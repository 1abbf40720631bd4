"""Slack detection: located from the computed tension, agreed by both integrators."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.dynamics.base import Scaling
from tether_ocp.integrators.base import IntegratorSettings
from tether_ocp.integrators.integration import Stepper
from tether_ocp.simulation import SlackTetherError

SCENARIOS = Path(__file__).parents[1] / "scenarios"


@pytest.fixture(scope="module")
def slack_case():
    return tether_ocp.load_scenario(SCENARIOS / "slack_retrograde_alphadot.toml")


def _run(scenario, **propagation):
    return tether_ocp.simulate(scenario.updated({"propagation": propagation}))


def test_slack_is_detected_and_stops_the_run(slack_case):
    trajectory = _run(slack_case)
    assert trajectory.status == "slack"
    assert trajectory.message == f"tether goes slack at t = {trajectory.slack_t_s:.3f} s"
    assert np.all(trajectory.tension_N[:-1] > 0)
    assert trajectory.t_s[-1] == trajectory.slack_t_s
    assert trajectory.summary()["slack_t_s"] == trajectory.slack_t_s


def test_slack_time_is_located_to_a_millisecond(slack_case):
    """An independent integration from t = 0 finds T > 0 1 ms before and T < 0 1 ms after."""
    t_slack = _run(slack_case).slack_t_s
    model, p, x0 = tether_ocp.prepare(slack_case)
    settings = IntegratorSettings(rtol=slack_case.propagation.rtol)
    stepper = Stepper(model, settings, Scaling.at_initial_state(model, x0, p))
    before, after = (float(model.tension(t, stepper(x0, p, 0.0, t), p))
                     for t in (t_slack - 1e-3, t_slack + 1e-3))
    assert before > 0 > after


def test_slack_time_independent_of_the_output_grid(slack_case):
    times = [_run(slack_case, output_step_s=step).slack_t_s for step in (10.0, 7.0, 1.0)]
    assert np.ptp(times) < 1e-3


def test_idas_and_cvodes_agree_on_the_slack_time(slack_case):
    t_idas = _run(slack_case, integrator="idas").slack_t_s
    t_adams = _run(slack_case, integrator="cvodes", cvodes_method="adams").slack_t_s
    t_bdf = _run(slack_case, integrator="cvodes", cvodes_method="bdf").slack_t_s
    print(f"slack at t = {t_idas:.6f} (idas), {t_adams:.6f} (cvodes adams), {t_bdf:.6f} s (bdf)")
    assert abs(t_idas - t_adams) < 1e-2 and abs(t_idas - t_bdf) < 1e-2


def test_continue_option_propagates_past_slack(slack_case):
    trajectory = tether_ocp.simulate(slack_case, on_slack="continue")
    stopped = _run(slack_case)
    assert trajectory.status == "completed" and trajectory.slack_t_s == stopped.slack_t_s
    assert trajectory.t_s[-1] == pytest.approx(slack_case.propagation.duration_s, abs=10.0)
    assert trajectory.tension_N.min() < 0
    assert "slack" in trajectory.message


def test_scenario_key_on_slack_continue(slack_case):
    trajectory = _run(slack_case, on_slack="continue")
    assert trajectory.status == "completed" and trajectory.slack_t_s is not None


def test_taut_runs_report_no_slack():
    trajectory = tether_ocp.simulate(tether_ocp.load_scenario(SCENARIOS / "fig04_alpha20.toml"))
    assert trajectory.slack_t_s is None and trajectory.status == "completed"


def test_tether_slack_at_the_start_is_a_clear_error(slack_case):
    """Tether along the orbit normal at rest: gravity gradient pushes the ends together."""
    scenario = slack_case.updated({"libration": {"beta_deg": 80.0, "alpha_dot_rad_s": 0.0}})
    with pytest.raises(SlackTetherError, match=r"slack at the initial state.*\[libration\]"):
        tether_ocp.simulate(scenario)
