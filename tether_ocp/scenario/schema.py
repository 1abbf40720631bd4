"""What a scenario file may hold: every table's keys, their types, defaults and rules, and
the validation that turns a parsed file into its normalised raw tables (TOML units).

A new key is one entry here: its type, default and check; the builders
(:mod:`tether_ocp.scenario.build`) read the validated value.
"""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable, Mapping
import dataclasses
from dataclasses import dataclass
from datetime import date, datetime, time, timezone
from typing import Any

from tether_ocp.forces.drag import DEFAULT_AREA_M2, DEFAULT_CD
from tether_ocp.forces.srp import DEFAULT_CR
from tether_ocp.integrators.registry import AUTO
from tether_ocp.dynamics.rigid import LAYOUTS as VALID_LAYOUTS
from tether_ocp.integrators.base import CVODES_METHODS as VALID_CVODES_METHODS
from tether_ocp.scenario.types import (MASS_RANGE_KG, MAX_RATE_RAD_S, MIN_TETHER_M,
                                       VALID_ATMOSPHERES, VALID_BODIES, VALID_DISTRIBUTIONS,
                                       VALID_DESIGN_FORCES, VALID_GRAVITY, VALID_INTEGRATORS,
                                       VALID_LAWS, VALID_OBJECTIVES, VALID_SUCCESS_MARGINS,
                                       RELEASE_VALUES, MeasurementNoise, TrackingWeights,
                                       VALID_ON_SLACK,
                                       VALID_STATE_CORRECTIONS, VALID_TETHER_MODELS,
                                       ScenarioError)

_Check = Callable[[Any], "str | None"]


@dataclass(frozen=True)
class _Key:
    """Spec of one key: its type, whether required, default and range check.

    ``kind`` is float, int, bool, str, list (a list of strings, each checked) or dict (an
    inline table, whose keys ``table(source, label, value)`` specifies);
    ``or_false`` also admits ``false`` for a str key (an option switched off); ``data``:
    the value enters the model only as a parameter value or the initial state, or not at
    all, so the model cache's key leaves it out (:mod:`tether_ocp.model_cache`;
    ``tests/test_model_cache.py`` checks that changing it changes no expression).
    """

    kind: type
    required: bool = False
    default: Any = None  # None with required=False: may be absent (exclusive pairs)
    check: _Check | None = None
    or_false: bool = False
    table: Callable[[str, str, Mapping], Mapping[str, "_Key"]] | None = None
    data: bool = False


@dataclass(frozen=True)
class _Table:
    """Spec of one table: its keys, whether required, pairs of which exactly one is given, and
    whether all of it is data (see :class:`_Key`)."""

    keys: Mapping[str, _Key]
    required: bool = False
    exactly_one: tuple[tuple[str, str], ...] = ()
    data: bool = False


def _positive(value: float) -> str | None:
    return None if value > 0 else "must be > 0"


def _within(lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False,
            why: str = "") -> _Check:
    def check(value: float) -> str | None:
        ok_lo = value > lo if lo_open else value >= lo
        ok_hi = value < hi if hi_open else value <= hi
        if ok_lo and ok_hi:
            return None
        if hi == math.inf:
            bound = f"must be {'>' if lo_open else '>='} {lo:g}"
        else:
            bound = f"must be in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        return bound + (f" ({why})" if why else "")

    return check


def _positive_within(lo: float, hi: float, why: str) -> _Check:
    """> 0 (said so first, it is the common slip), then within [lo, hi] for ``why``."""
    in_range = _within(lo, hi, why=why)
    return lambda value: _positive(value) or in_range(value)


def _one_of(options: tuple[str, ...]) -> _Check:
    def check(value: str) -> str | None:
        return None if value in options else "must be one of " + ", ".join(map(json.dumps, options))

    return check


def _non_negative(value: int) -> str | None:
    return None if value >= 0 else "must be >= 0"


def _at_least(minimum: int) -> _Check:
    def check(value: int) -> str | None:
        return None if value >= minimum else f"must be >= {minimum}"

    return check


def _non_empty(value: str) -> str | None:
    return None if value.strip() else "must not be empty"


def parse_epoch(text: str) -> datetime:
    """Parse an ISO 8601 date-time into a naive UTC datetime (raises ValueError)."""
    epoch = datetime.fromisoformat(text)
    if epoch.tzinfo is not None:
        epoch = epoch.astimezone(timezone.utc).replace(tzinfo=None)
    return epoch


def _epoch_check(value: str) -> str | None:
    try:
        parse_epoch(value)
    except (ValueError, OverflowError) as exc:  # Overflow: a time zone moves it past year 1
        return f"must be an ISO 8601 date-time such as \"2004-08-16T00:00:00\" ({exc})"
    return None


