"""Point-mass (spherical) Earth gravity, and its difference between two nearby points."""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca

from tether_ocp.constants import GM_EARTH_M3_S2
from tether_ocp.parameters import Parameter


def point_mass_acceleration(gm, r):
    """-gm r / |r|^3 (m/s^2) for gm in m^3/s^2 and r (3,) in m (casadi)."""
    radius = ca.norm_2(r)
    return -gm * r / radius**3


def tidal_difference(gm, r_cm, d, mu):
    """a(r2) - a(r1) of point-mass gravity, without cancellation, m/s^2.

    r1 = r_cm - mu d, r2 = r_cm + (1 - mu) d (m), mu = m2/m; see :func:`central_pair`.
    """
    return central_pair(gm, r_cm, d, mu)[1]


def central_pair(gm, r_cm, d, mu):
    """(a(r1), a(r2) - a(r1)) of point-mass gravity, the difference without cancellation,
    m/s^2, for r1 = r_cm - mu d, r2 = r_cm + (1 - mu) d (m), mu = m2/m.

    The plain difference of two ~9 m/s^2 accelerations loses 1e-10 of a 10 m tether's
    ~1e-5 m/s^2 difference; here no two large numbers are subtracted:
    a2 - a1 = -gm [d / |r2|^3 - r1 (|r2|^3 - |r1|^3) / (|r1|^3 |r2|^3)], with
    |r2|^2 - |r1|^2 = d.(2 r_cm + (1 - 2 mu) d) carried through |r2|^3 - |r1|^3. The
    centre of mass's acceleration is then a(r1) + mu (a(r2) - a(r1)): the pair shares
    |r1|^3 and the difference (heyoka's form; the Taylor step has 17 series products and
    9 divisions instead of 20 and 11 with (m1 a(r1) + m2 a(r2)) / m).
    """
    r1, r2 = r_cm - mu * d, r_cm + (1 - mu) * d
    s1, s2 = ca.dot(r1, r1), ca.dot(r2, r2)
    n1, n2 = ca.sqrt(s1), ca.sqrt(s2)
    c1, c2 = s1 * n1, s2 * n2  # |r1|^3, |r2|^3
    square_gap = ca.dot(d, 2 * r_cm + (1 - 2 * mu) * d)  # |r2|^2 - |r1|^2
    cube_gap = square_gap / (n1 + n2) * (s1 + n1 * n2 + s2)  # |r2|^3 - |r1|^3
    return -gm * r1 / c1, -gm * (d / c2 - r1 * (cube_gap / (c1 * c2)))


class PointMassGravity:
    """Central gravity a = -GM r / |r|^3 (m/s^2), potential -GM/|r| (J/kg)."""

    central = True  # conserves angular momentum about the Earth's centre

    parameters = (
        Parameter("gm_m3_s2", GM_EARTH_M3_S2, "m^3/s^2", "Earth's gravitational parameter"),
    )

    def acceleration(self, r: ca.SX, v: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        return point_mass_acceleration(p["gm_m3_s2"], r)

    def split_central(self, r: ca.SX, v: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]):
        """(GM, 0): all of it is the central term."""
        return p["gm_m3_s2"], ca.SX.zeros(3)

    def potential(self, r: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        return -p["gm_m3_s2"] / ca.norm_2(r)
