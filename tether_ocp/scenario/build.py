"""From the validated raw tables to the :class:`~tether_ocp.scenario.types.Scenario`: units,
the rules that tie keys and tables together, and the public entry points."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from datetime import date, datetime, time, timedelta
from os import PathLike
from pathlib import Path
from typing import Any

from tether_ocp.constants import GM_EARTH_M3_S2, R_EARTH_M
from tether_ocp.dynamics.knots import ProfileError, read_profile
from tether_ocp.environment.ephemeris import coverage_utc
from tether_ocp.environment.gravity_models import load_gravity_model
from tether_ocp.environment.timescales import utc_table_range
from tether_ocp.integrators.registry import default_rtol, rtol_floor
from tether_ocp.scenario.schema import BARE_KEY, BARE_WORD, error, fmt, parse_epoch, validate
from tether_ocp.scenario.types import (DEPLOYMENT_HORIZON_ORBITS, MAX_APOGEE_RADIUS_M,
                                       MAX_AREA_TO_MASS_M2_KG, MAX_DURATION_S, MAX_OUTPUTS,
                                       MAX_TETHER_FRACTION, MIN_DRAG_PERIGEE_KM, RELEASE_VALUES,
                                       Control, Deployment,
                                       Distribution, Forces, Libration, Orbit, Propagation,
                                       Satellites, Scenario, ScenarioError, Tether,
                                       MeasurementNoise, TrackingWeights, Uncertainty)

def _build_orbit(raw: dict, source: str) -> Orbit:
    if "altitude_km" in raw:
        a_key = "altitude_km"
        a_m = R_EARTH_M + raw["altitude_km"] * 1e3
    else:
        a_key = "semi_major_axis_km"
        a_m = raw["semi_major_axis_km"] * 1e3
    e = raw["eccentricity"]
    perigee_alt_km = (a_m * (1.0 - e) - R_EARTH_M) / 1e3
    if perigee_alt_km < 0.0:
        raise ScenarioError(
            f"{source}: [orbit] {a_key} = {fmt(raw[a_key])} with [orbit] eccentricity = {fmt(e)}: "
            f"perigee altitude {perigee_alt_km:.3f} km is below the Earth's surface"
        )
    apogee_m = a_m * (1.0 + e)
    if apogee_m > MAX_APOGEE_RADIUS_M:
        raise ScenarioError(
            f"{source}: [orbit] {a_key} = {fmt(raw[a_key])} with [orbit] eccentricity = {fmt(e)}: "
            f"apogee {apogee_m / 1e3:.6g} km from the Earth's centre is beyond "
            f"{MAX_APOGEE_RADIUS_M / 1e3:.6g} km, the Moon's closest perigee less its sphere of "
            "influence: there the Earth no longer dominates the orbit"
        )
    return Orbit(
        epoch_utc=raw["epoch_utc"],
        epoch=parse_epoch(raw["epoch_utc"]),
        semi_major_axis_m=a_m,
        eccentricity=e,
        inclination_rad=math.radians(raw["inclination_deg"]),
        raan_rad=math.radians(raw["raan_deg"]),
        arg_perigee_rad=math.radians(raw["arg_perigee_deg"]),
        true_anomaly_rad=math.radians(raw["true_anomaly_deg"]),
    )


def _build_propagation(raw: dict, semi_major_axis_m: float, source: str) -> Propagation:
    period_s = 2.0 * math.pi * math.sqrt(semi_major_axis_m**3 / GM_EARTH_M3_S2)
    duration_key = "duration_s" if "duration_s" in raw else "duration_orbits"
    if "duration_s" in raw:
        duration_s = raw["duration_s"]
    else:  # a min-time deployment without a duration has the default horizon
        duration_s = raw.get("duration_orbits", DEPLOYMENT_HORIZON_ORBITS) * period_s
    if not duration_s <= MAX_DURATION_S:
        rule = (f"the run of {duration_s:.6g} s is longer than {MAX_DURATION_S:.0f} s (366 days): "
                "the Earth orientation and the ephemeris cover the whole run, segment by "
                "segment; split it")
        raise error(source, "propagation", duration_key, raw[duration_key], rule)
    if raw["output_step_s"] > duration_s:
        rule = f"must be <= the duration ({duration_s:.6g} s)"
        raise error(source, "propagation", "output_step_s", raw["output_step_s"], rule)
    if duration_s / raw["output_step_s"] > MAX_OUTPUTS:
        rule = (f"gives {duration_s / raw['output_step_s']:.3g} outputs over {duration_s:.6g} s: "
                f"at most {MAX_OUTPUTS:,} (each holds ~2 kB of results in memory)")
        raise error(source, "propagation", "output_step_s", raw["output_step_s"], rule)
    rtol = raw.get("rtol", default_rtol(raw["integrator"]))
    floor = rtol_floor(raw["integrator"])
    if rtol < floor:
        rule = (f"must be >= {floor:g} with integrator {fmt(raw['integrator'])}: tighter than "
                "double precision can hold (SUNDIALS stops at 1e-16, the one-step methods "
                "at 1e-18)")
        raise error(source, "propagation", "rtol", rtol, rule)
    interval = raw.get("correction_interval_s", raw["output_step_s"])
    multiple = interval / raw["output_step_s"]
    if abs(multiple - round(multiple)) > 1e-9 * multiple or round(multiple) < 1:
        rule = f"must be a whole multiple of output_step_s ({raw['output_step_s']:g} s)"
        raise error(source, "propagation", "correction_interval_s", interval, rule)
    return Propagation(
        duration_s=duration_s,
        output_step_s=raw["output_step_s"],
        integrator=raw["integrator"],
        cvodes_method=raw["cvodes_method"],
        rtol=rtol,
        on_slack=raw["on_slack"],
        layout=raw["layout"],
        state_correction=raw["state_correction"],
        correction_interval_s=interval,
        rtol_named="rtol" in raw,
    )


ELASTIC_KEYS = ("stiffness_N", "damping_ratio", "initial_stretch_m")
"""The keys of an elastic line; refused with another [tether] model."""


def _build_tether(raw: dict, source: str, final_length_m: float | None,
                  duration_s: float) -> Tether:
    """The tether: constant length_m, or the profile file (relative to the scenario file)
    whose final length length_m (if given) must equal; and its model's keys."""
    line = _line_keys(raw, source)
    if "profile" not in raw:
        if "length_m" in raw:
            return Tether(raw["length_m"], **line)
        if final_length_m is not None:
            return Tether(final_length_m, **line)
        raise ScenarioError(f"{source}: missing required key [tether] length_m (or give "
                            "[tether] profile, or [deployment] final_length_m)")
    name = raw["profile"]
    path = Path(name)
    if not path.is_absolute() and Path(source).is_file():
        path = Path(source).parent / path
    try:
        profile = read_profile(path)
    except ProfileError as err:
        raise error(source, "tether", "profile", name, str(err)) from None
    final = profile.final_length_m
    if "length_m" in raw and not math.isclose(raw["length_m"], final, rel_tol=1e-9):
        raise error(source, "tether", "length_m", raw["length_m"],
                    f"must equal the final length of [tether] profile ({final:.9g} m); "
                    "or leave it out")
    if duration_s > profile.end_s and not profile.settles():
        rule = (f"the last knot (t_s = {profile.end_s:g}) has length_rate_m_s or "
                "length_accel_m_s2 != 0, but L stays constant after it and the propagation "
                f"runs on to {duration_s:g} s: end the profile at rest or shorten the duration")
        raise error(source, "tether", "profile", name, rule)
    return Tether(final, profile, **line)


