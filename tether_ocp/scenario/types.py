"""The validated scenario in SI units: its tables as frozen dataclasses, and the domain the
model and its data serve (the limits the validation enforces)."""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime

from tether_ocp.correction import CORRECTION_METRICS
from tether_ocp.dynamics.knots import KnotProfile
from tether_ocp.dynamics.registry import MODELS
from tether_ocp.environment.atmosphere import ATMOSPHERE_MODELS
from tether_ocp.environment.gravity_models import GRAVITY_MODELS
from tether_ocp.environment.timescales import SECONDS_PER_DAY
from tether_ocp.forces.drag import DEFAULT_AREA_M2, DEFAULT_CD
from tether_ocp.forces.srp import DEFAULT_CR
from tether_ocp.integrators.registry import AUTO, METHODS, default_rtol

VALID_INTEGRATORS = (AUTO, *METHODS)
VALID_GRAVITY = ("point-mass", *GRAVITY_MODELS)
VALID_BODIES = ("sun", "moon")
VALID_ATMOSPHERES = tuple(ATMOSPHERE_MODELS)
VALID_STATE_CORRECTIONS = ("off", *CORRECTION_METRICS)
VALID_ON_SLACK = ("stop", "continue")
VALID_DISTRIBUTIONS = ("normal", "uniform")
VALID_TETHER_MODELS = tuple(MODELS)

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
VALID_LAWS = ("tvlqr", "nmpc")
RELEASE_VALUES = ("ejection_speed_m_s", "ejection_direction_deg")
"""The deployment errors an [uncertainty] table may name besides the libration: the
ejection speed (a normal about the [deployment] ejection speed) and the angle of the
ejection off the tether line (a cone: the angle drawn, its azimuth uniform)."""
VALID_DESIGN_FORCES = ("point-mass", "scenario")
VALID_SUCCESS_MARGINS = ("margin", "taut")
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

    @property
    def reduced_mass_kg(self) -> float:
        """m1 m2 / (m1 + m2), kg: the mass the tension's relative motion sees."""
        return self.m1_kg * self.m2_kg / (self.m1_kg + self.m2_kg)


