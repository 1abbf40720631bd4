"""The tether models by name (``[tether] model``): one line each. A new model is a module of
this wing that implements :class:`~tether_ocp.dynamics.base.TetherDynamics`, and a line here."""

from __future__ import annotations

from tether_ocp.dynamics.elastic import ElasticTether
from tether_ocp.dynamics.rigid import RigidTether

MODELS: dict[str, type] = {model.name: model for model in (
    RigidTether,
    ElasticTether,
)}
