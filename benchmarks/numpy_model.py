"""The tethered pair's ODE in plain NumPy: the SciPy peer of the work-precision benchmark.

This is the model ``tether_ocp`` integrates with CVODES (the ODE form, tension eliminated),
written again as a user without CasADi would, for ``scipy.integrate.solve_ivp``. It reads
the package's *data* (gravity coefficients, the atmosphere tables, constants, the epoch's
time scales and Earth-orientation matrices, DE405's Chebyshev coefficients through
``jplephem``/``de405``) and does all the *math* in NumPy here. Nothing is imported by the
package.

State, relative layout (12, SI): y = (r_cm, v_cm, d, d_dot), d = r2 - r1,
r1 = r_cm - mu d, r2 = r_cm + (1 - mu) d, mu = m2 / m, constant length L:

    r_cm'' = (m1 a1 + m2 a2) / m
    d''    = (a2 - a1) - T d / L (1/m1 + 1/m2)
    T      = (d'.d' + d.(a2 - a1)) / (|d|^2 / L (1/m1 + 1/m2)),

the tension from the acceleration-level constraint d'.d' + d.d'' = 0 (L constant; with
|d|^2 in place of L^2 as the package's symbolic elimination gives). a_k is the sum of the
forces per unit mass on satellite k at (r_k, v_k, t), in the order the package adds them:
gravity (point mass or geopotential), third bodies (in the scenario's order), radiation
pressure, drag.

Forces (each mirrors the package's model of the same name, see the functions below):
point-mass gravity; spherical harmonics in the Earth-fixed frame by the normalized
Cunningham recursion (Montenbruck & Gill, *Satellite Orbits*, 2000, sec. 3.2), rotated by
R(t) = W R3(ERA0 + omega t - s) A(X, Y)^T with the package's Chebyshev fits of X, Y, s;
Sun and Moon from DE405's Chebyshev series (Clenshaw) at TDB = TDB0 + (1 + tdb_rate) t,
with Battin's cancellation-free third-body term; cannonball radiation pressure with the
smooth conical shadow of the WGS 84 ellipsoid; cannonball drag in a Harris-Priester (or
exponential) atmosphere co-rotating about the CIP, at the geodetic height above WGS 84
about the Earth's figure axis.

Why the arithmetic follows the package's operation order
--------------------------------------------------------
d'' is the small difference a2 - a1 (~1e-5 m/s^2) of two ~8.7 m/s^2 accelerations. Formed by
subtraction, one rounding unit of a_k (1.8e-15 m/s^2) would be 1e-10 of d'' (4e-10 in the
tension on fig07, measured); like the package, this model forms the central term's difference
without cancellation (:func:`_tidal_difference`) and subtracts only the rest (harmonics and
the small forces, <= 1.2e-2 m/s^2). What remains is rounding of order 1e-16 of d''. The
gravity terms also use the sequence of IEEE operations that CasADi evaluates, including its
construction-time simplifications: |r|^3 = sqrt(s) s with s = (x^2 + y^2) + z^2; a constant
times a (constant x expression) product is folded into one constant; sums of the
spherical-harmonic terms run in the package's order, sequentially (``np.add.accumulate``,
never BLAS or pairwise sums); 3x3 products are written out left to right (no FMA). That makes
most blocks agree bit for bit, so a difference in a test points at the formulas, not at
rounding. Forces below ~1e-5 m/s^2 only need the same formulas.

Public: :func:`build_rhs` -> (rhs, y0); ``rhs(t, y)`` takes y of shape (12,) or (12, k)
(``solve_ivp(..., vectorized=True)``); :func:`tension` and :class:`NumpyTetherModel`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["NumpyTetherModel", "build_rhs", "tension"]

_KM = 1000.0
_SATURATION = 20.0  # the package's shadow-factor clamp on |x|
_ANGLE_FLOOR = 1e-12  # rad, the package's floor in sin(separation)
_SHADOW_WIDTH = 1.0  # SolarRadiationPressure's default; build_model passes no other


# ----------------------------------------------------------------------------- helpers
def _norm3_sq(x, y, z):
    """(x^2 + y^2) + z^2, the order of CasADi's dot/norm_2."""
    return (x * x + y * y) + z * z


def _dot3(a, b):
    return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]


# ----------------------------------------------------------------------------- gravity
def _point_mass(gm: float, r: np.ndarray) -> np.ndarray:
    """-GM r / |r|^3 (m/s^2); |r|^3 as sqrt(s) s, s = |r|^2."""
    s = _norm3_sq(r[0], r[1], r[2])
    cube = np.sqrt(s) * s
    return -((gm * r) / cube)


