"""heyoka's Taylor integrator on the point-mass tethered pair: a work-precision peer.

heyoka.py (https://bluescarni.github.io/heyoka.py) is an *optional* benchmark peer, not a
dependency of ``tether_ocp``: :func:`available` says whether it can be imported, and
nothing here is imported by the package.

Model (DESIGN.md "The model", paper eqs 2-7 and 15, constant length L)
-----------------------------------------------------------------------
State in the relative layout y = (r_cm, v_cm, d, d_dot) (12, SI), r1 = r_cm - mu d,
r2 = r_cm + (1 - mu) d, mu = m2 / m, a(r) = -GM r / |r|^3:

    r_cm'' = (m1 a(r1) + m2 a(r2)) / m = a(r1) + mu (a(r2) - a(r1))
    d''    = a(r2) - a(r1) - T / L (1/m1 + 1/m2) d
    T      = (d'.d' + d.(a(r2) - a(r1))) / (|d|^2 / L (1/m1 + 1/m2))

(|d|^2 rather than L^2 in T makes d.d' an exact invariant of the ODE; on the constraint
manifold the two are the same.)

Nondimensionalisation (heyoka controls one scalar tolerance on the whole state)
-------------------------------------------------------------------------------
Time unit 1/n with n = sqrt(GM / R^3), R = |r_cm0|; r_cm in units of R, v_cm of R n,
d of L, d_dot of L n. Every component is then O(1) (d_dot / (L n) ~ 5 for fig05's
alpha_dot = 0.005 rad/s), and the nondimensional ODE is

    rho' = u,      u' = a^(q) + mu eps D,        a^(x) = -x / |x|^3
    del' = w,      w' = D - lam del,             lam = (w.w + del.D) / |del|^2

with eps = L / R, q = rho - mu eps del, p = rho + (1 - mu) eps del and D = (a^(p) -
a^(q)) / eps the tidal difference in units of L n^2. D is the difference of two O(1)
vectors that agree to ~eps = 1.5e-6, so it is evaluated without subtracting them:

    D = -[del / |p|^3 - q ((|p|^3 - |q|^3) / eps) / (|p|^3 |q|^3)],
    (|p|^3 - |q|^3) / eps = s / (|p| + |q|) (|p|^2 + |p||q| + |q|^2),
    s = (|p|^2 - |q|^2) / eps = del.(2 rho + (1 - 2 mu) eps del).

mu and eps are heyoka runtime parameters, so one JIT-compiled integrator per tolerance
serves every point-mass scenario. The tension is T = (m1 m2 / m) L n^2 lam, evaluated by
a heyoka compiled function of the same expression on the output states.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

__all__ = ["available", "build", "propagate", "HeyokaPropagator"]

GM_M3_S2 = 3.986004415e14
"""GGM01C's GM (DESIGN.md conventions); the scenario's model must use the same value."""


def available() -> bool:
    """True if heyoka.py can be imported."""
    try:
        import heyoka  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class _Compiled:
    """One JIT-compiled Taylor integrator and tension function (shared across scenarios)."""

    ta: object  # heyoka.taylor_adaptive (double, or long double for references)
    tension: object  # heyoka.cfunc: nondimensional state -> lam (double)
    tol: float
    high_accuracy: bool
    build_s: float  # construction + JIT of both, s
    fp_type: type = float


_COMPILED: dict[tuple, _Compiled] = {}


def _equations():
    """The nondimensional ODE (list of (var, rhs)) and the tension multiplier lam."""
    import heyoka as hy

    names = ("rx", "ry", "rz", "ux", "uy", "uz", "dx", "dy", "dz", "wx", "wy", "wz")
    rho0, rho1, rho2, u0, u1, u2, del0, del1, del2, w0, w1, w2 = hy.make_vars(*names)
    rho, u, dl, w = (rho0, rho1, rho2), (u0, u1, u2), (del0, del1, del2), (w0, w1, w2)
    mu, eps = hy.par[0], hy.par[1]

    def dot(a, b):
        return hy.sum([x * y for x, y in zip(a, b)])

    q = [r - mu * eps * x for r, x in zip(rho, dl)]
    p = [r + (1.0 - mu) * eps * x for r, x in zip(rho, dl)]
    rq2, rp2 = dot(q, q), dot(p, p)
    rq, rp = hy.sqrt(rq2), hy.sqrt(rp2)
    rq3, rp3 = rq2 * rq, rp2 * rp
    s = dot(dl, [2.0 * r + (1.0 - 2.0 * mu) * eps * x for r, x in zip(rho, dl)])
    k = s / (rp + rq) * (rp2 + rp * rq + rq2) / (rp3 * rq3)
    tidal = [k * qi - x / rp3 for qi, x in zip(q, dl)]  # D, units of L n^2
    lam = (dot(w, w) + dot(dl, tidal)) / dot(dl, dl)
    rhs = ([*u]
           + [-qi / rq3 + mu * eps * ti for qi, ti in zip(q, tidal)]
           + [*w]
           + [ti - lam * x for ti, x in zip(tidal, dl)])
    variables = [*rho, *u, *dl, *w]
    return variables, list(zip(variables, rhs)), lam


def _compiled(tol: float, high_accuracy: bool = False, fp_type: type = float) -> _Compiled:
    """The integrator for ``tol``, built (and timed) on first use in this process, then
    reused. heyoka's own caches (in memory, and on disk under
    ``heyoka.llvm_state.get_diskcache_path()``) can make a first build fast too: see
    :func:`sweep` for cold and warm construction times."""
    key = (tol, high_accuracy, fp_type)
    if key not in _COMPILED:
        import heyoka as hy

        start = time.perf_counter()
        variables, system, lam = _equations()
        state = np.array([1.0, 0, 0, 0, 1.0, 0, 1.0, 0, 0, 0, 1.0, 0], dtype=fp_type)
        ta = hy.taylor_adaptive(system, state, tol=fp_type(tol), compact_mode=False,
                                high_accuracy=high_accuracy, fp_type=fp_type,
                                pars=np.array([0.25, 1.5e-6], dtype=fp_type))
        tension = hy.cfunc([lam], variables, compact_mode=False)
        _COMPILED[key] = _Compiled(ta, tension, tol, high_accuracy,
                                   time.perf_counter() - start, fp_type)
    return _COMPILED[key]


class HeyokaPropagator:
    """heyoka's Taylor integrator bound to one point-mass scenario.

    Built by :func:`build`; the JIT-compiled integrator underneath is shared by all
    propagators of the same tolerance (``build_s`` is its one-off construction time).

    Attributes
    ----------
    tol : float
        heyoka tolerance (absolute and relative) on the nondimensional state.
    build_s : float
        Construction and JIT time of the integrator and the tension function, s.
    m1, m2, length, gm : float
        Masses (kg), tether length (m), GM (m^3/s^2) from the scenario's model.
    x0 : ndarray (12,)
        Initial state (r_cm, v_cm, d, d_dot), SI, from ``tether_ocp.initial_state``.
    r_unit, n : float
        Length unit |r_cm0| (m) and time unit's inverse n = sqrt(GM / R^3) (rad/s).
    """

    def __init__(self, compiled: _Compiled, m1: float, m2: float, length: float, gm: float,
                 x0: np.ndarray):
        self._compiled = compiled
        self.tol = compiled.tol
        self.build_s = compiled.build_s
        self.m1, self.m2, self.length, self.gm = m1, m2, length, gm
        self.x0 = np.asarray(x0, dtype=float).reshape(12)
        self.r_unit = float(np.linalg.norm(self.x0[0:3]))
        self.n = math.sqrt(gm / self.r_unit**3)
        self._scale = np.repeat([self.r_unit, self.r_unit * self.n,
                                 length, length * self.n], 3)
        self._pars = np.array([m2 / (m1 + m2), length / self.r_unit])

    @property
    def ta(self):
        """The underlying ``heyoka.taylor_adaptive`` object."""
        return self._compiled.ta

    def to_nondimensional(self, y: np.ndarray) -> np.ndarray:
        """SI states (..., 12) -> nondimensional states."""
        return np.asarray(y, dtype=float) / self._scale

    def to_si(self, y: np.ndarray) -> np.ndarray:
        """Nondimensional states (..., 12) -> SI states."""
        return np.asarray(y, dtype=float) * self._scale

    def tension(self, y: np.ndarray) -> np.ndarray:
        """Tension (N) of SI states (n, 12), with the integrator's own expression."""
        y = np.atleast_2d(self.to_nondimensional(y))
        pars = np.repeat(self._pars[:, None], y.shape[0], axis=1)
        lam = self._compiled.tension(np.ascontiguousarray(y.T), pars=pars)[0]
        return self.m1 * self.m2 / (self.m1 + self.m2) * self.length * self.n**2 * lam

    def propagate(self, t_grid) -> dict:
        """Integrate from ``x0`` at ``t_grid[0]`` with ``propagate_grid`` on ``t_grid``.

        Parameters
        ----------
        t_grid : array_like (n,)
            Increasing output times, s.

        Returns
        -------
        dict
            ``t`` (n,) s; ``y`` (n, 12) SI relative layout; ``tension`` (n,) N (negative
            where the rigid model pushes: a real tether is slack there, ``slack`` says
            whether that happens); ``wall_s`` the ``propagate_grid`` call alone, s;
            ``tension_s`` the tension evaluation, s; ``build_s``; ``nsteps``; ``min_h_s``,
            ``max_h_s`` Taylor step sizes, s; ``order``; ``tol``.

        Raises
        ------
        RuntimeError
            If heyoka does not reach the end of the grid.
        """
        import heyoka as hy

        t = np.asarray(t_grid, dtype=float).reshape(-1)
        if t.size < 1 or np.any(np.diff(t) <= 0.0):
            raise ValueError("t_grid must be strictly increasing")
        ta, fp = self._compiled.ta, self._compiled.fp_type
        # long double: the SI -> nondimensional conversion is exact to double rounding
        ta.time = fp(t[0]) * fp(self.n)
        ta.state[:] = self.to_nondimensional(self.x0).astype(fp)
        ta.pars[:] = self._pars.astype(fp)
        tau = t.astype(fp) * fp(self.n)
        tau[0] = ta.time  # the grid must start exactly at the integrator's time
        start = time.perf_counter()
        outcome, min_h, max_h, nsteps, _, states = ta.propagate_grid(tau)
        wall_s = time.perf_counter() - start
        if outcome != hy.taylor_outcome.time_limit:
            raise RuntimeError(f"heyoka propagate_grid stopped early: {outcome}")
        y = self.to_si(np.asarray(states, dtype=float))
        start = time.perf_counter()
        tension = self.tension(y)
        tension_s = time.perf_counter() - start
        return {
            "t": t, "y": y, "tension": tension, "wall_s": wall_s, "tension_s": tension_s,
            "build_s": self.build_s, "nsteps": int(nsteps), "min_h_s": float(min_h) / self.n,
            "max_h_s": float(max_h) / self.n, "order": int(ta.order), "tol": self.tol,
            "slack": bool(np.any(tension <= 0.0)),
        }


