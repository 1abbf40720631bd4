"""The symbolic model kept with the compiled code: its key says what its expressions depend on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp import model_cache
from tether_ocp.integrators import compiled
from tether_ocp.scenario.schema import data_keys

SCENARIOS = Path(__file__).parents[1] / "scenarios"
FIG07 = tether_ocp.load_scenario(SCENARIOS / "fig07_perturbed_baseline.toml").updated(
    {"propagation": {"duration_s": 3600.0}})

DATA_CHANGES = [  # every data key of the scenario schema, to another valid value
    {"satellites": {"m1_kg": 16.0, "m2_kg": 4.0, "area1_m2": 0.3, "area2_m2": 0.2,
                    "cd1": 2.0, "cd2": 2.1, "cr1": 1.2, "cr2": 1.1}},
    {"tether": {"length_m": 12.0}},
    {"orbit": {"altitude_km": 500.0, "eccentricity": 0.01, "inclination_deg": 60.0,
               "raan_deg": 10.0, "arg_perigee_deg": 5.0, "true_anomaly_deg": 20.0}},
    {"orbit": {"semi_major_axis_km": 6900.0}},
    {"propagation": {"duration_s": 7 * 3600.0, "output_step_s": 60.0, "integrator": "idas",
                     "rtol": 1e-10, "on_slack": "continue"}},
    {"propagation": {"duration_orbits": 2.0, "integrator": "cvodes", "cvodes_method": "bdf"}},
    {"propagation": {"state_correction": "paper", "correction_interval_s": 100.0}},
    {"libration": {"alpha_deg": 5.0}, "name": "another", "description": "another"},
    {"control": {"control_step_s": 2.0, "r": 10.0, "design_forces": "scenario"}},
]


ELSEWHERE = {("tether", "profile"),  # test_profiles_with_as_many_knots_share_a_key
             *(("tether", key) for key in ("stiffness_N", "damping_ratio", "initial_stretch_m"))}
# the elastic line's: test_elastic_lines_of_other_values_share_a_key


def test_every_data_key_is_changed_here():
    """A key the schema marks as data is left out of the key: each must be changed by
    DATA_CHANGES (or its own test), so that one wrongly marked is caught."""
    keys, whole = data_keys()
    marked = {(table, key) for table, names in keys.items() for key in names}
    changed = {(table, key) for change in DATA_CHANGES for table, entries in change.items()
               if isinstance(entries, dict) for key in entries}
    assert marked - changed == ELSEWHERE
    assert set(whole) == {"name", "description", "libration", "uncertainty", "control"}


def _fresh(scenario) -> tether_ocp.RigidTether:
    """The scenario's model built from its forces, whatever is cached."""
    saved = dict(model_cache._CORES)
    model_cache._CORES.clear()
    try:
        return tether_ocp.build_model(scenario)
    finally:
        model_cache._CORES.clear()
        model_cache._CORES.update(saved)


def _key(scenario) -> str:
    """The key build_model gives the scenario's model, which is that of its names."""
    model = _fresh(scenario)
    assert model.structure_key == model_cache.structure_key(scenario.raw, model.params.names)
    return model.structure_key


@pytest.mark.parametrize("change", DATA_CHANGES, ids=lambda c: "+".join(
    f"{table}.{key}" for table, entries in c.items() if isinstance(entries, dict)
    for key in entries) or "name")
def test_what_the_key_leaves_out_changes_no_expression(change):
    """A scenario that differs in values the key leaves out has the same key and the same
    expressions, as long as its parameters have the same names (a span of other ephemeris
    slots has other names, so another key)."""
    other = FIG07.updated(change)
    base, changed = _fresh(FIG07), _fresh(other)
    if base.params.names == changed.params.names:
        assert _key(other) == _key(FIG07)
        assert changed.core.serialize() == base.core.serialize()
    else:
        assert _key(other) != _key(FIG07)