def _check_line(raw: dict, tether: Tether, source: str) -> None:
    """The rigid line's own options: the state correction (onto its constraints) and the
    state layout."""
    if tether.model == "rigid":
        return
    for key, off in (("state_correction", "off"), ("layout", "relative")):
        given = raw["propagation"][key]
        if given != off:
            raise error(source, "propagation", key, given,
                        f'applies to model = "rigid" (its length constraint); model = '
                        f'"{tether.model}" has none: leave it out')


def _line_keys(raw: dict, source: str) -> dict:
    """The model and its keys: stiffness_N required for an elastic line (damping_ratio 0 by
    default, initial_stretch_m the static stretch), none of them for a rigid one."""
    model = raw["model"]
    if model != "elastic":
        for key in ELASTIC_KEYS:
            if key in raw:
                raise error(source, "tether", key, raw[key],
                            f'applies to model = "elastic" only, not to model = "{model}"')
        return {"model": model}
    if "stiffness_N" not in raw:
        raise ScenarioError(f'{source}: missing required key [tether] stiffness_N (the axial '
                            'stiffness EA in N, > 0) with [tether] model = "elastic"')
    return {"model": model, "stiffness_N": raw["stiffness_N"],
            "damping_ratio": raw.get("damping_ratio", 0.0),
            "initial_stretch_m": raw.get("initial_stretch_m")}


