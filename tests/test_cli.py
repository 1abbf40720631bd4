"""The command line: every shipped scenario runs; outputs read back with the exact names."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tether_ocp.cli import EXIT_ERROR, EXIT_OK, EXIT_SLACK, main
from tether_ocp.trajectory import COLUMNS

SCENARIOS = sorted((Path(__file__).parents[1] / "scenarios").glob("*.toml"))
BASELINE = Path(__file__).parents[1] / "scenarios" / "deploy_10m.toml"
"""A 10 m tether at rest on the local vertical: the paper's baseline tension."""
SUMMARY_KEYS = {
    "tension_min_N", "tension_min_t_s", "tension_max_N", "tension_mean_N", "alpha_min_deg", "alpha_max_deg",
    "beta_min_deg", "beta_max_deg", "length_error_max_m", "energy_rel_drift", "slack_t_s",
    "steps", "wall_s",
}


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_runs_through_the_cli(path, tmp_path, capsys):
    """One orbit of each scenario: CSV, netCDF, PNG written; stdout holds one JSON object."""
    csv_path, nc_path, png = tmp_path / "out.csv", tmp_path / "out.nc", tmp_path / "out.png"
    shorten = ["--set", "propagation.duration_orbits=1"]
    status = main(["run", str(path), "--out", str(csv_path), "--plot", str(png), "--summary",
                   *shorten])
    captured = capsys.readouterr()
    summary = json.loads(captured.out)  # exactly one JSON document, nothing else
    assert SUMMARY_KEYS <= set(summary)
    assert summary["accuracy_warning"] is None  # the defaults keep |d| = L
    # the rigid line stops at slack; an elastic one carries on through it
    stopped = summary["slack_t_s"] is not None and summary["tether_model"] == "rigid"
    assert status == (EXIT_SLACK if stopped else EXIT_OK)
    assert png.stat().st_size > 10_000

    with open(csv_path, newline="") as handle:
        header = next(csv.reader(handle))
    assert header[: len(COLUMNS)] == list(COLUMNS)
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    sampled = table[:, header.index("tension_N")]
    # the continuous minimum: at or below the samples, by far less than the tension's range
    # over 10 s outputs (tests/test_tension.py checks its value against dense sampling)
    assert sampled.min() - 1e-3 * np.abs(sampled).max() <= summary["tension_min_N"]
    assert summary["tension_min_N"] <= sampled.min()
    assert 0.0 <= summary["tension_min_t_s"] <= table[-1, 0]

    assert main(["run", str(path), "--out", str(nc_path), *shorten]) == status
    capsys.readouterr()
    with xr.open_dataset(nc_path, engine="scipy") as data:
        assert set(COLUMNS) <= set(data.variables)
        np.testing.assert_array_equal(data["t_s"].values, table[:, 0])
        np.testing.assert_array_equal(data["beta_deg"].values, table[:, header.index("beta_deg")])


def test_summary_values_of_the_baseline(capsys):
    """The baseline's summary: taut, the paper's 0.144 mN, energy drift reported."""
    assert main(["run", str(BASELINE), "--summary"]) == EXIT_OK
    summary = json.loads(capsys.readouterr().out)
    assert round(summary["tension_mean_N"] * 1e3, 4) == 0.1440
    assert summary["slack_t_s"] is None and summary["energy_rel_drift"] < 1e-9


