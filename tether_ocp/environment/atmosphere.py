"""Symbolic thermosphere density models for aerodynamic drag.

Each model is a small immutable object with a ``name`` and a builder
``density(r, t, sun_position) -> casadi scalar`` (kg/m^3) that uses casadi
operations only, so it evaluates on SX, MX or plain numbers:

* ``r``: position (3,), m, in the geocentric inertial frame;
* ``t``: time, s since the scenario epoch (passed on to ``sun_position``);
* ``sun_position``: a callable ``t -> (3,)`` geocentric inertial Sun position in m,
  or ``None`` for models that do not need the Sun (``needs_sun`` is False).

Height and frame
----------------
Both tables give density against height above the Earth's ellipsoid: the models take
the exact geodetic height above WGS 84 (:mod:`tether_ocp.environment.ellipsoid`) about
the Earth's figure axis ``earth_axis(t)`` from the Earth orientation, and
Harris-Priester turns its bulge about that axis. Without ``earth_axis`` the inertial z
axis stands in for it (a 2004 epoch's pole is 0.025 deg from J2000's: up to 9 m of
height at mid latitudes); the first-order height r - a (1 - f sin^2 phi') was up to 27 m
low in LEO, a density ~3e-4 too high at 400 km.

Band switching uses ``casadi.if_else``: the models stay symbolic and
differentiable inside each band, and their slope is discontinuous at band
boundaries (see each class).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import casadi as ca

from tether_ocp.environment.ellipsoid import WGS84, Ellipsoid

SunPosition = Callable[[ca.SX], ca.SX]
"""``sun_position(t) -> (3,)``: geocentric inertial Sun position, m."""

EarthAxis = Callable[[ca.SX], ca.SX]
"""``earth_axis(t) -> (3,)``: the Earth's figure axis, a unit vector in the inertial frame."""


class Atmosphere(Protocol):
    """A density model: ``density(r, t, sun_position)`` in kg/m^3."""

    name: ClassVar[str]
    needs_sun: ClassVar[bool]

    def density(self, r: ca.SX, t: ca.SX, sun_position: SunPosition | None) -> ca.SX:
        ...

    def kinks(self, r: ca.SX, t: ca.SX) -> ca.SX:
        """Height above each band boundary, m (a vector): the density's slope (or value)
        jumps where an entry changes sign."""
        ...


def _height_m(ellipsoid: Ellipsoid, earth_axis: EarthAxis | None, r: ca.SX, t: ca.SX) -> ca.SX:
    """Geodetic height (m) of the inertial position r at t above ``ellipsoid``."""
    return ellipsoid.geodetic_height_m(r, None if earth_axis is None else earth_axis(t))


def _select_band(height: ca.SX, starts: Sequence[float], values: Sequence[ca.SX]) -> ca.SX:
    """``values[i]`` where ``starts[i] <= height < starts[i + 1]``.

    ``values[0]`` also applies below ``starts[1]`` and ``values[-1]`` above
    ``starts[-1]`` (``starts[0]`` is not tested). A chain of ``if_else`` nodes, so
    it works on SX, MX and numbers and differentiates band by band.
    """
    selected = values[0]
    for start, value in zip(starts[1:], values[1:]):
        selected = ca.if_else(height >= start, value, selected)
    return selected


