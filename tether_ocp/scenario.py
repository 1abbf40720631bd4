"""TOML scenario files: parsed, validated and converted to SI units before anything is built.

A scenario names the two satellites, the tether, the centre of mass's orbit, the initial
libration, the force model and the propagation settings. TOML keys carry their unit in the
name (``altitude_km``, ``alpha_deg``); the dataclasses here store SI units (m, s, rad).
Every rule violation raises :class:`ScenarioError` with one line naming the source, the key
(``[table] key``), the offending value and the rule.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import date, datetime, time, timedelta, timezone
from os import PathLike
from pathlib import Path
from typing import Any

from tether_ocp.constants import GM_EARTH_M3_S2, R_EARTH_M

from tether_ocp.environment.atmosphere import ATMOSPHERE_MODELS
from tether_ocp.environment.ephemeris import coverage_utc
from tether_ocp.environment.timescales import SECONDS_PER_DAY, utc_table_range
from tether_ocp.correction import CORRECTION_METRICS
from tether_ocp.dynamics.knots import KnotProfile, ProfileError, read_profile
from tether_ocp.forces.drag import DEFAULT_AREA_M2, DEFAULT_CD
from tether_ocp.forces.srp import DEFAULT_CR
from tether_ocp.environment.gravity_models import GRAVITY_MODELS, load_gravity_model
from tether_ocp.integrators.base import CVODES_METHODS as VALID_CVODES_METHODS
from tether_ocp.integrators.registry import AUTO, METHODS, default_rtol, rtol_floor
from tether_ocp.dynamics.rigid import LAYOUTS as VALID_LAYOUTS

VALID_INTEGRATORS = (AUTO, *METHODS)
VALID_GRAVITY = ("point-mass", *GRAVITY_MODELS)
VALID_BODIES = ("sun", "moon")
VALID_ATMOSPHERES = tuple(ATMOSPHERE_MODELS)
VALID_STATE_CORRECTIONS = ("off", *CORRECTION_METRICS)
VALID_ON_SLACK = ("stop", "continue")
VALID_DISTRIBUTIONS = ("normal", "uniform")

# the physical domain: what the model and its data can serve (README, "Scenario files")
MASS_RANGE_KG = (1e-3, 1e7)
"""A gram (chip satellites weigh a few) to ten thousand tonnes (the ISS: 420 t)."""
MIN_TETHER_M = 0.01
"""Shortest tether: the satellites are point masses, and no satellite is smaller than 1 cm."""
MAX_TETHER_FRACTION = 1e-3
"""Longest tether against the perigee radius (6.8 km at 400 km): the model is a short
tether, massless, rigid and straight between two point masses; a longer one has a mass,
stretch and bow of its own and the gravity gradient varies along it, which it leaves out."""
MAX_APOGEE_RADIUS_M = 2.9e8
"""Farthest apogee from the Earth's centre: the Moon's closest perigee (356 400 km) less its
sphere of influence there (61 000 km). Beyond, the Moon or the Sun, not the Earth, can
dominate the orbit, and a geocentric model with them as tidal perturbations no longer
describes it."""
MIN_DRAG_PERIGEE_KM = 100.0
"""Lowest perigee altitude with drag: the Harris-Priester table starts at 100 km, and below it
the flow is no longer free-molecular (the cannonball Cd) and the orbit decays within hours."""
MAX_AREA_TO_MASS_M2_KG = 100.0
"""Largest area-to-mass ratio: the lightest solar sails reach ~30 m^2/kg; beyond, drag and
radiation pressure are no longer perturbations of the orbit."""
MAX_RATE_RAD_S = 10.0
"""Largest libration rate: ~9000 orbital rates, millions of integration steps a day."""
MAX_DURATION_S = 366 * SECONDS_PER_DAY
"""Longest run: the Earth orientation and the ephemeris are built over the whole run, and
every one of their segments is evaluated at every step."""
MAX_OUTPUTS = 1_000_000
"""Most outputs of a run: each holds ~2 kB of results while they are evaluated (2 GB)."""
VALID_OBJECTIVES = ("min-time", "min-effort")
DEPLOYMENT_HORIZON_ORBITS = 3.0
"""The horizon of a min-time [deployment] scenario that gives no duration, in Keplerian
periods: the longest t_f considered and the span over which the baselines are judged."""


class ScenarioError(ValueError):
    """A scenario file or dictionary breaks a rule; the message is one line."""


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class Satellites:
    """Masses of the two satellites.

    Attributes
    ----------
    m1_kg, m2_kg : float
        Masses of satellite 1 and 2 (the tether runs from 1 to 2), kg.
    area1_m2, area2_m2 : float
        Cross-section areas for drag and solar radiation pressure, m^2.
    cd1, cd2, cr1, cr2 : float
        Drag and radiation-pressure coefficients (cannonball), dimensionless.
    """

    m1_kg: float
    m2_kg: float
    area1_m2: float = DEFAULT_AREA_M2[1]
    area2_m2: float = DEFAULT_AREA_M2[2]
    cd1: float = DEFAULT_CD
    cd2: float = DEFAULT_CD
    cr1: float = DEFAULT_CR
    cr2: float = DEFAULT_CR


@dataclass(frozen=True)
class Tether:
    """The tether.

    Attributes
    ----------
    length_m : float
        Its length, m: constant without a profile; with one, the profile's final length
        (the length after deployment).
    profile : KnotProfile or None
        The prescribed length L(t) read from ``[tether] profile``, or None (constant).
    """

    length_m: float
    profile: KnotProfile | None = None


@dataclass(frozen=True)
class Orbit:
    """Osculating Keplerian elements of the centre of mass at the epoch.

    Attributes
    ----------
    epoch_utc : str
        The epoch as written in the scenario (ISO 8601, UTC).
    epoch : datetime
        The epoch as a naive datetime in UTC.
    semi_major_axis_m : float
        Semi-major axis, m.
    eccentricity : float
        Eccentricity, in [0, 1).
    inclination_rad, raan_rad, arg_perigee_rad, true_anomaly_rad : float
        Inclination, right ascension of the ascending node, argument of perigee and true
        anomaly, rad.
    """

    epoch_utc: str
    epoch: datetime
    semi_major_axis_m: float
    eccentricity: float
    inclination_rad: float
    raan_rad: float
    arg_perigee_rad: float
    true_anomaly_rad: float


@dataclass(frozen=True)
class Libration:
    """Initial libration of the tether in the centre of mass's local frame (DESIGN.md).

    Attributes
    ----------
    alpha_rad, beta_rad : float
        In-plane and out-of-plane angles, rad.
    alpha_dot_rad_s, beta_dot_rad_s : float
        Their rates relative to the rotating local frame, rad/s.
    """

    alpha_rad: float
    beta_rad: float
    alpha_dot_rad_s: float
    beta_dot_rad_s: float


@dataclass(frozen=True)
class Forces:
    """Force model selection.

    Attributes
    ----------
    gravity : str
        Gravity model, one of ``VALID_GRAVITY``.
    degree, order : int or None
        Truncation of a spherical-harmonic model (None for point-mass gravity).
    third_body : tuple of str
        Bodies whose attraction is included, from ``VALID_BODIES``.
    srp : bool
        Solar radiation pressure on or off.
    drag : str or None
        Atmosphere model from ``VALID_ATMOSPHERES``, or None for no drag.
    ut1_utc_s : float
        UT1 - UTC, s (Earth rotation angle).
    polar_motion_x_rad, polar_motion_y_rad : float
        Pole coordinates, rad.
    """

    gravity: str
    degree: int | None = None
    order: int | None = None
    third_body: tuple[str, ...] = ()
    srp: bool = False
    drag: str | None = None
    ut1_utc_s: float = 0.0
    polar_motion_x_rad: float = 0.0
    polar_motion_y_rad: float = 0.0

    @property
    def perturbed(self) -> bool:
        """Whether any force beyond point-mass gravity is on."""
        return (self.gravity != "point-mass" or bool(self.third_body) or self.srp
                or self.drag is not None)

    @property
    def needs_ephemeris(self) -> bool:
        """Whether a force needs the Sun or the Moon (DE405): third bodies, radiation
        pressure, an atmosphere with a diurnal bulge."""
        return (bool(self.third_body) or self.srp
                or (self.drag is not None and ATMOSPHERE_MODELS[self.drag].needs_sun))

    @property
    def needs_earth_orientation(self) -> bool:
        """Whether a force needs the Earth's orientation: the geopotential, the atmosphere's
        heights and rotation, the ellipsoid's shadow."""
        return self.gravity != "point-mass" or self.srp or self.drag is not None


