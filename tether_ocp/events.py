"""Regime events of a tether that carries on through slack: where the line goes slack and where
it snaps taut again.

The line's regime function g (T = max(0, g); :attr:`TetherDynamics.regime_expr`) is
sampled between the outputs at :data:`SAMPLES_PER_PERIOD` points per period of the line's
own longitudinal mode (or at the outputs, if they are closer), on one restarted
integration per output interval. Each regime is integrated with its own smooth equations
(the regime is a state of the model's), so that g continues smoothly past its zero. Where
g changes sign between two samples, the crossing is located to :data:`EVENT_TIME_TOL_S` by
Brent's method on integrations restarted from the sample before it (the package's own root
finding: CasADi 3.8's IDAS misses roots, casadi issue #4393), and the integration restarts
from the event, just on the new regime's side of it, in the new regime. A slack or taut phase shorter than the samples' spacing, a quarter of the line's
half period, can pass unseen; a snap's taut phase lasts half a period.

The samples are kept (their tension, and the states they were integrated from) for the
extremes of the continuous tension (:func:`tether_ocp.tension.tension_extreme`): a snap's
peak lies between outputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tether_ocp.tension import TensionSamples, tension_extreme

if TYPE_CHECKING:
    from tether_ocp.dynamics.base import TetherDynamics

EVENT_TIME_TOL_S = 1e-9
"""How closely (s) the time of a slack or retaut event is located."""

SAMPLES_PER_PERIOD = 8
"""Samples of the regime function per period of the line's longitudinal mode."""


@dataclass(frozen=True)
class Event:
    """A change of regime: ``kind`` ``"slack"`` (g fell through 0) or ``"retaut"`` (rose),
    at ``t_s`` (s), the state there ``state``."""

    t_s: float
    kind: str
    state: np.ndarray


@dataclass
class EventRun:
    """A propagation through the line's regimes.

    states : (len(grid), n) the states at the outputs.
    events : the slack and retaut events, in time order.
    samples : the tension at every sample and event, with the states they were reached from.
    steps : integrator steps in all.
    """

    states: np.ndarray
    events: list[Event]
    samples: TensionSamples
    steps: int


def scan_count(period_s: float, output_step_s: float) -> int:
    """Samples per output interval: :data:`SAMPLES_PER_PERIOD` per longitudinal period
    (``period_s``, s), at least one."""
    return max(1, math.ceil(SAMPLES_PER_PERIOD * output_step_s / period_s))