# --------------------------------------------------------------------------- exponential
VALLADO_TABLE_8_4: tuple[tuple[float, float, float], ...] = (
    # base altitude h0 (km), nominal density rho0 (kg/m^3), scale height H (km)
    (0.0, 1.225, 7.249),
    (25.0, 3.899e-2, 6.349),
    (30.0, 1.774e-2, 6.682),
    (40.0, 3.972e-3, 7.554),
    (50.0, 1.057e-3, 8.382),
    (60.0, 3.206e-4, 7.714),
    (70.0, 8.770e-5, 6.549),
    (80.0, 1.905e-5, 5.799),
    (90.0, 3.396e-6, 5.382),
    (100.0, 5.297e-7, 5.877),
    (110.0, 9.661e-8, 7.263),
    (120.0, 2.438e-8, 9.473),
    (130.0, 8.484e-9, 12.636),
    (140.0, 3.845e-9, 16.149),
    (150.0, 2.070e-9, 22.523),
    (180.0, 5.464e-10, 29.740),
    (200.0, 2.789e-10, 37.105),
    (250.0, 7.248e-11, 45.546),
    (300.0, 2.418e-11, 53.628),
    (350.0, 9.518e-12, 53.298),
    (400.0, 3.725e-12, 58.515),
    (450.0, 1.585e-12, 60.828),
    (500.0, 6.967e-13, 63.822),
    (600.0, 1.454e-13, 71.835),
    (700.0, 3.614e-14, 88.667),
    (800.0, 1.170e-14, 124.64),
    (900.0, 5.245e-15, 181.05),
    (1000.0, 3.019e-15, 268.00),
)
"""Exponential atmosphere, Vallado, *Fundamentals of Astrodynamics and
Applications* (4th ed., 2013), Table 8-4. Band i covers h0_i <= h < h0_{i+1}; the
last band is h >= 1000 km."""


@dataclass(frozen=True, kw_only=True)
class ExponentialAtmosphere:
    """Piecewise exponential density, rho = rho0 exp(-(h - h0) / H) (kg/m^3).

    The band (h0, rho0, H) containing the height h is taken from Vallado's
    Table 8-4 (:data:`VALLADO_TABLE_8_4`); static (no Sun, no time dependence),
    a mean-solar-activity profile.

    Smoothness: inside each band the density is analytic. At each of the 27 band
    boundaries the slope d(ln rho)/dh jumps from -1/H_{i-1} to -1/H_i (e.g. at
    400 km from -1/53.3 km to -1/58.5 km), and the density itself jumps by the
    table's rounding: the bands do not meet exactly, by at most 0.14 % (at 25 km;
    < 0.01 % above 30 km, 0.0004 % at 400 km). Integrators cross these points with
    a step-size cut; an optimiser working across a boundary sees a kink.

    Outside the table: below 0 km the first band is extrapolated; above 1000 km
    the table's own last band (H = 268 km) applies without limit.

    Parameters
    ----------
    ellipsoid : the reference ellipsoid heights are measured above (WGS 84).
    earth_axis : t -> the Earth's figure axis (inertial unit vector); None: the z axis.
    """

    ellipsoid: Ellipsoid = WGS84
    earth_axis: EarthAxis | None = None

    name: ClassVar[str] = "exponential"
    needs_sun: ClassVar[bool] = False

    def density(self, r: ca.SX, t: ca.SX = 0.0, sun_position: SunPosition | None = None) -> ca.SX:
        """Density (kg/m^3) at position r (m, inertial) and time t (s, for the axis);
        sun_position unused."""
        height = _height_m(self.ellipsoid, self.earth_axis, r, t)
        starts = [1e3 * h0_km for h0_km, _, _ in VALLADO_TABLE_8_4]
        log_rho = [
            math.log(rho0) - (height - 1e3 * h0_km) / (1e3 * scale_km)
            for h0_km, rho0, scale_km in VALLADO_TABLE_8_4
        ]
        return ca.exp(_select_band(height, starts, log_rho))

    def kinks(self, r: ca.SX, t: ca.SX = 0.0) -> ca.SX:
        """Height above each of the 27 band boundaries, m (see :class:`Atmosphere`)."""
        height = _height_m(self.ellipsoid, self.earth_axis, r, t)
        return ca.vertcat(*(height - 1e3 * h0_km for h0_km, _, _ in VALLADO_TABLE_8_4[1:]))


