"""Self-checks of the independent numpy/scipy reference (tests/reference.py).

The reference is what the CasADi model is tested against, so it is checked here on its
own against closed forms and conservation laws (DESIGN.md "Checks every change can use"):
equilibrium tension (paper eq 1), conservation of energy and angular momentum, the length
constraint, small-libration periods, tolerance convergence, and a 50-digit evaluation of
the tidal difference. Nothing here imports ``tether_ocp``.
"""

from __future__ import annotations

import decimal
import time

import numpy as np
import pytest
from scipy.special import ellipk

import reference as ref

GM = 3.986004415e14  # m^3/s^2, GGM01C
R_EARTH = 6378136.3  # m, GGM01C reference radius
M1, M2, L = 15.0, 5.0, 10.0  # kg, kg, m
RADIUS = R_EARTH + 400e3  # m
N = np.sqrt(GM / RADIUS**3)  # rad/s
PERIOD = 2.0 * np.pi / N  # s
INCL = np.radians(51.0)


def _initial_state(alpha_deg=0.0, beta_deg=0.0, alpha_dot=0.0, beta_dot=0.0):
    """Circular 400 km orbit; tether at (alpha, beta) in the CM local frame, rates relative
    to that frame (DESIGN.md "Conventions")."""
    r0 = np.array([RADIUS, 0.0, 0.0])
    v0 = np.sqrt(GM / RADIUS) * np.array([0.0, np.cos(INCL), np.sin(INCL)])
    omega = np.cross(r0, v0) / RADIUS**2
    r_hat = r0 / RADIUS
    h_hat = omega / np.linalg.norm(omega)
    th_hat = np.cross(h_hat, r_hat)
    a, b = np.radians(alpha_deg), np.radians(beta_deg)
    e = np.cos(b) * np.cos(a) * r_hat + np.cos(b) * np.sin(a) * th_hat + np.sin(b) * h_hat
    e_a = np.cos(b) * (-np.sin(a) * r_hat + np.cos(a) * th_hat)
    e_b = -np.sin(b) * np.cos(a) * r_hat - np.sin(b) * np.sin(a) * th_hat + np.cos(b) * h_hat
    d0 = L * e
    d_dot0 = np.cross(omega, d0) + L * (alpha_dot * e_a + beta_dot * e_b)
    return r0, v0, d0, d_dot0


def _angles(out):
    """In-plane alpha and out-of-plane beta (rad) of the tether in the CM local frame."""
    r_hat = out["r_cm"] / np.linalg.norm(out["r_cm"], axis=1)[:, None]
    h = np.cross(out["r_cm"], out["v_cm"])
    h_hat = h / np.linalg.norm(h, axis=1)[:, None]
    th_hat = np.cross(h_hat, r_hat)
    e = out["d"] / np.linalg.norm(out["d"], axis=1)[:, None]
    alpha = np.arctan2(np.sum(e * th_hat, axis=1), np.sum(e * r_hat, axis=1))
    beta = np.arcsin(np.clip(np.sum(e * h_hat, axis=1), -1.0, 1.0))
    return alpha, beta


def _run(t_end, npts, rtol=1e-13, atol=1e-13, **angles):
    t_grid = np.linspace(0.0, t_end, npts)
    tic = time.perf_counter()
    out = ref.reference_trajectory(M1, M2, L, GM, *_initial_state(**angles), t_grid,
                                   rtol=rtol, atol=atol)
    out["runtime"] = time.perf_counter() - tic
    return out


@pytest.fixture(scope="module")
def librating():
    """20 deg in-plane tilt, rates of the orbiting frame, 3 orbits, two tolerances."""
    return {tol: _run(3.0 * PERIOD, 1201, rtol=tol, atol=tol, alpha_deg=20.0)
            for tol in (1e-13, 1e-11)}