_ZERO = _Key(float, default=0.0)


def _data(key: _Key) -> _Key:
    """The same spec, marked as data (see :class:`_Key`)."""
    return dataclasses.replace(key, data=True)


_MASS = _positive_within(*MASS_RANGE_KG, why="kg: from chip satellites to the largest stations")
_CD = _positive_within(0.0, 10.0, why="free-molecular flow gives 2 to 3 for compact shapes")
_RATE = _Key(float, default=0.0, check=_within(-MAX_RATE_RAD_S, MAX_RATE_RAD_S,
                                                why="rad/s: millions of steps a day beyond"))

_TOP_KEYS = {
    "name": _Key(str, required=True, check=_non_empty, data=True),
    "description": _Key(str, default="", data=True),
}

_TABLES: dict[str, _Table] = {
    "satellites": _Table(
        {
            "m1_kg": _Key(float, True, check=_MASS, data=True),
            "m2_kg": _Key(float, True, check=_MASS, data=True),
            "area1_m2": _Key(float, default=DEFAULT_AREA_M2[1], check=_positive, data=True),
            "area2_m2": _Key(float, default=DEFAULT_AREA_M2[2], check=_positive, data=True),
            "cd1": _Key(float, default=DEFAULT_CD, check=_CD, data=True),
            "cd2": _Key(float, default=DEFAULT_CD, check=_CD, data=True),
            "cr1": _Key(float, default=DEFAULT_CR, check=_within(1.0, 2.0), data=True),
            "cr2": _Key(float, default=DEFAULT_CR, check=_within(1.0, 2.0), data=True),
        },
        required=True,
    ),
    "tether": _Table(
        {
            "model": _Key(str, default="rigid", check=_one_of(VALID_TETHER_MODELS)),
            "length_m": _Key(float, check=_positive_within(
                MIN_TETHER_M, math.inf, why="m: the satellites are point masses, none is under "
                "1 cm"), data=True),
            # a profile's knots are parameters (their count is in the parameter names)
            "profile": _Key(str, check=_non_empty, data=True),
            # the elastic line's (build.py refuses them with another model)
            "stiffness_N": _Key(float, check=_positive, data=True),
            "damping_ratio": _Key(float, check=_non_negative, data=True),
            "initial_stretch_m": _Key(float, data=True),
        },
        required=True,
    ),
    "orbit": _Table(
        {
            "epoch_utc": _Key(str, True, check=_epoch_check),
            "altitude_km": _Key(float, data=True),
            "semi_major_axis_km": _Key(float, check=_positive, data=True),
            "eccentricity": _Key(float, default=0.0, check=_within(0.0, 1.0, hi_open=True), data=True),
            "inclination_deg": _Key(float, True, check=_within(0.0, 180.0), data=True),
            "raan_deg": _data(_ZERO),
            "arg_perigee_deg": _data(_ZERO),
            "true_anomaly_deg": _data(_ZERO),
        },
        required=True,
        exactly_one=(("altitude_km", "semi_major_axis_km"),),
    ),
    "libration": _Table(
        {
            "alpha_deg": _ZERO,
            "beta_deg": _Key(float, default=0.0, check=_within(-90.0, 90.0)),
            "alpha_dot_rad_s": _RATE,
            "beta_dot_rad_s": _RATE,
        },
        data=True,
    ),
    "forces": _Table(
        {
            "gravity": _Key(str, default="point-mass", check=_one_of(VALID_GRAVITY)),
            "degree": _Key(int, check=_non_negative),
            "order": _Key(int, check=_non_negative),
            "third_body": _Key(list, default=[], check=_one_of(VALID_BODIES)),
            "srp": _Key(bool, default=False),
            "drag": _Key(str, default=False, check=_one_of(VALID_ATMOSPHERES), or_false=True),
            "ut1_utc_s": _Key(float, default=0.0, check=_within(-1.0, 1.0)),
            "polar_motion_x_arcsec": _Key(float, default=0.0, check=_within(-1.0, 1.0)),
            "polar_motion_y_arcsec": _Key(float, default=0.0, check=_within(-1.0, 1.0)),
        }
    ),
    "propagation": _Table(
        {
            "duration_s": _Key(float, check=_positive, data=True),
            "duration_orbits": _Key(float, check=_positive, data=True),
            "output_step_s": _Key(float, True, check=_positive, data=True),
            "integrator": _Key(str, default=AUTO, check=_one_of(VALID_INTEGRATORS), data=True),
            "cvodes_method": _Key(str, default="adams", check=_one_of(VALID_CVODES_METHODS), data=True),
            "rtol": _Key(float, check=_within(0.0, 1.0, lo_open=True, hi_open=True), data=True),
            "on_slack": _Key(str, default="stop", check=_one_of(VALID_ON_SLACK), data=True),
            "layout": _Key(str, default="relative", check=_one_of(VALID_LAYOUTS)),
            "state_correction": _Key(str, default="off", check=_one_of(VALID_STATE_CORRECTIONS), data=True),
            "correction_interval_s": _Key(float, check=_positive, data=True),
        },
        required=True,
        exactly_one=(("duration_s", "duration_orbits"),),
    ),
    "deployment": _Table(
        {
            "initial_length_m": _Key(float, True, check=_positive),
            "ejection_speed_m_s": _Key(float, check=_non_negative),
            "initial_rate_m_s": _Key(float),
            "final_rate_m_s": _Key(float, default=0.0),
            "min_length_m": _Key(float, check=_positive),
            "max_length_m": _Key(float, check=_positive),
            "max_tension_N": _Key(float, check=_positive),
            "final_length_m": _Key(float, check=_positive),
            "max_rate_m_s": _Key(float, True, check=_positive),
            "max_accel_m_s2": _Key(float, True, check=_positive),
            "max_jerk_m_s3": _Key(float, True, check=_positive),
            "tension_margin_N": _Key(float, True, check=_positive),
            "final_alpha_max_deg": _Key(float, True, check=_within(0.0, 90.0, lo_open=True)),
            "final_beta_max_deg": _Key(float, True, check=_within(0.0, 90.0, lo_open=True)),
            "final_rate_max_rad_s": _Key(float, True, check=_positive),
            "objective": _Key(str, default="min-time", check=_one_of(VALID_OBJECTIVES)),
            "intervals": _Key(int, default=80, check=_at_least(4)),
            "max_intervals": _Key(int, default=1000, check=_at_least(4)),
        }
    ),
}