def test_bad_scenario_is_one_line_on_stderr(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(BASELINE.read_text().replace("m1_kg = 15.0", "m1_kg = -15.0"))
    assert main(["run", str(bad), "--summary"]) == EXIT_ERROR
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "[satellites] m1_kg" in lines[0] and "bad.toml" in lines[0]


@pytest.mark.parametrize("override, key", [
    ("propagation.rtol=-1", "[propagation] rtol"),
    ("orbit.altitude=400", "[orbit] altitude"),
    ("propagation.integrator='rk4'", "[propagation] integrator"),
])
def test_bad_override_names_the_key(override, key, capsys):
    assert main(["run", str(BASELINE), "--set", override]) == EXIT_ERROR
    assert key in capsys.readouterr().err


def test_overrides_are_validated_together(capsys):
    """An elastic line needs its stiffness: the two may come in separate --set options."""
    baseline = next(p for p in SCENARIOS if p.stem == "fig03_baseline_400km")
    status = main(["run", str(baseline), "--summary", "--set", 'tether.model="elastic"',
                   "--set", "tether.stiffness_N=2e4", "--set", "propagation.duration_s=20"])
    summary = json.loads(capsys.readouterr().out)
    assert status == EXIT_OK and summary["tether_model"] == "elastic"
    assert summary["stretch_max_m"] == pytest.approx(0.1439e-3 / 2000, rel=1e-3)  # T0 / k


def test_integrator_that_cannot_take_the_model_is_one_line(capsys):
    """taylor on the perturbed fig07 model: refused before any build, naming the key."""
    path = next(p for p in SCENARIOS if p.stem == "fig07_perturbed_baseline")
    assert main(["run", str(path), "--set", "propagation.integrator='taylor'"]) == EXIT_ERROR
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1
    assert "[propagation] integrator = 'taylor'" in lines[0] and "use 'dop853'" in lines[0]


def test_unknown_output_type_is_refused(tmp_path, capsys):
    assert main(["run", str(BASELINE), "--out", str(tmp_path / "x.xlsx")]) == EXIT_ERROR
    assert ".csv or .nc" in capsys.readouterr().err


def test_slack_run_stops_and_still_writes(tmp_path, capsys):
    """A slack tether stops the run with the message; the rows up to it are written."""
    path = next(p for p in SCENARIOS if p.stem.startswith("slack"))
    out = tmp_path / "slack.csv"
    assert main(["run", str(path), "--out", str(out), "--summary"]) == EXIT_SLACK
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert f"tether goes slack at t = {summary['slack_t_s']:.3f} s" in captured.err
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table[-1, 0] == pytest.approx(summary["slack_t_s"], abs=1e-9)
    assert main(["run", str(path), "--summary", "--continue-on-slack"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out)["t_end_s"] > summary["slack_t_s"]


@pytest.mark.skipif(shutil.which("tether-ocp") is None, reason="console script not installed")
def test_console_script(tmp_path):
    """The installed command works as the README's quick start shows."""
    result = subprocess.run(
        ["tether-ocp", "run", str(BASELINE), "--summary", "--set",
         "propagation.duration_s=600"], capture_output=True, text=True, check=True)
    assert json.loads(result.stdout)["t_end_s"] == 600.0
    assert result.stderr  # progress goes to stderr


def test_module_entry_point():
    result = subprocess.run([sys.executable, "-m", "tether_ocp.cli", "--help"],
                            capture_output=True, text=True, check=True)
    assert "run" in result.stdout


def test_correction_comparison_verb(tmp_path, capsys):
    """`tether-ocp correction` runs without and with the correction and plots both (Fig. 10)."""
    path = next(p for p in SCENARIOS if p.stem == "fig10_state_correction")
    png = tmp_path / "fig10.png"
    status = main(["correction", str(path), "--plot", str(png), "--summary",
                   "--set", "propagation.duration_s=3600", "--metric", "mass"])
    summary = json.loads(capsys.readouterr().out)
    assert status == EXIT_OK and png.stat().st_size > 10_000
    assert summary["without"]["state_correction"] == "off"
    assert summary["with"]["state_correction"] == "mass"
    assert summary["with"]["length_error_max_m"] < summary["without"]["length_error_max_m"]
    assert summary["with"]["correction_newton_iters_max"] <= 3


def test_the_version_is_written_once(capsys):
    """`tether-ocp --version`, tether_ocp.__version__ and the installed distribution's
    metadata (which pyproject.toml reads from tether_ocp/_version.py) agree."""
    import importlib.metadata

    import tether_ocp

    with pytest.raises(SystemExit) as stopped:
        main(["--version"])
    assert stopped.value.code == 0
    assert capsys.readouterr().out.strip() == f"tether-ocp {tether_ocp.__version__}"
    assert importlib.metadata.version("tether_ocp") == tether_ocp.__version__
    changelog = (Path(__file__).parents[1] / "CHANGELOG.md").read_text()
    assert f"## [{tether_ocp.__version__}]" in changelog
