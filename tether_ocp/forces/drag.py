"""Aerodynamic drag on one satellite: cannonball model in a co-rotating atmosphere."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import casadi as ca

from tether_ocp.environment.atmosphere import Atmosphere
from tether_ocp.environment.earth_orientation import EARTH_ROTATION_RATE_RAD_S
from tether_ocp.parameters import Parameter

DEFAULT_AREA_M2 = {1: 0.25, 2: 0.10}
"""Representative cross-section areas (m^2) of the paper's two microsatellites
(~15 kg and ~5 kg): the paper gives none. Used for drag and radiation pressure."""

DEFAULT_CD = 2.2
"""Representative drag coefficient (-) of a compact satellite in free-molecular flow."""

_SATELLITES = (1, 2)


def _area_parameter(satellite: int, area_m2: float) -> Parameter:
    """``area<k>_m2``; srp.py declares the identical Parameter (forces import no force)."""
    return Parameter(
        f"area{satellite}_m2", float(area_m2), "m^2",
        f"cross-section area of satellite {satellite} (cannonball: drag and radiation pressure)",
    )


def relative_velocity(r: ca.SX, v: ca.SX, omega: ca.SX | None = None) -> ca.SX:
    """Velocity relative to the co-rotating atmosphere, v - omega_E x r (m/s).

    omega : the Earth's angular velocity (3,), rad/s, in the frame of r and v, e.g.
        :meth:`~tether_ocp.environment.earth_orientation.EarthOrientation.angular_velocity`;
        default the rate of the Earth rotation angle about the z axis. The true axis is
        0.025 deg from J2000's z for 2004 epochs: 0.2 m/s of the 7.7 km/s, 0.7 m on the
        drag case of issue 10 after 12 h. The real atmosphere's winds (~100 m/s) are far
        larger and not modelled.
    """
    if omega is None:
        omega = ca.vertcat(0.0, 0.0, EARTH_ROTATION_RATE_RAD_S)
    return v - ca.cross(omega, r)


class Drag:
    """Cannonball drag on satellite k: a = -1/2 rho Cd (A / m) |v_rel| v_rel (m/s^2).

    v_rel = v - omega_E x r is the velocity relative to an atmosphere rotating
    rigidly with the Earth (:func:`relative_velocity`), omega_E(t) its angular
    velocity; rho the density of ``atmosphere`` at r (kg/m^3). At 400 km with A/m = 0.25/15 m^2/kg and
    Cd = 2.2, |a| ~ 3.5e-6 m/s^2 (exponential atmosphere); see the tests.

    Parameters
    ----------
    satellite : 1 or 2; uses ``m<k>_kg`` and declares ``area<k>_m2`` and ``cd<k>``.
    area_m2 : cross-section area A, m^2 (the same parameter as the radiation
        pressure's area). Representative values: :data:`DEFAULT_AREA_M2`.
    atmosphere : density model, e.g.
        :class:`tether_ocp.environment.atmosphere.HarrisPriesterAtmosphere`.
    cd : drag coefficient Cd (-), default :data:`DEFAULT_CD`.
    sun_position : t -> geocentric Sun position (3,), m; required when the
        atmosphere needs the Sun (``atmosphere.needs_sun``).
    earth_rotation : t -> the Earth's angular velocity (3,), rad/s, inertial, e.g.
        :meth:`~tether_ocp.environment.earth_orientation.EarthOrientation.angular_velocity`;
        None: the rotation rate about the inertial z axis.

    Notes
    -----
    Dissipative: ``potential`` returns None.
    """

    central = False

    def __init__(
        self,
        satellite: int,
        *,
        area_m2: float,
        atmosphere: Atmosphere,
        cd: float = DEFAULT_CD,
        sun_position: Callable | None = None,
        earth_rotation: Callable | None = None,
    ):
        if satellite not in _SATELLITES:
            raise ValueError(f"satellite must be 1 or 2, got {satellite!r}")
        if not float(area_m2) > 0:
            raise ValueError(f"area_m2 = {area_m2} must be positive")
        if not (math.isfinite(float(cd)) and float(cd) >= 0):
            raise ValueError(f"cd = {cd} must be non-negative")
        if not callable(getattr(atmosphere, "density", None)):
            raise TypeError(f"atmosphere {atmosphere!r} has no density(r, t, sun_position)")
        if atmosphere.needs_sun and sun_position is None:
            raise ValueError(f"the {atmosphere.name!r} atmosphere needs sun_position(t)")
        self.satellite = satellite
        self.atmosphere = atmosphere
        self.sun_position = sun_position
        self.earth_rotation = earth_rotation
        self._area, self._cd = f"area{satellite}_m2", f"cd{satellite}"
        self._mass = f"m{satellite}_kg"
        self.parameters = (
            _area_parameter(satellite, area_m2),
            Parameter(self._cd, float(cd), "-", f"drag coefficient of satellite {satellite}"),
        )

    def acceleration(self, r: ca.SX, v: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        omega = None if self.earth_rotation is None else self.earth_rotation(t)
        v_rel = relative_velocity(r, v, omega)
        rho = self.atmosphere.density(r, t, self.sun_position)
        ballistic = p[self._cd] * p[self._area] / p[self._mass]  # m^2/kg
        return -0.5 * rho * ballistic * ca.norm_2(v_rel) * v_rel

    def kinks(self, r: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        """The atmosphere's band boundaries (``Atmosphere.kinks``): the drag's slope jumps
        where an entry changes sign."""
        return self.atmosphere.kinks(r, t)

    def potential(self, r: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> None:
        return None