_WEIGHTS = {field.name: field.default for field in dataclasses.fields(TrackingWeights)}
_TABLES["control"] = _Table({
    "law": _Key(str, default="tvlqr", check=_one_of(VALID_LAWS)),
    "control_step_s": _Key(float, default=1.0, check=_positive),
    "horizon_s": _Key(float, default=20.0, check=_positive),
    **{name: _Key(float, default=default, check=_positive if name == "r" else _non_negative)
       for name, default in _WEIGHTS.items()},
    "design_forces": _Key(str, default="point-mass", check=_one_of(VALID_DESIGN_FORCES)),
    "success_margin": _Key(str, default="margin", check=_one_of(VALID_SUCCESS_MARGINS)),
    "reference_bounds_share": _Key(float, default=0.5, check=_within(0.0, 1.0, lo_open=True)),
    "reference_margin_factor": _Key(float, default=1.5, check=_within(1.0, math.inf)),
    **{f"noise_{name}": _Key(float, default=0.0, check=_non_negative)
       for name in MeasurementNoise.names()},
}, data=True)

_DIST_KEY = _Key(str, True, check=_one_of(VALID_DISTRIBUTIONS))
_DISTRIBUTION_KEYS = {
    "normal": {"dist": _DIST_KEY, "sd": _Key(float, True, check=_positive)},
    "uniform": {"dist": _DIST_KEY, "low": _Key(float, True), "high": _Key(float, True)},
}


def _distribution_keys(source: str, table: str, value: Mapping) -> Mapping[str, _Key]:
    """The keys of an uncertain value's table: those of its ``dist``."""
    if "dist" not in value:
        raise ScenarioError(f"{source}: missing required key {_label(table, 'dist')} (one of "
                            + ", ".join(map(json.dumps, VALID_DISTRIBUTIONS)) + ")")
    return _DISTRIBUTION_KEYS[_coerce(source, table, "dist", _DIST_KEY, value["dist"])]


_TABLES["uncertainty"] = _Table({
    "samples": _Key(int, check=_positive),
    "seed": _Key(int, check=_non_negative),
    **{key: _Key(dict, table=_distribution_keys) for key in (*_TABLES["libration"].keys,
                                                             *RELEASE_VALUES)},
}, data=True)


def data_keys() -> tuple[dict[str, tuple[str, ...]], tuple[str, ...]]:
    """({table: its data keys}, the top-level keys and tables that are data altogether)
    (see :class:`_Key`)."""
    keys = {name: tuple(key for key, spec in table.keys.items() if spec.data)
            for name, table in _TABLES.items() if not table.data}
    whole = (*(key for key, spec in _TOP_KEYS.items() if spec.data),
             *(name for name, table in _TABLES.items() if table.data))
    return keys, whole

BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
BARE_WORD = re.compile(r"[^\s\"'=\[\]{},#]+")

EXCLUSIVE = tuple((name, pair) for name, table in _TABLES.items() for pair in table.exactly_one)