def test_profiles_with_as_many_knots_share_a_key(tmp_path):
    """A [tether] profile's knots are parameters: two files of as many knots (other values,
    other paths, as the deployment's re-simulation writes them) give one key and one model;
    a third with another count another key."""
    from tether_ocp.dynamics.knots import KnotProfile

    def scenario_with(name, lengths):
        t = 100.0 * np.arange(len(lengths))
        KnotProfile(t, lengths, np.zeros(len(lengths)), np.zeros(len(lengths))).to_csv(
            tmp_path / name)
        return FIG07.updated({"tether": {"profile": str(tmp_path / name)}})

    first = scenario_with("a.csv", [1.0, 4.0, 10.0])
    second = scenario_with("b.csv", [2.0, 6.0, 10.0])
    third = scenario_with("c.csv", [1.0, 3.0, 6.0, 10.0])
    assert _key(first) == _key(second) != _key(third)
    assert _fresh(first).core.serialize() == _fresh(second).core.serialize()


def test_elastic_lines_of_other_values_share_a_key():
    """The elastic line's stiffness, damping and initial stretch are parameters: other values
    give one key and one model; a stretch given (a parameter) or left to the static one
    (computed) another key."""
    line = {"model": "elastic", "stiffness_N": 2e4, "damping_ratio": 0.05,
            "initial_stretch_m": 1e-6}
    first = FIG07.updated({"tether": line})
    second = FIG07.updated({"tether": {**line, "stiffness_N": 1e6, "damping_ratio": 0.0,
                                       "initial_stretch_m": -0.01}})
    static = FIG07.updated({"tether": {"model": "elastic", "stiffness_N": 2e4}})
    assert _key(first) == _key(second) != _key(static) != _key(FIG07)
    assert _fresh(first).core.serialize() == _fresh(second).core.serialize()


@pytest.mark.parametrize("change", [
    {"forces": {"degree": 8, "order": 8}},
    {"forces": {"srp": False}},
    {"propagation": {"layout": "satellites"}},
    {"orbit": {"epoch_utc": "2004-08-17T00:00:00"}},
], ids=lambda c: "+".join(f"{t}.{k}" for t, e in c.items() for k in e))
def test_what_shapes_the_expressions_is_in_the_key(change):
    assert _key(FIG07.updated(change)) != _key(FIG07)


def test_a_model_loaded_from_the_cache_is_the_model_built(tmp_path, monkeypatch):
    monkeypatch.setenv("TETHER_OCP_COMPILE", "1")
    monkeypatch.setenv("TETHER_OCP_CACHE", str(tmp_path))
    if compiled.compiler() is None:
        pytest.skip("no C compiler on this machine")
    monkeypatch.setattr(model_cache, "_CORES", {})
    built = tether_ocp.build_model(FIG07)
    assert len(list(tmp_path.glob("build-*/model-*.casadi"))) == 1
    model_cache._CORES.clear()  # another process: the core comes from the file
    loaded = tether_ocp.build_model(FIG07)
    assert loaded.core is not built.core
    for name in ("ode", "tension", "to_satellites", "from_relative", "cm_acceleration",
                 "invariant_errors"):
        assert getattr(loaded, name).serialize() == getattr(built, name).serialize(), name
    assert [ca_sx.serialize() for ca_sx in loaded.central_equations()] == [
        ca_sx.serialize() for ca_sx in built.central_equations()]


def test_a_keyed_model_names_its_functions_by_its_key():
    """The compiled Functions of a model from the cache are keyed by its structure key (the
    key determines the expressions); a model built without one, by its serialization."""
    keyed = tether_ocp.build_model(FIG07)
    assert keyed.structure_key == _key(FIG07)
    assert keyed.identity(keyed.tension) == f"model {keyed.structure_key}: tension"
    from tether_ocp.forces import PointMassGravity
    from tether_ocp.dynamics.length import ConstantLength

    plain = tether_ocp.RigidTether(15.0, 5.0, [PointMassGravity()], [PointMassGravity()],
                                   ConstantLength(10.0))
    assert plain.structure_key is None
    assert plain.identity(plain.tension) == plain.tension.serialize()
