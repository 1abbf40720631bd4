"""tether_ocp: dynamics and optimal control of short tethered satellite systems.

Quick use::

    import tether_ocp
    scenario = tether_ocp.load_scenario("scenarios/fig03_baseline_400km.toml")
    trajectory = tether_ocp.simulate(scenario)
    print(trajectory.summary())
"""

import importlib

from tether_ocp._version import __version__
from tether_ocp.dynamics.knots import KnotProfile, read_profile
from tether_ocp.dynamics.rigid import RigidTether
from tether_ocp.integrators.base import IntegrationError
from tether_ocp.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict
from tether_ocp.simulation import (InaccurateRunWarning, Propagator, SlackTetherError,
                                   build_model, initial_state, prepare, simulate)
from tether_ocp.trajectory import COLUMNS, Trajectory

__all__ = [
    "__version__",
    "COLUMNS",
    "DeploymentResult",
    "Envelope",
    "InaccurateRunWarning",
    "IntegrationError",
    "KnotProfile",
    "Propagator",
    "Scenario",
    "ScenarioError",
    "SlackTetherError",
    "SweepResult",
    "TensionSensitivity",
    "RigidTether",
    "Trajectory",
    "build_model",
    "initial_state",
    "load_scenario",
    "optimize_deployment",
    "prepare",
    "read_profile",
    "run_sweep",
    "safe_envelope",
    "scenario_from_dict",
    "simulate",
    "tension_sensitivity",
]

_LAZY = {  # the studies' wings, imported on first use (scipy.optimize alone costs 0.2-0.45 s)
    "Envelope": "tether_ocp.analysis.envelope", "safe_envelope": "tether_ocp.analysis.envelope",
    "TensionSensitivity": "tether_ocp.analysis.sensitivity",
    "tension_sensitivity": "tether_ocp.analysis.sensitivity",
    "SweepResult": "tether_ocp.analysis.sweep", "run_sweep": "tether_ocp.analysis.sweep",
    "DeploymentResult": "tether_ocp.deployment.solve",
    "optimize_deployment": "tether_ocp.deployment.solve",
}


def __getattr__(name: str) -> object:
    """A study's name (:data:`_LAZY`), imported on first use."""
    if name not in _LAZY:
        raise AttributeError(f"module 'tether_ocp' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