def _tidal_difference(gm: float, r_cm: np.ndarray, d: np.ndarray, mu: float) -> np.ndarray:
    """a(r2) - a(r1) of point-mass gravity without cancellation (3, k), m/s^2, for
    r1 = r_cm - mu d, r2 = r_cm + (1 - mu) d: |r2|^3 - |r1|^3 is formed from
    |r2|^2 - |r1|^2 = d.(2 r_cm + (1 - 2 mu) d), never as a difference of large numbers."""
    r1, r2 = r_cm - mu * d, r_cm + (1.0 - mu) * d
    s1, s2 = _dot3(r1, r1), _dot3(r2, r2)
    n1, n2 = np.sqrt(s1), np.sqrt(s2)
    c1, c2 = s1 * n1, s2 * n2
    cube_gap = _dot3(d, 2.0 * r_cm + (1.0 - 2.0 * mu) * d) / (n1 + n2) * ((s1 + n1 * n2) + s2)
    return -gm * (d * ((1.0 - mu) / c2 + mu / c1) - r_cm * (cube_gap / (c1 * c2)))


class _Geopotential:
    """The harmonics of spherical-harmonic gravity (degree >= 1, no central term), Earth-fixed.

    Normalized Cunningham recursion for V_nm + i W_nm = (R/r)^(n+1) Pbar_nm(sin phi) e^(i m lambda)
    in Cartesian coordinates (Montenbruck & Gill 2000, eqs. 3.29-3.33, normalization folded
    into the factors): with xs = x R / r^2 (and ys, zs), rho = R^2 / r^2,

        V_00 = R / r,  V_mm + i W_mm = c_m (xs + i ys)(V_m-1,m-1 + i W_m-1,m-1),
        V_nm = a_nm zs V_n-1,m - b_nm rho V_n-2,m      (W likewise),
        c_1 = sqrt(3), c_m = sqrt((2m + 1) / (2m)),
        a_nm = sqrt((2n+1)(2n-1) / ((n-m)(n+m))),
        b_nm = sqrt((2n+1)(n+m-1)(n-m-1) / ((2n-3)(n+m)(n-m))),

    and the acceleration (GM / R^2) sum over (n, m) of the weighted V, W of degree n + 1:

        a_z = -k4 (C V_n+1,m + S W_n+1,m),
        m = 0: a_x = -k1 C V_n+1,1,  a_y = -k1 C W_n+1,1,
        m > 0: a_x = -k2 (C V_n+1,m+1 + S W_n+1,m+1) + k3 (C V_n+1,m-1 + S W_n+1,m-1),
               a_y =  k2 (S V_n+1,m+1 - C W_n+1,m+1) + k3 (S V_n+1,m-1 - C W_n+1,m-1),
        k1 = sqrt((2n+1)(n+1)(n+2) / (2 (2n+3))),  k2 = 1/2 sqrt((2n+1)(n+m+1)(n+m+2) / (2n+3)),
        k3 = 1/2 sqrt(f (2n+1)(n-m+1)(n-m+2) / (2n+3)), f = 2 for m = 1 else 1,
        k4 = sqrt((2n+1)(n+m+1)(n-m+1) / (2n+3)).

    Vectorised over k positions (last axis) and, per degree, over the orders m.
    """

    def __init__(self, C: np.ndarray, S: np.ndarray, radius: float, degree: int, order: int):
        self.radius = float(radius)
        self.n_max, self.m_max = degree + 1, order + 1
        nn, mm = self.n_max + 1, self.m_max + 1
        a = np.zeros((nn, mm))
        b_radius = np.zeros((nn, mm))  # b_nm R: CasADi folds b (R scale) into (b R) scale
        for n in range(1, nn):
            for m in range(min(n - 1, self.m_max) + 1):
                a[n, m] = math.sqrt((2 * n + 1) * (2 * n - 1) / ((n - m) * (n + m)))
                if n >= m + 2:
                    b = math.sqrt((2 * n + 1) * (n + m - 1) * (n - m - 1)
                                  / ((2 * n - 3) * (n + m) * (n - m)))
                    b_radius[n, m] = b * self.radius
        self.c_diag = np.array([0.0, math.sqrt(3.0)]
                               + [math.sqrt((2 * m + 1) / (2 * m)) for m in range(2, mm)])
        self.a, self.b_radius = a, b_radius

        # weights[component, V or W, n, m]
        w = np.zeros((3, 2, nn, mm))
        for n in range(1, degree + 1):  # the central term (n = 0) is _point_mass's
            for m in range(min(n, order) + 1):
                c, s = float(C[n, m]), float(S[n, m])
                k4 = math.sqrt((2 * n + 1) * (n + m + 1) * (n - m + 1) / (2 * n + 3))
                w[2, 0, n + 1, m] -= k4 * c
                w[2, 1, n + 1, m] -= k4 * s
                if m == 0:
                    k1 = math.sqrt((2 * n + 1) * (n + 1) * (n + 2) / (2 * (2 * n + 3)))
                    w[0, 0, n + 1, 1] -= k1 * c
                    w[1, 1, n + 1, 1] -= k1 * c
                    continue
                k2 = 0.5 * math.sqrt((2 * n + 1) * (n + m + 1) * (n + m + 2) / (2 * n + 3))
                f = 2 if m == 1 else 1
                k3 = 0.5 * math.sqrt(f * (2 * n + 1) * (n - m + 1) * (n - m + 2) / (2 * n + 3))
                w[0, 0, n + 1, m + 1] -= k2 * c
                w[0, 1, n + 1, m + 1] -= k2 * s
                w[0, 0, n + 1, m - 1] += k3 * c
                w[0, 1, n + 1, m - 1] += k3 * s
                w[1, 0, n + 1, m + 1] += k2 * s
                w[1, 1, n + 1, m + 1] -= k2 * c
                w[1, 0, n + 1, m - 1] += k3 * s
                w[1, 1, n + 1, m - 1] -= k3 * c
        w[:, 1, :, 0] = 0.0  # W_n0 = 0: no terms
        # The diagonal terms are c_m times an inner expression; CasADi folds weight * c_m
        # into one constant (V_mm for m >= 1; W_mm for m >= 2, W_11 = (c_1 ys) V_00 is not).
        for m in range(1, min(nn, mm)):
            w[:, 0, m, m] *= self.c_diag[m]
            if m >= 2:
                w[:, 1, m, m] *= self.c_diag[m]
        keep = np.flatnonzero(np.any(w.reshape(3, -1) != 0.0, axis=0))
        self.keep = keep  # the terms with a weight, in the package's order (V, then W)
        self.weights = w.reshape(3, -1)[:, keep, None]

    def acceleration(self, gm: float, x, y, z) -> np.ndarray:
        """(3, k) acceleration, m/s^2, at Earth-fixed positions x, y, z (each (k,))."""
        R = self.radius
        k = x.shape[0]
        nn, mm = self.n_max + 1, self.m_max + 1
        c_diag = self.c_diag
        r2 = _norm3_sq(x, y, z)
        scale = R / r2
        xs, ys, zs = x * scale, y * scale, z * scale
        vw = np.zeros((2, nn, mm, k))  # V_nm and W_nm
        inner = np.zeros((2, mm, k))  # diagonal: V_mm + i W_mm = c_m (inner_v + i inner_w)
        v = vw[0, 0, 0] = R / np.sqrt(r2)
        # the sectorial (diagonal) terms first: each needs only the previous one
        inner[0, 1] = xs * v
        vw[0, 1, 1] = c_diag[1] * inner[0, 1]
        vw[1, 1, 1] = (c_diag[1] * ys) * v  # W_00 = 0
        for m in range(2, min(nn, mm)):
            v, w = vw[0, m - 1, m - 1], vw[1, m - 1, m - 1]
            inner[0, m] = xs * v - ys * w
            inner[1, m] = xs * w + ys * v
            vw[:, m, m] = c_diag[m] * inner[:, m]
        # then every order at once along the degree: V_nm = a zs V_n-1,m - b rho V_n-2,m
        # (b_n,n-1 = 0 and V_n-2,n-1 = 0 leave V_n,n-1 = a zs V_n-1,n-1 exactly)
        az = self.a[:, :, None] * zs
        bs = self.b_radius[:, :, None] * scale
        vw[0, 1, 0] = az[1, 0] * vw[0, 0, 0]
        for n in range(2, nn):
            top = min(n - 1, mm - 1) + 1
            vw[:, n, :top] = az[n, :top] * vw[:, n - 1, :top] - bs[n, :top] * vw[:, n - 2, :top]
        diag = np.arange(1, min(nn, mm))
        vw[0, diag, diag] = inner[0, diag]  # the weights carry c_m (see __init__)
        vw[1, diag[1:], diag[1:]] = inner[1, diag[1:]]
        products = self.weights * vw.reshape(-1, k)[self.keep]
        sums = np.add.accumulate(products, axis=1)[:, -1]  # sequential, the package's order
        return (gm / R**2) * sums


