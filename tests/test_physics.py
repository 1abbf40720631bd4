"""Validation of the propagated physics against closed forms, conservation laws and an
independent reference (DESIGN.md "Checks every change can use"; AIAA 2004-5311).

Each test names the physics it checks and its source. Closed forms:

* equilibrium tension, paper eq 1: T = 3 n^2 L m1 m2 / m, n = sqrt(GM / a^3);
* small-libration periods (linearised pitch/roll of a dumbbell in a circular orbit,
  alpha'' + 3 n^2 alpha = 0 and beta'' + 4 n^2 beta = 0): 2 pi / (sqrt(3) n) in plane,
  2 pi / (2 n) out of plane;
* point-mass gravity with a rigid tether of constant length: energy and angular momentum
  are conserved exactly (the tether force is internal, central and does no work).

The independent reference is ``tests/reference.py`` (numpy/scipy DOP853, paper eq 15 for
the tension), which does not import ``tether_ocp``. Run with ``pytest -s`` to see the
measured numbers.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.constants import GM_EARTH_M3_S2, R_EARTH_M
from tether_ocp.libration import libration_angles

from reference import reference_trajectory

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
SHIPPED = sorted(SCENARIO_DIR.glob("*.toml"))
EPS = np.finfo(float).eps


# --------------------------------------------------------------------------- helpers
@lru_cache(maxsize=None)
def _load(name: str, changes_json: str = "{}") -> tether_ocp.Scenario:
    scenario = tether_ocp.load_scenario(SCENARIO_DIR / f"{name}.toml")
    changes = json.loads(changes_json)
    return scenario.updated(changes) if changes else scenario


def scenario(name: str, changes: dict | None = None) -> tether_ocp.Scenario:
    """A shipped scenario, optionally updated (nested dict in TOML units)."""
    return _load(name, json.dumps(changes or {}, sort_keys=True))


@lru_cache(maxsize=None)
def _simulate(name: str, changes_json: str) -> tether_ocp.Trajectory:
    return tether_ocp.simulate(_load(name, changes_json))


def simulate(name: str, changes: dict | None = None) -> tether_ocp.Trajectory:
    """Simulate a shipped scenario (cached: several tests share runs)."""
    return _simulate(name, json.dumps(changes or {}, sort_keys=True))


def mean_motion(sc: tether_ocp.Scenario) -> float:
    """n = sqrt(GM / a^3), rad/s."""
    return float(np.sqrt(GM_EARTH_M3_S2 / sc.orbit.semi_major_axis_m**3))


def relative_initial_state(sc: tether_ocp.Scenario):
    """(r_cm, v_cm, d, d_dot) at t = 0 from the package's initial_state, and the params."""
    model, p, x0 = tether_ocp.prepare(sc)
    y = np.asarray(model.to_relative(0.0, x0, p)).ravel()
    return (y[0:3], y[3:6], y[6:9], y[9:12]), dict(zip(model.params.names, p)), model


def reference_for(sc: tether_ocp.Scenario, t_s: np.ndarray) -> dict:
    """tests/reference.py's trajectory (keys tension, d, ...) from the scenario's initial
    state on the times t_s."""
    (r_cm0, v_cm0, d0, d_dot0), par, _ = relative_initial_state(sc)
    return reference_trajectory(par["m1_kg"], par["m2_kg"], par["length_m"], par["gm_m3_s2"],
                                r_cm0, v_cm0, d0, d_dot0, t_s)


def tension_error(trajectory: tether_ocp.Trajectory, reference: dict) -> float:
    """max |T - T_ref| / max |T_ref|."""
    peak = np.max(np.abs(reference["tension"]))
    return float(np.max(np.abs(trajectory.tension_N - reference["tension"])) / peak)