@dataclass(frozen=True)
class Tether:
    """The tether.

    Attributes
    ----------
    length_m : float
        Its (unstretched) length, m: constant without a profile; with one, the profile's
        final length (the length after deployment).
    profile : KnotProfile or None
        The prescribed length L(t) read from ``[tether] profile``, or None (constant).
    model : str
        The tether model, one of ``VALID_TETHER_MODELS``: ``"rigid"`` (the paper's) or
        ``"elastic"`` (a tension-only spring-damper line).
    stiffness_N, damping_ratio, initial_stretch_m : float or None
        The elastic line's axial stiffness EA (N), damping ratio zeta (-) and initial
        stretch l(0) - L(0) (m; None: the static stretch); None for a rigid line.
    """

    length_m: float
    profile: KnotProfile | None = None
    model: str = "rigid"
    stiffness_N: float | None = None
    damping_ratio: float | None = None
    initial_stretch_m: float | None = None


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
        ``beta_dot_rad_s``, and for a deployment :data:`RELEASE_VALUES`) ->
        :class:`Distribution`; the keys not named keep their value.
    """

    samples: int
    seed: int
    distributions: dict[str, Distribution]


@dataclass(frozen=True)
class Deployment:
    """The length manoeuvre to design (``[deployment]``; see :mod:`tether_ocp.deployment`):
    a deployment (L_f > L0), a retrieval (L_f < L0) or libration damping (L_f = L0).

    Attributes
    ----------
    initial_length_m, final_length_m : float
        Length at the start and at t_f, m.
    initial_rate_m_s : float
        L'(0), m/s (a deployment may call it ``ejection_speed_m_s``).
    final_rate_m_s : float
        L'(t_f), m/s (0: at rest).
    min_length_m, max_length_m : float
        Bounds on L throughout, m (defaults: just above 0, and max(L0, L_f)).
    max_rate_m_s, max_accel_m_s2, max_jerk_m_s3 : float
        Spool limits on the magnitudes of L', L'' and the jerk (m/s, m/s^2, m/s^3).
    tension_margin_N : float
        The tension must stay at or above it over the whole manoeuvre, N.
    max_tension_N : float or None
        Ceiling on the tension over the whole manoeuvre, N (None: no ceiling).
    final_alpha_max_rad, final_beta_max_rad : float
        Bounds on abs(alpha), abs(beta) at t_f, rad.
    final_rate_max_rad_s : float
        Bound on abs(alpha_dot), abs(beta_dot) at t_f (relative to the local frame), rad/s.
    objective : str
        ``"min-time"`` (t_f free) or ``"min-effort"`` (the integral of L''^2 over a t_f
        fixed at the [propagation] duration).
    intervals : int
        Mesh intervals of the first transcription (the refinement's start).
    max_intervals : int
        The refinement stops, unconverged, rather than exceed this many intervals.
    """

    initial_length_m: float
    initial_rate_m_s: float
    final_length_m: float
    final_rate_m_s: float
    min_length_m: float
    max_length_m: float
    max_rate_m_s: float
    max_accel_m_s2: float
    max_jerk_m_s3: float
    tension_margin_N: float
    max_tension_N: float | None
    final_alpha_max_rad: float
    final_beta_max_rad: float
    final_rate_max_rad_s: float
    objective: str
    intervals: int
    max_intervals: int

    @property
    def manoeuvre(self) -> str:
        """``"deployment"``, ``"retrieval"`` or ``"damping"`` (L_f above, below or at L0)."""
        if self.final_length_m > self.initial_length_m:
            return "deployment"
        return "retrieval" if self.final_length_m < self.initial_length_m else "damping"


def _require_non_negative(values: object, names: Sequence[str], prefix: str = "") -> None:
    """Raise ValueError naming the first of the attributes ``names`` that is not a finite
    number >= 0 (as the key ``prefix + name``)."""
    for name in names:
        value = getattr(values, name)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{prefix}{name} = {value}: must be a finite number >= 0")


@dataclass(frozen=True)
class TrackingWeights:
    """The weights of the tracking cost, each on a deviation over its unit, squared
    (:mod:`tether_ocp.deployment.tracking`).

    Parameters
    ----------
    q_alpha, q_beta, q_alpha_dot, q_beta_dot, q_length, q_rate, q_accel : float
        The tracked quantities' weights (dimensionless, >= 0).
    r : float
        The jerk correction's weight (> 0), in units of the jerk limit.
    q_final : float
        The terminal cost's multiple of the running weights (>= 0).

    The defaults weigh L'' and the jerk a hundred times the rest: with r = q_accel = 1 the
    corrections ride the spool limits (the README's closed-loop section).
    """

    q_alpha: float = 1.0
    q_beta: float = 1.0
    q_alpha_dot: float = 1.0
    q_beta_dot: float = 1.0
    q_length: float = 1.0
    q_rate: float = 1.0
    q_accel: float = 100.0
    r: float = 100.0
    q_final: float = 100.0

    def __post_init__(self):
        _require_non_negative(self, ("q_alpha", "q_beta", "q_alpha_dot", "q_beta_dot",
                                     "q_length", "q_rate", "q_accel", "q_final"))
        if not (math.isfinite(self.r) and self.r > 0):
            raise ValueError(f"r = {self.r}: must be a finite number > 0")


@dataclass(frozen=True)
class MeasurementNoise:
    """White noise on what the closed loop measures (standard deviations, >= 0; 0 is none).

    Parameters
    ----------
    length_m, length_rate_m_s : float
        The spool's length and length rate.
    tension_N : float
        The deployer's tension sensor.
    baseline_m, baseline_rate_m_s : float
        Each axis of the relative position and velocity of the two satellites, as a GPS
        baseline gives them (from which the libration angles and rates follow).
    """

    length_m: float = 0.0
    length_rate_m_s: float = 0.0
    tension_N: float = 0.0
    baseline_m: float = 0.0
    baseline_rate_m_s: float = 0.0

    def __post_init__(self):
        _require_non_negative(self, self.names(), "noise_")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The measured quantities, as the ``noise_*`` keys name them (after ``noise_``)."""
        return tuple(item.name for item in dataclasses.fields(cls))


@dataclass(frozen=True)
class Control:
    """The closed loop that tracks the [deployment] optimum (``[control]``; see
    :mod:`tether_ocp.deployment.closed_loop`).

    Attributes
    ----------
    law : str
        ``"tvlqr"``: time-varying LQR gains along the optimum; ``"nmpc"``: the horizon's
        corrections re-optimised by IPOPT at every step (:mod:`tether_ocp.deployment.predictive`).
    control_step_s : float
        The spool's command is updated this often, s.
    weights : TrackingWeights
        The tracking cost.
    design_forces : str
        ``"point-mass"``: the optimum and the gains on point-mass gravity alone, the truth
        on the scenario's [forces]; ``"scenario"``: both on the scenario's forces.
    success_margin : str
        ``"margin"``: a flight succeeds with the tension at or above the margin
        throughout; ``"taut"``: above 0.
    reference_bounds_share : float
        The reference is designed to this share of the final libration bounds, in (0, 1],
        so that a tracked flight ends inside them.
    reference_margin_factor : float
        The reference keeps this multiple of the tension margin, >= 1.
    noise : MeasurementNoise
        The measurements' noise (the ``noise_*`` keys).
    horizon_s : float
        The receding horizon of ``law = "nmpc"``, s (at least the control step).
    """

    law: str
    control_step_s: float
    weights: TrackingWeights
    design_forces: str
    success_margin: str
    reference_bounds_share: float
    reference_margin_factor: float
    noise: MeasurementNoise = MeasurementNoise()
    horizon_s: float = 20.0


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
    control : Control
        The ``[control]`` table (its defaults when the file has none).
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
    control: Control | None = None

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
        from tether_ocp.scenario.build import deep_merge, scenario_from_dict
        from tether_ocp.scenario.schema import EXCLUSIVE, fmt

        if not isinstance(changes, Mapping):
            raise ScenarioError(f"{self.source}: overrides must be a table, got {fmt(changes)}")
        merged = copy.deepcopy(self.raw)
        for table, pair in EXCLUSIVE:
            given = changes.get(table)
            if isinstance(given, Mapping) and sum(key in given for key in pair) == 1:
                merged[table] = {k: v for k, v in merged[table].items() if k not in pair}
        return scenario_from_dict(deep_merge(merged, changes), self.source)
