"""The interface every force model implements."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import casadi as ca

from tether_ocp.parameters import Parameter


class Force(Protocol):
    """A force per unit mass acting on one satellite."""

    parameters: tuple[Parameter, ...]

    def acceleration(self, r: ca.SX, v: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        """Acceleration (3,) in m/s^2 in the inertial frame."""
        ...

    # Gravity forces may also define split_central(r, v, t, p) -> (GM, rest) with
    # acceleration = -GM r/|r|^3 + rest; the model then forms the satellites'
    # difference of the central term without cancellation.
    #
    # A force that switches within seconds (the shadow's edge for radiation pressure) may
    # define transition(r, t, p) -> SX scalar: an argument whose magnitude falls below 1
    # inside the switch and grows away from it; the one-step integrators keep their steps
    # from leaping over it (tether_ocp.integrators.integration.STEP_FRACTION). A force whose
    # formula switches (a table's bands: its slope jumps) may define
    # kinks(r, t, p) -> SX vector, functions that change sign where it switches; dop853
    # ends a step just past each (tether_ocp.integrators.runge_kutta.KINK_OVERSHOOT).

    def potential(self, r: ca.SX, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX | None:
        """Potential energy per unit mass (J/kg) if the force is conservative, else None."""
        ...
