"""Rotation from the inertial frame (GCRS) to the Earth-fixed frame (ITRS) over a run.

IAU 2006/2000A, CIO based (IERS Conventions 2010, eqs. 5.1, 5.6, 5.10):

    R(t) = W  R3(ERA(t))  C(t),        r_earth_fixed = R(t) r_inertial,

with C(t) the GCRS-to-CIRS matrix of the celestial intermediate pole's coordinates
X(t), Y(t) and the CIO locator s(t) (``erfa.c2ixys``),

    C = R3(-s) A^T,   A = [[1 - a X^2, -a X Y, X], [-a X Y, 1 - a Y^2, Y], [-X, -Y, 1 - a (X^2 + Y^2)]],
    a = 1 / (1 + sqrt(1 - X^2 - Y^2)),

ERA the Earth rotation angle (``erfa.era00``, linear in UT1) and W the polar motion
matrix (``erfa.pom00``). X, Y and s come from ``erfa.xys06a`` (the full IAU 2006/2000A
series) through Chebyshev fits over the run (:mod:`tether_ocp.environment.chebyshev`,
a segment of degree 40 per 32 days at most, each fitted to 1e-14 rad), so
R(t) is a smooth casadi expression of the model time t. Against ``erfa.c2t06a``
(tests, epochs 2000-2030): within 6e-14 rad over 1 day and 3e-13 rad over 30 days,
most of it the held s' below; C held at its epoch value erred by 1.9e-7 rad after 12 h
and up to 7.3e-7 rad after a day.

Held constant, and what that costs (measured against ``erfa.c2t06a``):

* the TIO locator s' in W (``erfa.sp00`` = -47 microarcsec per century): it moves by
  1.9e-13 rad in 30 days;
* UT1 - UTC = ``ut1_utc_s`` (0 by default): leaving it 0 errs by up to 0.9 s x
  7.29e-5 rad/s = 6.6e-5 rad (13.5 arcsec, 420 m at the equator) in ERA; UT1
  advancing with SI seconds neglects the excess length of day, ~1e-7 rad per day;
* polar motion (x_p, y_p ~ 0.3 arcsec = 1.5e-6 rad) is 0 unless given.

Span: the fits cover [-pad, span_s + pad] (pad :data:`OVERSHOOT_PAD_S`, for an
integrator stepping past its last output); a numeric t outside [0, span_s] raises
ValueError. A symbolic t beyond the span extrapolates the polynomials (a single
segment has no switch, which keeps R(t) smooth), so build the orientation for the
span you integrate (:meth:`EarthOrientation.check_duration`).
"""

from __future__ import annotations

import math

import casadi as ca
import erfa
import numpy as np

from tether_ocp.environment.chebyshev import (OVERSHOOT_PAD_S, PiecewiseChebyshev, Span,
                                              fit_segments, slots_for)
from tether_ocp.environment.timescales import SECONDS_PER_DAY, Epoch
from tether_ocp.parameters import Parameter

EARTH_ROTATION_RATE_RAD_S = 2.0 * math.pi * 1.00273781191135448 / 86400.0
"""Rate of the Earth rotation angle, rad per second of UT1 (IERS 2010 eq. 5.15)."""

FIT_TOLERANCE_RAD = 1e-14
"""Largest error of the X, Y, s fits at their check points, rad."""

LONGEST_SEGMENT_S = 32 * SECONDS_PER_DAY
"""Longest Chebyshev segment of X, Y, s (a 30-day run is one segment)."""

DEGREE = 40
"""Degree of every segment of X, Y, s: the lowest that fits 32 days to 1e-14 rad at the
epochs tried (2000-2030: 36-38; 6 would do for 2 days), fixed so that a run of any length
up to 32 days has the same model (the series' coefficients are its data; a longer span
has more segments)."""


