"""A run whose integration let the tether length drift is flagged, not returned as if sound."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.cli import EXIT_OK, main
from tether_ocp.dynamics.rigid import LENGTH_DRIFT_LIMIT

SCENARIOS = Path(__file__).parents[1] / "scenarios"
FIG05 = SCENARIOS / "fig05_beta20_alphadot.toml"
FIG10 = SCENARIOS / "fig10_state_correction.toml"
LOOSE = {"duration_s": 1200.0, "rtol": 1e-3,  # IDAS: the length drifts by 1.4 % of L
         "integrator": "idas"}


def _scenario(path: Path, **propagation) -> tether_ocp.Scenario:
    return tether_ocp.load_scenario(path).updated({"propagation": propagation})


def test_a_loose_tolerance_warns_and_says_what_to_do():
    with pytest.warns(tether_ocp.InaccurateRunWarning, match=r"tighten \[propagation\] rtol"):
        trajectory = tether_ocp.simulate(_scenario(FIG05, **LOOSE))
    drift = np.max(np.abs(trajectory.length_error_m) / trajectory.length_m)
    assert drift > 10 * LENGTH_DRIFT_LIMIT
    assert trajectory.length_drift() == pytest.approx(drift, rel=1e-12)
    assert "idas rtol 0.001" in trajectory.summary()["accuracy_warning"]


def test_the_default_tolerance_keeps_the_length_far_inside_the_limit():
    with warnings.catch_warnings():
        warnings.simplefilter("error", tether_ocp.InaccurateRunWarning)
        trajectory = tether_ocp.simulate(_scenario(FIG05, duration_s=1200.0))
    assert trajectory.length_drift() < 1e-4 * LENGTH_DRIFT_LIMIT
    assert trajectory.summary()["accuracy_warning"] is None


def test_a_corrected_run_is_judged_by_the_drift_before_each_correction():
    """The correction puts every output back on |d| = L, hiding the integrator's drift."""
    scenario = _scenario(FIG10, state_correction="mass", **LOOSE)
    with pytest.warns(tether_ocp.InaccurateRunWarning):
        trajectory = tether_ocp.simulate(scenario)
    assert np.max(np.abs(trajectory.length_error_m)) < 1e-12 * trajectory.length_m[0]
    assert trajectory.length_drift() > LENGTH_DRIFT_LIMIT  # 2e-4 within each 60 s stretch


def test_the_command_line_warns_in_one_line(capsys):
    overrides = [f"--set=propagation.{key}={value}" for key, value in LOOSE.items()]
    assert main(["run", str(FIG05), "--summary", *overrides]) == EXIT_OK
    captured = capsys.readouterr()
    warning_lines = [line for line in captured.err.splitlines() if "warning" in line]
    assert len(warning_lines) == 1
    assert warning_lines[0].startswith("tether-ocp: warning: ")
    assert "fig05_beta20_alphadot.toml" in warning_lines[0]
    assert json.loads(captured.out)["accuracy_warning"] is not None
