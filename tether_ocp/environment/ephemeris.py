"""Geocentric Sun and Moon from JPL DE405 as casadi expressions of the model time.

The ephemeris' own Chebyshev segments (``de405`` package, read through
``jplephem.ephem.Ephemeris``) that cover the run are turned into casadi
polynomials at construction: each segment is a Clenshaw recurrence in its
normalised time x = 2 (TDB - start) / length - 1, and ``ca.if_else`` switches
between consecutive segments at their boundaries. The result is the ephemeris
itself (to rounding, ~1e-8 m) at every t, differentiable in t, with no data
looked up at evaluation time.

Frames, units and time: positions are geometric (no light time or aberration),
in metres, in the ICRF axes (DE405's frame, the package's inertial frame = GCRS
axes). DE405's argument is TDB (strictly T_eph), taken from the UTC epoch by
:class:`~tether_ocp.environment.timescales.Epoch`; its linearised TDB adds < 4e-8 s over
12 h, i.e. < 1e-4 m (Moon) and < 5e-3 m (Sun).

DE405 gives the Moon geocentric and the Sun and the Earth-Moon barycentre (EMB)
barycentric, so

    moon = Moon - Earth,    sun = Sun - Earth,    Earth = EMB - Moon / (1 + EMRAT).

Span: the expressions are exact on [0, span_s] (plus a 600 s pad that absorbs an
integrator stepping past its end) and NaN beyond, so a run longer than the span
fails loudly instead of extrapolating a polynomial. A numeric t outside
[0, span_s] raises ValueError at once, and :meth:`Ephemeris.check_duration` lets
an integration layer reject a too-long run before building anything.

Gravitational parameters (DE405 constants, AU^3/day^2, AU = 149597870.691 km):
GM_sun = GMS, GM_moon = GMB / (1 + EMRAT) (GMB is the Earth-Moon system's GM,
EMRAT = GM_earth / GM_moon = 81.30056), converted to m^3/s^2.

Source: Standish, "JPL Planetary and Lunar Ephemerides, DE405/LE405",
JPL IOM 312.F-98-048 (1998).
"""

from __future__ import annotations

import functools
import math
from datetime import datetime

import casadi as ca
import de405
import erfa
import numpy as np
from jplephem.ephem import Ephemeris as _JplEphemeris

from tether_ocp.environment.chebyshev import (OVERSHOOT_PAD_S, ChebyshevSegment,
                                              PiecewiseChebyshev, Span, slots_for)
from tether_ocp.environment.timescales import SECONDS_PER_DAY, Epoch
from tether_ocp.parameters import Parameter

_KM = 1000.0


@functools.lru_cache(maxsize=1)
def _de405() -> _JplEphemeris:
    """DE405 through jplephem (its constants and file layout), loaded once per process."""
    return _JplEphemeris(de405)


@functools.lru_cache(maxsize=None)
def _series(body: str) -> np.ndarray:
    """A body's DE405 series (n_sets, 3, n_coefficients), km, memory-mapped: a run reads the
    few sets it covers, not the 17 MB of the Moon's 600 years (0.05 s for the three bodies)."""
    return np.load(_de405().path(f"jpl-{body}.npy"), mmap_mode="r")


def coverage_utc() -> tuple[datetime, datetime]:
    """The UTC dates DE405 covers, a day inside its span at each end (JD(TDB) 2305424.5 to
    2525008.5: 1599-12-09 to 2201-02-20; TDB - UTC is far below a day there)."""
    jpl = _de405()
    return _utc_date(float(jpl.jalpha) + 1.0), _utc_date(float(jpl.jomega) - 1.0)


def _utc_date(jd: float) -> datetime:
    year, month, day, _ = erfa.jd2cal(jd, 0.0)
    return datetime(int(year), int(month), int(day))


def _chebyshev_track(coefficients, start: float, days: float, epoch: Epoch, t_lo: float,
                     t_hi: float) -> PiecewiseChebyshev:
    """One DE405 series (a body's 3 coordinates, m) over the segments touching [t_lo, t_hi].

    ``coefficients`` has shape (n_sets, 3, n_coefficients) in km, sets of equal length
    ``days`` starting at JD(TDB) ``start``; raises ValueError outside their coverage.
    """
    n_sets = coefficients.shape[0]
    tdb1, tdb2 = epoch.jd_tdb
    base = tdb1 - start  # exact for the half-integer day part erfa gives in jd1
    rate = 1.0 + epoch.tdb_rate  # TDB seconds per model second
    first = math.floor((base + tdb2 + rate * t_lo / SECONDS_PER_DAY) / days)
    last = math.floor((base + tdb2 + rate * t_hi / SECONDS_PER_DAY) / days)
    if first < 0 or last >= n_sets:
        raise ValueError("outside the ephemeris' coverage")
    scale = 2.0 * rate / (days * SECONDS_PER_DAY)  # dx/dt
    segments, boundaries = [], []
    for k in range(first, last + 1):
        offset_days = (base - k * days) + tdb2  # of t = 0 from the segment's start
        segments.append(ChebyshevSegment(np.array(coefficients[k]), scale,
                                         2.0 * offset_days / days - 1.0))
        if k > first:  # model time of the segment's start
            boundaries.append(-offset_days * SECONDS_PER_DAY / rate)
    return PiecewiseChebyshev(segments, boundaries, factor=_KM)


