"""Independent high-precision reference for the rigid-tether pair in point-mass gravity.

This module is deliberately written with plain numpy/scipy and does **not** import
``tether_ocp``: it is a second, hand-written implementation of the same physics used by
the tests to check the CasADi model.

Model (DESIGN.md "The model"; Pernicka et al., AIAA 2004-5311, eqs 2-7 and 15)
-------------------------------------------------------------------------------
Two point masses m1, m2 (m = m1 + m2, mu = m2/m) joined by a massless rigid tether of
constant length L, each attracted by a point-mass Earth, a(r) = -gm r / |r|^3.
State in centre-of-mass / relative form, y = (r_cm, v_cm, d, d_dot) with d = r2 - r1
(from m1 to m2), r1 = r_cm - mu d, r2 = r_cm + (1 - mu) d:

    r_cm'' = (m1 a(r1) + m2 a(r2)) / m = a(r1) + mu (a(r2) - a(r1))
    d''    = a(r2) - a(r1) - (T / L) d / (m mu (1 - mu))
    T      = m mu (1 - mu) / L * (d'.d' + d.(a(r2) - a(r1)))      (eq 15, L' = L'' = 0)

Numerics
--------
* The tidal difference a(r2) - a(r1) (~4e-5 m/s^2 for a 10 m tether in LEO) is the
  difference of two ~8.7 m/s^2 vectors. Subtracting them in float64 loses 6-9 digits
  (measured relative error of the difference up to ~6e-10 for L = 10 m, ~4e-9 over
  random 0.1-100 m tethers). We use instead the exact rearrangement
  (p = r2, q = r1, p - q = d, all lengths positive)

      a(p) - a(q) = -gm [ d/|p|^3 - q (|p|^3 - |q|^3) / (|p|^3 |q|^3) ],
      |p|^3 - |q|^3 = (|p| - |q|)(|p|^2 + |p||q| + |q|^2),
      |p| - |q|     = d.(p + q) / (|p| + |q|),   p + q = 2 r_cm + (1 - 2 mu) d,

  in which no two nearly equal numbers are subtracted. Measured against a 50-digit
  ``decimal`` evaluation (test_reference_selfcheck.py::test_tidal_difference_precision,
  100 random geometries, |r| 6.5-8e6 m, |d| 0.1-100 m, mu 0.05-0.95): max relative error
  of the difference 7e-16 (a few ulp).
* The integrator (DOP853) works on nondimensional variables: r_cm / |r_cm0|,
  v_cm / |v_cm0|, d / L and d_dot / (L w), w = max(n, |d_dot0| / L),
  n = sqrt(gm / |r_cm0|^3), so that a single (rtol, atol) controls every component on its
  own scale. Time stays in seconds.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "tidal_difference",
    "tension",
    "reference_trajectory",
    "energy",
    "angular_momentum",
]


def tidal_difference(gm, r_cm, d, mu):
    """a(r2) - a(r1) for point-mass gravity, evaluated without cancellation.

    Parameters
    ----------
    gm : float
        Gravitational parameter, m^3/s^2.
    r_cm, d : array_like, shape (3,) or (n, 3)
        Centre-of-mass position and tether vector (r2 - r1), m.
    mu : float
        Mass ratio m2 / m.

    Returns
    -------
    ndarray, same shape as ``d``
        a(r2) - a(r1), m/s^2, with r1 = r_cm - mu d, r2 = r_cm + (1 - mu) d.
    """
    r_cm = np.asarray(r_cm, dtype=float)
    d = np.asarray(d, dtype=float)
    q = r_cm - mu * d  # r1
    p = r_cm + (1.0 - mu) * d  # r2
    rp2 = np.sum(p * p, axis=-1)
    rq2 = np.sum(q * q, axis=-1)
    rp = np.sqrt(rp2)
    rq = np.sqrt(rq2)
    # |p|^2 - |q|^2 = (p - q).(p + q) = d.(2 r_cm + (1 - 2 mu) d): no cancellation.
    dsq = np.sum(d * (2.0 * r_cm + (1.0 - 2.0 * mu) * d), axis=-1)
    dr = dsq / (rp + rq)  # |p| - |q|
    dr3 = dr * (rp2 + rp * rq + rq2)  # |p|^3 - |q|^3
    rp3 = rp2 * rp
    rq3 = rq2 * rq
    return -gm * (d / rp3[..., None] - q * (dr3 / (rp3 * rq3))[..., None])


def _accel(gm, r):
    """Point-mass gravity a(r) = -gm r / |r|^3, rows of r."""
    r = np.asarray(r, dtype=float)
    rn = np.sqrt(np.sum(r * r, axis=-1))
    return -gm * r / (rn**3)[..., None]


def tension(m1, m2, length, gm, r_cm, d, d_dot):
    """Rigid-tether tension, paper eq 15 (constant length), N.

    T = m mu (1 - mu) / L * (d'.d' + d.(a(r2) - a(r1))); vectorised over rows.
    """
    m = m1 + m2
    mu = m2 / m
    d = np.asarray(d, dtype=float)
    d_dot = np.asarray(d_dot, dtype=float)
    da = tidal_difference(gm, r_cm, d, mu)
    return m * mu * (1.0 - mu) / length * (
        np.sum(d_dot * d_dot, axis=-1) + np.sum(d * da, axis=-1)
    )


def _rhs_factory(m1, m2, length, gm, sr, sv, sd, sw):
    """Right-hand side in nondimensional variables (time in seconds).

    Written with Python floats (``math.sqrt``) rather than numpy 3-vectors: the numpy
    per-call overhead made the RHS ~8x slower. It evaluates the same formulas as
    :func:`tidal_difference` / :func:`_accel` (the self-check tests compare the two).
    """
    mu = m2 / (m1 + m2)
    nu = 1.0 - mu
    c12 = 1.0 - 2.0 * mu
    inv_l2 = 1.0 / (length * length)
    vr = sv / sr  # d(r_cm/sr)/dt = (sv/sr) * (v_cm/sv)
    ks = 1.0 / sv
    dd = sw / sd
    kw = 1.0 / sw
    sqrt = math.sqrt

    def rhs(_t, y):
        y0, y1, y2, y3, y4, y5, y6, y7, y8, y9, y10, y11 = y.tolist()
        rx, ry, rz = sr * y0, sr * y1, sr * y2
        dx, dy, dz = sd * y6, sd * y7, sd * y8
        wx, wy, wz = sw * y9, sw * y10, sw * y11
        qx, qy, qz = rx - mu * dx, ry - mu * dy, rz - mu * dz  # r1
        px, py, pz = rx + nu * dx, ry + nu * dy, rz + nu * dz  # r2
        rp2 = px * px + py * py + pz * pz
        rq2 = qx * qx + qy * qy + qz * qz
        rp = sqrt(rp2)
        rq = sqrt(rq2)
        # |r2|^2 - |r1|^2 = d.(2 r_cm + (1 - 2 mu) d), then |r2| - |r1|, |r2|^3 - |r1|^3
        dsq = dx * (2.0 * rx + c12 * dx) + dy * (2.0 * ry + c12 * dy) + dz * (2.0 * rz + c12 * dz)
        dr3 = dsq / (rp + rq) * (rp2 + rp * rq + rq2)
        rp3 = rp2 * rp
        rq3 = rq2 * rq
        kp = -gm / rp3
        kq = gm * dr3 / (rp3 * rq3)
        ax, ay, az = kp * dx + kq * qx, kp * dy + kq * qy, kp * dz + kq * qz  # a(r2) - a(r1)
        g1 = -gm / rq3
        # (T / L) / (m mu (1 - mu)) = (d'.d' + d.(a(r2) - a(r1))) / L^2, from eq 15
        lam = (wx * wx + wy * wy + wz * wz + dx * ax + dy * ay + dz * az) * inv_l2
        return np.array([
            vr * y3, vr * y4, vr * y5,
            (g1 * qx + mu * ax) * ks, (g1 * qy + mu * ay) * ks, (g1 * qz + mu * az) * ks,
            dd * y9, dd * y10, dd * y11,
            (ax - lam * dx) * kw, (ay - lam * dy) * kw, (az - lam * dz) * kw,
        ])

    return rhs


def reference_trajectory(m1, m2, length, gm, r_cm0, v_cm0, d0, d_dot0, t_grid,
                         rtol=1e-13, atol=1e-13) -> dict:
    """Propagate the rigid-tether pair in point-mass gravity with DOP853.

    Parameters
    ----------
    m1, m2 : float
        Satellite masses, kg.
    length : float
        Constant tether length L, m.
    gm : float
        Gravitational parameter, m^3/s^2.
    r_cm0, v_cm0 : array_like, shape (3,)
        Centre-of-mass position (m) and velocity (m/s) at ``t_grid[0]``, inertial frame.
    d0, d_dot0 : array_like, shape (3,)
        Tether vector r2 - r1 (m) and its rate (m/s) at ``t_grid[0]``. Must satisfy the
        length constraint |d0| = L and d0.d_dot0 = 0 (relative 1e-9), else ValueError.
    t_grid : array_like, shape (n,)
        Increasing output times, s; the integration runs from ``t_grid[0]`` to
        ``t_grid[-1]``.
    rtol, atol : float
        DOP853 tolerances on the nondimensional state (see module docstring).

    Returns
    -------
    dict
        ``t`` (n,), ``r_cm`` (n, 3), ``v_cm`` (n, 3), ``d`` (n, 3), ``d_dot`` (n, 3),
        ``tension`` (n,) in N (eq 15 evaluated on the output states), ``nfev`` (int).

    Raises
    ------
    RuntimeError
        If ``solve_ivp`` reports failure.
    """
    r_cm0 = np.asarray(r_cm0, dtype=float).reshape(3)
    v_cm0 = np.asarray(v_cm0, dtype=float).reshape(3)
    d0 = np.asarray(d0, dtype=float).reshape(3)
    d_dot0 = np.asarray(d_dot0, dtype=float).reshape(3)
    t_grid = np.asarray(t_grid, dtype=float).reshape(-1)
    if t_grid.size < 2 or np.any(np.diff(t_grid) <= 0.0):
        raise ValueError("t_grid must be strictly increasing with at least 2 points")

    sr = float(np.linalg.norm(r_cm0))
    sv = float(np.linalg.norm(v_cm0))
    sd = float(length)
    n = np.sqrt(gm / sr**3)
    w = max(n, float(np.linalg.norm(d_dot0)) / length)
    sw = length * w

    if abs(np.linalg.norm(d0) - length) > 1e-9 * length:
        raise ValueError(f"|d0| = {np.linalg.norm(d0)!r} m differs from L = {length!r} m")
    if abs(d0 @ d_dot0) > 1e-9 * length * sw:
        raise ValueError(f"d0.d_dot0 = {d0 @ d_dot0!r} m^2/s: initial state violates the "
                         "velocity-level length constraint")

    y0 = np.concatenate([r_cm0 / sr, v_cm0 / sv, d0 / sd, d_dot0 / sw])
    rhs = _rhs_factory(m1, m2, length, gm, sr, sv, sd, sw)
    sol = solve_ivp(rhs, (t_grid[0], t_grid[-1]), y0, method="DOP853", t_eval=t_grid,
                    dense_output=False, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"reference integration failed: {sol.message}")

    y = sol.y.T
    r_cm = sr * y[:, 0:3]
    v_cm = sv * y[:, 3:6]
    d = sd * y[:, 6:9]
    d_dot = sw * y[:, 9:12]
    return {
        "t": sol.t.copy(),
        "r_cm": r_cm,
        "v_cm": v_cm,
        "d": d,
        "d_dot": d_dot,
        "tension": tension(m1, m2, length, gm, r_cm, d, d_dot),
        "nfev": int(sol.nfev),
    }


def energy(m1, m2, gm, r_cm, v_cm, d, d_dot):
    """Total energy (kinetic + point-mass potential of both satellites), J.

    Kinetic energy in the exact CM/relative split, 1/2 m |v_cm|^2 + 1/2 (m1 m2/m) |d'|^2;
    potential -gm (m1/|r1| + m2/|r2|). Vectorised over rows (returns (n,) or scalar).
    """
    m = m1 + m2
    mu = m2 / m
    r_cm = np.asarray(r_cm, dtype=float)
    v_cm = np.asarray(v_cm, dtype=float)
    d = np.asarray(d, dtype=float)
    d_dot = np.asarray(d_dot, dtype=float)
    r1 = r_cm - mu * d
    r2 = r_cm + (1.0 - mu) * d
    kin = 0.5 * m * np.sum(v_cm * v_cm, axis=-1) \
        + 0.5 * m * mu * (1.0 - mu) * np.sum(d_dot * d_dot, axis=-1)
    pot = -gm * (m1 / np.sqrt(np.sum(r1 * r1, axis=-1)) + m2 / np.sqrt(np.sum(r2 * r2, axis=-1)))
    return kin + pot


def angular_momentum(m1, m2, *state):
    """Total angular momentum about Earth's centre, kg m^2/s, shape (n, 3) or (3,).

    Call as ``angular_momentum(m1, m2, r_cm, v_cm, d, d_dot)`` or, with the same
    argument list as :func:`energy`, ``angular_momentum(m1, m2, gm, r_cm, v_cm, d,
    d_dot)`` (gm is then ignored: H does not depend on it).

    H = m1 r1 x v1 + m2 r2 x v2 = m r_cm x v_cm + (m1 m2/m) d x d'.
    """
    if len(state) == 5:
        state = state[1:]
    if len(state) != 4:
        raise TypeError("angular_momentum(m1, m2, [gm,] r_cm, v_cm, d, d_dot)")
    r_cm, v_cm, d, d_dot = (np.asarray(a, dtype=float) for a in state)
    m = m1 + m2
    mu = m2 / m
    return m * np.cross(r_cm, v_cm) + m * mu * (1.0 - mu) * np.cross(d, d_dot)