# --------------------------------------------------------------------------- precision
def _decimal_tidal(r_cm, d, mu, digits=50):
    """a(r2) - a(r1) evaluated in 50-digit decimal arithmetic from the same float inputs."""
    with decimal.localcontext() as ctx:
        ctx.prec = digits
        D = decimal.Decimal
        mu_d, gm = D(mu), D(GM)
        q = [D(float(a)) - mu_d * D(float(b)) for a, b in zip(r_cm, d)]
        p = [D(float(a)) + (1 - mu_d) * D(float(b)) for a, b in zip(r_cm, d)]
        nq = sum(x * x for x in q).sqrt()
        npp = sum(x * x for x in p).sqrt()
        return np.array([float(-gm * pi / npp**3 + gm * qi / nq**3) for pi, qi in zip(p, q)])


def test_tidal_difference_precision():
    """The cancellation-free a(r2) - a(r1) against 50-digit arithmetic."""
    rng = np.random.default_rng(20040816)
    err_stable, err_naive = 0.0, 0.0
    for _ in range(100):
        u = rng.normal(size=3)
        e = rng.normal(size=3)
        r_cm = rng.uniform(6.5e6, 8.0e6) * u / np.linalg.norm(u)
        d = rng.uniform(0.1, 100.0) * e / np.linalg.norm(e)
        mu = rng.uniform(0.05, 0.95)
        exact = _decimal_tidal(r_cm, d, mu)
        stable = ref.tidal_difference(GM, r_cm, d, mu)
        naive = ref._accel(GM, r_cm + (1 - mu) * d) - ref._accel(GM, r_cm - mu * d)
        scale = np.linalg.norm(exact)
        err_stable = max(err_stable, np.linalg.norm(stable - exact) / scale)
        err_naive = max(err_naive, np.linalg.norm(naive - exact) / scale)
    print(f"tidal difference: stable {err_stable:.2e}, naive float64 {err_naive:.2e} (rel)")
    assert err_stable < 1e-14
    # documents why the rearrangement is needed (measured ~6e-10)
    assert err_naive > 100 * err_stable


def test_scalar_rhs_matches_vectorised_formulas():
    """The float-by-float RHS used by the integrator against the numpy helpers."""
    r0, v0, d0, dd0 = _initial_state(alpha_deg=33.0, beta_deg=-12.0, alpha_dot=0.01)
    sr, sv, sd, sw = 7.0e6, 7.5e3, 10.0, 0.3
    rhs = ref._rhs_factory(M1, M2, L, GM, sr, sv, sd, sw)
    y = np.concatenate([r0 / sr, v0 / sv, d0 / sd, dd0 / sw])
    f = rhs(0.0, y)
    mu = M2 / (M1 + M2)
    da = ref.tidal_difference(GM, r0, d0, mu)
    a_cm = (M1 * ref._accel(GM, r0 - mu * d0) + M2 * ref._accel(GM, r0 + (1 - mu) * d0)) \
        / (M1 + M2)
    tens = ref.tension(M1, M2, L, GM, r0, d0, dd0)
    d_ddot = da - tens / L * d0 / ((M1 + M2) * mu * (1 - mu))
    np.testing.assert_allclose(f[0:3] * sr, v0, rtol=1e-15, atol=0)
    np.testing.assert_allclose(f[3:6] * sv, a_cm, rtol=1e-14, atol=1e-14 * np.linalg.norm(a_cm))
    np.testing.assert_allclose(f[6:9] * sd, dd0, rtol=1e-15, atol=0)
    np.testing.assert_allclose(f[9:12] * sw, d_ddot, rtol=0, atol=1e-13 * np.linalg.norm(d_ddot))


# --------------------------------------------------------------------------- equilibrium
def test_equilibrium_tension_and_alignment():
    """Radial tether rotating with a circular orbit: T = 3 n^2 L m1 m2/m (paper eq 1)."""
    out = _run(PERIOD, 401)
    t_eq = 3.0 * N**2 * L * M1 * M2 / (M1 + M2)
    assert round(t_eq * 1e3, 4) == 0.1440  # mN, DESIGN.md
    rel = np.max(np.abs(out["tension"] / t_eq - 1.0))
    # Exact rigid value for this initial state (d'.d' = n^2 L^2, radial geometry); eq 1
    # differs from it by O(L/R) ~ 1e-6.
    mu = M2 / (M1 + M2)
    r1, r2 = RADIUS - mu * L, RADIUS + (1 - mu) * L
    t_exact = (M1 + M2) * mu * (1 - mu) / L * (N**2 * L**2 + GM * L * (1 / r1**2 - 1 / r2**2))
    rel_exact = np.max(np.abs(out["tension"] / t_exact - 1.0))
    cross = np.linalg.norm(np.cross(out["d"], out["r_cm"]), axis=1)
    ang = np.max(np.arctan2(cross, np.sum(out["d"] * out["r_cm"], axis=1)))
    print(f"equilibrium: T/T_eq-1 {rel:.2e}, T/T_exact-1 {rel_exact:.2e}, angle {ang:.2e} rad,"
          f" nfev {out['nfev']}, {out['runtime']:.3f} s")
    assert rel < 1e-4
    assert rel_exact < 1e-10
    assert ang < 1e-8


