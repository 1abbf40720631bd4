"""Unit tests of tether_ocp.scenario: shipped files, unit conversion, every validation rule."""

import copy
import json
import math
from datetime import datetime
from pathlib import Path

import pytest

from tether_ocp.constants import GM_EARTH_M3_S2, R_EARTH_M
from tether_ocp.scenario import (
    Forces,
    Scenario,
    ScenarioError,
    load_scenario,
    parse_override,
    scenario_from_dict,
)
from toml_text import toml_document

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
SHIPPED = sorted(SCENARIO_DIR.glob("*.toml"))

BASE = {
    "name": "test_case",
    "satellites": {"m1_kg": 15.0, "m2_kg": 5.0},
    "tether": {"length_m": 10.0},
    "orbit": {"epoch_utc": "2004-08-16T00:00:00", "altitude_km": 400.0, "inclination_deg": 51.0},
    "propagation": {"duration_orbits": 3.0, "output_step_s": 10.0},
}


DELETE = object()


def _modified(changes):
    """BASE with ``changes`` applied: {table: {key: value or DELETE}}, table DELETE, top keys."""
    data = copy.deepcopy(BASE)
    for table, value in changes.items():
        if value is DELETE:
            del data[table]
        elif isinstance(value, dict) and isinstance(data.get(table), dict):
            for key, item in value.items():
                if item is DELETE:
                    del data[table][key]
                else:
                    data[table][key] = item
        else:
            data[table] = value
    return data


def _load(tmp_path, data, name="case.toml"):
    path = tmp_path / name
    path.write_text(toml_document(data))
    return load_scenario(path)


def _error(tmp_path, changes):
    with pytest.raises(ScenarioError) as info:
        _load(tmp_path, _modified(changes))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(tmp_path / "case.toml") + ": ")
    return message


# --------------------------------------------------------------------------- shipped files


PAPER_CASES_3_ORBITS = {
    "fig03_baseline_400km", "fig04_alpha20", "fig04_beta20", "fig05_beta20_alphadot",
    "fig06_alphadot", "fig06_betadot", "fig09_baseline_900km",
}