# --------------------------------------------------------------------------- Harris-Priester
HARRIS_PRIESTER_TABLE_3_8: tuple[tuple[float, float, float], ...] = (
    # height (km), minimum (antapex) density, maximum (apex) density, both g/km^3
    (100.0, 497400.0, 497400.0),
    (120.0, 24900.0, 24900.0),
    (130.0, 8377.0, 8710.0),
    (140.0, 3899.0, 4059.0),
    (150.0, 2122.0, 2215.0),
    (160.0, 1263.0, 1344.0),
    (170.0, 800.8, 875.8),
    (180.0, 528.3, 601.0),
    (190.0, 361.7, 429.7),
    (200.0, 255.7, 316.2),
    (210.0, 183.9, 239.6),
    (220.0, 134.1, 185.3),
    (230.0, 99.49, 145.5),
    (240.0, 74.88, 115.7),
    (250.0, 57.09, 93.08),
    (260.0, 44.03, 75.55),
    (270.0, 34.30, 61.82),
    (280.0, 26.97, 50.95),
    (290.0, 21.39, 42.26),
    (300.0, 17.08, 35.26),
    (320.0, 10.99, 25.11),
    (340.0, 7.214, 18.19),
    (360.0, 4.824, 13.37),
    (380.0, 3.274, 9.955),
    (400.0, 2.249, 7.492),
    (420.0, 1.558, 5.684),
    (440.0, 1.091, 4.355),
    (460.0, 0.7701, 3.362),
    (480.0, 0.5474, 2.612),
    (500.0, 0.3916, 2.042),
    (520.0, 0.2819, 1.605),
    (540.0, 0.2042, 1.267),
    (560.0, 0.1488, 1.005),
    (580.0, 0.1092, 0.7997),
    (600.0, 0.08070, 0.6390),
    (620.0, 0.06012, 0.5123),
    (640.0, 0.04519, 0.4121),
    (660.0, 0.03430, 0.3325),
    (680.0, 0.02632, 0.2691),
    (700.0, 0.02043, 0.2185),
    (720.0, 0.01607, 0.1779),
    (740.0, 0.01281, 0.1452),
    (760.0, 0.01036, 0.1190),
    (780.0, 0.008496, 0.09776),
    (800.0, 0.007069, 0.08059),
    (840.0, 0.004680, 0.05741),
    (880.0, 0.003200, 0.04210),
    (920.0, 0.002210, 0.03130),
    (960.0, 0.001560, 0.02360),
    (1000.0, 0.001150, 0.01810),
)
"""Harris-Priester density parameters for mean solar activity, Montenbruck & Gill,
*Satellite Orbits* (Springer, 2000), Sect. 3.5.2, Table 3.8. 1 g/km^3 = 1e-12 kg/m^3."""

_G_PER_KM3 = 1e-12  # kg/m^3