class _Orientation:
    """R(t) = W R3(ERA0 + omega t - s) A(X, Y)^T, inertial to Earth-fixed (IERS 2010 eq. 5.10),
    with X, Y, s from the package's Chebyshev fits of erfa.xys06a (the data: coefficients,
    their time maps and the segment boundaries), evaluated here by Clenshaw's recurrence."""

    def __init__(self, eo, rate: float):
        fit = eo.pole_coordinates
        self.segments = [(np.asarray(seg.coefficients, dtype=float), seg.scale, seg.shift)
                         for seg in fit.segments]
        self.boundaries = np.asarray(fit.boundaries_s, dtype=float)
        self.w = np.asarray(eo.polar_motion).tolist()
        self.era0, self.rate = eo.era0_rad, rate

    def xys(self, t: float) -> list[float]:
        """X, Y, s (rad) at one model time t (the segment t falls in, as the package's
        switch: t < boundary takes the earlier one)."""
        coefficients, scale, shift = self.segments[int(np.searchsorted(self.boundaries, t,
                                                                       side="right"))]
        x = scale * t + shift
        out = []
        for c in coefficients.tolist():
            b1 = b2 = 0.0
            for cj in c[:0:-1]:
                b1, b2 = cj + 2 * x * b1 - b2, b1
            out.append(c[0] + x * b1 - b2)
        return out

    def rotation(self, t: float) -> np.ndarray:
        """R(t) (3, 3), products left to right."""
        x, y, s = self.xys(t)
        a = 1.0 / (1.0 + math.sqrt(1.0 - x * x - y * y))
        at = ((1.0 - a * x * x, -a * x * y, -x), (-a * x * y, 1.0 - a * y * y, -y),
              (x, y, 1.0 - a * (x * x + y * y)))  # A^T
        angle = self.era0 + self.rate * t - s
        c, sn = math.cos(angle), math.sin(angle)
        spin = ((c, sn, 0.0), (-sn, c, 0.0), (0.0, 0.0, 1.0))
        m = [[(spin[i][0] * at[0][j] + spin[i][1] * at[1][j]) + spin[i][2] * at[2][j]
              for j in range(3)] for i in range(3)]
        w = self.w
        return np.array([[(w[i][0] * m[0][j] + w[i][1] * m[1][j]) + w[i][2] * m[2][j]
                          for j in range(3)] for i in range(3)])

    def rotations(self, t) -> np.ndarray:
        """(3, 3) for a scalar t, (3, 3, k) for t (k,)."""
        if np.ndim(t) == 0:
            return self.rotation(float(t))
        return np.stack([self.rotation(float(tk)) for tk in t], axis=-1)

    def axes(self, t) -> tuple[np.ndarray, np.ndarray]:
        """The figure axis R^T e_z and the angular velocity omega (X, Y, sqrt(1 - X^2 - Y^2)),
        each (3, 1) for a scalar t or (3, k)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        figure = np.stack([self.rotation(float(tk))[2] for tk in ts], axis=1)
        spins = []
        for tk in ts:
            x, y, _ = self.xys(float(tk))
            spins.append([x, y, math.sqrt(1.0 - x * x - y * y)])
        return figure, self.rate * np.array(spins).T


def _rotate(R: np.ndarray, r) -> list:
    """R r for R (3, 3) or (3, 3, k), r (3, k): sums left to right."""
    return [(R[i, 0] * r[0] + R[i, 1] * r[1]) + R[i, 2] * r[2] for i in range(3)]


def _rotate_back(R: np.ndarray, a) -> np.ndarray:
    """R^T a."""
    return np.array([(R[0, i] * a[0] + R[1, i] * a[1]) + R[2, i] * a[2] for i in range(3)])


# ----------------------------------------------------------------------------- Sun and Moon
class _ChebyshevSeries:
    """One DE405 series (3 coordinates, km -> m) as a function of the model time t (s)."""

    def __init__(self, coefficients: np.ndarray, start_jd: float, days: float, jd_tdb, rate: float):
        self.coefficients = _KM * coefficients  # (n_sets, 3, n)
        self.days = days
        tdb1, tdb2 = jd_tdb
        self.base, self.tdb2, self.rate = tdb1 - start_jd, tdb2, rate
        self.scale = 2.0 * rate / (days * 86400.0)  # dx/dt

    def _segment(self, t):
        """Set index and normalised time x in [-1, 1] for model times t (k,)."""
        u = self.base + self.tdb2 + self.rate * t / 86400.0
        index = np.floor(u / self.days).astype(np.int64)
        # the boundary test the package uses (t >= start of the set, in model seconds)
        offset = (self.base - index * self.days) + self.tdb2
        index = np.where(t < -offset * 86400.0 / self.rate, index - 1, index)
        after = (self.base - (index + 1) * self.days) + self.tdb2
        index = np.where(t >= -after * 86400.0 / self.rate, index + 1, index)
        if np.any(index < 0) or np.any(index >= self.coefficients.shape[0]):
            raise ValueError("time outside DE405's coverage (years 1600-2200)")
        offset = (self.base - index * self.days) + self.tdb2
        return index, self.scale * t + (2.0 * offset / self.days - 1.0)

    def position(self, t) -> np.ndarray:
        """(3, k) position in m at model times t (k,): Clenshaw's recurrence."""
        t = np.asarray(t, dtype=float)
        if t.size == 1:
            return self.position_at(float(t.reshape(-1)[0]))
        index, x = self._segment(t)
        c = self.coefficients[index].transpose(1, 2, 0)  # (3, n, k)
        b1 = np.zeros((3, x.shape[0]))
        b2 = np.zeros_like(b1)
        for j in range(c.shape[1] - 1, 0, -1):
            b1, b2 = c[:, j] + 2 * x * b1 - b2, b1
        return c[:, 0] + x * b1 - b2

    def position_at(self, t: float) -> np.ndarray:
        """(3, 1) position in m at one model time t: the same recurrence on Python floats."""
        base, tdb2, rate, days = self.base, self.tdb2, self.rate, self.days
        index = math.floor((base + tdb2 + rate * t / 86400.0) / days)
        if t < -((base - index * days) + tdb2) * 86400.0 / rate:  # as in _segment
            index -= 1
        elif t >= -((base - (index + 1) * days) + tdb2) * 86400.0 / rate:
            index += 1
        if not 0 <= index < self.coefficients.shape[0]:
            raise ValueError("time outside DE405's coverage (years 1600-2200)")
        x = self.scale * t + (2.0 * ((base - index * days) + tdb2) / days - 1.0)
        out = []
        for c in self.coefficients[index].tolist():
            b1 = b2 = 0.0
            for cj in c[:0:-1]:
                b1, b2 = cj + 2 * x * b1 - b2, b1
            out.append(c[0] + x * b1 - b2)
        return np.array(out).reshape(3, 1)