def test_all_shipped_scenarios_are_present():
    names = {p.stem for p in SHIPPED}
    assert names >= PAPER_CASES_3_ORBITS | {
        "slack_retrograde_alphadot", "fig10_state_correction", "fig07_perturbed_baseline",
        "fig08_perturbed_fig5", "fig09_perturbed_900km", "deploy_10m", "deploy_10m_perturbed",
        "retrieve_10m", "damp_libration_10m", "deploy_10m_closed_loop"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_loads(path):
    sc = load_scenario(path)
    assert isinstance(sc, Scenario)
    assert sc.name == path.stem
    assert ("AIAA 2004-5311 Fig." in sc.description
            or path.stem.startswith(("slack", "deploy", "damp", "retrieve")))
    retrieved = 0.5 if path.stem.startswith("retrieve") else 10.0  # a retrieval's L_f
    assert (sc.satellites.m1_kg, sc.satellites.m2_kg, sc.tether.length_m) == (15.0, 5.0, retrieved)
    assert sc.orbit.eccentricity == 0.0
    assert sc.orbit.inclination_rad == pytest.approx(math.radians(51.0))
    assert sc.orbit.epoch == datetime(2004, 8, 16)
    every_force = "perturbed" in path.stem or path.stem.endswith("closed_loop")
    assert sc.forces.gravity == ("GGM01C" if every_force else "point-mass")
    # the paper's cases run at the default; fig10 shows the correction against IDAS's drift
    expected = ("idas", 3e-13) if path.stem.startswith("fig10") else ("auto", 1e-14)
    assert (sc.propagation.integrator, sc.propagation.rtol) == expected
    if path.stem in PAPER_CASES_3_ORBITS:
        assert sc.propagation.output_step_s == 10.0
        assert sc.raw["propagation"]["duration_orbits"] == 3.0
    altitude_km = 900.0 if path.stem.startswith("fig09") else 400.0
    assert sc.orbit.semi_major_axis_m == pytest.approx(R_EARTH_M + altitude_km * 1e3, rel=1e-15)


def test_fig03_values_converted_to_si():
    sc = load_scenario(SCENARIO_DIR / "fig03_baseline_400km.toml")
    a = 6778.1363e3
    assert sc.orbit.semi_major_axis_m == pytest.approx(a, rel=1e-15)
    period = 2 * math.pi * math.sqrt(a**3 / GM_EARTH_M3_S2)
    assert sc.propagation.duration_s == pytest.approx(3 * period, rel=1e-14)
    assert sc.propagation.duration_s == pytest.approx(16660.87, abs=0.01)
    assert sc.orbit.epoch_utc == "2004-08-16T00:00:00"
    assert (sc.orbit.raan_rad, sc.orbit.arg_perigee_rad, sc.orbit.true_anomaly_rad) == (0, 0, 0)
    lib = sc.libration
    assert (lib.alpha_rad, lib.beta_rad, lib.alpha_dot_rad_s, lib.beta_dot_rad_s) == (0, 0, 0, 0)
    assert sc.source == str(SCENARIO_DIR / "fig03_baseline_400km.toml")


def test_angles_and_rates_converted():
    sc = load_scenario(SCENARIO_DIR / "fig05_beta20_alphadot.toml")
    assert sc.libration.beta_rad == pytest.approx(math.radians(20.0))
    assert sc.libration.alpha_dot_rad_s == 0.005
    assert sc.libration.alpha_rad == 0.0


# --------------------------------------------------------------------------- valid variants


def test_defaults_when_optional_tables_and_keys_are_absent(tmp_path):
    sc = _load(tmp_path, BASE)
    assert sc.description == ""
    assert sc.forces == Forces("point-mass") and not sc.forces.perturbed
    assert (sc.satellites.area1_m2, sc.satellites.area2_m2, sc.satellites.cd1,
            sc.satellites.cr2) == (0.25, 0.10, 2.2, 1.3)
    assert sc.libration.alpha_rad == sc.libration.beta_dot_rad_s == 0.0
    p = sc.propagation
    assert (p.integrator, p.cvodes_method, p.rtol, p.on_slack, p.layout) == (
        "auto", "adams", 1e-14, "stop", "relative",
    )
    assert sc.raw["libration"]["beta_deg"] == 0.0 and "rtol" not in sc.raw["propagation"]
    # the default tolerance follows the integrator, also when it is changed later
    for integrator, rtol in (("idas", 3e-13), ("cvodes", 3e-13), ("dop853", 1e-14),
                             ("taylor", 1e-14)):
        assert sc.updated({"propagation": {"integrator": integrator}}).propagation.rtol == rtol
    given = sc.updated({"propagation": {"rtol": 1e-10}})
    assert given.updated({"propagation": {"integrator": "idas"}}).propagation.rtol == 1e-10


def test_ints_accepted_for_floats(tmp_path):
    sc = _load(tmp_path, _modified({"satellites": {"m1_kg": 15}, "propagation": {"duration_orbits": 3}}))
    assert sc.satellites.m1_kg == 15.0 and isinstance(sc.satellites.m1_kg, float)


def test_semi_major_axis_and_duration_seconds(tmp_path):
    data = _modified({
        "orbit": {"altitude_km": DELETE, "semi_major_axis_km": 7000.0, "eccentricity": 0.01},
        "propagation": {"duration_orbits": DELETE, "duration_s": 600.0},
    })
    sc = _load(tmp_path, data)
    assert sc.orbit.semi_major_axis_m == 7.0e6
    assert sc.orbit.eccentricity == 0.01
    assert sc.propagation.duration_s == 600.0


def test_epoch_with_offset_stored_as_naive_utc(tmp_path):
    sc = _load(tmp_path, _modified({"orbit": {"epoch_utc": "2004-08-16T02:30:00+02:00"}}))
    assert sc.orbit.epoch == datetime(2004, 8, 16, 0, 30)
    assert sc.orbit.epoch.tzinfo is None
    assert sc.orbit.epoch_utc == "2004-08-16T02:30:00+02:00"


def test_scenario_from_dict_default_source():
    sc = scenario_from_dict(BASE)
    assert sc.source == "<dict>"
    with pytest.raises(ScenarioError, match=r"^<dict>: \[tether\] length_m = 0.0: must be > 0$"):
        scenario_from_dict(_modified({"tether": {"length_m": 0.0}}))


# --------------------------------------------------------------------------- bad input


def test_message_format_exact(tmp_path):
    message = _error(tmp_path, {"satellites": {"m1_kg": -1.0}})
    assert message == f"{tmp_path / 'case.toml'}: [satellites] m1_kg = -1.0: must be > 0"


def test_unknown_key_lists_valid_keys(tmp_path):
    message = _error(tmp_path, {"orbit": {"altitude": 400.0}})
    assert "unknown key [orbit] altitude; valid keys: altitude_km, arg_perigee_deg," in message
    assert "true_anomaly_deg" in message


def test_unknown_table_lists_valid_tables(tmp_path):
    message = _error(tmp_path, {"orbits": {"altitude_km": 400.0}})
    assert ("unknown key orbits; valid keys: control, deployment, description, forces, libration, name, "
            "orbit," in message)


def test_unknown_top_level_key(tmp_path):
    assert "unknown key title" in _error(tmp_path, {"title": "x"})


def test_missing_required_key(tmp_path):
    message = _error(tmp_path, {"satellites": {"m1_kg": DELETE}})
    assert "missing required key [satellites] m1_kg" in message


def test_missing_required_top_level_key(tmp_path):
    assert "missing required key name" in _error(tmp_path, {"name": DELETE})


def test_missing_required_table(tmp_path):
    message = _error(tmp_path, {"tether": DELETE})
    assert "missing required table [tether]" in message and "length_m" in message


def test_empty_name(tmp_path):
    assert 'name = "  ": must not be empty' in _error(tmp_path, {"name": "  "})


def test_string_where_number_expected(tmp_path):
    message = _error(tmp_path, {"satellites": {"m2_kg": "5"}})
    assert '[satellites] m2_kg = "5": must be a number' in message


def test_bool_is_not_a_number(tmp_path):
    assert "[tether] length_m = true: must be a number" in _error(tmp_path, {"tether": {"length_m": True}})


def test_number_where_string_expected(tmp_path):
    message = _error(tmp_path, {"propagation": {"integrator": 3}})
    assert "[propagation] integrator = 3: must be a string" in message


def test_unquoted_datetime_is_not_a_string(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(toml_document(BASE).replace('"2004-08-16T00:00:00"', "2004-08-16T00:00:00"))
    with pytest.raises(ScenarioError, match=r"\[orbit\] epoch_utc = .*must be a string") as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_value_where_table_expected(tmp_path):
    assert "satellites = 5: must be a table" in _error(tmp_path, {"satellites": 5})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_rejected(tmp_path, value):
    message = _error(tmp_path, {"libration": {"alpha_deg": value}})
    assert "[libration] alpha_deg" in message and "must be a finite number" in message


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("satellites", "m1_kg", 0.0),
        ("satellites", "m2_kg", -5.0),
        ("tether", "length_m", -10.0),
        ("propagation", "output_step_s", 0.0),
        ("propagation", "duration_orbits", -3.0),
    ],
)
def test_must_be_positive(tmp_path, table, key, value):
    message = _error(tmp_path, {table: {key: value}})
    assert f"[{table}] {key} = {value!r}: must be > 0" in message


