"""TOML scenario files: parsed, validated and converted to SI units before anything is built.

A scenario names the two satellites, the tether, the centre of mass's orbit, the initial
libration, the force model and the propagation settings. TOML keys carry their unit in the
name (``altitude_km``, ``alpha_deg``); the dataclasses store SI units (m, s, rad). Every rule
violation raises :class:`ScenarioError` with one line naming the source, the key
(``[table] key``), the offending value and the rule.

The package has three parts: :mod:`~tether_ocp.scenario.types` (the validated dataclasses
and the physical domain), :mod:`~tether_ocp.scenario.schema` (every key, its type, default
and check) and :mod:`~tether_ocp.scenario.build` (units, the rules between keys, and the
entry points re-exported here).
"""

from tether_ocp.scenario.build import load_scenario, parse_override, scenario_from_dict
from tether_ocp.scenario.types import (VALID_ATMOSPHERES, VALID_BODIES, VALID_GRAVITY,
                                       VALID_INTEGRATORS, VALID_ON_SLACK,
                                       VALID_STATE_CORRECTIONS, Control, Deployment,
                                       Distribution, Forces, MeasurementNoise, Scenario,
                                       ScenarioError, TrackingWeights, Uncertainty)

__all__ = [
    "Control",
    "Deployment",
    "Distribution",
    "Forces",
    "MeasurementNoise",
    "Scenario",
    "ScenarioError",
    "TrackingWeights",
    "Uncertainty",
    "VALID_ATMOSPHERES",
    "VALID_BODIES",
    "VALID_GRAVITY",
    "VALID_INTEGRATORS",
    "VALID_ON_SLACK",
    "VALID_STATE_CORRECTIONS",
    "load_scenario",
    "parse_override",
    "scenario_from_dict",
]