@dataclass(frozen=True, kw_only=True)
class HarrisPriesterAtmosphere:
    """Harris-Priester density with the diurnal bulge (Montenbruck & Gill Sect. 3.5.2).

    rho = rho_m(h) + (rho_M(h) - rho_m(h)) cos^n(psi / 2), where rho_m, rho_M are
    the antapex (night) and apex (day) densities of Table 3.8
    (:data:`HARRIS_PRIESTER_TABLE_3_8`, mean solar activity), interpolated
    exponentially between table heights (ln rho linear in h), and psi is the angle
    between the position and the apex of the bulge. The apex lies at the Sun's
    declination delta and at right ascension alpha + lag (the bulge peaks about 2 h
    after local noon), both of date: the Sun's direction turned by ``lag_deg`` about
    the Earth's axis k (Rodrigues: e_b = c u + s k x u + (1 - c)(k.u) k for the Sun's
    direction u), the same vector as Montenbruck & Gill's true-of-date coordinates give,
    without atan2 singularities. cos^n(psi/2) = ((1 + cos psi) / 2)^(n/2).

    Smoothness: continuous everywhere; the slope d(ln rho_m)/dh, d(ln rho_M)/dh
    jumps at each of the 48 interior table heights. The bulge factor is
    continuously differentiable for n >= 2 (required).

    Outside the table (100-1000 km): below 100 km the 100-120 km segment is
    extrapolated (scale height 6.7 km), above 1000 km the 960-1000 km segment
    (antapex scale height 131 km, apex 151 km). Montenbruck & Gill define the
    model on 100-1000 km only; the extrapolation keeps it continuous.

    Parameters
    ----------
    exponent : n (-), >= 2. Montenbruck & Gill recommend 2 for low-inclination and
        6 for polar orbits. Default 4, the middle value, chosen for the paper's
        51 deg orbit (a judgement: the source gives no value for mid inclinations).
    lag_deg : right-ascension lag of the bulge apex behind the Sun, deg (30).
    ellipsoid : the reference ellipsoid heights are measured above (WGS 84).
    earth_axis : t -> the Earth's figure axis (inertial unit vector); None: the z axis.
    """

    exponent: float = 4.0
    lag_deg: float = 30.0
    ellipsoid: Ellipsoid = WGS84
    earth_axis: EarthAxis | None = None

    name: ClassVar[str] = "harris-priester"
    needs_sun: ClassVar[bool] = True

    def __post_init__(self):
        if not self.exponent >= 2.0:
            raise ValueError(f"exponent n must be >= 2 (smooth bulge), got {self.exponent}")
        if not -180.0 <= self.lag_deg <= 180.0:
            raise ValueError(f"lag_deg must be in [-180, 180], got {self.lag_deg}")

    def density(self, r: ca.SX, t: ca.SX, sun_position: SunPosition | None) -> ca.SX:
        """Density (kg/m^3) at position r (m, inertial) and time t (s)."""
        if sun_position is None:
            raise ValueError("the Harris-Priester model needs sun_position(t)")
        height = _height_m(self.ellipsoid, self.earth_axis, r, t)
        rho_min = ca.exp(self._log_interpolate(height, column=1))
        rho_max = ca.exp(self._log_interpolate(height, column=2))

        sun = sun_position(t)
        sun = sun / ca.norm_2(sun)
        lag = math.radians(self.lag_deg)
        c, s = math.cos(lag), math.sin(lag)
        if self.earth_axis is None:  # about z
            apex = ca.vertcat(c * sun[0] - s * sun[1], s * sun[0] + c * sun[1], sun[2])
        else:
            k = self.earth_axis(t)
            apex = c * sun + s * ca.cross(k, sun) + (1.0 - c) * ca.dot(k, sun) * k
        cos_psi = ca.dot(apex, r) / ca.norm_2(r)
        half_angle_cos_sq = ca.fmax((1.0 + cos_psi) / 2.0, 0.0)  # cos^2(psi/2)
        bulge = half_angle_cos_sq ** (self.exponent / 2.0)
        return rho_min + (rho_max - rho_min) * bulge

    def kinks(self, r: ca.SX, t: ca.SX) -> ca.SX:
        """Height above each of the 48 interior table heights, m (see :class:`Atmosphere`)."""
        height = _height_m(self.ellipsoid, self.earth_axis, r, t)
        return ca.vertcat(*(height - 1e3 * row[0] for row in HARRIS_PRIESTER_TABLE_3_8[1:-1]))

    @staticmethod
    def _log_interpolate(height: ca.SX, column: int) -> ca.SX:
        """ln(density in kg/m^3), linear in height between table nodes."""
        heights = [1e3 * row[0] for row in HARRIS_PRIESTER_TABLE_3_8]
        logs = [math.log(row[column] * _G_PER_KM3) for row in HARRIS_PRIESTER_TABLE_3_8]
        segments = [
            logs[i]
            + (logs[i + 1] - logs[i]) / (heights[i + 1] - heights[i]) * (height - heights[i])
            for i in range(len(heights) - 1)
        ]
        return _select_band(height, heights[:-1], segments)


ATMOSPHERE_MODELS: dict[str, type] = {
    model.name: model for model in (ExponentialAtmosphere, HarrisPriesterAtmosphere)
}
"""Density models by ``name``, for the scenario layer."""


def atmosphere_model(name: str, **options: Any) -> Atmosphere:
    """The density model called ``name`` with its options (unknown ones are an error)."""
    try:
        model = ATMOSPHERE_MODELS[name]
    except KeyError:
        raise ValueError(
            f"unknown atmosphere {name!r}; valid: {', '.join(ATMOSPHERE_MODELS)}"
        ) from None
    return model(**options)