class _Ephemeris:
    """Geocentric Sun and Moon from DE405: moon, sun - (emb - moon / (1 + EMRAT))."""

    def __init__(self, epoch):
        import de405
        from jplephem.ephem import Ephemeris

        jpl = Ephemeris(de405)
        au_m = float(jpl.AU) * _KM
        per_day2 = au_m**3 / 86400.0**2
        self.emrat = float(jpl.EMRAT)
        gm_earth_moon = float(jpl.GMB) * per_day2
        self.gm_sun = float(jpl.GMS) * per_day2
        self.gm_moon = gm_earth_moon / (1.0 + self.emrat)
        self.earth_share = 1.0 / (1.0 + self.emrat)
        rate = 1.0 + epoch.tdb_rate
        jd_tdb = epoch.jd_tdb
        series = {}
        for body in ("moon", "sun", "earthmoon"):
            coefficients = jpl.load(body)
            days = (float(jpl.jomega) - float(jpl.jalpha)) / coefficients.shape[0]
            series[body] = _ChebyshevSeries(coefficients, float(jpl.jalpha), days, jd_tdb, rate)
        self._series = series

    def sun_moon(self, t):
        """Geocentric Sun and Moon, each (3, k) in m (k = 1 for a scalar t)."""
        s = self._series
        moon = s["moon"].position(t)
        earth = s["earthmoon"].position(t) - self.earth_share * moon
        return s["sun"].position(t) - earth, moon


