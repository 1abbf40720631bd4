"""The paper's state correction (AIAA 2004-5311 eqs 20-32) as a symbolic Newton solve.

Given a state s, find the smallest change ds, measured by 1/2 ds' W ds, with
f(s + ds) = 0, f = [d.d - L(t)^2, d.d' - L(t) L'(t)]. Metrics (on the per-satellite
state r1, v1, r2, v2):

``paper``  W = diag(I/|r1|^2, I/|v1|^2, I/|r2|^2, I/|v2|^2) (eq 23, least percent
           change), evaluated at the uncorrected state;
``mass``   W = diag(m1 I, m1 I, m2 I, m2 I): the kinetic-energy metric. Its
           correction moves only d and d', never the centre of mass or the momentum.

The unknowns are eta = sqrt(W) ds_sat (so the cost is 1/2 |eta|^2) and the two
multipliers; the KKT system [eta + J' lambda; f] = 0, with f scaled to relative
units, is solved by a fixed number of Newton steps unrolled in CasADi SX from
eta = lambda = 0. The unrolled solve is an ordinary expression: it evaluates on
numbers or symbols, and its derivatives are the implicit-function derivatives
once Newton has converged. Convergence is tested on the iterates it returns.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tether_ocp.integrators.compiled import cached
from tether_ocp.dynamics.base import Scaling
from tether_ocp.dynamics.rigid import RigidTether

CORRECTION_METRICS = ("paper", "mass")
NEWTON_STEPS = 5
"""Newton steps unrolled in the symbolic solve (2 suffice from a propagated state)."""
NEWTON_TOL = 1e-14
"""Converged when |f| in relative units (f1/L^2, f2/(L v)) is below this and the last
Newton step moved no state by more than this fraction of its scale. Multiplied by
the round-off amplification of the layout, max(1, |r|/L): in the ``satellites``
layout d = r2 - r1 carries only about 1e-10 relative digits."""


class CorrectionError(RuntimeError):
    """The correction's Newton iteration did not converge."""


@dataclass(frozen=True)
class CorrectionInfo:
    """What one correction did.

    iterations : Newton steps until converged.
    constraint_residual : max |f| in relative units after the correction.
    dx : the change of the state, in the model's layout and SI units.
    """

    iterations: int
    constraint_residual: float
    dx: np.ndarray


