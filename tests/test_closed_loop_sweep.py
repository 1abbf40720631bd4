"""The closed-loop Monte Carlo: each sample's ejection and libration errors flown open and
closed loop, the same rows on a Dask cluster as on the local cores, and the success
probabilities with their Clopper-Pearson intervals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.analysis.closed_loop_sweep import (COLUMNS, evaluate_sample, prepare,
                                                   run_closed_loop_sweep)
from tether_ocp.analysis.executors import DaskExecutor, LocalExecutor
from tether_ocp.analysis.sweep import binomial_interval
from tether_ocp.analysis.uncertainty import draw_release
from tether_ocp.deployment.closed_loop import design_scenario
from tether_ocp.deployment.transcription import Transcription

SCENARIOS = Path(__file__).parents[1] / "scenarios"
ERRORS = {"uncertainty": {"samples": 3, "seed": 7,
                          "ejection_speed_m_s": {"dist": "normal", "sd": 5e-4},
                          "alpha_deg": {"dist": "normal", "sd": 0.5},
                          "beta_deg": {"dist": "normal", "sd": 0.5}},
          "control": {"control_step_s": 2.0}}


@pytest.fixture(scope="module")
def sweep_case():
    """deploy_10m with 1 % ejection and 0.5 deg libration errors, its reference designed on
    20 intervals (not refined: the law needs a profile, not the converged optimum)."""
    scenario = tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml").updated(ERRORS)
    design = tether_ocp.optimize_deployment(design_scenario(scenario),
                                            Transcription(intervals=20), verify_optimum=False)
    assert design.status == "solved"
    return scenario, design


def test_a_dask_cluster_and_the_local_cores_fly_the_same_samples(sweep_case):
    scenario, design = sweep_case
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        on_dask = run_closed_loop_sweep(scenario, design=design,
                                        executor=DaskExecutor(client=client))
    local = run_closed_loop_sweep(scenario, design=design, executor=LocalExecutor(1))
    assert on_dask.executor == "dask" and on_dask.workers == 2
    assert [row["sample"] for row in local.rows] == [0, 1, 2]
    for a, b in zip(local.rows, on_dask.rows):
        assert list(a) == list(COLUMNS)
        np.testing.assert_array_equal([a[c] for c in COLUMNS], [b[c] for c in COLUMNS])
    summary = local.summary()
    for loop in ("open", "closed"):
        hits = summary[loop]["successes"]
        assert summary[loop]["success_probability"] == hits / 3
        assert summary[loop]["success_probability_ci95"] == list(binomial_interval(hits, 3))
    # the closed loop holds every sample within the final bounds; open loop none
    assert summary["closed"]["successes"] == 3 and summary["open"]["successes"] == 0
    assert all(abs(row["closed_final_alpha_deg"]) <= 2.0 for row in local.rows)


def test_a_sample_starts_with_its_drawn_ejection(sweep_case):
    """The ejection speed of sample k is the draw's, and without errors both loops fly the
    design start: the closed loop as the open loop."""
    scenario, design = sweep_case
    job = prepare(scenario, design)
    row = evaluate_sample(job, 1)
    speed, cone, _ = draw_release(scenario.uncertainty, 0.05, 1)
    assert row["ejection_speed_m_s"] == speed and cone == 0.0 == row["ejection_direction_deg"]
    exact = tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml").updated(
        {"uncertainty": {"samples": 1, "ejection_direction_deg": {"dist": "uniform", "low": 0.0,
                                                                  "high": 1e-12}},
         "control": ERRORS["control"]})
    nominal = evaluate_sample(prepare(exact, design), 0)
    assert nominal["closed_final_alpha_deg"] == pytest.approx(nominal["open_final_alpha_deg"],
                                                              abs=1e-6)
    assert math.isfinite(nominal["closed_tension_min_N"])


def test_measurement_noise_moves_the_closed_loop_alone_and_repeats(sweep_case):
    """1 mm of length and 1 uN of tension noise: the open loop (which measures nothing)
    flies as without it, the closed loop differently but within its bounds, and the same
    sample draws the same noise."""
    scenario, design = sweep_case
    quiet = evaluate_sample(prepare(scenario, design), 0)
    noisy_job = prepare(scenario.updated({"control": {"noise_length_m": 1e-3,
                                                      "noise_tension_N": 1e-6}}), design)
    noisy = evaluate_sample(noisy_job, 0)
    assert evaluate_sample(noisy_job, 0) == noisy
    assert all(noisy[c] == quiet[c] for c in COLUMNS if not c.startswith("closed_"))
    assert noisy["closed_final_alpha_deg"] != quiet["closed_final_alpha_deg"]
    assert noisy["closed_success"] == 1.0
    assert abs(noisy["closed_final_alpha_deg"] - quiet["closed_final_alpha_deg"]) < 0.05


def test_ejection_errors_need_a_deployment():
    with pytest.raises(tether_ocp.ScenarioError) as caught:
        tether_ocp.load_scenario(SCENARIOS / "fig03_baseline_400km.toml").updated(
            {"uncertainty": {"samples": 2, "ejection_speed_m_s": {"dist": "normal", "sd": 1e-3}}})
    assert str(caught.value).endswith(
        '[uncertainty] ejection_speed_m_s = "{...}": is an ejection error: it needs a '
        "[deployment] table that deploys")


def test_a_profile_of_a_swept_deployment_replays_as_a_plain_run(sweep_case):
    """The re-simulation of a scenario with ejection errors and [control] runs its knots
    without them (they describe the sweep, not the run)."""
    from tether_ocp.deployment.problem import DeploymentProblem
    from tether_ocp.deployment.verification import propagate_profile

    scenario, design = sweep_case
    run = propagate_profile(DeploymentProblem.from_scenario(scenario), design.profile, 60.0, 10.0)
    assert run.trajectory.t_s[-1] == pytest.approx(60.0) and run.tension_min_N > 0