def _third_body(gm: float, r, s) -> np.ndarray:
    """GM [(s - r)/|s - r|^3 - s/|s|^3] = -GM/|s - r|^3 (r + f(q) s), q = r.(r - 2s)/s.s,
    f(q) = q (3 + 3q + q^2) / (1 + (1 + q)^(3/2)) (Battin 1999, sec. 8.4)."""
    q = _dot3(r, r - 2.0 * s) / _norm3_sq(s[0], s[1], s[2])
    diff = s - r
    dd = _norm3_sq(diff[0], diff[1], diff[2])
    f = q * ((3.0 + 3.0 * q) + q * q) / (1.0 + (1.0 + q) ** 1.5)
    return (-gm / (np.sqrt(dd) * dd)) * (r + f * s)


# ----------------------------------------------------------------------------- SRP
def _to_sphere(r, axis, stretch: float):
    """r + (a/b - 1)(k.r) k: the affine map taking the ellipsoid to the sphere of radius a."""
    return r + stretch * _dot3(axis, r) * axis


def _shadow_factor(r, sun, width: float, axis, ellipsoid: tuple, sun_radius: float):
    """Smooth conical shadow of the ellipsoid (a, b, f) about ``axis``: r and the Sun mapped by
    :func:`_to_sphere`, then nu = 1/2 + (tanh x sech x + 2 atan(tanh(x/2))) / pi,
    x = (c - b) / (w a), a = asin(R_sun/|s - r|), b = asin(a_E/|r|), c = the Earth-Sun
    angle seen from r, clamped at |x| = 20."""
    equatorial, polar, _ = ellipsoid
    stretch = equatorial / polar - 1.0
    r = _to_sphere(r, axis, stretch)
    to_sun = _to_sphere(sun, axis, stretch) - r
    sun_distance = np.sqrt(_norm3_sq(*to_sun))
    radius = np.sqrt(_norm3_sq(*r))
    earth_radius = equatorial
    a = np.arcsin(sun_radius / sun_distance)
    b = np.arcsin(earth_radius / radius)
    e = -r / radius
    u = to_sun / sun_distance
    cross = np.array([e[1] * u[2] - e[2] * u[1], e[2] * u[0] - e[0] * u[2],
                      e[0] * u[1] - e[1] * u[0]])
    sin_c = np.sqrt(_norm3_sq(*cross) + _ANGLE_FLOOR**2)
    separation = np.arctan2(sin_c, _dot3(e, u))
    x = np.clip((separation - b) / (width * a), -_SATURATION, _SATURATION)
    return 0.5 + (np.tanh(x) / np.cosh(x) + 2.0 * np.arctan(np.tanh(x / 2.0))) / math.pi


