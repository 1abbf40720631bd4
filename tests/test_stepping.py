"""The compiled step loop's dense output (tether_ocp.integrators.stepping): outputs far more
numerous than a step's event evaluates, for both one-step methods, against the closed form;
the output grid must not change the steps taken."""

from __future__ import annotations

import numpy as np
import pytest

from tether_ocp.integrators.runge_kutta import dop853, dop853_event
from tether_ocp.integrators.stepping import SLOTS
from tether_ocp.integrators.taylor import taylor, taylor_event, taylor_order

from test_runge_kutta import OMEGA, oscillator_rhs


def _integrators():
    rhs = oscillator_rhs()
    order = taylor_order(1e-14)
    return {"taylor": taylor(taylor_event(rhs, order), order, 10**6),
            "dop853": dop853(dop853_event(rhs), rhs, 10**6)}


@pytest.mark.parametrize("method", ["taylor", "dop853"])
def test_many_outputs_per_step_match_the_closed_form(method):
    """y'' = -w^2 y over 6 s with outputs every 0.004 s: each step holds more outputs than
    one event evaluates (``SLOTS``; dop853 ~20 per step, taylor ~170), so most outputs come
    from the events that continue a step; every one matches cos(w t), and the steps are
    those of a grid with one output."""
    integrator = _integrators()[method]
    span, outputs = 6.0, 1500
    y = integrator(np.array([1.0, 0.0]), np.array([OMEGA]), 1e-14, 0.0, span / outputs,
                   outputs, span)
    fine = integrator.stats()["nsteps"]
    times = span / outputs * np.arange(1, outputs + 1)
    exact = np.column_stack([np.cos(OMEGA * times), -OMEGA * np.sin(OMEGA * times)])
    error = float(np.max(np.abs(y - exact)))
    integrator(np.array([1.0, 0.0]), np.array([OMEGA]), 1e-14, 0.0, span, 1, span)
    coarse = integrator.stats()["nsteps"]
    print(f"\n{method}: {outputs} outputs in {fine} steps, max error {error:.1e}")
    assert outputs / fine > 2 * SLOTS
    assert error <= 1e-12
    assert fine == coarse