@dataclass(frozen=True)
class Propagation:
    """Propagation settings.

    Attributes
    ----------
    duration_s : float
        Propagated time span, s.
    output_step_s : float
        Spacing of the output samples, s.
    integrator : str
        ``"auto"`` (the default: taylor or dop853, whichever is the more accurate per unit
        of time on the model, see :func:`tether_ocp.integrators.integration.auto_method`),
        ``"idas"`` (DAE with the tension as algebraic state), ``"cvodes"`` (ODE),
        ``"dop853"`` (the ODE by a compiled explicit 8th-order Runge-Kutta pair) or
        ``"taylor"`` (a compiled Taylor method; smooth models such as point mass only).
    cvodes_method : str
        ``"adams"`` or ``"bdf"``; used by CVODES only.
    rtol : float
        Relative tolerance of the integrator, dimensionless (default: 1e-14 for auto,
        dop853 and taylor, 3e-13 for idas and cvodes).
    on_slack : str
        ``"stop"`` or ``"continue"`` when the tension goes negative.
    layout : str
        State layout: ``"relative"`` (centre of mass and tether vector) or
        ``"satellites"`` (r1, v1, r2, v2).
    state_correction : str
        ``"off"``, ``"paper"`` or ``"mass"``: the metric of the least-change projection
        onto the length constraints.
    correction_interval_s : float
        Time between corrections, s: a whole multiple of ``output_step_s`` (its default).
    rtol_named : bool
        Whether the scenario names its rtol (else ``rtol`` is its integrator's default).
    """

    duration_s: float
    output_step_s: float
    integrator: str
    cvodes_method: str
    rtol: float
    on_slack: str
    layout: str
    state_correction: str
    correction_interval_s: float
    rtol_named: bool = False

    def rtol_for(self, method: str) -> float:
        """The rtol another integrator ``method`` runs this scenario at (e.g. IDAS/CVODES
        for its derivatives): the scenario's if it names one, else ``method``'s default."""
        return self.rtol if self.rtol_named else default_rtol(method)


