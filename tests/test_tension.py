"""The minimum tension over the horizon is the minimum of the continuous tension."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tether_ocp

SCENARIOS = Path(__file__).parents[1] / "scenarios"


def _load(name: str, **propagation):
    return tether_ocp.load_scenario(SCENARIOS / f"{name}.toml").updated(
        {"propagation": propagation})


def test_the_minimum_between_coarse_outputs_matches_dense_sampling():
    """fig05 (a tumbling tether) with 60 s outputs: the samples miss the tension's dips;
    the refined minimum is that of a 0.25 s sampling of the same motion, to the dip dense
    sampling can still miss (1/2 T'' (0.125 s)^2)."""
    scenario = _load("fig05_beta20_alphadot", duration_s=2400.0, output_step_s=60.0)
    coarse = tether_ocp.simulate(scenario)
    dense = tether_ocp.simulate(_load("fig05_beta20_alphadot", duration_s=2400.0,
                                      output_step_s=0.25))
    minimum = coarse.tension_minimum
    k = int(np.argmin(dense.tension_N))
    curvature = (dense.tension_N[k - 1] - 2 * dense.tension_N[k] + dense.tension_N[k + 1]) / 0.25**2
    missed = 0.5 * curvature * 0.125**2
    print(f"coarse samples {coarse.tension_N.min():.12e}, continuous {minimum.tension_N:.12e} "
          f"at {minimum.t_s:.4f} s, dense {dense.tension_N[k]:.12e} at {dense.t_s[k]:.2f} s")
    assert coarse.tension_N.min() - minimum.tension_N > 1e-4 * minimum.tension_N  # it matters
    assert dense.tension_N[k] - missed - 1e-12 * minimum.tension_N <= minimum.tension_N
    assert minimum.tension_N <= dense.tension_N[k] + 1e-12 * minimum.tension_N
    assert abs(minimum.t_s - dense.t_s[k]) <= 0.125
    model, p, _ = tether_ocp.prepare(scenario)  # the state returned is the minimum's
    assert float(model.tension(minimum.t_s, minimum.state, p)) == pytest.approx(
        minimum.tension_N, rel=1e-14)


def test_a_minimum_at_the_end_of_the_horizon_is_the_end():
    """Released at rest 20 deg off the vertical, the tension falls for the first ~536 s:
    over 500 s its minimum is the last one, at the end."""
    trajectory = tether_ocp.simulate(_load("fig04_alpha20", duration_s=500.0))
    minimum = trajectory.tension_minimum
    assert np.all(np.diff(trajectory.tension_N) < 0)
    assert minimum.t_s == trajectory.t_s[-1]
    assert minimum.tension_N == trajectory.tension_N[-1]


def test_a_constant_tension_is_its_own_minimum():
    """At equilibrium the tension is constant to round-off: no dip is invented."""
    trajectory = tether_ocp.simulate(_load("fig03_baseline_400km", duration_s=3000.0))
    minimum = trajectory.tension_minimum
    assert minimum.tension_N == pytest.approx(trajectory.tension_N.min(), rel=1e-11)


def test_a_slack_tether_has_no_positive_minimum():
    """Stopped at the slack instant the minimum is the zero there; carried on, negative."""
    stopped = tether_ocp.simulate(_load("slack_retrograde_alphadot"))
    assert abs(stopped.tension_minimum.tension_N) < 1e-9 * stopped.tension_N.max()
    assert stopped.tension_minimum.t_s == pytest.approx(stopped.slack_t_s, abs=1e-3)
    carried = tether_ocp.simulate(_load("slack_retrograde_alphadot"), on_slack="continue")
    assert carried.tension_minimum.tension_N <= carried.tension_N.min() < 0
    assert carried.summary()["tension_min_N"] == carried.tension_minimum.tension_N


@pytest.mark.parametrize("f, a, b", [
    (lambda t: (t - 0.3) ** 2, 0.0, 1.0),
    (lambda t: np.cos(3.0 * t) + 0.1 * t, 0.0, 4.0),
    (lambda t: abs(t - 2.5e3), 0.0, 1e4),  # a kink: golden sections
    (lambda t: -t, 0.0, 10.0),  # the minimum at the end
    (lambda t: 1.0, 5.0, 6.0),
])
def test_the_bounded_minimum_takes_scipys_steps(f, a, b):
    """The minimum is SciPy's minimize_scalar(method="bounded") (not imported by a run):
    the same points, so the same answer to the last bit."""
    from scipy.optimize import minimize_scalar

    from tether_ocp.tension import MINIMUM_TIME_TOL_S, _bounded_minimum

    ours, theirs = [], []
    x, fx = _bounded_minimum(lambda t: ours.append(t) or f(t), a, b, MINIMUM_TIME_TOL_S)
    result = minimize_scalar(lambda t: theirs.append(float(t)) or f(t), bounds=(a, b),
                             method="bounded", options={"xatol": MINIMUM_TIME_TOL_S})
    assert ours == theirs
    assert (x, fx) == (float(result.x), float(result.fun))
