"""The scenario values a study varies, declared once: the initial libration and the model's
parameters.

A study (derivatives, the safe envelope, Monte Carlo) names scenario values by their scenario
keys and units: ``alpha_deg``, ``beta_deg`` (degrees), ``alpha_dot_rad_s``, ``beta_dot_rad_s``
(rad/s), and every parameter the model declares (``m1_kg``, ``length_m``, ``cd1``, ...; see
:mod:`tether_ocp.parameters`). :class:`StudyValues` turns a choice of them, numbers or CasADi
symbols, into the initial state and the parameter vector, through the same
:func:`tether_ocp.simulation.initial_state` a propagation uses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from tether_ocp.dynamics.base import TetherDynamics
from tether_ocp.parameters import Parameter, ParameterSet
from tether_ocp.scenario import Scenario, ScenarioError
from tether_ocp.simulation import initial_state

LIBRATION_VALUES = ("alpha_deg", "beta_deg", "alpha_dot_rad_s", "beta_dot_rad_s")
"""The initial libration's scenario keys, in the order of ``initial_state``'s ``libration``."""

_DESCRIPTIONS = {
    "alpha_deg": ("deg", "initial in-plane libration angle"),
    "beta_deg": ("deg", "initial out-of-plane libration angle"),
    "alpha_dot_rad_s": ("rad/s", "initial in-plane libration rate, relative to the local frame"),
    "beta_dot_rad_s": ("rad/s", "initial out-of-plane libration rate, relative to the local frame"),
}


def nominal_libration(scenario: Scenario) -> dict[str, float]:
    """The scenario's own initial libration, :data:`LIBRATION_VALUES` in their units (no
    model needed)."""
    given = scenario.raw["libration"]
    return {name: float(given[name]) for name in LIBRATION_VALUES}


class StudyValues:
    """The values of a scenario that a study may vary, with their nominal values and units.

    Parameters
    ----------
    scenario : the scenario (its ``[libration]`` gives the libration's nominal values).
    model : the scenario's model (its declared parameters are the rest).
    """

    def __init__(self, scenario: Scenario, model: TetherDynamics):
        self.scenario, self.model = scenario, model
        libration = [Parameter(name, value, *_DESCRIPTIONS[name])
                     for name, value in nominal_libration(scenario).items()]
        self.parameters = ParameterSet([*libration, *model.params.parameters])
        self._linearisations: dict[tuple[str, ...], ca.Function] = {}

    @property
    def names(self) -> tuple[str, ...]:
        """The values a study can name: the libration and the physical parameters (not the
        tabulated environment data)."""
        return self.parameters.physical_names

    def parameter(self, name: str) -> Parameter:
        """The declaration of the value ``name`` (its nominal value, unit, description)."""
        self.require([name])
        return next(par for par in self.parameters.parameters if par.name == name)

    def nominal(self, name: str) -> float:
        """The scenario's own value of ``name``, in its unit."""
        return self.parameter(name).nominal

    def require(self, names: Sequence[str]) -> tuple[str, ...]:
        """``names`` as a tuple; ScenarioError (one line) for a name the scenario lacks."""
        names = tuple(names)
        unknown = [name for name in names if name not in self.names]
        if unknown:
            raise ScenarioError(f"{self.scenario.source}: {', '.join(map(repr, unknown))} is "
                                "not a value of this scenario's model; valid: "
                                + ", ".join(self.names))
        if len(set(names)) != len(names):
            raise ScenarioError(f"{self.scenario.source}: a value is named twice in {names}")
        return names

    def initial(self, values: Mapping[str, float] | None = None):
        """(x0 (n_x,), p): the initial state and the parameter vector with ``values`` (in their
        units; numbers, or CasADi symbols for a symbolic result) replacing the nominal ones."""
        values = dict(values or {})
        self.require(list(values))
        chosen = {par.name: values.get(par.name, par.nominal) for par in self.parameters.parameters}
        symbolic = any(isinstance(v, (ca.SX, ca.MX)) for v in values.values())
        if symbolic:
            p = ca.vertcat(*[chosen[name] for name in self.model.params.names])
        else:
            p = self.model.params.values({name: value for name, value in values.items()
                                          if name not in LIBRATION_VALUES})
        # math.radians is this product, bit for bit; it serves symbols too
        libration = tuple(chosen[name] * (math.pi / 180.0 if name.endswith("_deg") else 1.0)
                          for name in LIBRATION_VALUES)
        return initial_state(self.scenario, self.model, p, libration), p

    def linearised(self, names: Sequence[str], at: Sequence[float] | None = None):
        """(x0, p, dx0, dp): the initial state (n_x,) and parameter vector with the k ``names``
        at the values ``at`` (default: the scenario's; the other values nominal), and their
        derivatives (n_x, k) and (len(p), k) with respect to the names, per unit of each (per
        degree for the angles)."""
        names = self.require(names)
        if names not in self._linearisations:
            q = ca.SX.sym("q", len(names))
            x0, p = self.initial({name: q[i] for i, name in enumerate(names)})
            self._linearisations[names] = ca.Function(
                "initial", [q], [x0, p, ca.jacobian(x0, q), ca.jacobian(p, q)])
        at = [self.nominal(name) for name in names] if at is None else list(at)
        x0, p, dx0, dp = (np.asarray(v, dtype=float) for v in self._linearisations[names](at))
        return x0.ravel(), p.ravel(), dx0.reshape(x0.size, -1), dp.reshape(p.size, -1)