class EarthOrientation(Span):
    """Inertial (GCRS) to Earth-fixed (ITRS) rotation as a casadi function of t.

    Parameters
    ----------
    epoch : the scenario epoch (its UT1 - UTC enters the Earth rotation angle).
    xp_rad, yp_rad : polar motion coordinates of the CIP (rad), IERS Bulletin A.
    span_s : the model times [0, span_s] (s) the expressions must cover, > 0.
    parametrised : the fits' data as tabulated parameters (see
        :meth:`~tether_ocp.environment.chebyshev.PiecewiseChebyshev.parametrise`) rather
        than constants; ``parameters`` and ``symbols`` then list them.

    Attributes
    ----------
    precession_nutation : (3, 3) numpy C, GCRS to CIRS at the epoch (erfa.c2i06a).
    polar_motion : (3, 3) numpy W, TIRS to ITRS (erfa.pom00 with s' at the epoch).
    era0_rad : Earth rotation angle at the epoch (rad, in [0, 2 pi)).
    pole_coordinates : the fitted X, Y, s (rad) as a :class:`PiecewiseChebyshev` of t.
    """

    span_label = "Earth orientation"

    def __init__(self, epoch: Epoch, xp_rad: float = 0.0, yp_rad: float = 0.0,
                 span_s: float = SECONDS_PER_DAY, parametrised: bool = False):
        span_s = float(span_s)
        if not (math.isfinite(span_s) and span_s > 0):
            raise ValueError(f"span_s = {span_s} s must be positive and finite")
        self.epoch = epoch
        self.span_s = span_s
        self.xp_rad = float(xp_rad)
        self.yp_rad = float(yp_rad)
        tt = epoch.jd_tt
        self.precession_nutation = np.array(erfa.c2i06a(*tt))
        self.polar_motion = np.array(erfa.pom00(self.xp_rad, self.yp_rad, erfa.sp00(*tt)))
        self.era0_rad = float(erfa.era00(*epoch.jd_ut1))
        self._w = ca.DM(self.polar_motion)

        def xys(t_s: np.ndarray) -> np.ndarray:
            return np.array(erfa.xys06a(tt[0], tt[1] + t_s / SECONDS_PER_DAY))

        self.pole_coordinates: PiecewiseChebyshev = fit_segments(
            xys, -OVERSHOOT_PAD_S, span_s + OVERSHOOT_PAD_S, tolerance=FIT_TOLERANCE_RAD,
            longest_s=LONGEST_SEGMENT_S, degrees=(DEGREE,))
        if parametrised:
            self.pole_coordinates.parametrise(
                "cip_xys", slots_for(len(self.pole_coordinates.segments)), "rad")
        self.parameters: tuple[Parameter, ...] = self.pole_coordinates.parameters
        self.symbols: dict[str, ca.SX] = self.pole_coordinates.symbols

    def earth_rotation_angle(self, t):
        """ERA(t) = ERA(epoch) + rate x UT1 seconds since the epoch (rad, not wrapped)."""
        return self.era0_rad + EARTH_ROTATION_RATE_RAD_S * self.epoch.ut1_seconds(t)

    def celestial_to_intermediate(self, t):
        """C(t), GCRS to CIRS (3x3 casadi), from the fitted X, Y, s."""
        x, y, s = self._pole_coordinates(t)
        return ca.mtimes(_rotation_z(-s), _cip_matrix(x, y).T)

    def inertial_to_earth_fixed(self, t):
        """R(t) = W R3(ERA(t) - s(t)) A(t)^T, a 3x3 casadi matrix (SX/MX for symbolic t,
        DM for numbers)."""
        return self._shared("rotation", t, self._rotation)

    def earth_fixed_to_inertial(self, t):
        """R(t)^T, the inverse rotation."""
        return self.inertial_to_earth_fixed(t).T

    def rotation_axis(self, t):
        """The celestial intermediate pole (X, Y, sqrt(1 - X^2 - Y^2)) in the inertial
        frame (unit (3,) casadi vector): the axis the Earth rotation angle turns about."""
        x, y, _ = self._pole_coordinates(t)
        return ca.vertcat(x, y, ca.sqrt(1.0 - x * x - y * y))

    def angular_velocity(self, t):
        """The Earth's angular velocity in the inertial frame (3,), rad/s: the rate of
        ERA about the celestial intermediate pole (precession-nutation adds ~1e-7 of it)."""
        return EARTH_ROTATION_RATE_RAD_S * self.rotation_axis(t)

    def figure_axis(self, t):
        """The Earth-fixed z axis (the ellipsoid's axis) in the inertial frame (3,):
        R(t)^T e_z, the pole moved from the rotation axis by polar motion."""
        return self.inertial_to_earth_fixed(t)[2, :].T

    def _rotation(self, t):
        x, y, s = self._pole_coordinates(t)
        spin = _rotation_z(self.earth_rotation_angle(t) - s)
        return ca.mtimes(self._w, ca.mtimes(spin, _cip_matrix(x, y).T))

    def _pole_coordinates(self, t):
        self._check_time(t)
        xys = self._shared("xys", t, self.pole_coordinates)
        return xys[0], xys[1], xys[2]


def _cip_matrix(x, y):
    """A(X, Y): CIRS to GCRS without the CIO locator (IERS 2010 eq. 5.10)."""
    a = 1.0 / (1.0 + ca.sqrt(1.0 - x * x - y * y))
    return ca.vertcat(
        ca.horzcat(1.0 - a * x * x, -a * x * y, x),
        ca.horzcat(-a * x * y, 1.0 - a * y * y, y),
        ca.horzcat(-x, -y, 1.0 - a * (x * x + y * y)),
    )


def _rotation_z(angle):
    """R3(angle): a rotation of the frame by ``angle`` about z (3x3 casadi)."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, s, 0), ca.horzcat(-s, c, 0), ca.horzcat(0, 0, 1))