def zero_crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Times of the sign changes of y(t), linearly interpolated between samples."""
    i = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def measured_period(t: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """Mean period over all full periods (every second crossing) from the first crossing."""
    crossings = zero_crossings(t, y)
    periods = (len(crossings) - 1) // 2
    assert periods >= 1, f"only {len(crossings)} zero crossings"
    return float((crossings[2 * periods] - crossings[0]) / periods), periods


def tether_angle_deg(d: np.ndarray, d_ref: np.ndarray) -> np.ndarray:
    """Angle (deg) between rows of d and d_ref (atan2 form: accurate for tiny angles)."""
    cross = np.linalg.norm(np.cross(d, d_ref), axis=1)
    return np.degrees(np.arctan2(cross, np.sum(d * d_ref, axis=1)))


# --------------------------------------------------------------------------- 1. equilibrium
@pytest.mark.parametrize("name, altitude_m, rounded_mN", [
    ("fig03_baseline_400km", 400e3, 0.1440),
    ("fig09_baseline_900km", 900e3, 0.1163),
])
def test_equilibrium_tension_and_attitude(name, altitude_m, rounded_mN):
    """Gravity-gradient equilibrium: mean tension = 3 n^2 L m1 m2 / m (paper eq 1,
    DESIGN.md "Checks") to 1e-4 relative, i.e. 0.1440 mN at 400 km (the paper, rounding n
    to 0.001131 rad/s, prints 0.1439) and 0.1163 mN at 900 km (paper Fig. 9); the tether
    stays on the local vertical, |alpha|, |beta| < 1e-6 deg (DESIGN.md "Conventions")."""
    sc = scenario(name)
    assert sc.orbit.semi_major_axis_m == pytest.approx(R_EARTH_M + altitude_m, rel=1e-15)
    tr = simulate(name)
    m1, m2, length = sc.satellites.m1_kg, sc.satellites.m2_kg, sc.tether.length_m
    n = mean_motion(sc)
    expected = 3.0 * n**2 * length * m1 * m2 / (m1 + m2)
    mean = tr.summary()["tension_mean_N"]
    alpha_max, beta_max = np.max(np.abs(tr.alpha_deg)), np.max(np.abs(tr.beta_deg))
    print(f"\n{name}: mean T {mean * 1e3:.7f} mN, eq 1 {expected * 1e3:.7f} mN, "
          f"rel {mean / expected - 1:.2e}; max|alpha| {alpha_max:.2e} deg, "
          f"max|beta| {beta_max:.2e} deg")
    assert tr.status == "completed"
    assert mean == pytest.approx(expected, rel=1e-4)
    assert round(mean * 1e3, 4) == pytest.approx(rounded_mN, abs=1e-12)
    assert round(expected * 1e3, 4) == pytest.approx(rounded_mN, abs=1e-12)
    assert alpha_max < 1e-6
    assert beta_max < 1e-6


# --------------------------------------------------------------------------- 2. periods
@pytest.mark.parametrize("key, factor", [("alpha_deg", np.sqrt(3.0)), ("beta_deg", 2.0)])
def test_small_libration_period(key, factor):
    """Small libration about the local vertical (DESIGN.md "Checks"): linearising the
    dumbbell's attitude equations gives alpha'' + 3 n^2 alpha = 0 (in-plane) and
    beta'' + 4 n^2 beta = 0 (out-of-plane), periods 2 pi/(sqrt(3) n) and 2 pi/(2 n).
    Started from 0.5 deg on the 400 km baseline (fig03); period from the linearly
    interpolated zero crossings, averaged over all full periods in 3 orbits; 1e-3 rel."""
    changes = {"libration": {key: 0.5}}
    sc = scenario("fig03_baseline_400km", changes)
    tr = simulate("fig03_baseline_400km", changes)
    expected = 2.0 * np.pi / (factor * mean_motion(sc))
    period, count = measured_period(tr.t_s, getattr(tr, key))
    print(f"\n{key} = 0.5: period {period:.4f} s over {count} periods, closed form "
          f"{expected:.4f} s, rel {period / expected - 1:.2e}")
    assert tr.status == "completed"
    assert period == pytest.approx(expected, rel=1e-3)


# --------------------------------------------------------------------------- 3. conservation
@pytest.mark.parametrize("integrator", ["idas", "cvodes"])
def test_conservation_12h(integrator):
    """Point-mass gravity with a rigid constant-length tether conserves total energy and
    angular momentum exactly (the tether force is internal and does no work; DESIGN.md
    "Checks"), and keeps |d| = L (eq 16). fig05 for 12 h: both relative drifts < 1e-9,
    max ||d| - L| < 1e-6 m. The trajectory's energy is recomputed here from the
    per-satellite states, sum of 1/2 m_i |v_i|^2 - GM m_i/|r_i|, and must match
    energy_J to 1e-12 relative."""
    changes = {"propagation": {"duration_s": 43200.0, "integrator": integrator}}
    sc = scenario("fig05_beta20_alphadot", changes)
    tr = simulate("fig05_beta20_alphadot", changes)
    summary = tr.summary()
    m1, m2 = sc.satellites.m1_kg, sc.satellites.m2_kg
    energy = (0.5 * m1 * np.sum(tr.v1_m_s**2, axis=1) + 0.5 * m2 * np.sum(tr.v2_m_s**2, axis=1)
              - GM_EARTH_M3_S2 * m1 / np.linalg.norm(tr.r1_m, axis=1)
              - GM_EARTH_M3_S2 * m2 / np.linalg.norm(tr.r2_m, axis=1))
    energy_mismatch = float(np.max(np.abs(energy - tr.energy_J) / np.abs(tr.energy_J)))
    print(f"\nfig05 12 h {integrator}: energy drift {summary['energy_rel_drift']:.2e}, "
          f"momentum drift {summary['angular_momentum_rel_drift']:.2e}, max length error "
          f"{summary['length_error_max_m']:.2e} m, energy recomputed rel {energy_mismatch:.2e}")
    assert tr.status == "completed"
    assert tr.t_s[-1] == pytest.approx(43200.0)
    assert summary["energy_rel_drift"] < 1e-9
    assert summary["angular_momentum_rel_drift"] < 1e-9
    assert summary["length_error_max_m"] < 1e-6
    assert energy_mismatch < 1e-12


# --------------------------------------------------------------------------- 4. reference
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_accuracy_against_reference(path):
    """Every shipped scenario over 3 orbits at default settings against the independent
    DOP853 reference (tests/reference.py, paper eqs 2-7 and 15 in CM/relative form, rtol
    1e-13) started from the same initial state (initial_state/to_relative) on the same
    t_s grid: max |T - T_ref| <= 1e-6 max |T_ref| and the tether direction (angle between
    d = r2 - r1 and d_ref) within 1e-4 deg (1e-3 deg for the fast-spinning fig06 cases,
    which test phase accuracy; DESIGN.md "Numerics"). A scenario whose tether goes slack
    is run with on_slack = "continue": the reference is the same rigid model (T < 0
    allowed), so the whole 3 orbits are compared."""
    sc = tether_ocp.load_scenario(path).updated({"propagation": {"duration_orbits": 3.0}})
    model = tether_ocp.build_model(sc)
    if sc.forces.gravity != "point-mass" or not model.conservative:
        pytest.skip("the reference models point-mass gravity and a constant length only")
    tr = tether_ocp.simulate(sc, on_slack="continue")
    assert tr.status == "completed"
    assert tr.t_s[-1] == pytest.approx(sc.propagation.duration_s, abs=sc.propagation.output_step_s)
    ref = reference_for(sc, tr.t_s)
    peak = np.max(np.abs(ref["tension"]))
    error = tension_error(tr, ref)
    angle_error = float(np.max(tether_angle_deg(tr.r2_m - tr.r1_m, ref["d"])))
    angle_tol = 1e-3 if path.stem.startswith("fig06") else 1e-4
    slack = "" if tr.slack_t_s is None else f", slack at {tr.slack_t_s:.2f} s (continued)"
    print(f"\n{path.stem}: tension error {error:.2e} of peak {peak * 1e3:.4f} mN, "
          f"tether direction error {angle_error:.2e} deg (tol {angle_tol:g}){slack}")
    assert error <= 1e-6
    assert angle_error <= angle_tol


# --------------------------------------------------------------------------- 5. idas/cvodes
def test_idas_and_cvodes_agree():
    """The index-1 DAE (IDAS, tension algebraic) and the ODE with T eliminated by eq 19
    (CVODES Adams) are the same physics (DESIGN.md "The model"): their fig05 tension
    histories over 3 orbits at the default rtol agree to 1e-7 of the peak tension."""
    idas = simulate("fig05_beta20_alphadot")
    cvodes = simulate("fig05_beta20_alphadot", {"propagation": {"integrator": "cvodes"}})
    assert idas.status == cvodes.status == "completed"
    np.testing.assert_array_equal(idas.t_s, cvodes.t_s)
    peak = np.max(np.abs(idas.tension_N))
    difference = float(np.max(np.abs(idas.tension_N - cvodes.tension_N)) / peak)
    print(f"\nfig05 idas vs cvodes: max tension difference {difference:.2e} of peak "
          f"{peak * 1e3:.4f} mN")
    assert difference <= 1e-7


# --------------------------------------------------------------------------- 6. initial state
@pytest.mark.parametrize("alpha_deg, beta_deg, alpha_dot, beta_dot", [
    (0.0, 0.0, 0.0, 0.0),
    (20.0, 0.0, 0.0, 0.0),
    (0.0, 20.0, 0.0, 0.0),
    (0.0, 20.0, 0.005, 0.0),
    (-35.0, 10.0, 0.001, -0.002),
    (170.0, -60.0, 0.05, 0.05),
    (0.0, 0.0, 0.0, 0.05),
])
def test_initial_state(alpha_deg, beta_deg, alpha_dot, beta_dot):
    """Initial state (DESIGN.md "Conventions", paper Fig. 2): the libration angles
    recomputed from the state equal the scenario's within 1e-9 deg; the state satisfies
    the length constraint (eq 16) and its derivative, |d| = L and d.d' = 0, to round-off
    (10 eps); the centre of mass of a circular orbit is at |r_cm| = a (10 eps)."""
    changes = {"libration": {"alpha_deg": alpha_deg, "beta_deg": beta_deg,
                             "alpha_dot_rad_s": alpha_dot, "beta_dot_rad_s": beta_dot}}
    sc = scenario("fig03_baseline_400km", changes)
    (r_cm, v_cm, d, d_dot), par, _ = relative_initial_state(sc)
    alpha, beta = (float(v[0]) for v in libration_angles(r_cm, v_cm, d))
    length = par["length_m"]
    radius = sc.orbit.semi_major_axis_m
    length_error = np.linalg.norm(d) - length
    rate_product = float(d @ d_dot)
    print(f"\n({alpha_deg}, {beta_deg}, {alpha_dot}, {beta_dot}): dalpha {alpha - alpha_deg:.1e} "
          f"deg, dbeta {beta - beta_deg:.1e} deg, |d|-L {length_error:.1e} m, d.d' "
          f"{rate_product:.1e} m^2/s, |r_cm|-a {np.linalg.norm(r_cm) - radius:.1e} m")
    assert sc.orbit.eccentricity == 0.0
    assert alpha == pytest.approx(alpha_deg, abs=1e-9)
    assert beta == pytest.approx(beta_deg, abs=1e-9)
    assert abs(length_error) <= 10 * EPS * length
    assert abs(rate_product) <= 10 * EPS * length * max(np.linalg.norm(d_dot), 1e-300)
    assert abs(np.linalg.norm(r_cm) - radius) <= 10 * EPS * radius


# --------------------------------------------------------------------------- 7. layouts
def test_relative_layout_keeps_the_length_better():
    """State layout (DESIGN.md "Numerics"): integrating r1, r2 (~7e6 m) directly, the
    paper's `satellites` layout, loses digits in the 10 m tether vector d = r2 - r1; the
    `relative` layout (r_cm, v_cm, d, d') integrates d itself. Same physics and tolerance
    (fig05, 3 orbits, default rtol): the relative layout's max ||d| - L| must be at least
    10x smaller."""
    relative = simulate("fig05_beta20_alphadot")
    satellites = simulate("fig05_beta20_alphadot", {"propagation": {"layout": "satellites"}})
    assert relative.status == satellites.status == "completed"
    assert relative.info["layout"] == "relative" and satellites.info["layout"] == "satellites"
    err_relative = relative.summary()["length_error_max_m"]
    err_satellites = satellites.summary()["length_error_max_m"]
    print(f"\nfig05 max length error: relative {err_relative:.2e} m, satellites "
          f"{err_satellites:.2e} m, ratio {err_satellites / err_relative:.1e}")
    assert err_relative * 10 <= err_satellites