def build(scenario, tol: float, *, high_accuracy: bool = False,
          long_double: bool = False) -> HeyokaPropagator:
    """heyoka's Taylor integrator (double precision, compact mode off) for a scenario.

    The JIT-compiled integrator is built once per ``tol`` and reused by every later
    call (and every scenario): ``build_s`` of the result is that one-off time.

    Parameters
    ----------
    scenario : tether_ocp.Scenario
        Point-mass gravity, constant length; the initial state comes from
        ``tether_ocp.initial_state`` (relative layout).
    tol : float
        heyoka tolerance on the nondimensional state (see module docstring).
    high_accuracy : bool
        heyoka's compensated-summation mode (slower); off for the benchmark.
    long_double : bool
        integrate in x86 80-bit extended precision (eps 1.1e-19, tol down to ~1e-19):
        the point-mass reference solution; outputs are rounded to double.

    Raises
    ------
    ValueError
        If the scenario has forces beyond point-mass gravity or another GM.
    """
    import tether_ocp

    if scenario.forces.perturbed:
        raise ValueError(f"{scenario.name}: the heyoka peer models point-mass gravity only")
    if scenario.propagation.layout != "relative":
        scenario = scenario.updated({"propagation": {"layout": "relative"}})
    model = tether_ocp.build_model(scenario)
    p = model.params.values()
    x0 = tether_ocp.initial_state(scenario, model, p)
    values = dict(zip(model.params.names, np.asarray(p, dtype=float).ravel()))
    if values["gm_m3_s2"] != GM_M3_S2:
        raise ValueError(f"model GM {values['gm_m3_s2']!r} differs from {GM_M3_S2!r}")
    fp_type = np.longdouble if long_double else float
    return HeyokaPropagator(_compiled(float(tol), bool(high_accuracy), fp_type), values["m1_kg"],
                            values["m2_kg"], values["length_m"], values["gm_m3_s2"], x0)


