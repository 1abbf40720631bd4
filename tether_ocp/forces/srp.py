"""Solar radiation pressure on one satellite: cannonball model, smooth conical shadow of
the ellipsoidal Earth."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import casadi as ca

from tether_ocp.environment.ellipsoid import WGS84, Ellipsoid
from tether_ocp.parameters import Parameter

SOLAR_PRESSURE_N_M2 = 4.56e-6
"""Solar radiation pressure at 1 AU, N/m^2 (Montenbruck & Gill, *Satellite Orbits*,
2000, Sect. 3.4: solar flux 1367 W/m^2 over the speed of light)."""

ASTRONOMICAL_UNIT_M = 149597870700.0
"""Astronomical unit, m (IAU 2012 Resolution B2)."""

SUN_RADIUS_M = 6.96e8
"""Solar radius, m (696 000 km, as in Montenbruck & Gill's shadow model, Sect. 3.4)."""

DEFAULT_CR = 1.3
"""Representative radiation-pressure coefficient of a small satellite (-): the paper
gives no value; 1 is a black body, 2 a perfect mirror."""

_SATELLITES = (1, 2)
_SATURATION = 20.0  # |x| beyond which the shadow factor is 0 or 1 to < 1e-25
_ANGLE_FLOOR = 1e-12  # rad: keeps the angle's derivative finite at exact alignment


def _area_parameter(satellite: int, area_m2: float) -> Parameter:
    """``area<k>_m2``; drag.py declares the identical Parameter (forces import no force)."""
    return Parameter(
        f"area{satellite}_m2", float(area_m2), "m^2",
        f"cross-section area of satellite {satellite} (cannonball: drag and radiation pressure)",
    )


def shadow_factor(r, sun, shadow_width: float = 1.0, ellipsoid: Ellipsoid = WGS84, axis=None):
    """Fraction of the Sun's disk seen from r past the Earth, smoothed (0 umbra, 1 sunlight).

    The Earth is the ``ellipsoid`` about ``axis``: r and the Sun are first mapped by
    :meth:`Ellipsoid.to_sphere` (the axial components stretched by a/b), which turns the
    ellipsoid into the sphere of radius a and keeps which rays graze it, so the edge
    of the shadow of the Sun's centre is the ellipsoid's exactly; the Sun's disk is
    distorted by up to f = 0.34 % of its 0.27 deg radius, about 0.01 s of the ~8 s
    penumbra. (The sphere of radius 6378136.3 m used before stands 21 km above WGS 84's
    poles; on issue 10's 12-h SRP case it moved the orbit by 5.4 cm.)

    Conical geometry on the sphere (Montenbruck & Gill 2000, Sect. 3.4): seen from the
    satellite, the Sun has apparent radius a = asin(R_sun / |s - r|), the Earth
    b = asin(R_E / |r|), and their centres are c apart. The exact occulted fraction
    is 0 for c >= a + b, 1 for c <= b - a (umbra) and the area of the overlapping
    disks in between (penumbra), a C^1 function with unbounded curvature at both
    edges. In LEO b (~70 deg) >> a (0.27 deg), the Earth's limb is nearly straight
    across the Sun's disk, and at normalised separation u = (c - b) / a the visible
    fraction is the circular-segment law g(u) = 1/2 + (u sqrt(1 - u^2) + asin u) / pi.
    The smooth factor replaces u by tanh(u / w), w = ``shadow_width``:

        nu = g(tanh(u / w)) = 1/2 + (tanh(x) sech(x) + gd(x)) / pi,  x = (c - b) / (w a),

    gd the Gudermannian, 2 atan(tanh(x/2)). nu is analytic in r (x is saturated at
    |x| = 20, where nu is 0 or 1 to 1e-26), rises monotonically
    (dnu/dx = 2 sech(x)^3 / pi > 0) and approaches 0 and 1 as
    (16 / (3 pi)) exp(-3 |x|). Against the exact conical fraction at 400 km with
    w = 1 (tests): within 0.07 inside the penumbra, 4e-3 at |c - b| = 2a (one Sun
    radius beyond its edges), 2e-4 at 3a, 1e-5 at 4a.

    Parameters
    ----------
    r : satellite position (3,), m, geocentric inertial (outside the Earth).
    sun : Sun position (3,), m, same frame.
    shadow_width : w (-), > 0: the transition width in units of the Sun's apparent
        radius a (~4.65e-3 rad). w = 1 matches the physical penumbra's slope at its
        middle. Smaller w sharpens toward a step; larger w spreads the transition.
    ellipsoid : the occulting Earth's shape (WGS 84; flattening 0 for a sphere).
    axis : the ellipsoid's axis (3,), a unit vector in the frame of r; default z.

    Returns
    -------
    Scalar nu in [0, 1], the same type (SX, MX, DM) as the inputs.
    """
    x = shadow_argument(r, sun, shadow_width, ellipsoid, axis)
    x = ca.fmin(ca.fmax(x, -_SATURATION), _SATURATION)
    return 0.5 + (ca.tanh(x) / ca.cosh(x) + 2.0 * ca.atan(ca.tanh(x / 2.0))) / math.pi


def shadow_argument(r, sun, shadow_width: float = 1.0, ellipsoid: Ellipsoid = WGS84, axis=None):
    """x = (c - b) / (w a) of :func:`shadow_factor`, not saturated (-): negative in the
    Earth's shadow, positive in sunlight, the penumbra about |x| < 1. Same arguments."""
    r = ellipsoid.to_sphere(r, axis)
    to_sun = ellipsoid.to_sphere(sun, axis) - r
    sun_distance = ca.norm_2(to_sun)
    radius = ca.norm_2(r)
    sun_radius_apparent = ca.asin(SUN_RADIUS_M / sun_distance)
    earth_radius_apparent = ca.asin(ellipsoid.equatorial_radius_m / radius)
    to_earth_unit = -r / radius
    to_sun_unit = to_sun / sun_distance
    sin_c = ca.sqrt(ca.sumsqr(ca.cross(to_earth_unit, to_sun_unit)) + _ANGLE_FLOOR**2)
    separation = ca.atan2(sin_c, ca.dot(to_earth_unit, to_sun_unit))
    return (separation - earth_radius_apparent) / (shadow_width * sun_radius_apparent)


class SolarRadiationPressure:
    """Cannonball solar radiation pressure on satellite k in the smooth shadow of the Earth.

    a = nu P_sun (AU / |s - r|)^2 Cr (A / m) (r - s) / |r - s|   (m/s^2)

    (Montenbruck & Gill, *Satellite Orbits*, 2000, Sect. 3.4), with
    P_sun = 4.56e-6 N/m^2 at 1 AU, AU = 149597870700 m, s the Sun's position and
    nu the shadow factor of :func:`shadow_factor`. For A/m = 0.25/15 m^2/kg and
    Cr = 1.3, |a| = 9.9e-8 m/s^2 in sunlight.

    Shadow width: nu is a smooth step of the Sun-Earth angular separation c about
    the Earth's apparent radius b, of width ``shadow_width`` (w, dimensionless) in
    units of the Sun's apparent radius a ~ 4.65e-3 rad. The default w = 1 has the
    physical penumbra's slope at mid-penumbra (at 400 km the penumbra is 2a =
    0.53 deg wide, crossed in ~8 s with the Sun in the orbit plane); nu then differs
    from the exact conical fraction by at most 0.07 inside the penumbra, 2e-4 two
    Sun radii beyond its edges and 1e-5 three radii beyond. Smaller w approaches a
    step (not the exact model, whose penumbra has a fixed width) and stiffens the
    transition for integrators and IPOPT (curvature ~ 1/(w a)^2); larger w spreads
    it over ~8 w seconds for coarse collocation grids, at the cost of a shadow that
    begins early and ends late by ~w a of angle.

    Parameters
    ----------
    satellite : 1 or 2; uses ``m<k>_kg`` and declares ``area<k>_m2`` and ``cr<k>``.
    area_m2 : cross-section area A, m^2 (the same parameter as the drag's area:
        declaring two different values for one satellite is an error). Representative
        values: :data:`tether_ocp.forces.drag.DEFAULT_AREA_M2`.
    cr : radiation-pressure coefficient Cr (-), default :data:`DEFAULT_CR`.
    sun_position : t -> geocentric Sun position (3,), m, e.g.
        :meth:`tether_ocp.environment.ephemeris.Ephemeris.sun`.
    shadow_width : transition width w of the shadow factor (-), > 0, default 1.
    earth_axis : t -> the Earth's figure axis (inertial unit vector), e.g.
        :meth:`~tether_ocp.environment.earth_orientation.EarthOrientation.figure_axis`;
        None: the inertial z axis. The shadow is the WGS 84 ellipsoid's about it.

    Notes
    -----
    Explicitly time dependent and non-conservative: ``potential`` returns None.
    """

    central = False

    def __init__(
        self,
        satellite: int,
        *,
        area_m2: float,
        sun_position: Callable,
        cr: float = DEFAULT_CR,
        shadow_width: float = 1.0,
        earth_axis: Callable | None = None,
    ):
        if satellite not in _SATELLITES:
            raise ValueError(f"satellite must be 1 or 2, got {satellite!r}")
        if not float(area_m2) > 0:
            raise ValueError(f"area_m2 = {area_m2} must be positive")
        if not float(cr) >= 0:
            raise ValueError(f"cr = {cr} must be non-negative")
        if not (math.isfinite(float(shadow_width)) and float(shadow_width) > 0):
            raise ValueError(f"shadow_width = {shadow_width} must be positive and finite")
        if not callable(sun_position):
            raise TypeError("sun_position must be a callable t -> (3,) Sun position in m")
        self.satellite = satellite
        self.sun_position = sun_position
        self.shadow_width = float(shadow_width)
        self.earth_axis = earth_axis
        self._area, self._cr = f"area{satellite}_m2", f"cr{satellite}"
        self._mass = f"m{satellite}_kg"
        self.parameters = (
            _area_parameter(satellite, area_m2),
            Parameter(self._cr, float(cr), "-",
                      f"radiation-pressure coefficient of satellite {satellite}"),
        )

    def acceleration(self, r: ca.SX, v: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        sun = self.sun_position(t)
        from_sun = r - sun
        distance = ca.norm_2(from_sun)
        axis = None if self.earth_axis is None else self.earth_axis(t)
        nu = shadow_factor(r, sun, self.shadow_width, axis=axis)
        pressure = SOLAR_PRESSURE_N_M2 * (ASTRONOMICAL_UNIT_M / distance) ** 2
        return nu * pressure * p[self._cr] * p[self._area] / p[self._mass] * from_sun / distance

    def transition(self, r: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        """The shadow's argument x (:func:`shadow_argument`): the force changes from full
        to none across |x| < 1, in ~8 s at 400 km, far less than a step of the orbit."""
        axis = None if self.earth_axis is None else self.earth_axis(t)
        return shadow_argument(r, self.sun_position(t), self.shadow_width, axis=axis)

    def potential(self, r: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> None:
        return None