# --------------------------------------------------------------------------- conservation
def test_librating_conservation(librating):
    """20 deg in-plane libration, 3 orbits: E and H conserved, |d| = L."""
    out = librating[1e-13]
    args = (out["r_cm"], out["v_cm"], out["d"], out["d_dot"])
    e = ref.energy(M1, M2, GM, *args)
    h = ref.angular_momentum(M1, M2, *args)
    np.testing.assert_array_equal(h, ref.angular_momentum(M1, M2, GM, *args))
    de = np.max(np.abs(e - e[0])) / abs(e[0])
    dh = np.max(np.linalg.norm(h - h[0], axis=1)) / np.linalg.norm(h[0])
    dl = np.max(np.abs(np.linalg.norm(out["d"], axis=1) - L))
    alpha, _ = _angles(out)
    print(f"librating: dE {de:.2e}, dH {dh:.2e}, ||d|-L| {dl:.2e} m, alpha max"
          f" {np.degrees(np.max(np.abs(alpha))):.3f} deg, T in [{out['tension'].min():.4e},"
          f" {out['tension'].max():.4e}] N, nfev {out['nfev']}, {out['runtime']:.3f} s")
    assert de < 1e-11
    assert dh < 1e-11
    assert dl < 1e-8
    # it does librate, with the initial amplitude, and stays taut
    assert 19.9 < np.degrees(np.max(np.abs(alpha))) < 20.1
    assert out["tension"].min() > 0.0


def test_energy_and_momentum_closed_forms():
    """energy/angular_momentum against the per-satellite definitions."""
    r0, v0, d0, dd0 = _initial_state(alpha_deg=10.0, beta_deg=5.0, alpha_dot=0.02)
    mu = M2 / (M1 + M2)
    r1, r2 = r0 - mu * d0, r0 + (1 - mu) * d0
    v1, v2 = v0 - mu * dd0, v0 + (1 - mu) * dd0
    e = 0.5 * M1 * v1 @ v1 + 0.5 * M2 * v2 @ v2 - GM * (M1 / np.linalg.norm(r1)
                                                       + M2 / np.linalg.norm(r2))
    h = M1 * np.cross(r1, v1) + M2 * np.cross(r2, v2)
    assert ref.energy(M1, M2, GM, r0, v0, d0, dd0) == pytest.approx(e, rel=1e-14)
    np.testing.assert_allclose(ref.angular_momentum(M1, M2, r0, v0, d0, dd0), h, rtol=1e-14,
                               atol=1e-14 * np.linalg.norm(h))
    rows = ref.energy(M1, M2, GM, *(np.tile(x, (4, 1)) for x in (r0, v0, d0, dd0)))
    assert rows.shape == (4,)


# --------------------------------------------------------------------------- convergence
def test_convergence_librating(librating):
    """rtol = atol = 1e-11 against 1e-13: tension agrees to < 1e-8 relative."""
    tight, loose = librating[1e-13], librating[1e-11]
    rel = np.max(np.abs(loose["tension"] - tight["tension"]) / np.abs(tight["tension"]))
    print(f"convergence librating: {rel:.2e} (nfev {loose['nfev']} vs {tight['nfev']},"
          f" {loose['runtime']:.3f} s vs {tight['runtime']:.3f} s)")
    assert rel < 1e-8