def propagate(scenario, t_grid, tol: float, long_double: bool = False) -> dict:
    """Propagate a scenario on ``t_grid`` (s) with heyoka at ``tol`` (in long double if
    ``long_double``).

    Returns the dict of :meth:`HeyokaPropagator.propagate`: ``t``, ``y`` (n, 12),
    ``tension`` (n,), ``wall_s`` (propagation only; ``build_s`` separately).
    """
    return build(scenario, tol, long_double=long_double).propagate(t_grid)



def _timed_build(scenario, tol: float, cache_dir: str | None) -> HeyokaPropagator:
    """A fresh build at ``tol`` (heyoka's memory cache cleared); ``cache_dir``: use that
    on-disk cache directory (an empty one gives a cold build), None: heyoka's default."""
    import heyoka as hy

    state = hy.llvm_state
    default_dir = state.get_diskcache_path()
    state.clear_memcache()
    _COMPILED.pop((float(tol), False, float), None)
    if cache_dir is not None:
        state.set_diskcache_path(cache_dir)
    try:
        return build(scenario, tol)
    finally:
        state.set_diskcache_path(default_dir)


def sweep(scenario_path: str = "scenarios/fig05_beta20_alphadot.toml",
          duration_s: float = 43200.0, output_step_s: float = 10.0,
          tols=(1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14, 1e-15, 1e-16),
          repeats: int = 5, reference_rtol: float = 1e-13) -> dict:
    """Work-precision sweep of heyoka against the DOP853 reference (tests/reference.py).

    Per tol: construction + JIT time cold (empty private on-disk cache, memory cache
    cleared) and warm (heyoka's on-disk cache hit); median ``propagate_grid`` wall time
    over ``repeats`` runs; Taylor order and steps; the tension error as max |dT| /
    max |T_ref| against (a) ``reference_trajectory`` at ``reference_rtol`` (the benchmark
    reference), (b) the same at DOP853's tightest rtol (2.3e-14) and (c) heyoka itself at
    tol 1e-16 in high-accuracy mode, which tell the reference's own error from heyoka's.
    Run from the repository root (``python benchmarks/heyoka_model.py``).
    """
    import sys
    import tempfile
    from pathlib import Path

    import tether_ocp

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from reference import reference_trajectory

    scenario = tether_ocp.load_scenario(scenario_path, {
        "propagation": {"duration_s": duration_s, "output_step_s": output_step_s}})
    t_grid = output_step_s * np.arange(int(np.floor(duration_s / output_step_s)) + 1)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for k, tol in enumerate(tols):
            cold = _timed_build(scenario, tol, str(Path(scratch, f"cold{k}")))
            warm = _timed_build(scenario, tol, str(Path(scratch, f"cold{k}")))
            runs = [warm.propagate(t_grid) for _ in range(repeats)]
            rows.append({"tol": tol, "order": runs[0]["order"], "build_cold_s": cold.build_s,
                         "build_warm_s": warm.build_s,
                         "wall_s": float(np.median([r["wall_s"] for r in runs])),
                         "nsteps": runs[0]["nsteps"], "tension": runs[0]["tension"]})
    prop = build(scenario, 1e-16, high_accuracy=True)
    self_ref = prop.propagate(t_grid)["tension"]
    x0, refs, info = prop.x0, {}, {}
    for rtol in (reference_rtol, 2.3e-14):
        start = time.perf_counter()
        ref = reference_trajectory(prop.m1, prop.m2, prop.length, prop.gm, x0[0:3],
                                   x0[3:6], x0[6:9], x0[9:12], t_grid, rtol=rtol, atol=rtol)
        refs[rtol] = ref["tension"]
        info[f"dop853_{rtol:g}"] = {"wall_s": time.perf_counter() - start, "nfev": ref["nfev"]}
    reference = refs[reference_rtol]
    peak = float(np.max(np.abs(reference)))
    for row in rows:
        tension = row.pop("tension")
        err = np.abs(tension - reference)
        row["err_ref"] = float(err.max() / peak)
        row["err_ref_pointwise"] = float(np.max(err / np.abs(reference)))
        row["err_tight_ref"] = float(np.abs(tension - refs[2.3e-14]).max() / peak)
        row["err_self"] = float(np.abs(tension - self_ref).max() / peak)
    info["reference_vs_self"] = float(np.abs(reference - self_ref).max() / peak)
    info["tight_reference_vs_self"] = float(np.abs(refs[2.3e-14] - self_ref).max() / peak)
    info["tension_min_N"] = float(reference.min())
    info["tension_max_N"] = peak
    info["outputs"] = len(t_grid)
    return {"rows": rows, "info": info}


if __name__ == "__main__":
    import os

    os.environ.setdefault("TETHER_OCP_COMPILE", "0")
    result = sweep()
    print(f"{'tol':>7} {'order':>5} {'cold_s':>7} {'warm_s':>7} {'wall_ms':>8} {'steps':>6} "
          f"{'err_ref':>9} {'err_pt':>9} {'err_tight':>9} {'err_self':>9}")
    for r in result["rows"]:
        print(f"{r['tol']:7.0e} {r['order']:5d} {r['build_cold_s']:7.3f} "
              f"{r['build_warm_s']:7.3f} {1e3 * r['wall_s']:8.3f} {r['nsteps']:6d} "
              f"{r['err_ref']:9.2e} {r['err_ref_pointwise']:9.2e} "
              f"{r['err_tight_ref']:9.2e} {r['err_self']:9.2e}")
    print(result["info"])
