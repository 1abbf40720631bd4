"""tether_ocp: dynamics and optimal control of short tethered satellite systems.

Quick use::

    import tether_ocp
    scenario = tether_ocp.load_scenario("scenarios/fig03_baseline_400km.toml")
    trajectory = tether_ocp.simulate(scenario)
    print(trajectory.summary())
"""

from tether_ocp.analysis.envelope import Envelope, safe_envelope
from tether_ocp.analysis.sensitivity import TensionSensitivity, tension_sensitivity
from tether_ocp.analysis.sweep import SweepResult, run_sweep
from tether_ocp.deployment.profile import KnotProfile, read_profile
from tether_ocp.deployment.solve import DeploymentResult, optimize_deployment
from tether_ocp.integrators.integration import IntegrationError
from tether_ocp.model import TetherModel
from tether_ocp.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict
from tether_ocp.simulation import (InaccurateRunWarning, Propagator, SlackTetherError,
                                   build_model, initial_state, prepare, simulate)
from tether_ocp.trajectory import COLUMNS, Trajectory

__all__ = [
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
    "TetherModel",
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