def propagate_through_events(model: "TetherDynamics", tension: Callable, scan, step,
                             grid: np.ndarray, x0: np.ndarray, p: np.ndarray) -> EventRun:
    """Integrate x0 over the output ``grid``, locating every slack and retaut event on the way.

    Parameters
    ----------
    model : the tether model: its ``regime`` g and ``in_regime`` (the state switched at an
        event; x0 starts in the regime the sign of g gives).
    tension : (t (1, m), states (n, m), p) -> (1, m): T of states (compiled).
    scan : a Stepper with K outputs (the samples of an interval: :func:`scan_count`).
    step : a Stepper with one output (the root finding, the restarts).
    grid : the output times (s); x0 (n,) at grid[0]; p the parameters.
    """
    from scipy.optimize import brentq  # 0.2-0.45 s to import: only for a line with events

    regime = model.regime
    t = float(grid[0])
    taut = float(regime(t, x0, p)) > 0
    x = model.in_regime(x0, taut)
    states, events, steps = [x], [], 0
    times, values, origin = [t], [float(tension(t, x, p))], [0]
    origin_times, origin_states = [t], [x]

    for t_next in grid[1:]:
        while True:
            h = float(t_next) - t
            sub_t = t + h * scan.times
            sub_x = scan.outputs(x, p, t, h)
            steps += int(scan.stats.get("nsteps", 0))
            g = np.asarray(regime(sub_t[None, :], sub_x.T, p)).ravel()
            crossed = np.flatnonzero((g > 0) != taut)
            if crossed.size == 0:
                _keep(times, values, origin, sub_t, tension(sub_t[None, :], sub_x.T, p),
                      len(origin_times) - 1)
                t, x = float(t_next), sub_x[-1]
                break
            j = int(crossed[0])
            before_t, before_x = (t, x) if j == 0 else (float(sub_t[j - 1]), sub_x[j - 1])
            _keep(times, values, origin, sub_t[:j],
                  tension(sub_t[None, :j], sub_x[:j].T, p) if j else np.zeros((1, 0)),
                  len(origin_times) - 1)

            def state_after(dt: float) -> np.ndarray:
                return np.asarray(step(before_x, p, before_t, dt))

            def g_after(dt: float) -> float:
                return float(regime(before_t + dt, state_after(dt), p))

            span = float(sub_t[j]) - before_t
            dt = brentq(g_after, 0.0, span, xtol=EVENT_TIME_TOL_S / 2, rtol=4 * np.finfo(float).eps)
            x = state_after(dt)
            while (float(regime(before_t + dt, x, p)) > 0) == taut and dt < span:
                dt = min(dt + EVENT_TIME_TOL_S / 2, span)  # to the new regime's side
                x = state_after(dt)
            taut = not taut
            t, x = before_t + dt, model.in_regime(x, taut)
            events.append(Event(t, "retaut" if taut else "slack", x))
            origin_times.append(t)
            origin_states.append(x)
            times.append(t)
            values.append(float(tension(t, x, p)))
            origin.append(len(origin_times) - 1)
        states.append(x)
        origin_times.append(t)
        origin_states.append(x)
    samples = TensionSamples(np.asarray(times), np.asarray(values), np.asarray(origin_times),
                             np.vstack(origin_states), np.asarray(origin, dtype=int))
    return EventRun(np.vstack(states), events, samples, steps)


def _keep(times: list, values: list, origin: list, sub_t: np.ndarray, tension,
          start: int) -> None:
    """Append samples (their times, tension and origin index) to the run's lists."""
    times.extend(float(v) for v in sub_t)
    values.extend(float(v) for v in np.asarray(tension).ravel())
    origin.extend([start] * len(sub_t))


def slack_intervals(events: list[Event], t_end: float) -> list[list[float | None]]:
    """[start, end] of each slack phase (end None if still slack at ``t_end``)."""
    intervals = []
    for event in events:
        if event.kind == "slack":
            intervals.append([event.t_s, None])
        elif intervals and intervals[-1][1] is None:
            intervals[-1][1] = event.t_s
    return intervals


@dataclass(frozen=True)
class Snap:
    """A retaut and the taut phase it starts: at ``t_s`` (s) the stretch grows at
    ``speed_m_s`` (m/s, s' there: the speed at which the satellites pull the line taut);
    the phase's peak tension ``peak_N`` (N) at ``peak_t_s`` (s)."""

    t_s: float
    speed_m_s: float
    peak_N: float
    peak_t_s: float


def find_snaps(model: "TetherDynamics", p: np.ndarray, events: list[Event],
               samples: TensionSamples, advance, t_end: float) -> list[Snap]:
    """Every retaut of ``events`` with the peak of the continuous tension over the taut phase
    it starts (to its slack event, or ``t_end``), refined from the phase's ``samples``
    (:func:`tether_ocp.tension.tension_extreme`)."""
    found = []
    for k, event in enumerate(events):
        if event.kind != "retaut":
            continue
        end = next((e.t_s for e in events[k + 1:] if e.kind == "slack"), t_end)
        inside = (samples.times >= event.t_s) & (samples.times <= end)
        phase = TensionSamples(samples.times[inside], samples.tension[inside],
                               samples.origin_times, samples.origin_states,
                               samples.origin[inside])
        peak = tension_extreme(model, p, phase, advance, largest=True)
        found.append(Snap(event.t_s, model.snap_speed(event.state),
                          peak.tension_N, peak.t_s))
    return found


def slack_time(events: list[Event], t_end: float) -> float:
    """The time (s) the line spends slack up to ``t_end``: its :func:`slack_intervals`
    summed, an open one ending at ``t_end``."""
    return float(sum((t_end if end is None else end) - start
                     for start, end in slack_intervals(events, t_end)))
