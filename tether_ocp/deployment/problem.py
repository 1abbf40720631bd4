"""The length manoeuvre: what is to be designed, apart from how it is discretised or solved.

Find the length profile L(t) on [0, t_f] (L, L', L'' continuous) that (DESIGN.md
"Deployment physics"; the scenario's [deployment] table)

    starts at L(0) = L0, L'(0) = the initial rate (a deployment's ejection speed), from
        the scenario's orbit and libration,
    ends at L(t_f) = L_f, L'(t_f) = the final rate, L''(t_f) = 0, with abs(alpha), abs(beta), abs(alpha'), abs(beta') at t_f within
        their bounds (rates relative to the local frame),
    keeps the minimum length <= L <= the maximum, abs(L') <= max rate, abs(L'') <= max
        acceleration, abs(L''') <= max jerk, and margin <= tension <= ceiling throughout,

under the scenario's own dynamics (:mod:`tether_ocp.deployment.dynamics`), minimising t_f
("min-time") or the integral of L''^2 over a t_f fixed at the [propagation] duration
("min-effort"). L_f above L0 is a deployment, below it a retrieval, equal to it libration
damping. A manoeuvre that ends at rest ends with the tension its final state gives: at
most m_red L_f ((n + w)^2 + w^2 + 2 n^2), m_red = m1 m2/(m1 + m2) and w the final rate
bound, near the local vertical under point-mass gravity; a retrieval to a few decimetres
cannot keep a margin above that (:func:`~tether_ocp.deployment.solve.statement_conflict`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tether_ocp.deployment.dynamics import DeploymentDynamics
from tether_ocp.scenario import Deployment, Scenario, ScenarioError


@dataclass(frozen=True)
class DeploymentProblem:
    """The statement of a scenario's deployment.

    Attributes
    ----------
    scenario : the scenario (its forces, orbit, libration and [deployment] table).
    settings : its validated [deployment] table (SI units).
    horizon_s : t_f for ``"min-effort"``; for ``"min-time"`` the longest t_f considered
        (the [propagation] duration, by default 3 orbits).
    """

    scenario: Scenario
    settings: Deployment
    horizon_s: float

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "DeploymentProblem":
        """The problem of a scenario with a [deployment] table (else a ScenarioError)."""
        if scenario.deployment is None:
            raise ScenarioError(f"{scenario.source}: no [deployment] table: nothing to design "
                                "(see the README's Deployment section for its keys)")
        return cls(scenario, scenario.deployment, scenario.propagation.duration_s)

    @property
    def min_time(self) -> bool:
        return self.settings.objective == "min-time"

    @cached_property
    def dynamics(self) -> DeploymentDynamics:
        """The scenario's model driven by (L, L', L'')."""
        return DeploymentDynamics(self.scenario)

    @cached_property
    def initial_state(self) -> np.ndarray:
        """x0 (12,), relative layout: the scenario's orbit and libration, |d| = L0, L'(0)."""
        s = self.settings
        return self.dynamics.initial_state(s.initial_length_m, s.initial_rate_m_s)

    @cached_property
    def state_scale(self) -> np.ndarray:
        """(12,) the size of each state, in its unit: |r_cm|, |v_cm|, the longest
        length allowed, and max(rate limit, that length times n) for d', so that x / scale is O(1)."""
        return self.state_scale_of(self.dynamics)

    def state_scale_of(self, dynamics: DeploymentDynamics) -> np.ndarray:
        """The size of each state of a model of this statement (:attr:`state_scale` for the
        design model's; the truth's own line may have more states)."""
        s = self.settings
        swing = max(s.max_rate_m_s, s.max_length_m * dynamics.mean_motion_rad_s)
        return dynamics.state_scale(s.max_length_m, swing)

    def propagate(self, times_s: np.ndarray, acceleration) -> tuple[np.ndarray, np.ndarray]:
        """The dynamics from the initial state, L(0) and L'(0), driven by
        L'' = acceleration(t, x, L, L') (:meth:`DeploymentDynamics.propagate`, the states
        scaled by :attr:`state_scale`, the longest length and the rate limit)."""
        s = self.settings
        scale = np.concatenate([self.state_scale, [s.max_length_m, s.max_rate_m_s]])
        return self.dynamics.propagate(self.initial_state, times_s, acceleration,
                                       s.initial_length_m, s.initial_rate_m_s, scale)

    @cached_property
    def effort_scale_m_s2(self) -> float:
        """The unit of the min-effort objective, m/s^2: the rms L'' of the cubic from
        (L0, L'(0)) to (L_f, L'(t_f)) over the horizon, the least effort with neither
        dynamics nor bounds, so the objective is O(1) at the optimum and IPOPT's tolerance
        acts on it; the acceleration limit when that cubic is still (damping at rest)."""
        s, t_f = self.settings, self.horizon_s
        d, v0, v1 = s.final_length_m - s.initial_length_m, s.initial_rate_m_s, s.final_rate_m_s
        mean_square = 4 / t_f**4 * (3 * d**2 - 3 * d * t_f * (v0 + v1)
                                    + t_f**2 * (v0**2 + v0 * v1 + v1**2))
        return float(np.sqrt(mean_square)) if mean_square > 0 else s.max_accel_m_s2

    @property
    def final_libration_bounds(self) -> np.ndarray:
        """Bounds on abs(alpha), abs(beta) (rad) and abs(alpha'), abs(beta') (rad/s) at t_f."""
        s = self.settings
        return np.array([s.final_alpha_max_rad, s.final_beta_max_rad,
                         s.final_rate_max_rad_s, s.final_rate_max_rad_s])

    @property
    def ejection_time_s(self) -> float | None:
        """L0 / abs(L'(0)), s: the time scale on which the short tether's rotation and
        tension change right after the start (None when it starts at rest)."""
        s = self.settings
        return s.initial_length_m / abs(s.initial_rate_m_s) if s.initial_rate_m_s else None