def test_duration_s_must_be_positive(tmp_path):
    changes = {"propagation": {"duration_orbits": DELETE, "duration_s": 0}}
    assert "[propagation] duration_s = 0.0: must be > 0" in _error(tmp_path, changes)


def test_semi_major_axis_must_be_positive(tmp_path):
    changes = {"orbit": {"altitude_km": DELETE, "semi_major_axis_km": -7000.0}}
    assert "[orbit] semi_major_axis_km = -7000.0: must be > 0" in _error(tmp_path, changes)


@pytest.mark.parametrize("value", [1.0, -0.1, 1.5])
def test_eccentricity_range(tmp_path, value):
    message = _error(tmp_path, {"orbit": {"eccentricity": value}})
    assert f"[orbit] eccentricity = {value!r}: must be in [0, 1)" in message


def test_perigee_below_surface(tmp_path):
    message = _error(tmp_path, {"orbit": {"eccentricity": 0.1}})
    # a = 6778.1363 km, perigee radius 6100.32267 km: 278.0 km below R_EARTH_M
    assert "[orbit] altitude_km = 400.0" in message and "[orbit] eccentricity = 0.1" in message
    assert "perigee altitude -277.814 km is below the Earth's surface" in message


def test_negative_altitude_is_below_surface(tmp_path):
    message = _error(tmp_path, {"orbit": {"altitude_km": -10.0}})
    assert "[orbit] altitude_km = -10.0" in message and "perigee altitude -10.000 km" in message


