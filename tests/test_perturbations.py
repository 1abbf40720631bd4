"""The perturbed model: force magnitudes, the paper's Figs. 7-8, and each force's effect.

Each force model is validated on its own in tests/test_geopotential.py,
test_ephemeris.py, test_earth_orientation.py and test_srp_drag.py; here they act
together inside the tether model.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import tether_ocp
from tether_ocp.constants import GM_EARTH_M3_S2
from tether_ocp.forces import (Drag, Geopotential, PointMassGravity, SolarRadiationPressure,
                               ThirdBodyGravity)
from tether_ocp.scenario import ScenarioError

SCENARIOS = Path(__file__).parents[1] / "scenarios"
FIG07 = tether_ocp.load_scenario(SCENARIOS / "fig07_perturbed_baseline.toml")


def _initial(scenario=FIG07):
    model, p, x0 = tether_ocp.prepare(scenario)
    sats = np.asarray(model.to_satellites(0.0, x0, p)).ravel()
    return model, p, x0, sats


def _acceleration(force, model, p, r, v, t=0.0):
    values = dict(zip(model.params.names, (float(value) for value in p)))
    return np.asarray(force.acceleration(ca.DM(r), ca.DM(v), t, values)).ravel()


def _forces_of(model, kind, satellite=1):
    return [f for f in (model.forces1 if satellite == 1 else model.forces2) if isinstance(f, kind)]


def test_force_magnitudes_on_the_baseline_orbit():
    """Each perturbation on satellite 1 at the fig07 epoch: the orders a mission analyst expects."""
    model, p, _, sats = _initial()
    r1, v1 = sats[0:3], sats[3:6]
    (geo,) = _forces_of(model, Geopotential)
    central = -GM_EARTH_M3_S2 * r1 / np.linalg.norm(r1) ** 3
    magnitudes = {"geopotential (non-central)": np.linalg.norm(
        _acceleration(geo, model, p, r1, v1) - central)}
    for body in _forces_of(model, ThirdBodyGravity):
        magnitudes[body.name] = np.linalg.norm(_acceleration(body, model, p, r1, v1))
    (srp,) = _forces_of(model, SolarRadiationPressure)
    (drag,) = _forces_of(model, Drag)
    # the epoch finds the pair in the Earth's shadow: take SRP on the day side as well
    magnitudes["srp (at epoch)"] = np.linalg.norm(_acceleration(srp, model, p, r1, v1))
    magnitudes["srp"] = np.linalg.norm(_acceleration(srp, model, p, -r1, -v1))
    magnitudes["drag"] = np.linalg.norm(_acceleration(drag, model, p, r1, v1))
    for name, value in magnitudes.items():
        print(f"{name:28s} {value:.3e} m/s^2")
    assert 5e-3 < magnitudes["geopotential (non-central)"] < 3e-2  # J2 ~ 1e-2
    assert 3e-7 < magnitudes["moon"] < 3e-6  # ~ 1e-6
    assert 2e-7 < magnitudes["sun"] < 1.5e-6  # ~ 5e-7
    sats_table = FIG07.satellites
    area_to_mass = sats_table.area1_m2 / sats_table.m1_kg
    cannonball = 4.56e-6 * sats_table.cr1 * area_to_mass  # ~1e-7 m/s^2 at 1 AU
    assert magnitudes["srp"] == pytest.approx(cannonball, rel=0.04)  # 1 AU +- 1.7 %, squared
    assert magnitudes["srp (at epoch)"] < 1e-3 * cannonball  # umbra
    # drag: 1/2 rho v_rel^2 Cd A/m with the model's own density and the atmosphere turning
    # with the Earth about its true axis (0.025 deg from the inertial z at this epoch)
    omega = np.asarray(drag.earth_rotation(0.0)).ravel()
    assert np.degrees(np.arccos(omega[2] / np.linalg.norm(omega))) == pytest.approx(0.025,
                                                                                abs=0.001)
    v_rel = v1 - np.cross(omega, r1)
    rho = float(drag.atmosphere.density(ca.DM(r1), 0.0, drag.sun_position))
    expected = 0.5 * rho * np.dot(v_rel, v_rel) * sats_table.cd1 * area_to_mass
    assert magnitudes["drag"] == pytest.approx(expected, rel=1e-6)
    assert 1e-13 < rho < 1e-10  # 400 km


@pytest.fixture(scope="module")
def perturbed_12h():
    runs = {}
    for name in ("fig07_perturbed_baseline", "fig08_perturbed_fig5", "fig09_perturbed_900km"):
        runs[name] = tether_ocp.simulate(tether_ocp.load_scenario(SCENARIOS / f"{name}.toml"))
        s = runs[name].summary()
        print(f"{name}: tension {s['tension_min_N'] * 1e3:.4f} .. {s['tension_max_N'] * 1e3:.4f} "
              f"mN, alpha {s['alpha_min_deg']:.2f} .. {s['alpha_max_deg']:.2f} deg, beta "
              f"{s['beta_min_deg']:.2f} .. {s['beta_max_deg']:.2f} deg, wall {s['wall_s']:.2f} s")
    return runs


def test_fig07_tension_is_maintained(perturbed_12h):
    """Paper Fig. 7: with every perturbation the baseline tether stays taut near 0.144 mN."""
    trajectory = perturbed_12h["fig07_perturbed_baseline"]
    assert trajectory.status == "completed" and trajectory.slack_t_s is None
    assert trajectory.t_s[-1] == 43200.0
    assert 0.1e-3 < trajectory.tension_N.min() and trajectory.tension_N.max() < 0.2e-3
    assert abs(trajectory.tension_N.mean() / 0.1440e-3 - 1) < 0.05


def test_fig08_motion_degraded_tension_maintained(perturbed_12h):
    """Paper Fig. 8: the Fig. 5 motion persists but is no longer the unperturbed one."""
    perturbed = perturbed_12h["fig08_perturbed_fig5"]
    unperturbed = tether_ocp.simulate(tether_ocp.load_scenario(
        SCENARIOS / "fig05_beta20_alphadot.toml").updated({"propagation": {"duration_s": 43200.0}}))
    assert perturbed.slack_t_s is None and perturbed.tension_N.min() > 0.9e-3
    beta_change = np.max(np.abs(perturbed.beta_deg - unperturbed.beta_deg))
    print(f"fig08: largest change of beta from the unperturbed fig05 run {beta_change:.3f} deg")
    assert beta_change > 0.1
    assert np.max(np.abs(perturbed.beta_deg)) < 30


def test_900km_perturbed_stays_above_a_tenth_of_a_millinewton(perturbed_12h):
    """Paper, Fig. 9 text: with perturbations the 900 km tension remains above 0.1 mN."""
    assert perturbed_12h["fig09_perturbed_900km"].tension_N.min() > 0.1e-3


# ------------------------------------------------------------ one force off at a time
_OFF = {
    "geopotential": {"gravity": "point-mass", "degree": None, "order": None},
    "sun": {"third_body": ["moon"]},
    "moon": {"third_body": ["sun"]},
    "srp": {"srp": False},
    "drag": {"drag": False},
}


def _without(scenario, force):
    forces = {**scenario.raw["forces"], **_OFF[force]}
    forces = {key: value for key, value in forces.items() if value is not None}
    return tether_ocp.scenario_from_dict({**scenario.raw, "forces": forces}, scenario.source)


def _estimates(scenario):
    """Expected relative tension change when a force is removed (orders of magnitude).

    Gravitational perturbations act alike (per unit mass) on both satellites: they change the
    orbit, and the tension, 3 n^2 L m1 m2/m, scales as the local gravity gradient, so
    dT/T ~ 3 |a|/g. Surface forces (drag, SRP) differ between the satellites by their area to
    mass ratios: the differential acceleration acts on the tether against the gradient,
    dT/T ~ |a2 - a1| / (3 n^2 L).
    """
    model, p, _, sats = _initial(scenario)
    r1, v1, r2, v2 = sats[0:3], sats[3:6], sats[6:9], sats[9:12]
    radius = np.linalg.norm(r1)
    g = GM_EARTH_M3_S2 / radius**2
    gradient = 3 * GM_EARTH_M3_S2 / radius**3 * scenario.tether.length_m
    (geo,) = _forces_of(model, Geopotential)
    central = PointMassGravity()
    estimates = {"geopotential": 3 * np.linalg.norm(
        _acceleration(geo, model, p, r1, v1) - _acceleration(central, model, p, r1, v1)) / g}
    for body in _forces_of(model, ThirdBodyGravity):
        estimates[body.name] = 3 * np.linalg.norm(_acceleration(body, model, p, r1, v1)) / g
    (drag1,), (drag2,) = _forces_of(model, Drag, 1), _forces_of(model, Drag, 2)
    difference = _acceleration(drag2, model, p, r2, v2) - _acceleration(drag1, model, p, r1, v1)
    estimates["drag"] = np.linalg.norm(difference) / gradient
    sats = scenario.satellites  # radiation pressure in sunlight (the epoch is in the shadow)
    estimates["srp"] = 4.56e-6 * abs(sats.cr2 * sats.area2_m2 / sats.m2_kg
                                     - sats.cr1 * sats.area1_m2 / sats.m1_kg) / gradient
    return estimates


def test_each_force_switched_off_changes_the_tension_by_its_expected_order():
    """One orbit of fig07 with all forces, then with each force off alone."""
    scenario = FIG07.updated({"propagation": {"duration_orbits": 1.0}})
    reference = tether_ocp.simulate(scenario).tension_N
    estimates = _estimates(scenario)
    changes = {}
    for force in _OFF:
        tension = tether_ocp.simulate(_without(scenario, force)).tension_N
        changes[force] = np.max(np.abs(tension - reference)) / np.mean(reference)
        print(f"{force:12s}: max |dT|/T = {changes[force]:.2e}, estimate {estimates[force]:.2e}")
    for force, change in changes.items():
        assert 0.1 < change / estimates[force] < 10, force
    # the Moon's and the Sun's tidal effects stand in the ratio of their tidal fields
    assert changes["moon"] / changes["sun"] == pytest.approx(
        estimates["moon"] / estimates["sun"], rel=0.3)


@pytest.mark.parametrize("forces, key, rule", [
    ({"gravity": "GGM01C", "degree": 95}, "[forces] degree", "above GGM01C's maximum degree 90"),
    ({"gravity": "EGM96", "degree": 71}, "[forces] degree", "above EGM96's maximum degree 70"),
    ({"gravity": "GGM01C", "degree": 12, "order": 13}, "[forces] order", "must be <= degree"),
    ({"gravity": "point-mass", "degree": 12}, "[forces] degree", "spherical-harmonic"),
    ({"third_body": ["sun", "jupiter"]}, "[forces] third_body", '"jupiter" must be one of'),
    ({"third_body": ["sun", "sun"]}, "[forces] third_body", "twice"),
    ({"third_body": "sun"}, "[forces] third_body", "list of strings"),
    ({"drag": True}, "[forces] drag", "must be a string or false"),
    ({"drag": "jacchia"}, "[forces] drag", "must be one of"),
    ({"srp": "yes"}, "[forces] srp", "true or false"),
    ({"gravity": "JGM3"}, "[forces] gravity", "must be one of"),
    ({"gravity": "GGM01C", "degree": 12.5}, "[forces] degree", "integer"),
])
def test_invalid_force_settings_are_named(forces, key, rule):
    with pytest.raises(ScenarioError) as err:
        FIG07.updated({"forces": forces})
    message = str(err.value)
    assert key in message and rule in message and "fig07_perturbed_baseline.toml" in message
    assert "\n" not in message


@pytest.mark.parametrize("key, value", [("area1_m2", 0.0), ("cd2", -1.0), ("cr1", 2.5)])
def test_invalid_surface_properties_are_named(key, value):
    with pytest.raises(ScenarioError, match=rf"\[satellites\] {key}"):
        FIG07.updated({"satellites": {key: value}})