# --------------------------------------------------------------------------- validation


def fmt(value: Any) -> str:
    """Format a value for a one-line message, TOML style where it matters."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (datetime, date, time)):
        return value.isoformat()
    return repr(value)


def _label(table: str, key: Any) -> str:
    shown = key if isinstance(key, str) and BARE_KEY.fullmatch(key) else json.dumps(str(key))
    return f"[{table}] {shown}" if table else shown


def error(source: str, table: str, key: str, value: Any, rule: str) -> ScenarioError:
    return ScenarioError(f"{source}: {_label(table, key)} = {fmt(value)}: {rule}")


def _coerce(source: str, table: str, key: str, spec: _Key, value: Any) -> Any:
    """Check the type, finiteness and range of one value; return it normalised."""
    if spec.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise error(source, table, key, value, "must be a number")
        value = float(value)
        if not math.isfinite(value):
            raise error(source, table, key, value, "must be a finite number")
    elif spec.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise error(source, table, key, value, "must be an integer")
    elif spec.kind is bool:
        if not isinstance(value, bool):
            raise error(source, table, key, value, "must be true or false")
    elif spec.kind is dict:
        if not isinstance(value, Mapping):
            raise error(source, table, key, value, "must be an inline table, e.g. "
                         '{ dist = "normal", sd = 1.0 }')
        label = f"{table}.{key}"
        return _validate_keys(source, label, value, spec.table(source, label, value))
    elif spec.kind is list:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise error(source, table, key, value, "must be a list of strings")
        for item in value:
            rule = spec.check(item) if spec.check else None
            if rule:
                raise error(source, table, key, value, f"{fmt(item)} {rule}")
        if len(set(value)) != len(value):
            raise error(source, table, key, value, "lists a name twice")
        return list(value)
    elif spec.or_false and value is False:
        return value
    elif not isinstance(value, str):
        hint = " (quote it)" if isinstance(value, (datetime, date, time)) else ""
        alternative = " or false" if spec.or_false else ""
        raise error(source, table, key, value, f"must be a string{alternative}" + hint)
    rule = spec.check(value) if spec.check else None
    if rule:
        raise error(source, table, key, value, rule)
    return value


def _validate_keys(
    source: str, table: str, data: Mapping, specs: Mapping[str, _Key], extra: tuple[str, ...] = ()
) -> dict:
    """Validate the plain keys of one table (``extra`` names sub-tables handled elsewhere)."""
    valid = set(specs) | set(extra)
    for key in data:
        if key not in valid:
            raise ScenarioError(
                f"{source}: unknown key {_label(table, key)}; valid keys: {', '.join(sorted(valid))}"
            )
    out = {}
    for key, spec in specs.items():
        if key in data:
            out[key] = _coerce(source, table, key, spec, data[key])
        elif spec.required:
            raise ScenarioError(f"{source}: missing required key {_label(table, key)}")
        elif spec.default is not None:
            out[key] = copy.copy(spec.default)
    return out


def validate(data: Mapping, source: str) -> dict:
    """Validate every table and key; return the normalised raw dict (TOML units)."""
    raw = _validate_keys(source, "", data, _TOP_KEYS, extra=tuple(_TABLES))
    for name, spec in _TABLES.items():
        given = data.get(name, {})
        if name not in data:
            if spec.required:
                raise ScenarioError(
                    f"{source}: missing required table [{name}] (keys: {', '.join(spec.keys)})"
                )
            if any(key.required for key in spec.keys.values()):
                continue  # an optional table with required keys: absent, not defaulted
        if not isinstance(given, Mapping):
            raise error(source, "", name, given, "must be a table")
        raw[name] = _validate_keys(source, name, given, spec.keys)
        for first, second in spec.exactly_one:
            table = raw[name]
            if first in table and second in table:
                raise ScenarioError(
                    f"{source}: [{name}] {first} = {fmt(table[first])} and [{name}] {second} = "
                    f"{fmt(table[second])}: give only one of them"
                )
            if first not in table and second not in table and not (
                    name == "propagation" and _min_time_deployment(data)):
                why = (" (a min-effort [deployment] fixes t_f at the duration)"
                       if name == "propagation" and "deployment" in data else "")
                raise ScenarioError(
                    f"{source}: missing key [{name}] {first} or [{name}] {second}: give exactly "
                    f"one{why}"
                )
    return raw


def _min_time_deployment(data: Mapping) -> bool:
    """Whether the (not yet validated) scenario has a [deployment] that is not min-effort,
    and so needs no duration (a bad objective is reported with the [deployment] table)."""
    table = data.get("deployment")
    return isinstance(table, Mapping) and table.get("objective") != "min-effort"