LENGTH_FLOOR = 1e-3
"""Without ``min_length_m``, L is kept >= LENGTH_FLOOR times the shorter of L0 and L_f."""


def _build_deployment(raw: dict, tether_length_m: float | None, libration: dict,
                      source: str) -> Deployment:
    final = raw.get("final_length_m", tether_length_m)
    if final is None:
        raise ScenarioError(f"{source}: missing key [deployment] final_length_m (or give "
                            "[tether] length_m)")
    if tether_length_m is not None and not math.isclose(final, tether_length_m,
                                                        rel_tol=1e-9):
        raise error(source, "deployment", "final_length_m", final,
                     f"must equal [tether] length_m ({tether_length_m:g} m) when both are "
                     "given")
    initial = raw["initial_length_m"]
    manoeuvre = ("deployment" if final > initial else
                 "retrieval" if final < initial else "damping")
    if manoeuvre == "damping" and not any(libration.values()):
        raise error(source, "deployment", "final_length_m", final,
                    "equals initial_length_m and [libration] starts at rest on the local "
                    "vertical: nothing to deploy, retrieve or damp (give a [libration] start "
                    "to damp it)")
    rate = _initial_rate(raw, manoeuvre, source)
    max_rate = raw["max_rate_m_s"]
    for key, value in (("ejection_speed_m_s" if "ejection_speed_m_s" in raw
                        else "initial_rate_m_s", rate), ("final_rate_m_s", raw["final_rate_m_s"])):
        if abs(value) > max_rate:
            raise error(source, "deployment", key, value,
                         f"exceeds [deployment] max_rate_m_s = {max_rate:g}: the spool limit "
                         "would be broken at the " + ("start" if key != "final_rate_m_s"
                                                      else "end"))
    if manoeuvre == "deployment" and raw["final_rate_m_s"] < 0:
        raise error(source, "deployment", "final_rate_m_s", raw["final_rate_m_s"],
                     "must be >= 0 for a deployment (L_f is its longest length)")
    if manoeuvre == "retrieval" and raw["final_rate_m_s"] > 0:
        raise error(source, "deployment", "final_rate_m_s", raw["final_rate_m_s"],
                     "must be <= 0 for a retrieval (L_f is its shortest length)")
    shortest, longest = min(initial, final), max(initial, final)
    low = raw.get("min_length_m", LENGTH_FLOOR * shortest)
    high = raw.get("max_length_m", longest)
    if not low < high:
        raise error(source, "deployment", "min_length_m", low,
                     f"must be below max_length_m = {high:g}")
    if low > shortest:
        raise error(source, "deployment", "min_length_m", low,
                     f"must be <= the shorter of initial_length_m and final_length_m "
                     f"({shortest:g} m)")
    if high < longest:
        raise error(source, "deployment", "max_length_m", high,
                     f"must be >= the longer of initial_length_m and final_length_m "
                     f"({longest:g} m)")
    ceiling = raw.get("max_tension_N")
    if ceiling is not None and ceiling <= raw["tension_margin_N"]:
        raise error(source, "deployment", "max_tension_N", ceiling,
                     f"must be above tension_margin_N = {raw['tension_margin_N']:g}")
    if raw["max_intervals"] < raw["intervals"]:
        raise error(source, "deployment", "max_intervals", raw["max_intervals"],
                     f"must be >= intervals = {raw['intervals']}")
    return Deployment(
        initial_length_m=initial, initial_rate_m_s=rate, final_length_m=final,
        final_rate_m_s=raw["final_rate_m_s"], min_length_m=low, max_length_m=high,
        max_rate_m_s=max_rate, max_accel_m_s2=raw["max_accel_m_s2"],
        max_jerk_m_s3=raw["max_jerk_m_s3"], tension_margin_N=raw["tension_margin_N"],
        max_tension_N=ceiling,
        final_alpha_max_rad=math.radians(raw["final_alpha_max_deg"]),
        final_beta_max_rad=math.radians(raw["final_beta_max_deg"]),
        final_rate_max_rad_s=raw["final_rate_max_rad_s"],
        objective=raw["objective"], intervals=raw["intervals"],
        max_intervals=raw["max_intervals"],
    )


