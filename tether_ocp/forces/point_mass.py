"""Point-mass (spherical) Earth gravity."""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca

from tether_ocp.constants import GM_EARTH_M3_S2
from tether_ocp.parameters import Parameter


class PointMassGravity:
    """Central gravity a = -GM r / |r|^3 (m/s^2), potential -GM/|r| (J/kg)."""

    central = True  # conserves angular momentum about the Earth's centre

    parameters = (
        Parameter("gm_m3_s2", GM_EARTH_M3_S2, "m^3/s^2", "Earth's gravitational parameter"),
    )

    def acceleration(self, r: ca.SX, v: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        radius = ca.norm_2(r)
        return -p["gm_m3_s2"] * r / radius**3

    def potential(self, r: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        return -p["gm_m3_s2"] / ca.norm_2(r)