def test_output_step_longer_than_duration(tmp_path):
    changes = {"propagation": {"duration_orbits": DELETE, "duration_s": 100.0, "output_step_s": 200.0}}
    message = _error(tmp_path, changes)
    assert "[propagation] output_step_s = 200.0: must be <= the duration (100 s)" in message


@pytest.mark.parametrize("value", [0.0, -1e-10, 1.0])
def test_rtol_range(tmp_path, value):
    message = _error(tmp_path, {"propagation": {"rtol": value}})
    assert f"[propagation] rtol = {value!r}: must be in (0, 1)" in message


@pytest.mark.parametrize(
    ("table", "key", "valid"),
    [
        ("propagation", "integrator", '"auto", "idas", "cvodes", "dop853", "taylor"'),
        ("propagation", "cvodes_method", '"adams", "bdf"'),
        ("propagation", "on_slack", '"stop", "continue"'),
        ("propagation", "layout", '"relative", "satellites"'),
        ("forces", "gravity", '"point-mass"'),
    ],
)
def test_unknown_choice_lists_valid_names(tmp_path, table, key, valid):
    message = _error(tmp_path, {table: {key: "bogus"}})
    assert f'[{table}] {key} = "bogus": must be one of {valid}' in message


def test_altitude_and_semi_major_axis_both(tmp_path):
    message = _error(tmp_path, {"orbit": {"semi_major_axis_km": 6778.0}})
    assert "[orbit] altitude_km = 400.0 and [orbit] semi_major_axis_km = 6778.0" in message
    assert "give only one of them" in message


def test_altitude_and_semi_major_axis_neither(tmp_path):
    message = _error(tmp_path, {"orbit": {"altitude_km": DELETE}})
    assert "missing key [orbit] altitude_km or [orbit] semi_major_axis_km: give exactly one" in message


def test_duration_both(tmp_path):
    message = _error(tmp_path, {"propagation": {"duration_s": 100.0}})
    assert "[propagation] duration_s = 100.0 and [propagation] duration_orbits = 3.0" in message


def test_duration_neither(tmp_path):
    message = _error(tmp_path, {"propagation": {"duration_orbits": DELETE}})
    assert "missing key [propagation] duration_s or [propagation] duration_orbits" in message


@pytest.mark.parametrize("value", ["16 Aug 2004", "2004-13-01T00:00:00", ""])
def test_bad_epoch(tmp_path, value):
    message = _error(tmp_path, {"orbit": {"epoch_utc": value}})
    assert f"[orbit] epoch_utc = {json.dumps(value)}: must be an ISO 8601 date-time" in message


