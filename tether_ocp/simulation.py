"""From a scenario to a trajectory: model assembly, initial state, propagation, slack.

Slack is detected from the computed tension itself (not from SUNDIALS root
finding, which CasADi 3.8's IDAS misses, casadi issue #4393): a sign change
between two outputs is bracketed and located with Brent's method on restarted
integrations from the earlier output, to ``SLACK_TIME_TOL_S``.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from tether_ocp.correction import StateCorrection
from tether_ocp.environment.earth_orientation import EarthOrientation
from tether_ocp.environment.ephemeris import Ephemeris
from tether_ocp.forces.registry import Body, Surroundings, forces_on
from tether_ocp.integrators.compiled import BuildInfo, all_cached
from tether_ocp.dynamics.base import Scaling
from tether_ocp.integrators.base import IntegratorSettings, UnsupportedModelError
from tether_ocp.integrators.integration import (GridIntegrator, Stepper, auto_method,
                                                check_supported)
from tether_ocp.integrators.registry import AUTO
from tether_ocp.dynamics.length import ConstantLength, LengthProfile
from tether_ocp.dynamics.base import TetherDynamics, declarations
from tether_ocp.dynamics.registry import MODELS
from tether_ocp.model_cache import cached_model, structure_key
from tether_ocp.orbit import elements_to_state
from tether_ocp.scenario import VALID_ON_SLACK, Scenario, ScenarioError
from tether_ocp.environment.timescales import Epoch
from tether_ocp.events import Event, propagate_through_events, scan_count
from tether_ocp.tension import (TensionMinimum, TensionSamples, compiled_tension,
                                tension_extreme, tension_series)
from tether_ocp.trajectory import Trajectory

SLACK_TIME_TOL_S = 1e-5
"""Accuracy (s) to which the time of a tension sign change is located."""


class SlackTetherError(ValueError):
    """The tether is slack (tension <= 0) at the initial state: nothing to propagate."""


class InaccurateRunWarning(UserWarning):
    """The integration kept the tether length too loosely for its numbers to be trusted."""


def build_model(scenario: Scenario, length: LengthProfile | None = None,
                tether_model: str | None = None) -> TetherDynamics:
    """The symbolic model a scenario describes (tether model, forces, length profile).

    Forces that need the Sun (third body, radiation pressure, Harris-Priester drag)
    share one DE405 ephemeris, and those that need the Earth's orientation (the
    geopotential's rotation; the figure axis for the atmosphere's heights and bulge and
    the shadow; the angular velocity the atmosphere co-rotates with) one
    EarthOrientation, both built for the scenario's duration, their data parameters of
    the model (so that one compiled model serves runs of any length up to ~4 days).
    ``length`` replaces the scenario's length (``[tether] profile``, else the constant
    ``length_m``), ``tether_model`` its ``[tether] model`` (a design model is rigid whatever
    the line it is flown on). Without either, the model is derived from the core cached for
    the scenario's structure when there is one (:mod:`tether_ocp.model_cache`).
    """
    forces, sats = scenario.forces, scenario.satellites
    epoch = Epoch(scenario.orbit.epoch, forces.ut1_utc_s)
    span_s = scenario.propagation.duration_s
    orientation = None
    if forces.needs_earth_orientation:
        orientation = EarthOrientation(epoch, forces.polar_motion_x_rad,
                                       forces.polar_motion_y_rad, span_s=span_s,
                                       parametrised=True)
    ephemeris = Ephemeris(epoch, span_s, parametrised=True) if forces.needs_ephemeris else None
    bodies = (Body(1, sats.m1_kg, sats.area1_m2, sats.cd1, sats.cr1),
              Body(2, sats.m2_kg, sats.area2_m2, sats.cd2, sats.cr2))
    forces1, forces2 = forces_on(Surroundings(forces, orientation, ephemeris), bodies)
    profile = length or scenario.tether.profile or ConstantLength(scenario.tether.length_m)
    environment = [part for part in (orientation, ephemeris) if part is not None]

    kind = MODELS[tether_model or scenario.tether.model]
    options = kind.scenario_options(scenario)
    masses = [body.mass_kg for body in bodies]

    def make(core: ca.Function | None) -> TetherDynamics:
        return kind(*masses, forces1, forces2, profile, environment=environment, core=core,
                    **options)

    if length is not None or tether_model is not None:  # not what the scenario's key describes
        return make(None)
    declared, _ = declarations(*masses, forces1, forces2, profile, environment,
                               kind.line_parameters(**options))
    names = list(dict.fromkeys(par.name for par in declared))  # the model's, duplicates once
    return cached_model(structure_key(scenario.raw, names), make)


def initial_state(scenario: Scenario, model: TetherDynamics, p, libration=None):
    """State x0 (12,) in the model's layout from the orbit elements and libration.

    The centre of mass takes the osculating elements (with the model's GM); the
    tether follows DESIGN.md's conventions. The local frame's turn about r_hat
    needs the centre of mass's acceleration, which depends weakly on d: it is
    evaluated at the tether placed with the orbital rate alone, then d is rebuilt.

    Parameters
    ----------
    scenario, model : the scenario and its model.
    p : parameter values, numbers or a CasADi symbol.
    libration : optional (alpha, beta, alpha_dot, beta_dot) in rad and rad/s replacing
        the scenario's; numbers or CasADi symbols.

    Returns
    -------
    numpy array (12,) for numbers; a CasADi expression if anything is symbolic, so
    the initial state can be differentiated (e.g. with respect to the angles).
    """
    orbit, lib = scenario.orbit, scenario.libration
    if libration is None:
        libration = (lib.alpha_rad, lib.beta_rad, lib.alpha_dot_rad_s, lib.beta_dot_rad_s)
    gm = p[model.params.names.index("gm_m3_s2")]
    r_cm, v_cm = elements_to_state(
        orbit.semi_major_axis_m, orbit.eccentricity, orbit.inclination_rad, orbit.raan_rad,
        orbit.arg_perigee_rad, orbit.true_anomaly_rad, gm,
    )
    first = model.initial_state(r_cm, v_cm, ca.DM.zeros(3), libration, p)
    x0 = model.initial_state(r_cm, v_cm, model.cm_acceleration(0.0, first, p), libration, p)
    return np.asarray(x0, dtype=float).ravel() if isinstance(x0, ca.DM) else x0


def integrator_settings(scenario: Scenario, model: TetherDynamics) -> IntegratorSettings:
    """The integrator and tolerance the scenario runs with on its model: ``"auto"``
    resolved by :func:`~tether_ocp.integrators.integration.auto_method`."""
    prop = scenario.propagation
    method = auto_method(model) if prop.integrator == AUTO else prop.integrator
    return IntegratorSettings(method, prop.rtol, prop.cvodes_method)


def prepare(scenario: Scenario) -> tuple[TetherDynamics, np.ndarray, np.ndarray]:
    """The scenario's model, its nominal parameter vector p and the initial state x0 (12,)."""
    model = build_model(scenario)
    p = model.params.values()
    return model, p, initial_state(scenario, model, p)


def require_taut(scenario: Scenario, model: TetherDynamics, x0: np.ndarray, p: np.ndarray) -> float:
    """The initial tension (N); SlackTetherError if the tether is slack there (<= 0) and its
    model stops being physics at slack (the rigid line; an elastic line may start slack)."""
    tension0 = float(model.tension(0.0, x0, p))
    if model.slack_is_terminal and not tension0 > 0:
        raise SlackTetherError(
            f"{scenario.source}: the tether is slack at the initial state (tension "
            f"{tension0:.4g} N <= 0): the libration angles/rates in [libration] give no "
            "pull; reduce them or start closer to the local vertical"
        )
    return tension0


@dataclass(frozen=True)
class Propagated:
    """One run of a :class:`Propagator`: what a trajectory is made of.

    times, states, tension_N : output times (n,), s (with ``stopped_at_slack``, the last is the
        slack instant), states (n, n_x) and tension (n,), N.
    slack_t_s : first time the tension reaches zero, s, or None.
    corrections : the state correction's record per output, or None.
    steps, wall_s : integrator steps and integration wall time, s.
    advance : the step between outputs (for the extremes of the continuous tension).
    events : the slack and retaut events of a line that carries on through slack
        (:mod:`tether_ocp.events`), in time order; empty for the rigid line.
    samples : the tension sampled between the outputs, for the extremes of a line with
        events; None: the outputs are the samples.
    """

    times: np.ndarray
    states: np.ndarray
    tension_N: np.ndarray
    slack_t_s: float | None
    stopped_at_slack: bool
    corrections: dict[str, np.ndarray] | None
    steps: int
    wall_s: float
    advance: Stepper
    events: list[Event] = field(default_factory=list)
    samples: TensionSamples | None = None

    def tension_samples(self) -> TensionSamples:
        """The samples the tension's extremes are refined from: those between the outputs of
        a line with events, else the outputs."""
        if self.samples is not None:
            return self.samples
        return TensionSamples.at_outputs(self.times, self.states, self.tension_N)

    def tension_extreme(self, model: TetherDynamics, p: np.ndarray,
                        largest: bool = False) -> TensionMinimum:
        """The minimum (``largest``: the maximum) of the run's continuous tension
        (:func:`tether_ocp.tension.tension_extreme`)."""
        return tension_extreme(model, p, self.tension_samples(), self.advance, largest)


class Propagator:
    """A scenario's model and integrators, built once, to propagate any initial state of it.

    :func:`simulate` is one run; a Monte Carlo worker keeps one for all its samples. The
    compiled integrators take each run's state scales as parameters, so another initial
    state or parameter vector rebuilds nothing (the state correction keeps the scales of the
    scenario's own initial state). The integrators are built on the first run.

    Parameters
    ----------
    scenario : the validated scenario.
    progress : optional callback receiving one-line progress messages.

    Attributes
    ----------
    model, p, x0 : the model, its nominal parameters and the scenario's initial state.
    builds : how each integrator came to be; build_s : the time building took, s.
    """

    def __init__(self, scenario: Scenario, progress: Callable[[str], None] | None = None):
        start = time.perf_counter()
        prop = scenario.propagation
        self.scenario, self._say = scenario, progress or (lambda message: None)
        self.model, self.p, self.x0 = prepare(scenario)
        self.settings = integrator_settings(scenario, self.model)
        self.grid = output_grid(prop.duration_s, prop.output_step_s)
        try:
            check_supported(self.model, self.settings)
        except UnsupportedModelError as err:
            raise ScenarioError(f"{scenario.source}: [propagation] integrator = "
                                f"{prop.integrator!r}: {err}") from None
        self.builds: list[BuildInfo] = []
        self._stepper: Stepper | None = None
        self._grid_integrator: GridIntegrator | None = None
        self._correction: StateCorrection | None = None
        self._steppers: dict[int, Stepper] = {}  # with n outputs, between corrections
        self.build_s = time.perf_counter() - start

    def build(self) -> None:
        """Build (compile or load) the integrators now; the first run does it otherwise."""
        if self._stepper is not None:
            return
        start = time.perf_counter()
        model, settings, prop = self.model, self.settings, self.scenario.propagation
        own = Scaling.at_initial_state(model, self.x0, self.p)
        if not model.slack_is_terminal:  # integrated between its events: the samples
            count = scan_count(model.regime_period_s(self.p), prop.output_step_s)
            self._scan = Stepper(model, settings, own, outputs=count)
            self.builds.append(self._scan.build_info)
        elif prop.state_correction == "off":
            self._grid_integrator = GridIntegrator(model, settings, self.grid, own)
            self.builds.append(self._grid_integrator.build_info)
        else:
            self._correction = StateCorrection(model, prop.state_correction, own)
            self.builds.append(self._correction.build_info)
            every = self._correction_every()
            intervals = len(self.grid) - 1  # the stretches _propagate_with_correction takes
            for n in {min(every, intervals), intervals % every} - {0}:
                self._steppers[n] = Stepper(model, settings, own, outputs=n)
                self.builds.append(self._steppers[n].build_info)
        self._stepper = Stepper(model, settings, own)  # between outputs: slack, minimum tension
        self.builds += [self._stepper.build_info, compiled_tension(model)[1]]
        self.build_s += time.perf_counter() - start

    def _correction_every(self) -> int:
        prop = self.scenario.propagation
        return int(round(prop.correction_interval_s / prop.output_step_s))

    def run(self, x0: np.ndarray, p: np.ndarray | None = None, *,
            on_slack: str = "stop") -> Propagated:
        """Propagate x0 (12,) with parameters p (default: the scenario's) over the grid.

        ``on_slack`` as in :func:`simulate`. The tension may be <= 0 at x0: the rigid model
        is integrated from there (callers decide whether that is an error).
        """
        p = self.p if p is None else np.asarray(p, dtype=float)
        self.build()
        scaling = Scaling.at_initial_state(self.model, x0, p)
        model, grid, stepper = self.model, self.grid, self._stepper.with_scaling(scaling)
        start = time.perf_counter()
        if not model.slack_is_terminal:
            through = propagate_through_events(
                model, compiled_tension(model)[0], self._scan.with_scaling(scaling),
                stepper, grid, x0, p)
            slack = next((e.t_s for e in through.events if e.kind == "slack"), None)
            return Propagated(grid, through.states, tension_series(model, grid, through.states, p),
                              slack, False, None, through.steps, time.perf_counter() - start,
                              stepper, through.events, through.samples)
        if self._grid_integrator is not None:
            integrator = self._grid_integrator.with_scaling(scaling)
            states, corrections = integrator(x0, p), None
            steps = int(integrator.stats["nsteps"])
        else:
            steppers = {n: s.with_scaling(scaling) for n, s in self._steppers.items()}
            states, corrections, steps = _propagate_with_correction(
                model, steppers, self._correction, x0, p, grid, self._correction_every())
        wall_s = time.perf_counter() - start
        tension = tension_series(model, grid, states, p)
        times, slack = grid, first_slack(model, stepper, grid, states, p, tension)
        slack_t = None if slack is None else slack[0]
        stopped = slack is not None and on_slack == "stop"
        if stopped:
            slack_x, crossing = slack[1], slack[2]
            times = np.append(grid[: crossing + 1], slack_t)
            states = np.vstack([states[: crossing + 1], slack_x])
            tension = np.append(tension[: crossing + 1], float(model.tension(slack_t, slack_x, p)))
            if corrections is not None:
                corrections = {key: value[: crossing + 1] for key, value in corrections.items()}
        return Propagated(times, states, tension, slack_t, stopped, corrections, steps, wall_s,
                          stepper)


def simulate(
    scenario: Scenario,
    *,
    on_slack: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> Trajectory:
    """Propagate a scenario and return its trajectory on the uniform output grid.

    Parameters
    ----------
    scenario : the validated scenario (see :func:`tether_ocp.load_scenario`).
    on_slack : ``"stop"`` or ``"continue"``; default: the scenario's setting.
        With ``"stop"`` the trajectory ends at the first slack instant (its last
        row, T = 0); with ``"continue"`` the rigid model carries on (T < 0 is then
        a compressive force no real tether gives) and the slack time is reported.
    progress : optional callback receiving one-line progress messages.

    Raises
    ------
    SlackTetherError : the initial state already has tension <= 0.
    tether_ocp.integrators.integration.IntegrationError : SUNDIALS failed.

    Warns
    -----
    InaccurateRunWarning : the length drifted by more than
        :data:`tether_ocp.dynamics.rigid.LENGTH_DRIFT_LIMIT` of L (also in the summary's
        ``accuracy_warning``).
    """
    say = progress or (lambda message: None)
    prop = scenario.propagation
    on_slack = on_slack or prop.on_slack
    if on_slack not in VALID_ON_SLACK:
        raise ValueError(f"on_slack = {on_slack!r}: must be one of {', '.join(VALID_ON_SLACK)}")

    propagator = Propagator(scenario, progress=say)
    model, p, x0 = propagator.model, propagator.p, propagator.x0
    require_taut(scenario, model, x0, p)
    propagator.build()
    method = propagator.settings.method
    chosen = f"{method} ({AUTO})" if prop.integrator == AUTO else method
    say(f"{scenario.name}: {chosen} rtol {prop.rtol:g}, state correction "
        f"{prop.state_correction}, {len(propagator.grid)} outputs over "
        f"{propagator.grid[-1]:.0f} s")
    run = propagator.run(x0, p, on_slack=on_slack)
    if run.slack_t_s is not None:
        say(f"tether goes slack at t = {run.slack_t_s:.3f} s")
    trajectory = Trajectory.from_states(
        model, p, run.times, run.states, scenario=scenario, advance=run.advance,
        slack_t_s=run.slack_t_s, stopped_at_slack=run.stopped_at_slack,
        steps=run.steps, wall_s=run.wall_s, build_s=propagator.build_s,
        corrections=run.corrections, cache_hit=all_cached(propagator.builds),
        tension_N=run.tension_N, integrator=method, events=run.events, samples=run.samples,
    )
    warning = trajectory.accuracy_warning()
    if warning is not None:
        warnings.warn(f"{scenario.source}: {warning}", InaccurateRunWarning, stacklevel=2)
    return trajectory


def compare_correction(scenario: Scenario, metric: str | None = None,
                       progress: Callable[[str], None] | None = None) -> dict[str, Trajectory]:
    """The scenario run without and with state correction (the paper's Fig. 10):
    ``{"without": ..., "with": ...}``, both carried on past a slack tether. ``metric``:
    the correction's; default the scenario's, or ``"paper"`` if it has none."""
    if metric is None:
        chosen = scenario.propagation.state_correction
        metric = chosen if chosen != "off" else "paper"
    settings = {"without": "off", "with": metric}
    return {label: simulate(scenario.updated({"propagation": {"state_correction": setting}}),
                            on_slack="continue", progress=progress)
            for label, setting in settings.items()}


def _propagate_with_correction(model, steppers, correction, x0, p, grid, every):
    """States on the grid, corrected after every ``every`` output steps, and a record.

    Each stretch between corrections is one integration (a multistep method must
    restart after the state is changed) by ``steppers[n]``, a step with n outputs. The
    record holds, per output (zeros where no correction was made): Newton iterations, the
    constraint errors just before the correction (|d| - L in m, d.d'/L - L' in m/s), the
    change of the centre of mass's position (m) and, for a conservative model, of the
    energy (J).
    """
    record = {name: np.zeros(len(grid)) for name in
              ("newton_iterations", "length_error_before_m", "rate_error_before_m_s",
               "cm_shift_m", "energy_change_J")}
    rows, steps, k = [np.asarray(x0, dtype=float)], 0, 0
    while k < len(grid) - 1:
        n = min(every, len(grid) - 1 - k)
        stretch = steppers[n].outputs(rows[-1], p, grid[k], grid[k + n] - grid[k])
        steps += int(steppers[n].stats["nsteps"])
        k += n
        length_error, rate_error = model.invariant_errors(grid[k], stretch[-1], p)
        corrected, info = correction(stretch[-1], grid[k], p)
        cm_shift = np.linalg.norm(np.asarray(model.to_relative(grid[k], info.dx, p)).ravel()[0:3])
        energy_change = (0.0 if model.energy_change is None
                         else float(model.energy_change(grid[k], stretch[-1], info.dx, p)))
        for name, value in zip(record, (info.iterations, float(length_error),
                                        float(rate_error), cm_shift, energy_change)):
            record[name][k] = value
        rows.extend(stretch[:-1])
        rows.append(corrected)
    return np.vstack(rows), record, steps


def output_grid(duration_s: float, step_s: float) -> np.ndarray:
    """Uniform grid k * step_s from 0 up to the last multiple not after duration_s (s)."""
    count = int(np.floor(duration_s / step_s * (1 + 1e-12)))
    return step_s * np.arange(count + 1)


def first_slack(model: TetherDynamics, stepper: Stepper, grid: np.ndarray, states: np.ndarray,
                p: np.ndarray, tension: np.ndarray) -> tuple[float, np.ndarray, int] | None:
    """(t, state, k): the first instant the tension goes from > 0 to <= 0, located between
    outputs k and k + 1 on restarted integrations (see the module docstring), or None."""
    crossing = _first_sign_change(tension)
    if crossing is None:
        return None
    slack_t, slack_x = _locate_zero(model, stepper, grid, states, p, crossing)
    return slack_t, slack_x, crossing


def _first_sign_change(tension: np.ndarray) -> int | None:
    """Index k of the first interval [k, k+1] where the tension goes from > 0 to <= 0."""
    drops = np.flatnonzero((tension[:-1] > 0) & (tension[1:] <= 0))
    return int(drops[0]) if drops.size else None


def _locate_zero(model, stepper, grid, states, p, k) -> tuple[float, np.ndarray]:
    """Time (s) and state of the tension zero in [grid[k], grid[k+1]].

    With state correction on, the located state is the uncorrected one: the
    correction acts on the output grid only.
    """
    t_k, x_k = grid[k], states[k]

    def tension_after(h: float) -> float:
        return float(model.tension(t_k + h, stepper(x_k, p, t_k, h), p))

    from scipy.optimize import brentq  # 0.2-0.45 s to import: only when a tether goes slack

    span = grid[k + 1] - t_k
    if tension_after(span) > 0:  # restarted run disagrees at round-off: take the grid value
        h = span
    else:
        h = brentq(tension_after, 0.0, span, xtol=SLACK_TIME_TOL_S, rtol=4 * np.finfo(float).eps)
    return t_k + h, stepper(x_k, p, t_k, h)