@dataclass(frozen=True)
class Distribution:
    """The distribution of one uncertain initial value, in the value's unit (TOML units).

    Attributes
    ----------
    dist : ``"normal"`` (mean: the scenario's own value, standard deviation ``sd``) or
        ``"uniform"`` (on [``low``, ``high``]).
    sd, low, high : float or None, whichever the distribution takes.
    """

    dist: str
    sd: float | None = None
    low: float | None = None
    high: float | None = None


@dataclass(frozen=True)
class Uncertainty:
    """The Monte Carlo uncertainty model of the initial libration.

    Attributes
    ----------
    samples : int
        Number of samples.
    seed : int
        Seed of the samples (sample k is drawn from the seed and k alone).
    distributions : dict
        Scenario key (``alpha_deg``, ``beta_deg``, ``alpha_dot_rad_s``,
        ``beta_dot_rad_s``) -> :class:`Distribution`; the keys not named keep their value.
    """

    samples: int
    seed: int
    distributions: dict[str, Distribution]


@dataclass(frozen=True)
class Deployment:
    """The deployment to design (``[deployment]``; see :mod:`tether_ocp.deployment`).

    Attributes
    ----------
    initial_length_m, final_length_m : float
        Length at the start (the ejection) and at t_f, m.
    ejection_speed_m_s : float
        L'(0), m/s.
    max_rate_m_s, max_accel_m_s2, max_jerk_m_s3 : float
        Spool limits on the magnitudes of L', L'' and the jerk (m/s, m/s^2, m/s^3).
    tension_margin_N : float
        The tension must stay at or above it over the whole deployment, N.
    final_alpha_max_rad, final_beta_max_rad : float
        Bounds on abs(alpha), abs(beta) at t_f, rad.
    final_rate_max_rad_s : float
        Bound on abs(alpha_dot), abs(beta_dot) at t_f (relative to the local frame), rad/s.
    objective : str
        ``"min-time"`` (t_f free) or ``"min-effort"`` (the integral of L''^2 over a t_f
        fixed at the [propagation] duration).
    intervals : int
        Mesh intervals of the transcription.
    """

    initial_length_m: float
    ejection_speed_m_s: float
    final_length_m: float
    max_rate_m_s: float
    max_accel_m_s2: float
    max_jerk_m_s3: float
    tension_margin_N: float
    final_alpha_max_rad: float
    final_beta_max_rad: float
    final_rate_max_rad_s: float
    objective: str
    intervals: int