class StateCorrection:
    """The least-change projection onto the length and length-rate constraints.

    Parameters
    ----------
    model : the tether model (any layout).
    metric : ``"paper"`` or ``"mass"``.
    scaling : gives the tether's length and rate scales for the relative residuals.
    """

    def __init__(self, model: RigidTether, metric: str, scaling: Scaling):
        if metric not in CORRECTION_METRICS:
            raise ValueError(f"unknown correction metric {metric!r}; valid: "
                             + ", ".join(CORRECTION_METRICS))
        self.metric = metric
        self.amplification = max(1.0, float(np.max(scaling.states[6:9])) / scaling.tether_m)
        # the scales are parameters: one compiled correction serves every initial state
        self._scales = np.concatenate((scaling.states, [scaling.tether_m,
                                                        scaling.tether_rate_m_s]))
        x, t, p = ca.SX.sym("x", 12), ca.SX.sym("t"), model.params.symbol
        scales = ca.SX.sym("scales", 14)
        states_scale, tether_m, tether_rate_m_s = scales[:12], scales[12], scales[13]
        satellites = model.to_satellites(t, x, p)
        to_satellites = ca.jacobian(satellites, x)  # constant: the layouts are linear maps
        sqrt_w = self._sqrt_weights(metric, satellites, model.params.symbols)
        eta, lam = ca.SX.sym("eta", 12), ca.SX.sym("lambda", 2)
        dx = ca.solve(to_satellites, eta / sqrt_w)
        x_new = x + dx
        f = ca.substitute(
            ca.vertcat(2 * model.constraint_position / tether_m**2,
                       model.constraint_velocity / (tether_m * tether_rate_m_s)),
            ca.vertcat(model.t, model.x), ca.vertcat(t, x_new),
        )
        jac = ca.jacobian(f, eta)
        row_norms = ca.substitute(ca.sqrt(ca.sum2(jac**2)), eta, ca.DM.zeros(12))
        kkt = ca.vertcat(eta + jac.T @ (lam / row_norms), f / row_norms)
        w = ca.vertcat(eta, lam)
        newton_step = ca.Function("newton_step", [w, x, t, p, scales],
                                  [w - ca.solve(ca.jacobian(kkt, w), kkt)])
        residual = ca.Function("residual", [eta, x, t, p, scales], [ca.norm_inf(f)])
        dx_of = ca.Function("dx", [eta, x, p], [dx])
        w_k = ca.DM.zeros(14)
        residuals, steps = [], []
        for _ in range(NEWTON_STEPS):
            w_next = newton_step(w_k, x, t, p, scales)
            residuals.append(residual(w_next[:12], x, t, p, scales))
            moved = dx_of(w_next[:12], x, p) - dx_of(w_k[:12], x, p)
            steps.append(ca.norm_inf(moved / states_scale))
            w_k = w_next
        dx_final = dx_of(w_k[:12], x, p)
        outputs = [x + dx_final, dx_final, ca.horzcat(*residuals), ca.horzcat(*steps)]
        inputs = [x, t, p, scales]
        names = (["x", "t", "p", "scales"], ["x_corrected", "dx", "residuals", "steps"])
        key = (model.identity(ca.Function("state_correction", inputs, outputs, *names))
               + f"\nmetric {metric}")
        self.function, self.build_info = cached(
            "state_correction", key,
            lambda jit: ca.Function("state_correction", inputs, outputs, *names, jit))

    @staticmethod
    def _sqrt_weights(metric: str, satellites: ca.SX, p) -> ca.SX:
        if metric == "mass":
            return ca.vertcat(*[ca.sqrt(p["m1_kg"])] * 6, *[ca.sqrt(p["m2_kg"])] * 6)
        return ca.vertcat(*[ca.repmat(1 / ca.norm_2(satellites[i:i + 3]), 3, 1)
                            for i in (0, 3, 6, 9)])

    def __call__(self, x: np.ndarray, t: float, p: np.ndarray) -> tuple[np.ndarray, CorrectionInfo]:
        """Corrected state (12,) and what the correction did; raises CorrectionError."""
        x_new, dx, residuals, steps = (np.asarray(v).ravel()
                                       for v in self.function(x, t, p, self._scales))
        tol = NEWTON_TOL * self.amplification
        converged = np.flatnonzero((residuals <= tol) & (steps <= tol))
        if not converged.size or not np.all(np.isfinite(x_new)):
            raise CorrectionError(
                f"state correction ({self.metric}) did not converge at t = {t:.3f} s: after "
                f"{NEWTON_STEPS} Newton steps |f| = {residuals[-1]:.2e} (tolerance "
                f"{tol:.1e}), last step {steps[-1]:.2e}; state = "
                + np.array2string(np.asarray(x, dtype=float).ravel(), precision=17, separator=", ")
            )
        return x_new, CorrectionInfo(int(converged[0]) + 1, float(residuals[-1]), dx)

    def symbolic(self, x: ca.MX, t, p: ca.MX) -> ca.MX:
        """The corrected state as an expression of symbolic x and p (differentiable)."""
        return self.function(x, t, p, self._scales)[0]


def propagate_corrected(
    step: Callable, correct: Callable, x0, p, grid: Sequence[float],
) -> list:
    """States on the grid, each step followed by the correction.

    ``step(x, p, t0, h)`` advances a state, ``correct(x, t, p)`` projects it; both may
    act on numbers or on CasADi symbols, so the chain can be differentiated.
    """
    states = [x0]
    for t_prev, t_next in zip(grid[:-1], grid[1:]):
        states.append(correct(step(states[-1], p, t_prev, t_next - t_prev), t_next, p))
    return states
