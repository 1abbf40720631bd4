"""Tether length profiles L(t).

A profile builds the symbolic length (m) from the time t (s) and the parameter
symbols; its rate and acceleration are obtained by symbolic differentiation in
the model, never typed by hand. Deployment profiles implement the same interface.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import casadi as ca

from tether_ocp.parameters import Parameter


class LengthProfile(Protocol):
    """A prescribed tether length L(t) > 0."""

    parameters: tuple[Parameter, ...]

    def length(self, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        """Tether length in m at time t (s)."""
        ...


class ConstantLength:
    """A tether of fixed length (m)."""

    def __init__(self, length_m: float):
        self.parameters = (Parameter("length_m", float(length_m), "m", "tether length"),)

    def length(self, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        return p["length_m"]