@dataclass(frozen=True)
class Scenario:
    """A validated scenario in SI units.

    Attributes
    ----------
    name, description : str
        Identifier and free-text description.
    satellites, tether, orbit, libration, forces, propagation
        The validated tables, SI units.
    deployment : Deployment or None
        The ``[deployment]`` table, if the scenario has one.
    source : str
        Where the scenario came from (file path or ``"<dict>"``), used in error messages.
    uncertainty : Uncertainty or None
        The ``[uncertainty]`` table (Monte Carlo sweeps), None if the scenario has none.
    raw : dict
        The validated input in TOML units, defaults filled in and numbers as floats
        (not the defaults that follow from other keys: ``rtol`` from the integrator,
        ``correction_interval_s`` from the output step); treat it as read-only.
    """

    name: str
    description: str
    satellites: Satellites
    tether: Tether
    orbit: Orbit
    libration: Libration
    forces: Forces
    propagation: Propagation
    source: str
    raw: dict = field(repr=False)
    uncertainty: Uncertainty | None = None
    deployment: Deployment | None = None

    def updated(self, changes: Mapping) -> Scenario:
        """Return the scenario with ``changes`` deep-merged into ``raw`` and re-validated.

        Parameters
        ----------
        changes : Mapping
            Nested dict in TOML units, e.g. ``{"propagation": {"duration_s": 3600.0}}``.
            Naming one key of a mutually exclusive pair (``altitude_km`` /
            ``semi_major_axis_km``, ``duration_s`` / ``duration_orbits``) drops the other.

        Returns
        -------
        Scenario
            A new scenario; ``self`` is unchanged.

        Raises
        ------
        ScenarioError
            If the merged scenario breaks a rule.
        """
        if not isinstance(changes, Mapping):
            raise ScenarioError(f"{self.source}: overrides must be a table, got {_fmt(changes)}")
        merged = copy.deepcopy(self.raw)
        for table, pair in _EXCLUSIVE:
            given = changes.get(table)
            if isinstance(given, Mapping) and sum(key in given for key in pair) == 1:
                merged[table] = {k: v for k, v in merged[table].items() if k not in pair}
        return scenario_from_dict(_deep_merge(merged, changes), self.source)


# --------------------------------------------------------------------------- schema

_Check = Callable[[Any], "str | None"]


@dataclass(frozen=True)
class _Key:
    """Spec of one key: its type, whether required, default and range check.

    ``kind`` is float, int, bool, str, list (a list of strings, each checked) or dict (an
    inline table, whose keys ``table(source, label, value)`` specifies);
    ``or_false`` also admits ``false`` for a str key (an option switched off).
    """

    kind: type
    required: bool = False
    default: Any = None  # None with required=False: may be absent (exclusive pairs)
    check: _Check | None = None
    or_false: bool = False
    table: Callable[[str, str, Mapping], Mapping[str, "_Key"]] | None = None


@dataclass(frozen=True)
class _Table:
    """Spec of one table: its keys, whether required, and pairs of which exactly one is given."""

    keys: Mapping[str, _Key]
    required: bool = False
    exactly_one: tuple[tuple[str, str], ...] = ()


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


def _parse_epoch(text: str) -> datetime:
    """Parse an ISO 8601 date-time into a naive UTC datetime (raises ValueError)."""
    epoch = datetime.fromisoformat(text)
    if epoch.tzinfo is not None:
        epoch = epoch.astimezone(timezone.utc).replace(tzinfo=None)
    return epoch


def _epoch_check(value: str) -> str | None:
    try:
        _parse_epoch(value)
    except (ValueError, OverflowError) as exc:  # Overflow: a time zone moves it past year 1
        return f"must be an ISO 8601 date-time such as \"2004-08-16T00:00:00\" ({exc})"
    return None


_ZERO = _Key(float, default=0.0)
_MASS = _positive_within(*MASS_RANGE_KG, why="kg: from chip satellites to the largest stations")
_CD = _positive_within(0.0, 10.0, why="free-molecular flow gives 2 to 3 for compact shapes")
_RATE = _Key(float, default=0.0, check=_within(-MAX_RATE_RAD_S, MAX_RATE_RAD_S,
                                                why="rad/s: millions of steps a day beyond"))