# ----------------------------------------------------------------------------- atmosphere
def _geodetic_height(r, axis, ellipsoid: tuple, steps: int):
    """Height above the ellipsoid (a, b, f) about ``axis``: Newton on the foot point's
    multiplier lam, F(lam) = p^2 a^2/(a^2 + lam)^2 + z^2 b^2/(b^2 + lam)^2 - 1, from the
    first-order height; h = lam sqrt(p^2/(a^2 + lam)^2 + z^2/(b^2 + lam)^2)."""
    a, b, f = ellipsoid
    z = _dot3(axis, r)
    z2 = z * z
    r2 = _dot3(r, r)
    p2 = r2 - z2
    radius = np.sqrt(r2)
    first_order = radius - a * (1.0 - f * z2 / r2)
    shrink = 1.0 - first_order / radius
    lam = first_order / (shrink * np.sqrt(p2 / a**4 + z2 / b**4))
    a2, b2 = a * a, b * b
    for _ in range(steps):
        da, db = a2 + lam, b2 + lam
        pu, zw = a2 * p2 / da / da, b2 * z2 / db / db
        lam = lam + (pu + zw - 1.0) / (2.0 * (pu / da + zw / db))
    da, db = a2 + lam, b2 + lam
    return lam * np.sqrt(p2 / da / da + z2 / db / db)


class _HarrisPriester:
    """rho = rho_m + (rho_M - rho_m) cos^n(psi/2); ln rho linear in height between the
    table's nodes (Montenbruck & Gill 2000, sec. 3.5.2); bulge apex = Sun direction
    turned by the lag about the Earth's axis (Rodrigues)."""

    def __init__(self, table, exponent: float, lag_deg: float, ellipsoid: tuple, steps: int):
        heights = np.array([1e3 * row[0] for row in table])
        self.starts = heights[1:-1]
        logs = [[math.log(row[col] * 1e-12) for row in table] for col in (1, 2)]
        self.nodes = heights[:-1]
        self.logs = np.array([lg[:-1] for lg in logs])  # (2, segments)
        self.slopes = np.array([[(lg[i + 1] - lg[i]) / (heights[i + 1] - heights[i])
                                 for i in range(len(heights) - 1)] for lg in logs])
        self.exponent, self.ellipsoid, self.steps = exponent, ellipsoid, steps
        lag = math.radians(lag_deg)
        self.cos_lag, self.sin_lag = math.cos(lag), math.sin(lag)

    def density(self, r, sun, axis):
        height = _geodetic_height(r, axis, self.ellipsoid, self.steps)
        i = np.searchsorted(self.starts, height, side="right")
        log_rho = self.logs[:, i] + self.slopes[:, i] * (height - self.nodes[i])
        rho_min, rho_max = np.exp(log_rho)
        u = sun / np.sqrt(_norm3_sq(*sun))
        k = axis
        k_cross_u = np.array([k[1] * u[2] - k[2] * u[1], k[2] * u[0] - k[0] * u[2],
                              k[0] * u[1] - k[1] * u[0]])
        apex = (self.cos_lag * u + self.sin_lag * k_cross_u
                + (1.0 - self.cos_lag) * _dot3(k, u) * k)
        cos_psi = _dot3(apex, r) / np.sqrt(_norm3_sq(*r))
        half = np.maximum((1.0 + cos_psi) / 2.0, 0.0)
        return rho_min + (rho_max - rho_min) * half ** (self.exponent / 2.0)


class _Exponential:
    """Piecewise exponential density rho0 exp(-(h - h0)/H) (Vallado Table 8-4)."""

    def __init__(self, table, ellipsoid: tuple, steps: int):
        self.starts = np.array([1e3 * row[0] for row in table])
        self.log_rho0 = np.array([math.log(row[1]) for row in table])
        self.scale_heights = np.array([1e3 * row[2] for row in table])
        self.ellipsoid, self.steps = ellipsoid, steps

    def density(self, r, sun, axis):
        height = _geodetic_height(r, axis, self.ellipsoid, self.steps)
        i = np.searchsorted(self.starts[1:], height, side="right")
        return np.exp(self.log_rho0[i] - (height - self.starts[i]) / self.scale_heights[i])