def _initial_rate(raw: dict, manoeuvre: str, source: str) -> float:
    """L'(0), m/s, from ``initial_rate_m_s`` or a deployment's ``ejection_speed_m_s``."""
    given = {key: raw[key] for key in ("ejection_speed_m_s", "initial_rate_m_s") if key in raw}
    if len(given) == 2 and given["ejection_speed_m_s"] != given["initial_rate_m_s"]:
        raise error(source, "deployment", "initial_rate_m_s", given["initial_rate_m_s"],
                     f"differs from ejection_speed_m_s = {given['ejection_speed_m_s']:g}: "
                     "both name L'(0); give one")
    if "ejection_speed_m_s" in given and manoeuvre != "deployment":
        raise error(source, "deployment", "ejection_speed_m_s", given["ejection_speed_m_s"],
                     f"names a deployment's L'(0), and this is a {manoeuvre}: give "
                     "initial_rate_m_s")
    rate = next(iter(given.values()), 0.0)
    if manoeuvre == "deployment" and rate < 0:
        raise error(source, "deployment", "initial_rate_m_s", rate,
                     "must be >= 0 for a deployment")
    if manoeuvre == "retrieval" and rate > 0:
        raise error(source, "deployment", "initial_rate_m_s", rate,
                     "must be <= 0 for a retrieval")
    return rate


def _build_forces(raw: dict, source: str) -> Forces:
    gravity = raw["gravity"]
    degree, order = raw.get("degree"), raw.get("order")
    if gravity == "point-mass":
        for key in ("degree", "order"):
            if key in raw:
                raise error(source, "forces", key, raw[key],
                             'applies to a spherical-harmonic gravity model, not "point-mass"')
    else:
        maximum = load_gravity_model(gravity).max_degree
        degree = 12 if degree is None else degree
        order = degree if order is None else order
        if degree > maximum:
            raise error(source, "forces", "degree", degree,
                         f"is above {gravity}'s maximum degree {maximum}")
        if order > degree:
            raise error(source, "forces", "order", order, f"must be <= degree ({degree})")
    arcsec = math.pi / (180.0 * 3600.0)
    return Forces(
        gravity=gravity, degree=degree, order=order, third_body=tuple(raw["third_body"]),
        srp=raw["srp"], drag=raw["drag"] or None, ut1_utc_s=raw["ut1_utc_s"],
        polar_motion_x_rad=raw["polar_motion_x_arcsec"] * arcsec,
        polar_motion_y_rad=raw["polar_motion_y_arcsec"] * arcsec,
    )


