"""heyoka's Taylor integrator (benchmarks/heyoka_model.py) against tether_ocp and the
independent DOP853 reference (tests/reference.py), fig05 over 3 orbits.

heyoka is an optional benchmark peer: the module is skipped when it is not installed.
Run with ``python -m pytest benchmarks/test_heyoka_model.py``.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("heyoka")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import tether_ocp  # noqa: E402
import heyoka_model  # noqa: E402
from reference import reference_trajectory  # noqa: E402

SCENARIO = ROOT / "scenarios" / "fig05_beta20_alphadot.toml"
TOL = 1e-15


@pytest.fixture(scope="module")
def scenario():
    return tether_ocp.load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def casadi_run(scenario):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("TETHER_OCP_COMPILE", "0")
        return tether_ocp.simulate(scenario)


@pytest.fixture(scope="module")
def heyoka_run(scenario, casadi_run):
    return heyoka_model.propagate(scenario, casadi_run.t_s, TOL)


def test_available():
    assert heyoka_model.available()


def test_tension_matches_tether_ocp(casadi_run, heyoka_run):
    """3 orbits of fig05 (IDAS, rtol 3e-13, CasADi VM): agreement to 1e-7 of the peak."""
    assert heyoka_run["t"][-1] == pytest.approx(casadi_run.t_s[-1])
    assert casadi_run.t_s[-1] > 16000.0  # three orbits at 400 km
    peak = np.max(np.abs(casadi_run.tension_N))
    error = np.max(np.abs(heyoka_run["tension"] - casadi_run.tension_N))
    assert error < 1e-7 * peak


def test_tension_matches_independent_reference(scenario, casadi_run, heyoka_run):
    """Against tests/reference.py (DOP853, rtol 1e-13, own cancellation-free tidal term):
    agreement to 1e-9 of the peak."""
    model = tether_ocp.build_model(scenario)
    p = model.params.values()
    x0 = tether_ocp.initial_state(scenario, model, p)
    values = dict(zip(model.params.names, np.asarray(p, dtype=float).ravel()))
    ref = reference_trajectory(values["m1_kg"], values["m2_kg"], values["length_m"],
                               values["gm_m3_s2"], x0[0:3], x0[3:6], x0[6:9], x0[9:12],
                               casadi_run.t_s)
    peak = np.max(np.abs(ref["tension"]))
    error = np.max(np.abs(heyoka_run["tension"] - ref["tension"]))
    assert error < 1e-9 * peak
    # the states too, on their own scales
    y = heyoka_run["y"]
    assert np.max(np.linalg.norm(y[:, 0:3] - ref["r_cm"], axis=1)) < 1e-9 * np.linalg.norm(x0[0:3])
    assert np.max(np.linalg.norm(y[:, 6:9] - ref["d"], axis=1)) < 1e-9 * values["length_m"]


def test_initial_state_and_constraints(scenario, heyoka_run):
    """The run starts at tether_ocp's initial state and keeps |d| = L, d.d' = 0."""
    model = tether_ocp.build_model(scenario)
    x0 = tether_ocp.initial_state(scenario, model, model.params.values())
    y = heyoka_run["y"]
    np.testing.assert_allclose(y[0], x0, rtol=1e-15, atol=1e-15)
    length = scenario.tether.length_m
    assert np.max(np.abs(np.linalg.norm(y[:, 6:9], axis=1) - length)) < 1e-11 * length
    rate = np.einsum("ij,ij->i", y[:, 6:9], y[:, 9:12]) / length
    assert np.max(np.abs(rate)) < 1e-11 * np.linalg.norm(x0[9:12])
    assert not heyoka_run["slack"]
    assert heyoka_run["wall_s"] > 0 and heyoka_run["build_s"] > 0


def test_integrator_built_once_per_tolerance(scenario, heyoka_run):
    """A second build at the same tol reuses the JIT-compiled integrator, and a reused
    integrator reproduces the first run exactly."""
    first, second = heyoka_model.build(scenario, TOL), heyoka_model.build(scenario, TOL)
    assert first.ta is second.ta
    assert first.build_s == second.build_s
    again = second.propagate(heyoka_run["t"])
    np.testing.assert_array_equal(again["tension"], heyoka_run["tension"])
