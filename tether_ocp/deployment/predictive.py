"""Receding-horizon (nonlinear model predictive) tracking of an optimal length manoeuvre.

At every control instant k the spool's corrections over the next H steps (``horizon_s``
over the control step) are re-optimised from the measured state by IPOPT, and the first
is applied. The problem is the deployment NLP restricted to the horizon, in multiple
shooting on the design model's one-step map (:class:`~.tracking.SpoolStep`):

* variables: the corrections u_j (held over step j) and the scaled states z_j, j = 1..H;
* dynamics: z_{j+1} = F(z_j, u_j, t_j, h_j), z_0 the measured state;
* the spool limits: the jerk L'''_ref + u within its limit on every step (the reference's
  mean jerk over the step, as the TVLQR saturation takes it), L' and L'' within theirs at
  every node;
* the tension at every node at or above the margin: the design model's tension plus the
  offset between the measured tension and the design model's at z_0 (so that the margin
  holds for the tension the load cell sees, not the model's);
* the objective: the TVLQR law's own cost (:mod:`.tracking`) over the horizon, the tracked
  quantities' deviations from the reference, nonlinear, and r (u/j_max)^2, closed by the
  law's Riccati cost-to-go P_{k+H} at the horizon's end. Where no constraint binds and
  the deviations are small, the first correction is the TVLQR law's (Bellman's principle
  on the same discrete model): a test checks that.

Near t_f the horizon is cut at the last instant (steps of zero length with no correction,
which leave the state where it is, and the terminal cost the final one). Each solve
starts from the last one shifted by a step. The time each solve takes is recorded: the
loop could run in real time if it stays below the control step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.deployment.tracking import TrackingLaw, tracked_units, weight_diagonal
from tether_ocp.scenario import TrackingWeights

SPOOL_BACKOFF = 1e-6
"""The rate and acceleration limits are imposed this much (relative) inside, so that
IPOPT's relaxation of its bounds leaves the solution within them."""

IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "tol": 1e-8, "max_iter": 200,
                 "warm_start_init_point": "yes", "mu_init": 1e-4}
"""IPOPT on a warm start: a small barrier parameter, since the shifted solution is near."""


@dataclass
class SolveRecord:
    """What the re-solves cost: wall time per solve (s), and how many fell back."""

    times_s: list[float] = field(default_factory=list)
    fallbacks: int = 0

    def summary(self) -> dict[str, float | int]:
        times = np.array(self.times_s) if self.times_s else np.array([math.nan])
        return {"solves": len(self.times_s), "solve_mean_s": float(times.mean()),
                "solve_max_s": float(times.max()), "fallbacks": self.fallbacks}