def _check_domain(raw: dict, orbit: Orbit, forces: Forces, propagation: Propagation,
                  tether: Tether, source: str) -> None:
    """The rules that tie tables together: what the model and its data can serve."""
    perigee_m = orbit.semi_major_axis_m * (1.0 - orbit.eccentricity)
    if tether.profile is None:
        key, value, longest = "length_m", tether.length_m, tether.length_m
    else:
        key, value = "profile", raw["tether"]["profile"]
        longest = tether.profile.derivative_range(0)[1]
    if longest > MAX_TETHER_FRACTION * perigee_m:
        reaches = "" if key == "length_m" else f"its length reaches {longest:.6g} m, which "
        rule = (f"{reaches}must be <= {MAX_TETHER_FRACTION:g} of the perigee radius "
                f"({MAX_TETHER_FRACTION * perigee_m:.6g} m here): the model is a short tether, "
                "massless, rigid and straight between two point masses")
        raise error(source, "tether", key, value, rule)
    perigee_km = (perigee_m - R_EARTH_M) / 1e3
    if forces.drag is not None and perigee_km < MIN_DRAG_PERIGEE_KM:
        rule = (f"the perigee altitude {perigee_km:.6g} km is below {MIN_DRAG_PERIGEE_KM:g} km, "
                "where the atmosphere tables start and the flow stops being free-molecular")
        raise error(source, "forces", "drag", raw["forces"]["drag"], rule)
    sats = raw["satellites"]
    for k in (1, 2):
        ratio = sats[f"area{k}_m2"] / sats[f"m{k}_kg"]
        if ratio > MAX_AREA_TO_MASS_M2_KG:
            rule = (f"gives area{k}_m2 / m{k}_kg = {ratio:.3g} m^2/kg: at most "
                    f"{MAX_AREA_TO_MASS_M2_KG:g} m^2/kg (solar sails reach ~30; beyond, drag and "
                    "radiation pressure are no longer perturbations)")
            raise error(source, "satellites", f"area{k}_m2", sats[f"area{k}_m2"], rule)
    end = orbit.epoch + timedelta(seconds=propagation.duration_s)
    run = f"the run ({orbit.epoch.isoformat()} to {end.isoformat()} UTC)"
    if forces.needs_ephemeris:
        first, last = coverage_utc()
        if not (first <= orbit.epoch and end <= last):
            rule = (f"{run} leaves DE405, which covers {first.date()} to {last.date()}; the "
                    "Sun and Moon of [forces] third_body, srp and the diurnal bulge come from it")
            raise error(source, "orbit", "epoch_utc", raw["orbit"]["epoch_utc"], rule)
    if forces.needs_ephemeris or forces.needs_earth_orientation:
        first, stop = utc_table_range()
        if not (first <= orbit.epoch and end < stop):
            rule = (f"{run} leaves the installed ERFA's leap-second table ({first.date()} to "
                    f"{(stop - timedelta(days=1)).date()}): TAI - UTC, and so the instant the "
                    "epoch names, is not known outside it (a newer pyerfa extends it)")
            raise error(source, "orbit", "epoch_utc", raw["orbit"]["epoch_utc"], rule)


def _build_uncertainty(raw: dict, libration: dict, deployment: Deployment | None,
                       source: str) -> Uncertainty | None:
    """The uncertainty model, or None for an absent (or empty) table."""
    if not raw:
        return None
    named = {key: value for key, value in raw.items() if key not in ("samples", "seed")}
    if "samples" not in raw:
        raise ScenarioError(f"{source}: missing required key [uncertainty] samples")
    if not named:
        raise ScenarioError(f"{source}: [uncertainty] names no uncertain value: give at least "
                            f"one of {', '.join(libration)} as an inline table such as "
                            '{ dist = "normal", sd = 1.0 }')
    for key, table in named.items():
        if key in RELEASE_VALUES and (deployment is None or deployment.manoeuvre != "deployment"):
            raise error(source, "uncertainty", key, "{...}",
                        "is an ejection error: it needs a [deployment] table that deploys")
        if table["dist"] == "uniform":
            if not table["low"] < table["high"]:
                raise error(source, f"uncertainty.{key}", "high", table["high"],
                             f"must be > low ({table['low']:g})")
            if key == "beta_deg" and not -90.0 <= table["low"] < table["high"] <= 90.0:
                raise error(source, "uncertainty.beta_deg", "low", table["low"],
                             "low and high must be in [-90, 90] (the range of beta)")
    return Uncertainty(samples=raw["samples"], seed=raw.get("seed", 0),
                       distributions={key: Distribution(**table) for key, table in named.items()})


def deep_merge(base: dict, changes: Mapping) -> dict:
    """Merge ``changes`` into ``base`` (in place) table by table; return ``base``."""
    for key, value in changes.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            deep_merge(base[key], value)
        else:
            base[key] = value
    return base


# --------------------------------------------------------------------------- public API