# ----------------------------------------------------------------------------- the model
class NumpyTetherModel:
    """The package's ODE (relative layout) for one scenario, evaluated with NumPy.

    Parameters
    ----------
    scenario : a :class:`tether_ocp.Scenario`; its satellites, tether, epoch and forces
        select and parametrise the forces exactly as ``tether_ocp.build_model`` does
        (defaults included: shadow width 1, Harris-Priester n = 4, lag 30 deg, WGS 84,
        UT1 - UTC and polar motion from the scenario).

    Attributes
    ----------
    m1, m2, length : masses (kg) and tether length (m).
    """

    def __init__(self, scenario):
        from tether_ocp.constants import GM_EARTH_M3_S2
        from tether_ocp.environment.timescales import Epoch

        sats, forces = scenario.satellites, scenario.forces
        self.m1, self.m2 = float(sats.m1_kg), float(sats.m2_kg)
        self.length = float(scenario.tether.length_m)
        self.mass = self.m1 + self.m2
        self.mu = self.m2 / self.mass
        self.inverse_mass_sum = 1.0 / self.m1 + 1.0 / self.m2
        epoch = Epoch(scenario.orbit.epoch, forces.ut1_utc_s)
        self._orientation = None
        if forces.needs_earth_orientation:
            from tether_ocp.environment.earth_orientation import (EARTH_ROTATION_RATE_RAD_S,
                                                                  EarthOrientation)

            # the package's fits of X, Y, s over the run (data); ERA advances with UT1
            # seconds = model seconds (UT1 - UTC held constant)
            eo = EarthOrientation(epoch, forces.polar_motion_x_rad, forces.polar_motion_y_rad,
                                  span_s=scenario.propagation.duration_s)
            self._orientation = _Orientation(eo, EARTH_ROTATION_RATE_RAD_S)
        self._geopotential = None
        if forces.gravity == "point-mass":
            self.gm = GM_EARTH_M3_S2
        else:
            from tether_ocp.environment.gravity_models import load_gravity_model

            field = load_gravity_model(forces.gravity)
            self.gm = field.gm_m3_s2
            self._geopotential = _Geopotential(field.C, field.S, field.radius_m,
                                               forces.degree, forces.order)
        self.third_bodies = tuple(forces.third_body)
        self.srp, self.drag = bool(forces.srp), forces.drag
        self._ephemeris = _Ephemeris(epoch) if forces.needs_ephemeris else None
        from tether_ocp.environment.ellipsoid import NEWTON_STEPS, WGS84

        ellipsoid = (WGS84.equatorial_radius_m, WGS84.polar_radius_m, WGS84.flattening)
        # per-satellite (coefficient, area m^2, mass kg) as columns (satellite 1, satellite 2)
        masses = np.array([self.m1, self.m2])
        areas = np.array([sats.area1_m2, sats.area2_m2], dtype=float)
        self._srp_columns = (np.array([sats.cr1, sats.cr2], dtype=float), areas, masses)
        self._drag_columns = (np.array([sats.cd1, sats.cd2], dtype=float), areas, masses)
        self._atmosphere = None
        if self.drag is not None:
            from tether_ocp.environment import atmosphere as atm

            if self.drag == "harris-priester":
                hp = atm.HarrisPriesterAtmosphere()  # the defaults build_model uses
                self._atmosphere = _HarrisPriester(atm.HARRIS_PRIESTER_TABLE_3_8, hp.exponent,
                                                   hp.lag_deg, ellipsoid, NEWTON_STEPS)
            elif self.drag == "exponential":
                self._atmosphere = _Exponential(atm.VALLADO_TABLE_8_4, ellipsoid, NEWTON_STEPS)
            else:
                raise ValueError(f"no NumPy model of the {self.drag!r} atmosphere")
        if self.srp:
            from tether_ocp.forces import srp as srp_module

            self._srp_constants = (srp_module.SOLAR_PRESSURE_N_M2, srp_module.ASTRONOMICAL_UNIT_M,
                                   srp_module.SUN_RADIUS_M, ellipsoid)
        self.shadow_width = _SHADOW_WIDTH

    # -- forces --------------------------------------------------------------------
    def _harmonics(self, t, r) -> np.ndarray:
        """Gravity minus its central term, (3, n), m/s^2 (0 for point-mass gravity)."""
        if self._geopotential is None:
            return np.zeros_like(r)
        R = self._orientation.rotations(t)  # per column from the scalar (libm) cos and sin
        x, y, z = _rotate(R, r)
        return _rotate_back(R, self._geopotential.acceleration(self.gm, x, y, z))

    def force_terms(self, t, r, v, k: int) -> list[tuple[str, np.ndarray]]:
        """The forces per unit mass, (label, (3, n)) in the order the package adds them,
        gravity as central term plus harmonics (see :meth:`central_and_rest`).

        r, v : (3, n) positions and velocities, satellite 1 in the first k columns and
        satellite 2 in the last n - k (their areas, coefficients and masses differ);
        t : a scalar, or (n,) times. Labels: ``"gravity"``, ``"sun"``, ``"moon"``,
        ``"srp"``, ``"drag"``.
        """
        central, rest = self.central_and_rest(t, r, v, k)
        return [("gravity", central + rest[0][1]), *rest[1:]]

    def central_and_rest(self, t, r, v, k: int) -> tuple[np.ndarray, list]:
        """-GM r/|r|^3 (3, n) and the other terms [(label, (3, n))], the harmonics first."""
        n = r.shape[1]
        terms = [("harmonics", self._harmonics(t, r))]
        sun = moon = None
        if self._ephemeris is not None:
            sun, moon = self._ephemeris.sun_moon(t)  # (3, 1) for a scalar t
        if self.srp or self.drag is not None:
            figure_axis, omega = self._orientation.axes(t)
        for body in self.third_bodies:
            if body == "sun":
                terms.append(("sun", _third_body(self._ephemeris.gm_sun, r, sun)))
            else:
                terms.append(("moon", _third_body(self._ephemeris.gm_moon, r, moon)))
        if self.srp:
            pressure_1au, au, sun_radius, ellipsoid = self._srp_constants
            cr, area, mass = (np.repeat(column, (k, n - k)) for column in self._srp_columns)
            from_sun = r - sun
            distance = np.sqrt(_norm3_sq(*from_sun))
            nu = _shadow_factor(r, sun, self.shadow_width, figure_axis, ellipsoid, sun_radius)
            ratio = au / distance
            pressure = pressure_1au * (ratio * ratio)
            terms.append(("srp", ((nu * pressure * cr * area / mass) * from_sun) / distance))
        if self.drag is not None:
            cd, area, mass = (np.repeat(column, (k, n - k)) for column in self._drag_columns)
            w = omega  # v - omega_E x r, about the CIP
            v_rel = v - np.array([w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2],
                                  w[0] * r[1] - w[1] * r[0]])
            rho = self._atmosphere.density(r, sun, figure_axis)
            speed = np.sqrt(_norm3_sq(*v_rel))
            terms.append(("drag", ((-0.5 * rho) * ((cd * area) / mass) * speed) * v_rel))
        return _point_mass(self.gm, r), terms

    def accelerations(self, t, r1, v1, r2, v2):
        """(a1, a2, rest1, rest2), each (3, k), m/s^2: the sums of the forces per unit mass
        and the same without the central term.

        Both satellites are evaluated as one (3, 2k) batch; t is a scalar or (k,).
        """
        k = r1.shape[1]
        if np.ndim(t) != 0:
            t = np.concatenate((np.asarray(t, dtype=float).reshape(k),) * 2)
        central, terms = self.central_and_rest(t, np.concatenate((r1, r2), axis=1),
                                               np.concatenate((v1, v2), axis=1), k)
        rest = terms[0][1]
        for _, term in terms[1:]:  # summed in the package's order
            rest = rest + term
        a = central + rest
        return a[:, :k], a[:, k:], rest[:, :k], rest[:, k:]

    # -- the ODE -------------------------------------------------------------------
    def _split(self, y):
        r_cm, v_cm, d, d_dot = y[0:3], y[3:6], y[6:9], y[9:12]
        mu, nu = self.mu, 1.0 - self.mu
        return r_cm - mu * d, v_cm - mu * d_dot, r_cm + nu * d, v_cm + nu * d_dot

    def _tension(self, d, d_dot, delta_a):
        """T = (d'.d' + d.(a2 - a1)) / (|d|^2 / L (1/m1 + 1/m2)), N."""
        numerator = _dot3(d_dot, d_dot) + _dot3(d, delta_a)
        return numerator / (_dot3(d, d) / self.length * self.inverse_mass_sum)

    def _columns_and_accelerations(self, t, y):
        """y as (12, k), whether it came as (12,), the accelerations a1, a2 (3, k) and
        a2 - a1 with its central part from :func:`_tidal_difference`."""
        y = np.asarray(y, dtype=float)
        flat = y.ndim == 1
        if flat:
            y = y[:, None]
        a1, a2, rest1, rest2 = self.accelerations(t, *self._split(y))
        delta_a = _tidal_difference(self.gm, y[0:3], y[6:9], self.mu) + (rest2 - rest1)
        return y, flat, a1, a2, delta_a

    def rhs(self, t, y) -> np.ndarray:
        """dy/dt for y (12,) or (12, k) at time t (s since the epoch; a scalar, or (k,))."""
        y, flat, a1, a2, delta_a = self._columns_and_accelerations(t, y)
        d, d_dot = y[6:9], y[9:12]
        T = self._tension(d, d_dot, delta_a)
        out = np.empty_like(y)
        out[0:3] = y[3:6]
        out[3:6] = (self.m1 * a1 + self.m2 * a2) / self.mass
        out[6:9] = d_dot
        out[9:12] = delta_a - ((T * d) / self.length) * self.inverse_mass_sum
        return out[:, 0] if flat else out

    __call__ = rhs

    def tension(self, t, y):
        """Tether tension (N): a float for y (12,), an array (k,) for y (12, k)."""
        y, flat, _, _, delta_a = self._columns_and_accelerations(t, y)
        T = self._tension(y[6:9], y[9:12], delta_a)
        return float(T[0]) if flat else T




def build_rhs(scenario) -> tuple[Callable, np.ndarray]:
    """The NumPy right-hand side of ``scenario``'s ODE and its initial state.

    Parameters
    ----------
    scenario : a :class:`tether_ocp.Scenario` (``tether_ocp.load_scenario``).

    Returns
    -------
    rhs : ``rhs(t, y)``, y (12,) or (12, k) in the relative layout (r_cm, v_cm, d, d_dot), SI;
        returns dy/dt of the same shape. Its model is ``rhs.__self__`` (a
        :class:`NumpyTetherModel`, with ``tension(t, y)``).
    y0 : (12,) initial state in the relative layout, from ``tether_ocp.initial_state`` (the
        package's own orbit and libration set-up: it is not what is benchmarked).
    """
    import tether_ocp

    model = NumpyTetherModel(scenario)
    package = tether_ocp.build_model(scenario)
    p = package.params.values()
    y0 = np.asarray(package.to_relative(0.0, tether_ocp.initial_state(scenario, package, p), p),
                    dtype=float).reshape(12)
    return model.rhs, y0
