"""The [uncertainty] table and the draws of a Monte Carlo sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.analysis.sweep import binomial_interval
from tether_ocp.analysis.uncertainty import draw

FIG05 = tether_ocp.load_scenario(Path(__file__).parents[1] / "scenarios" / "fig05_beta20_alphadot.toml")
ISSUE_TABLE = {"samples": 1000, "seed": 1, "alpha_deg": {"dist": "normal", "sd": 5.0},
               "beta_deg": {"dist": "uniform", "low": -10.0, "high": 10.0},
               "alpha_dot_rad_s": {"dist": "normal", "sd": 1e-3}}
NOMINAL = {name: FIG05.raw["libration"][name]
           for name in ("alpha_deg", "beta_deg", "alpha_dot_rad_s", "beta_dot_rad_s")}


def test_the_issues_table_is_read():
    uncertainty = FIG05.updated({"uncertainty": ISSUE_TABLE}).uncertainty
    assert (uncertainty.samples, uncertainty.seed) == (1000, 1)
    assert uncertainty.distributions["beta_deg"].low == -10.0
    assert uncertainty.distributions["alpha_dot_rad_s"].sd == 1e-3
    assert FIG05.uncertainty is None


@pytest.mark.parametrize("table, message", [
    ({"samples": 10}, r"\[uncertainty\] names no uncertain value: give at least one of alpha_deg"),
    ({"alpha_deg": {"dist": "normal", "sd": 1.0}}, r"missing required key \[uncertainty\] samples"),
    ({"samples": 0, "alpha_deg": {"dist": "normal", "sd": 1.0}}, r"\[uncertainty\] samples = 0: must be > 0"),
    ({"samples": 2, "alpha_deg": {"dist": "gauss", "sd": 1.0}},
     r'\[uncertainty.alpha_deg\] dist = "gauss": must be one of "normal", "uniform"'),
    ({"samples": 2, "alpha_deg": {"sd": 1.0}}, r"missing required key \[uncertainty.alpha_deg\] dist"),
    ({"samples": 2, "alpha_deg": {"dist": "normal", "sd": -1.0}},
     r"\[uncertainty.alpha_deg\] sd = -1.0: must be > 0"),
    ({"samples": 2, "alpha_deg": {"dist": "normal", "low": 1.0}},
     r"unknown key \[uncertainty.alpha_deg\] low; valid keys: dist, sd"),
    ({"samples": 2, "beta_deg": {"dist": "uniform", "low": 1.0, "high": 0.0}},
     r"\[uncertainty.beta_deg\] high = 0.0: must be > low \(1\)"),
    ({"samples": 2, "beta_deg": {"dist": "uniform", "low": -100.0, "high": 0.0}},
     r"\[uncertainty.beta_deg\] low = -100.0: low and high must be in \[-90, 90\]"),
    ({"samples": 2, "gamma_deg": {"dist": "normal", "sd": 1.0}},
     r"unknown key \[uncertainty\] gamma_deg; valid keys: alpha_deg"),
    ({"samples": 2, "alpha_deg": 5.0}, r"\[uncertainty\] alpha_deg = 5.0: must be an inline table"),
    ({"samples": 2, "seed": -1, "alpha_deg": {"dist": "normal", "sd": 1.0}},
     r"\[uncertainty\] seed = -1: must be >= 0"),
])
def test_a_bad_table_is_a_one_line_error(table, message):
    with pytest.raises(tether_ocp.ScenarioError, match=message) as error:
        FIG05.updated({"uncertainty": table})
    assert "\n" not in str(error.value)


def test_a_sample_depends_on_the_seed_and_its_index_alone():
    uncertainty = FIG05.updated({"uncertainty": ISSUE_TABLE}).uncertainty
    first = [draw(uncertainty, NOMINAL, k) for k in range(5)]
    assert [draw(uncertainty, NOMINAL, k) for k in reversed(range(5))][::-1] == first
    other_seed = FIG05.updated({"uncertainty": {**ISSUE_TABLE, "seed": 2}}).uncertainty
    assert draw(other_seed, NOMINAL, 0) != first[0]
    assert first[0]["beta_dot_rad_s"] == NOMINAL["beta_dot_rad_s"]  # not uncertain
    # making beta certain leaves alpha's draws alone
    alpha_only = FIG05.updated({"uncertainty": {"samples": 5, "seed": 1, "alpha_deg": {
        "dist": "normal", "sd": 5.0}}}).uncertainty
    assert [draw(alpha_only, NOMINAL, k)["alpha_deg"] for k in range(5)] == [
        sample["alpha_deg"] for sample in first]


def test_the_draws_follow_their_distributions():
    """4000 samples: the normal's mean is the scenario's value (within 4 standard errors),
    its sd the table's (within 5 %); the uniform fills [low, high] with mean (low+high)/2."""
    uncertainty = FIG05.updated({"uncertainty": ISSUE_TABLE}).uncertainty
    samples = [draw(uncertainty, NOMINAL, k) for k in range(4000)]
    alpha_dot = np.array([s["alpha_dot_rad_s"] for s in samples])
    beta = np.array([s["beta_deg"] for s in samples])
    assert abs(alpha_dot.mean() - NOMINAL["alpha_dot_rad_s"]) < 4 * 1e-3 / np.sqrt(4000)
    assert alpha_dot.std(ddof=1) == pytest.approx(1e-3, rel=0.05)
    assert beta.min() >= -10.0 and beta.max() <= 10.0
    assert abs(beta.mean()) < 4 * (20 / np.sqrt(12)) / np.sqrt(4000)
    assert np.histogram(beta, bins=4, range=(-10, 10))[0].min() > 900


def test_the_slack_probability_interval_is_clopper_pearsons():
    """Exact binomial limits: none of 10 slack, [0, 1 - 0.025^(1/10)]; 5 of 10,
    [0.187086, 0.812914] (published tables)."""
    low, high = binomial_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** 0.1, rel=1e-12)
    low, high = binomial_interval(5, 10)
    assert (low, high) == pytest.approx((0.187086, 0.812914), abs=1e-6)
    assert binomial_interval(10, 10)[1] == 1.0