def scenario_from_dict(data: Mapping, source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a nested mapping (TOML units) and convert it to SI.

    Parameters
    ----------
    data : Mapping
        The scenario, with the same tables and keys as a TOML scenario file.
    source : str
        Name used in error messages (a file path, or ``"<dict>"``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        On the first broken rule: unknown or missing key, wrong type, value out of range.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario must be a table, got {fmt(data)}")
    raw = validate(data, source)
    orbit = _build_orbit(raw["orbit"], source)
    forces = _build_forces(raw["forces"], source)
    propagation = _build_propagation(raw["propagation"], orbit.semi_major_axis_m, source)
    lib = raw["libration"]
    deployment_raw = raw.get("deployment")
    tether = _build_tether(raw["tether"], source, None if deployment_raw is None
                           else deployment_raw.get("final_length_m"), propagation.duration_s)
    deployment = None
    if deployment_raw is not None:
        given = raw["tether"].get("length_m", tether.length_m if tether.profile else None)
        deployment = _build_deployment(deployment_raw, given, raw["libration"], source)
    _check_domain(raw, orbit, forces, propagation, tether, source)
    _check_line(raw, tether, source)
    return Scenario(
        name=raw["name"],
        description=raw["description"],
        satellites=Satellites(**raw["satellites"]),
        tether=tether,
        orbit=orbit,
        libration=Libration(
            alpha_rad=math.radians(lib["alpha_deg"]),
            beta_rad=math.radians(lib["beta_deg"]),
            alpha_dot_rad_s=lib["alpha_dot_rad_s"],
            beta_dot_rad_s=lib["beta_dot_rad_s"],
        ),
        forces=forces,
        propagation=propagation,
        source=source,
        raw=raw,
        uncertainty=_build_uncertainty(raw["uncertainty"], lib, deployment, source),
        deployment=deployment,
        control=_build_control(raw["control"], source),
    )


def _build_control(raw: dict, source: str) -> Control:
    if raw["law"] == "nmpc" and raw["horizon_s"] < raw["control_step_s"]:
        raise error(source, "control", "horizon_s", raw["horizon_s"],
                    f"must be at least control_step_s ({fmt(raw['control_step_s'])} s): "
                    "the horizon holds one step or more")
    weights = TrackingWeights(**{field.name: raw[field.name]
                                 for field in dataclasses.fields(TrackingWeights)})
    return Control(raw["law"], raw["control_step_s"], weights, raw["design_forces"],
                   raw["success_margin"], raw["reference_bounds_share"],
                   raw["reference_margin_factor"],
                   MeasurementNoise(**{name: raw[f"noise_{name}"]
                                       for name in MeasurementNoise.names()}),
                   raw["horizon_s"])


def load_scenario(path: str | PathLike, overrides: Mapping | None = None) -> Scenario:
    """Read, validate and convert a TOML scenario file.

    Parameters
    ----------
    path : str or PathLike
        The TOML file.
    overrides : Mapping, optional
        Nested dict merged in with :meth:`Scenario.updated` (same rules as the file).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not valid TOML, or breaks a rule.
    """
    source = str(path)
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read scenario file: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{source}: not a UTF-8 text file ({exc.reason})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: TOML syntax error: {exc}") from exc
    scenario = scenario_from_dict(data, source)
    return scenario if overrides is None else scenario.updated(overrides)


def parse_override(text: str) -> dict:
    """Turn a command-line override ``table.key=value`` into a nested dict.

    The value is read as a TOML value (``3600``, ``1e-9``, ``"x"``, ``true``); a bare word
    (``cvodes``) or a date-time (``2004-08-16T12:00:00``) is kept as a string.

    Parameters
    ----------
    text : str
        E.g. ``"propagation.duration_s=3600"``.

    Returns
    -------
    dict
        E.g. ``{"propagation": {"duration_s": 3600}}``.

    Raises
    ------
    ScenarioError
        If ``text`` is not ``dotted.key=value`` or the value cannot be read.
    """
    key, sep, value = text.partition("=")
    parts = [part.strip() for part in key.split(".")]
    value = value.strip()
    if not sep or not value or not all(BARE_KEY.fullmatch(part) for part in parts):
        raise ScenarioError(
            f"override {fmt(text)}: expected key=value with a dotted key, "
            "e.g. propagation.duration_s=3600"
        )
    try:
        document = tomllib.loads(f"v = {value}")
    except tomllib.TOMLDecodeError as exc:
        if not BARE_WORD.fullmatch(value):
            raise ScenarioError(f"override {fmt(text)}: cannot read the value: {exc}") from exc
        parsed: Any = value
    else:
        if set(document) != {"v"}:
            raise ScenarioError(f"override {fmt(text)}: the value must be a single TOML value")
        parsed = value if isinstance(document["v"], (datetime, date, time)) else document["v"]
    for part in reversed(parts):
        parsed = {part: parsed}
    return parsed