def test_convergence_fast_spin():
    """The hard case (phase accuracy): alpha_dot = 0.05 rad/s over one orbit."""
    tight = _run(PERIOD, 2001, rtol=1e-13, atol=1e-13, alpha_dot=0.05)
    loose = _run(PERIOD, 2001, rtol=1e-11, atol=1e-11, alpha_dot=0.05)
    rel = np.max(np.abs(loose["tension"] - tight["tension"]) / np.abs(tight["tension"]))
    dl = np.max(np.abs(np.linalg.norm(tight["d"], axis=1) - L))
    e = ref.energy(M1, M2, GM, tight["r_cm"], tight["v_cm"], tight["d"], tight["d_dot"])
    de = np.max(np.abs(e - e[0])) / abs(e[0])
    print(f"convergence spin: {rel:.2e}, ||d|-L| {dl:.2e} m, dE {de:.2e}"
          f" (nfev {loose['nfev']} vs {tight['nfev']}, {loose['runtime']:.3f} s vs"
          f" {tight['runtime']:.3f} s)")
    assert rel < 1e-8
    assert dl < 1e-8
    assert de < 1e-11


# --------------------------------------------------------------------------- periods
def _zero_crossing_period(t, x):
    """Mean period from the upward zero crossings of x(t) (linear interpolation)."""
    i = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    assert tc.size >= 2
    return (tc[-1] - tc[0]) / (tc.size - 1)


@pytest.mark.parametrize("plane, expected", [("in", 2 * np.pi / (np.sqrt(3) * N)),
                                             ("out", 2 * np.pi / (2 * N))])
def test_small_libration_periods(plane, expected):
    """In-plane 2 pi/(sqrt(3) n), out-of-plane 2 pi/(2 n) (DESIGN.md), 0.5 deg amplitude."""
    kw = {"alpha_deg": 0.5} if plane == "in" else {"beta_deg": 0.5}
    out = _run(3.0 * PERIOD, 6001, **kw)
    alpha, beta = _angles(out)
    period = _zero_crossing_period(out["t"], alpha if plane == "in" else beta)
    print(f"{plane}-plane period {period:.3f} s vs {expected:.3f} s:"
          f" {period / expected - 1:.2e}")
    assert period == pytest.approx(expected, rel=1e-4)
    if plane == "in":
        # finite amplitude: alpha'' + (3/2) n^2 sin(2 alpha) = 0 is a pendulum in 2 alpha,
        # period = T0 * (2/pi) K(k), k = sin(alpha0)
        k = np.sin(np.radians(0.5))
        exact = expected * 2.0 / np.pi * ellipk(k * k)
        print(f"  vs finite-amplitude pendulum period: {period / exact - 1:.2e}")
        assert period == pytest.approx(exact, rel=5e-6)


# --------------------------------------------------------------------------- interface
def test_output_layout_and_errors(monkeypatch):
    r0, v0, d0, dd0 = _initial_state(alpha_deg=5.0)
    t_grid = np.linspace(0.0, 100.0, 11)
    out = ref.reference_trajectory(M1, M2, L, GM, r0, v0, d0, dd0, t_grid)
    assert out["t"].shape == (11,) and out["tension"].shape == (11,)
    for key in ("r_cm", "v_cm", "d", "d_dot"):
        assert out[key].shape == (11, 3)
    np.testing.assert_array_equal(out["t"], t_grid)
    np.testing.assert_allclose(out["d"][0], d0, rtol=0, atol=1e-15 * L)
    assert isinstance(out["nfev"], int) and out["nfev"] > 0

    with pytest.raises(ValueError):
        ref.reference_trajectory(M1, M2, L, GM, r0, v0, 1.01 * d0, dd0, t_grid)
    with pytest.raises(ValueError):
        ref.reference_trajectory(M1, M2, L, GM, r0, v0, d0, dd0 + 1e-3 * d0, t_grid)

    class _Failed:
        success = False
        message = "forced failure"

    monkeypatch.setattr(ref, "solve_ivp", lambda *a, **k: _Failed())
    with pytest.raises(RuntimeError, match="forced failure"):
        ref.reference_trajectory(M1, M2, L, GM, r0, v0, d0, dd0, t_grid)