_TOP_KEYS = {
    "name": _Key(str, required=True, check=_non_empty),
    "description": _Key(str, default=""),
}

_TABLES: dict[str, _Table] = {
    "satellites": _Table(
        {
            "m1_kg": _Key(float, True, check=_MASS),
            "m2_kg": _Key(float, True, check=_MASS),
            "area1_m2": _Key(float, default=DEFAULT_AREA_M2[1], check=_positive),
            "area2_m2": _Key(float, default=DEFAULT_AREA_M2[2], check=_positive),
            "cd1": _Key(float, default=DEFAULT_CD, check=_CD),
            "cd2": _Key(float, default=DEFAULT_CD, check=_CD),
            "cr1": _Key(float, default=DEFAULT_CR, check=_within(1.0, 2.0)),
            "cr2": _Key(float, default=DEFAULT_CR, check=_within(1.0, 2.0)),
        },
        required=True,
    ),
    "tether": _Table({"length_m": _Key(float, check=_positive_within(
        MIN_TETHER_M, math.inf, why="m: the satellites are point masses, none is under 1 cm")),
                      "profile": _Key(str, check=_non_empty)}, required=True),
    "orbit": _Table(
        {
            "epoch_utc": _Key(str, True, check=_epoch_check),
            "altitude_km": _Key(float),
            "semi_major_axis_km": _Key(float, check=_positive),
            "eccentricity": _Key(float, default=0.0, check=_within(0.0, 1.0, hi_open=True)),
            "inclination_deg": _Key(float, True, check=_within(0.0, 180.0)),
            "raan_deg": _ZERO,
            "arg_perigee_deg": _ZERO,
            "true_anomaly_deg": _ZERO,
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
        }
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
            "duration_s": _Key(float, check=_positive),
            "duration_orbits": _Key(float, check=_positive),
            "output_step_s": _Key(float, True, check=_positive),
            "integrator": _Key(str, default=AUTO, check=_one_of(VALID_INTEGRATORS)),
            "cvodes_method": _Key(str, default="adams", check=_one_of(VALID_CVODES_METHODS)),
            "rtol": _Key(float, check=_within(0.0, 1.0, lo_open=True, hi_open=True)),
            "on_slack": _Key(str, default="stop", check=_one_of(VALID_ON_SLACK)),
            "layout": _Key(str, default="relative", check=_one_of(VALID_LAYOUTS)),
            "state_correction": _Key(str, default="off", check=_one_of(VALID_STATE_CORRECTIONS)),
            "correction_interval_s": _Key(float, check=_positive),
        },
        required=True,
        exactly_one=(("duration_s", "duration_orbits"),),
    ),
    "deployment": _Table(
        {
            "initial_length_m": _Key(float, True, check=_positive),
            "ejection_speed_m_s": _Key(float, True, check=_non_negative),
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
        }
    ),
}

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
    **{key: _Key(dict, table=_distribution_keys) for key in _TABLES["libration"].keys},
})

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_BARE_WORD = re.compile(r"[^\s\"'=\[\]{},#]+")

_EXCLUSIVE = tuple((name, pair) for name, table in _TABLES.items() for pair in table.exactly_one)


# --------------------------------------------------------------------------- validation