@pytest.mark.parametrize("value", [90.5, -91.0])
def test_beta_range(tmp_path, value):
    message = _error(tmp_path, {"libration": {"beta_deg": value}})
    assert f"[libration] beta_deg = {value!r}: must be in [-90, 90]" in message


@pytest.mark.parametrize("value", [-1.0, 180.5])
def test_inclination_range(tmp_path, value):
    message = _error(tmp_path, {"orbit": {"inclination_deg": value}})
    assert f"[orbit] inclination_deg = {value!r}: must be in [0, 180]" in message


def test_toml_syntax_error(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[satellites]\nm1_kg = = 3\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: TOML syntax error: ") and "line 3" in message
    assert "\n" not in message


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message == f"{path}: cannot read scenario file: No such file or directory"


def test_not_a_mapping():
    with pytest.raises(ScenarioError, match=r"^x: a scenario must be a table"):
        scenario_from_dict([1, 2], source="x")


# --------------------------------------------------------------------------- overrides


@pytest.fixture
def fig03():
    return load_scenario(SCENARIO_DIR / "fig03_baseline_400km.toml")


def test_updated_duration_s_replaces_duration_orbits(fig03):
    sc = fig03.updated({"propagation": {"duration_s": 100.0}})
    assert sc.propagation.duration_s == 100.0
    assert "duration_orbits" not in sc.raw["propagation"]
    assert sc.propagation.output_step_s == 10.0 and sc.orbit == fig03.orbit
    assert fig03.raw["propagation"]["duration_orbits"] == 3.0  # original untouched
    assert sc.source == fig03.source


def test_updated_semi_major_axis_replaces_altitude(fig03):
    sc = fig03.updated({"orbit": {"semi_major_axis_km": 7000.0}})
    assert sc.orbit.semi_major_axis_m == 7.0e6
    assert "altitude_km" not in sc.raw["orbit"]


def test_updated_both_of_a_pair_is_rejected(fig03):
    with pytest.raises(ScenarioError, match="give only one of them"):
        fig03.updated({"propagation": {"duration_s": 1.0e3, "duration_orbits": 1.0}})


def test_updated_keeps_other_keys_and_adds_new(fig03):
    sc = fig03.updated({"propagation": {"integrator": "cvodes"}, "libration": {"alpha_deg": 10}})
    assert sc.propagation.integrator == "cvodes"
    assert sc.libration.alpha_rad == pytest.approx(math.radians(10.0))
    assert sc.propagation.duration_s == fig03.propagation.duration_s


def test_bad_override_rejected_with_file_and_key(fig03):
    with pytest.raises(ScenarioError) as info:
        fig03.updated({"satellites": {"m1_kg": -1.0}})
    assert str(info.value) == f"{fig03.source}: [satellites] m1_kg = -1.0: must be > 0"


def test_override_unknown_key_lists_valid_keys(fig03):
    with pytest.raises(ScenarioError) as info:
        fig03.updated({"propagation": {"duraton_s": 5.0}})
    message = str(info.value)
    assert message.startswith(fig03.source)
    assert "unknown key [propagation] duraton_s; valid keys: correction_interval_s, cvodes_method," in message


def test_override_output_step_checked_against_new_duration(fig03):
    with pytest.raises(ScenarioError, match=r"\[propagation\] output_step_s = 10.0: must be <="):
        fig03.updated({"propagation": {"duration_s": 5.0}})


def test_load_scenario_with_overrides():
    path = SCENARIO_DIR / "fig04_alpha20.toml"
    sc = load_scenario(path, {"propagation": {"duration_s": 3600.0, "rtol": 1e-8}})
    assert sc.propagation.duration_s == 3600.0 and sc.propagation.rtol == 1e-8
    with pytest.raises(ScenarioError, match=r"fig04_alpha20.toml: \[propagation\] rtol = 0.0"):
        load_scenario(path, {"propagation": {"rtol": 0.0}})


def test_updated_requires_a_mapping(fig03):
    with pytest.raises(ScenarioError, match="overrides must be a table"):
        fig03.updated(["propagation.duration_s=1"])


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("propagation.duration_s=3600", {"propagation": {"duration_s": 3600}}),
        ("propagation.rtol = 1e-9", {"propagation": {"rtol": 1e-9}}),
        ("propagation.integrator=cvodes", {"propagation": {"integrator": "cvodes"}}),
        ("forces.gravity=point-mass", {"forces": {"gravity": "point-mass"}}),
        ('name="my case"', {"name": "my case"}),
        ("orbit.epoch_utc=2004-08-16T12:00:00", {"orbit": {"epoch_utc": "2004-08-16T12:00:00"}}),
        ("satellites.m1_kg=true", {"satellites": {"m1_kg": True}}),
    ],
)
def test_parse_override(text, expected):
    assert parse_override(text) == expected