class PredictiveLaw:
    """The receding-horizon law of the module docstring around a TVLQR law.

    Parameters
    ----------
    law : the TVLQR law: its instants, reference, design map and cost-to-go.
    problem : the design statement: its limits and margin.
    weights : the tracking cost (the law's own).
    horizon_s : the horizon, s (at least one control step).
    control_step_s : the control step, s.

    Attributes
    ----------
    steps : H, the steps of the horizon.
    record : the solves' times and fallbacks, over every flight flown with it.
    """

    def __init__(self, law: TrackingLaw, problem: DeploymentProblem, weights: TrackingWeights,
                 horizon_s: float, control_step_s: float):
        if law.cost_to_go is None:
            raise ValueError("the predictive law needs the TVLQR law's cost-to-go")
        if not horizon_s >= control_step_s:
            raise ValueError(f"horizon_s = {horizon_s}: must be at least the control step "
                             f"({control_step_s} s)")
        self.law, self.problem = law, problem
        self.steps = H = int(round(horizon_s / control_step_s))
        s = problem.settings
        self._jerk = s.max_jerk_m_s3
        step = law.step
        step_map = step.map.expand()  # the design model's few substeps, inline
        weight = ca.DM(weight_diagonal(weights) / tracked_units(problem)**2)
        z0, times, lengths = ca.SX.sym("z0", 15), ca.SX.sym("t", H), ca.SX.sym("h", H)
        reference_tracked, active = ca.SX.sym("y_ref", 7, H), ca.SX.sym("active", H)
        z_end, terminal = ca.SX.sym("z_ref_end", 15), ca.SX.sym("P_end", 15, 15)
        offset = ca.SX.sym("tension_offset")
        u, z = ca.SX.sym("u", H), ca.SX.sym("z", 15, H)
        cost, defects, tension = 0, [], []
        previous = z0
        for j in range(H):
            if j > 0:  # the stage at j = 0 is the measured state's: a constant
                deviation = step.outputs(times[j], previous)[0] - reference_tracked[:, j]
                cost += active[j] * ca.sum1(weight * deviation**2)
            cost += weights.r * u[j]**2
            defects.append(z[:, j] - step_map(previous, u[j] * self._jerk, times[j], lengths[j]))
            tension.append(step.outputs(times[j] + lengths[j], z[:, j])[1] + offset)
            previous = z[:, j]
        deviation = z[:, H - 1] - z_end
        cost += ca.bilin(terminal, deviation, deviation)
        parameters = ca.vertcat(z0, times, lengths, ca.vec(reference_tracked), active, z_end,
                                ca.vec(terminal), offset)
        self._solver = ca.nlpsol("predictive", "ipopt",
                                 {"x": ca.vertcat(u, ca.vec(z)), "p": parameters, "f": cost,
                                  "g": ca.vertcat(*defects, *tension)},
                                 {"ipopt": IPOPT_OPTIONS, "print_time": False})
        self._margin = s.tension_margin_N
        self.record = SolveRecord()
        self._previous: dict | None = None

    def correction(self, k: int, seen: np.ndarray, tension_seen_N: float,
                   jerk_limit_m_s3: float) -> float:
        """The jerk correction (m/s^3) to hold over step k, from the measured scaled state
        and tension: the first of the horizon's optimum; the TVLQR law's if IPOPT fails.
        A flight starts at k = 0, from no previous solution."""
        law, H = self.law, self.steps
        if k == 0:
            self._previous = None
        last = law.times_s.size - 1
        nodes = np.minimum(np.arange(k, k + H + 1), last)
        times = law.times_s[nodes]
        lengths = np.diff(times)
        active = nodes[:-1] < last  # a node at t_f is weighed by the terminal cost
        reference_jerk = np.append(law.reference_jerk, 0.0)[nodes[:-1]]
        offset = tension_seen_N - law.step.tracked(times[0], seen)[1]
        parameters = np.concatenate([seen, times[:-1], lengths,
                                     law.reference_tracked[nodes[:-1]].ravel(),
                                     active.astype(float), law.reference[nodes[-1]],
                                     law.cost_to_go[nodes[-1]].ravel(order="F"), [offset]])
        moving = lengths > 0
        lbu = np.where(moving, -1.0 - reference_jerk / self._jerk, 0.0)
        ubu = np.where(moving, 1.0 - reference_jerk / self._jerk, 0.0)
        low_z = np.full((H, 15), -np.inf)
        high_z = np.full((H, 15), np.inf)
        low_z[:, 13:15], high_z[:, 13:15] = -1 + SPOOL_BACKOFF, 1 - SPOOL_BACKOFF
        start = self._start(seen, H)
        began = time.perf_counter()
        solution = self._solver(x0=start["x"], lam_x0=start["lam_x"], lam_g0=start["lam_g"],
                                p=parameters,
                                lbx=np.concatenate([lbu, low_z.ravel()]),
                                ubx=np.concatenate([ubu, high_z.ravel()]),
                                lbg=np.concatenate([np.zeros(15 * H), np.full(H, self._margin)]),
                                ubg=np.concatenate([np.zeros(15 * H), np.full(H, np.inf)]))
        self.record.times_s.append(time.perf_counter() - began)
        if not self._solver.stats()["success"]:
            self.record.fallbacks += 1
            self._previous = None
            return law.correction(k, seen, tension_seen_N, jerk_limit_m_s3)
        self._previous = {key: np.asarray(solution[key]).ravel()
                          for key in ("x", "lam_x", "lam_g")}
        return float(solution["x"][0]) * self._jerk

    def _start(self, seen: np.ndarray, H: int) -> dict[str, np.ndarray]:
        """The last solution shifted by one step (its last step repeated); without one,
        no correction and the measured state held."""
        if self._previous is None:
            return {"x": np.concatenate([np.zeros(H), np.tile(seen, H)]),
                    "lam_x": np.zeros(16 * H), "lam_g": np.zeros(16 * H)}
        x, lam_x, lam_g = (self._previous[key] for key in ("x", "lam_x", "lam_g"))

        def shifted(values, width):
            blocks = values.reshape(-1, width)
            return np.vstack([blocks[1:], blocks[-1:]]).ravel()

        u, z = x[:H], x[H:]
        lu, lz = lam_x[:H], lam_x[H:]
        defects, tension = lam_g[:15 * H], lam_g[15 * H:]
        return {"x": np.concatenate([shifted(u, 1), shifted(z, 15)]),
                "lam_x": np.concatenate([shifted(lu, 1), shifted(lz, 15)]),
                "lam_g": np.concatenate([shifted(defects, 15), shifted(tension, 1)])}