def _fmt(value: Any) -> str:
    """Format a value for a one-line message, TOML style where it matters."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (datetime, date, time)):
        return value.isoformat()
    return repr(value)


def _label(table: str, key: Any) -> str:
    shown = key if isinstance(key, str) and _BARE_KEY.fullmatch(key) else json.dumps(str(key))
    return f"[{table}] {shown}" if table else shown


def _error(source: str, table: str, key: str, value: Any, rule: str) -> ScenarioError:
    return ScenarioError(f"{source}: {_label(table, key)} = {_fmt(value)}: {rule}")


def _coerce(source: str, table: str, key: str, spec: _Key, value: Any) -> Any:
    """Check the type, finiteness and range of one value; return it normalised."""
    if spec.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _error(source, table, key, value, "must be a number")
        value = float(value)
        if not math.isfinite(value):
            raise _error(source, table, key, value, "must be a finite number")
    elif spec.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _error(source, table, key, value, "must be an integer")
    elif spec.kind is bool:
        if not isinstance(value, bool):
            raise _error(source, table, key, value, "must be true or false")
    elif spec.kind is dict:
        if not isinstance(value, Mapping):
            raise _error(source, table, key, value, "must be an inline table, e.g. "
                         '{ dist = "normal", sd = 1.0 }')
        label = f"{table}.{key}"
        return _validate_keys(source, label, value, spec.table(source, label, value))
    elif spec.kind is list:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise _error(source, table, key, value, "must be a list of strings")
        for item in value:
            rule = spec.check(item) if spec.check else None
            if rule:
                raise _error(source, table, key, value, f"{_fmt(item)} {rule}")
        if len(set(value)) != len(value):
            raise _error(source, table, key, value, "lists a name twice")
        return list(value)
    elif spec.or_false and value is False:
        return value
    elif not isinstance(value, str):
        hint = " (quote it)" if isinstance(value, (datetime, date, time)) else ""
        alternative = " or false" if spec.or_false else ""
        raise _error(source, table, key, value, f"must be a string{alternative}" + hint)
    rule = spec.check(value) if spec.check else None
    if rule:
        raise _error(source, table, key, value, rule)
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


def _validate(data: Mapping, source: str) -> dict:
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
            raise _error(source, "", name, given, "must be a table")
        raw[name] = _validate_keys(source, name, given, spec.keys)
        for first, second in spec.exactly_one:
            table = raw[name]
            if first in table and second in table:
                raise ScenarioError(
                    f"{source}: [{name}] {first} = {_fmt(table[first])} and [{name}] {second} = "
                    f"{_fmt(table[second])}: give only one of them"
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
            f"{source}: [orbit] {a_key} = {_fmt(raw[a_key])} with [orbit] eccentricity = {_fmt(e)}: "
            f"perigee altitude {perigee_alt_km:.3f} km is below the Earth's surface"
        )
    apogee_m = a_m * (1.0 + e)
    if apogee_m > MAX_APOGEE_RADIUS_M:
        raise ScenarioError(
            f"{source}: [orbit] {a_key} = {_fmt(raw[a_key])} with [orbit] eccentricity = {_fmt(e)}: "
            f"apogee {apogee_m / 1e3:.6g} km from the Earth's centre is beyond "
            f"{MAX_APOGEE_RADIUS_M / 1e3:.6g} km, the Moon's closest perigee less its sphere of "
            "influence: there the Earth no longer dominates the orbit"
        )
    return Orbit(
        epoch_utc=raw["epoch_utc"],
        epoch=_parse_epoch(raw["epoch_utc"]),
        semi_major_axis_m=a_m,
        eccentricity=e,
        inclination_rad=math.radians(raw["inclination_deg"]),
        raan_rad=math.radians(raw["raan_deg"]),
        arg_perigee_rad=math.radians(raw["arg_perigee_deg"]),
        true_anomaly_rad=math.radians(raw["true_anomaly_deg"]),
    )


def _min_time_deployment(data: Mapping) -> bool:
    """Whether the (not yet validated) scenario has a [deployment] that is not min-effort,
    and so needs no duration (a bad objective is reported with the [deployment] table)."""
    table = data.get("deployment")
    return isinstance(table, Mapping) and table.get("objective") != "min-effort"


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
        raise _error(source, "propagation", duration_key, raw[duration_key], rule)
    if raw["output_step_s"] > duration_s:
        rule = f"must be <= the duration ({duration_s:.6g} s)"
        raise _error(source, "propagation", "output_step_s", raw["output_step_s"], rule)
    if duration_s / raw["output_step_s"] > MAX_OUTPUTS:
        rule = (f"gives {duration_s / raw['output_step_s']:.3g} outputs over {duration_s:.6g} s: "
                f"at most {MAX_OUTPUTS:,} (each holds ~2 kB of results in memory)")
        raise _error(source, "propagation", "output_step_s", raw["output_step_s"], rule)
    rtol = raw.get("rtol", default_rtol(raw["integrator"]))
    floor = rtol_floor(raw["integrator"])
    if rtol < floor:
        rule = (f"must be >= {floor:g} with integrator {_fmt(raw['integrator'])}: tighter than "
                "double precision can hold (SUNDIALS stops at 1e-16, the one-step methods "
                "at 1e-18)")
        raise _error(source, "propagation", "rtol", rtol, rule)
    interval = raw.get("correction_interval_s", raw["output_step_s"])
    multiple = interval / raw["output_step_s"]
    if abs(multiple - round(multiple)) > 1e-9 * multiple or round(multiple) < 1:
        rule = f"must be a whole multiple of output_step_s ({raw['output_step_s']:g} s)"
        raise _error(source, "propagation", "correction_interval_s", interval, rule)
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


def _build_tether(raw: dict, source: str, final_length_m: float | None,
                  duration_s: float) -> Tether:
    """The tether: constant length_m, or the profile file (relative to the scenario file)
    whose final length length_m (if given) must equal."""
    if "profile" not in raw:
        if "length_m" in raw:
            return Tether(raw["length_m"])
        if final_length_m is not None:
            return Tether(final_length_m)
        raise ScenarioError(f"{source}: missing required key [tether] length_m (or give "
                            "[tether] profile, or [deployment] final_length_m)")
    name = raw["profile"]
    path = Path(name)
    if not path.is_absolute() and Path(source).is_file():
        path = Path(source).parent / path
    try:
        profile = read_profile(path)
    except ProfileError as err:
        raise _error(source, "tether", "profile", name, str(err)) from None
    final = profile.final_length_m
    if "length_m" in raw and not math.isclose(raw["length_m"], final, rel_tol=1e-9):
        raise _error(source, "tether", "length_m", raw["length_m"],
                     f"must equal the final length of [tether] profile ({final:.9g} m); "
                     "or leave it out")
    if duration_s > profile.end_s and not profile.settles():
        rule = (f"the last knot (t_s = {profile.end_s:g}) has length_rate_m_s or "
                "length_accel_m_s2 != 0, but L stays constant after it and the propagation "
                f"runs on to {duration_s:g} s: end the profile at rest or shorten the duration")
        raise _error(source, "tether", "profile", name, rule)
    return Tether(final, profile)


def _build_deployment(raw: dict, tether_length_m: float | None, source: str) -> Deployment:
    final = raw.get("final_length_m", tether_length_m)
    if final is None:
        raise ScenarioError(f"{source}: missing key [deployment] final_length_m (or give "
                            "[tether] length_m)")
    if tether_length_m is not None and not math.isclose(final, tether_length_m,
                                                        rel_tol=1e-9):
        raise _error(source, "deployment", "final_length_m", final,
                     f"must equal [tether] length_m ({tether_length_m:g} m) when both are "
                     "given")
    if not raw["initial_length_m"] < final:
        raise _error(source, "deployment", "initial_length_m", raw["initial_length_m"],
                     f"must be below the final length ({final:g} m)")
    if raw["ejection_speed_m_s"] > raw["max_rate_m_s"]:
        raise _error(source, "deployment", "ejection_speed_m_s", raw["ejection_speed_m_s"],
                     f"exceeds [deployment] max_rate_m_s = {raw['max_rate_m_s']:g}: the spool "
                     "limit would be broken at the start")
    return Deployment(
        initial_length_m=raw["initial_length_m"], ejection_speed_m_s=raw["ejection_speed_m_s"],
        final_length_m=final, max_rate_m_s=raw["max_rate_m_s"],
        max_accel_m_s2=raw["max_accel_m_s2"], max_jerk_m_s3=raw["max_jerk_m_s3"],
        tension_margin_N=raw["tension_margin_N"],
        final_alpha_max_rad=math.radians(raw["final_alpha_max_deg"]),
        final_beta_max_rad=math.radians(raw["final_beta_max_deg"]),
        final_rate_max_rad_s=raw["final_rate_max_rad_s"],
        objective=raw["objective"], intervals=raw["intervals"],
    )


def _build_forces(raw: dict, source: str) -> Forces:
    gravity = raw["gravity"]
    degree, order = raw.get("degree"), raw.get("order")
    if gravity == "point-mass":
        for key in ("degree", "order"):
            if key in raw:
                raise _error(source, "forces", key, raw[key],
                             'applies to a spherical-harmonic gravity model, not "point-mass"')
    else:
        maximum = load_gravity_model(gravity).max_degree
        degree = 12 if degree is None else degree
        order = degree if order is None else order
        if degree > maximum:
            raise _error(source, "forces", "degree", degree,
                         f"is above {gravity}'s maximum degree {maximum}")
        if order > degree:
            raise _error(source, "forces", "order", order, f"must be <= degree ({degree})")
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
        raise _error(source, "tether", key, value, rule)
    perigee_km = (perigee_m - R_EARTH_M) / 1e3
    if forces.drag is not None and perigee_km < MIN_DRAG_PERIGEE_KM:
        rule = (f"the perigee altitude {perigee_km:.6g} km is below {MIN_DRAG_PERIGEE_KM:g} km, "
                "where the atmosphere tables start and the flow stops being free-molecular")
        raise _error(source, "forces", "drag", raw["forces"]["drag"], rule)
    sats = raw["satellites"]
    for k in (1, 2):
        ratio = sats[f"area{k}_m2"] / sats[f"m{k}_kg"]
        if ratio > MAX_AREA_TO_MASS_M2_KG:
            rule = (f"gives area{k}_m2 / m{k}_kg = {ratio:.3g} m^2/kg: at most "
                    f"{MAX_AREA_TO_MASS_M2_KG:g} m^2/kg (solar sails reach ~30; beyond, drag and "
                    "radiation pressure are no longer perturbations)")
            raise _error(source, "satellites", f"area{k}_m2", sats[f"area{k}_m2"], rule)
    end = orbit.epoch + timedelta(seconds=propagation.duration_s)
    run = f"the run ({orbit.epoch.isoformat()} to {end.isoformat()} UTC)"
    if forces.needs_ephemeris:
        first, last = coverage_utc()
        if not (first <= orbit.epoch and end <= last):
            rule = (f"{run} leaves DE405, which covers {first.date()} to {last.date()}; the "
                    "Sun and Moon of [forces] third_body, srp and the diurnal bulge come from it")
            raise _error(source, "orbit", "epoch_utc", raw["orbit"]["epoch_utc"], rule)
    if forces.needs_ephemeris or forces.needs_earth_orientation:
        first, stop = utc_table_range()
        if not (first <= orbit.epoch and end < stop):
            rule = (f"{run} leaves the installed ERFA's leap-second table ({first.date()} to "
                    f"{(stop - timedelta(days=1)).date()}): TAI - UTC, and so the instant the "
                    "epoch names, is not known outside it (a newer pyerfa extends it)")
            raise _error(source, "orbit", "epoch_utc", raw["orbit"]["epoch_utc"], rule)


def _build_uncertainty(raw: dict, libration: dict, source: str) -> Uncertainty | None:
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
        if table["dist"] == "uniform":
            if not table["low"] < table["high"]:
                raise _error(source, f"uncertainty.{key}", "high", table["high"],
                             f"must be > low ({table['low']:g})")
            if key == "beta_deg" and not -90.0 <= table["low"] < table["high"] <= 90.0:
                raise _error(source, "uncertainty.beta_deg", "low", table["low"],
                             "low and high must be in [-90, 90] (the range of beta)")
    return Uncertainty(samples=raw["samples"], seed=raw.get("seed", 0),
                       distributions={key: Distribution(**table) for key, table in named.items()})


def _deep_merge(base: dict, changes: Mapping) -> dict:
    """Merge ``changes`` into ``base`` (in place) table by table; return ``base``."""
    for key, value in changes.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            _deep_merge(base[key], value)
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
        raise ScenarioError(f"{source}: a scenario must be a table, got {_fmt(data)}")
    raw = _validate(data, source)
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
        deployment = _build_deployment(deployment_raw, given, source)
    _check_domain(raw, orbit, forces, propagation, tether, source)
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
        uncertainty=_build_uncertainty(raw["uncertainty"], lib, source),
        deployment=deployment,
    )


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
    if not sep or not value or not all(_BARE_KEY.fullmatch(part) for part in parts):
        raise ScenarioError(
            f"override {_fmt(text)}: expected key=value with a dotted key, "
            "e.g. propagation.duration_s=3600"
        )
    try:
        document = tomllib.loads(f"v = {value}")
    except tomllib.TOMLDecodeError as exc:
        if not _BARE_WORD.fullmatch(value):
            raise ScenarioError(f"override {_fmt(text)}: cannot read the value: {exc}") from exc
        parsed: Any = value
    else:
        if set(document) != {"v"}:
            raise ScenarioError(f"override {_fmt(text)}: the value must be a single TOML value")
        parsed = value if isinstance(document["v"], (datetime, date, time)) else document["v"]
    for part in reversed(parts):
        parsed = {part: parsed}
    return parsed