class Ephemeris(Span):
    """Geocentric Sun and Moon (m, ICRF axes) from DE405 over the model times [0, span_s].

    Parameters
    ----------
    epoch : scenario epoch (t = 0); TDB is taken from it.
    span_s : length of the run (s) the expressions must cover, > 0.

    Attributes
    ----------
    gm_sun_m3_s2, gm_moon_m3_s2, gm_earth_m3_s2 : DE405's GMs (m^3/s^2); see module
        docstring for how the Moon's and the Earth's follow from GMB and EMRAT.
    emrat : Earth/Moon mass ratio of DE405.
    name : ``"DE405"``.

    parametrised : the series' data as tabulated parameters (see
        :meth:`~tether_ocp.environment.chebyshev.PiecewiseChebyshev.parametrise`; at least
        2 slots per body, so that every run up to ~4 days has the same model) rather than
        constants; ``parameters`` and ``symbols`` then list them.

    Raises
    ------
    ValueError
        If span_s is not positive and finite, or the span leaves DE405's
        coverage (JD 2305424.5 to 2525008.5, years 1600-2200).
    """

    name = "DE405"
    span_label = "ephemeris"

    def __init__(self, epoch: Epoch, span_s: float, parametrised: bool = False):
        span_s = float(span_s)
        if not (math.isfinite(span_s) and span_s > 0):
            raise ValueError(f"span_s = {span_s} s must be positive and finite")
        self.epoch = epoch
        self.span_s = span_s
        jpl = _de405()
        au_m = float(jpl.AU) * _KM
        per_day2 = au_m**3 / SECONDS_PER_DAY**2
        self.emrat = float(jpl.EMRAT)
        gm_earth_moon = float(jpl.GMB) * per_day2
        self.gm_sun_m3_s2 = float(jpl.GMS) * per_day2
        self.gm_moon_m3_s2 = gm_earth_moon / (1.0 + self.emrat)
        self.gm_earth_m3_s2 = gm_earth_moon * self.emrat / (1.0 + self.emrat)
        self._earth_share = 1.0 / (1.0 + self.emrat)

        t_lo, t_hi = -OVERSHOOT_PAD_S, span_s + OVERSHOOT_PAD_S
        self._t_lo, self._t_hi = t_lo, t_hi
        tracks = {}
        for body in ("moon", "sun", "earthmoon"):
            coefficients = _series(body)
            days = (float(jpl.jomega) - float(jpl.jalpha)) / coefficients.shape[0]
            try:
                tracks[body] = _chebyshev_track(
                    coefficients, float(jpl.jalpha), days, epoch, t_lo, t_hi
                )
            except ValueError:
                raise ValueError(
                    f"the span [0, {span_s}] s from {epoch.utc.isoformat()} UTC leaves "
                    f"DE405's coverage (JD(TDB) {float(jpl.jalpha)} to {float(jpl.jomega)})"
                ) from None
        self._tracks = tracks
        self.parameters: tuple[Parameter, ...] = ()
        self.symbols: dict[str, ca.SX] = {}
        self._bounds = (t_lo, t_hi)
        if parametrised:
            for body, track in tracks.items():
                track.parametrise(f"de405_{body}", slots_for(len(track.segments), 2), "m")
            bounds = [Parameter(f"de405_{end}_s", value, "s", "end of the ephemeris' span",
                                tabulated=True) for end, value in (("first", t_lo), ("last", t_hi))]
            self._bounds = tuple(ca.SX.sym(par.name) for par in bounds)
            self.parameters = (*(par for track in tracks.values() for par in track.parameters),
                               *bounds)
            self.symbols = {par.name: symbol for par, symbol in zip(bounds, self._bounds)}
            for track in tracks.values():
                self.symbols.update(track.symbols)

    def moon(self, t):
        """Geocentric Moon (3,) in m at model time t (s)."""
        self._check_time(t)
        return self._shared("moon", t, lambda t: self._covered(t, self._tracks["moon"](t)))

    def sun(self, t):
        """Geocentric Sun (3,) in m at model time t (s)."""
        self._check_time(t)
        return self._shared("sun", t, self._sun)

    def _sun(self, t):
        tracks = self._tracks
        earth = tracks["earthmoon"](t) - self._earth_share * self.moon(t)
        return self._covered(t, tracks["sun"](t) - earth)

    def _covered(self, t, value):
        t_lo, t_hi = self._bounds if isinstance(t, ca.SX) else (self._t_lo, self._t_hi)
        inside = ca.logic_and(t >= t_lo, t <= t_hi)
        return ca.if_else(inside, value, ca.DM.nan(3))