@pytest.mark.parametrize(
    "text",
    ["propagation.duration_s", "=3", "propagation..duration_s=1", "propagation.duration_s=",
     "a b.c=1", "name=my case", "x.y=[1, 2", "x.y=1\nz=2"],
)
def test_parse_override_bad_syntax(text):
    with pytest.raises(ScenarioError) as info:
        parse_override(text)
    assert str(info.value).startswith("override ")
    assert "\n" not in str(info.value)


def test_parse_override_feeds_updated(fig03):
    sc = fig03.updated(parse_override("propagation.duration_s=600"))
    assert sc.propagation.duration_s == 600.0
    with pytest.raises(ScenarioError, match=r"\[propagation\] layout = \"rel\": must be one of"):
        fig03.updated(parse_override("propagation.layout=rel"))


# --------------------------------------------------------------------------- physical domain
PERTURBED = {"forces": {"gravity": "GGM01C", "third_body": ["sun", "moon"], "srp": True,
                        "drag": "harris-priester"}}


@pytest.mark.parametrize(
    ("changes", "label", "rule"),
    [
        ({"tether": {"length_m": 1e30}}, "[tether] length_m = 1e+30",
         "must be <= 0.001 of the perigee radius (6778.14 m here): the model is a short tether"),
        ({"tether": {"length_m": 6779.0}}, "[tether] length_m = 6779.0", "of the perigee radius"),
        ({"tether": {"length_m": 1e-3}}, "[tether] length_m = 0.001",
         "must be >= 0.01 (m: the satellites are point masses"),
        ({"orbit": {"altitude_km": 1e9}}, "[orbit] altitude_km = 1000000000.0 with [orbit] "
         "eccentricity = 0.0", "apogee 1.00001e+09 km from the Earth's centre is beyond 290000 km"),
        ({"orbit": {"altitude_km": DELETE, "semi_major_axis_km": 200000.0, "eccentricity": 0.5}},
         "[orbit] semi_major_axis_km = 200000.0", "apogee 300000 km from the Earth's centre"),
        ({**PERTURBED, "orbit": {"altitude_km": 90.0}}, '[forces] drag = "harris-priester"',
         "the perigee altitude 90 km is below 100 km"),
        ({"satellites": {"m1_kg": 1e-4}}, "[satellites] m1_kg = 0.0001",
         "must be in [0.001, 1e+07] (kg:"),
        ({"satellites": {"m2_kg": 1e30}}, "[satellites] m2_kg = 1e+30", "must be in [0.001, 1e+07]"),
        ({"satellites": {"area2_m2": 600.0}}, "[satellites] area2_m2 = 600.0",
         "gives area2_m2 / m2_kg = 120 m^2/kg: at most 100 m^2/kg"),
        ({"satellites": {"cd1": 1e300}}, "[satellites] cd1 = 1e+300", "must be in [0, 10]"),
        ({"libration": {"alpha_dot_rad_s": 100.0}}, "[libration] alpha_dot_rad_s = 100.0",
         "must be in [-10, 10]"),
        ({"libration": {"beta_dot_rad_s": -1e300}}, "[libration] beta_dot_rad_s = -1e+300",
         "must be in [-10, 10]"),
        ({**PERTURBED, "orbit": {"epoch_utc": "2300-01-01T00:00:00"}},
         '[orbit] epoch_utc = "2300-01-01T00:00:00"',
         "the run (2300-01-01T00:00:00 to 2300-01-01T04:37:40.870239 UTC) leaves DE405, which "
         "covers 1599-12-10 to 2201-02-19"),
        ({"forces": {"third_body": ["moon"]}, "orbit": {"epoch_utc": "1500-01-01T00:00:00"}},
         '[orbit] epoch_utc = "1500-01-01T00:00:00"', "leaves DE405"),
        ({"forces": {"gravity": "EGM96"}, "orbit": {"epoch_utc": "2040-01-01T00:00:00"}},
         '[orbit] epoch_utc = "2040-01-01T00:00:00"',
         "leaves the installed ERFA's leap-second table (1960-01-01 to 2028-12-31): TAI - UTC"),
        ({"forces": {"drag": "exponential"}, "orbit": {"epoch_utc": "1959-12-31T23:00:00"}},
         '[orbit] epoch_utc = "1959-12-31T23:00:00"', "leap-second table"),
        ({"forces": {"srp": True}, "orbit": {"epoch_utc": "2028-12-31T20:00:00"}},
         '[orbit] epoch_utc = "2028-12-31T20:00:00"', "to 2029-01-01T00:37:40.870239 UTC) leaves"),
        ({"orbit": {"epoch_utc": "0001-01-01T00:00:00+01:00"}},
         '[orbit] epoch_utc = "0001-01-01T00:00:00+01:00"', "must be an ISO 8601 date-time"),
        ({"propagation": {"duration_orbits": DELETE, "duration_s": 1e300}},
         "[propagation] duration_s = 1e+300", "is longer than 31622400 s (366 days)"),
        ({"propagation": {"duration_orbits": 1e308}}, "[propagation] duration_orbits = 1e+308",
         "the run of inf s is longer"),
        ({"propagation": {"output_step_s": 1e-300}}, "[propagation] output_step_s = 1e-300",
         "outputs over 16660.9 s: at most 1,000,000"),
        ({"propagation": {"rtol": 1e-300}}, "[propagation] rtol = 1e-300",
         'must be >= 1e-18 with integrator "auto"'),
        ({"propagation": {"rtol": 1e-17, "integrator": "cvodes"}}, "[propagation] rtol = 1e-17",
         'must be >= 1e-16 with integrator "cvodes"'),
    ],
)
def test_what_the_model_and_its_data_cannot_serve(tmp_path, changes, label, rule):
    message = _error(tmp_path, changes)
    assert f"{label}: " in message or f"{label} with" in message
    assert rule in message


@pytest.mark.parametrize(
    "changes",
    [
        {"tether": {"length_m": 6778.0}},  # just inside 1e-3 of the perigee radius
        {"tether": {"length_m": 0.01}},
        {"orbit": {"altitude_km": 283000.0}},  # apogee 289 378 km
        {"forces": {"third_body": ["moon"]}, "orbit": {"epoch_utc": "2028-12-31T19:00:00"}},
        {"orbit": {"epoch_utc": "2300-01-01T00:00:00"}},  # point mass: no epoch-dependent data
        {"forces": {"gravity": "GGM01C"}, "orbit": {"epoch_utc": "1960-01-01T00:00:00"}},
        {**PERTURBED, "orbit": {"altitude_km": 100.0}},
        {"propagation": {"rtol": 1e-16, "integrator": "idas"}},
        {"propagation": {"duration_orbits": DELETE, "duration_s": 366 * 86400.0,
                         "output_step_s": 100.0}},
    ],
)
def test_the_edges_of_the_domain_are_inside(tmp_path, changes):
    assert isinstance(_load(tmp_path, _modified(changes)), Scenario)
