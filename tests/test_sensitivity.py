"""Derivatives of the tension by forward sensitivities, against central finite differences.

The differences are of independent propagations: the compiled Taylor integrator at rtol
1e-15 (tension error ~4e-12 on fig05, a thousand times below the derivative integrator's),
whose round-off stays far below the differences at these steps; the derivatives come from
CVODES's forward sensitivities at the scenario's rtol 3e-13.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.analysis.sensitivity import tension_sensitivity
from tether_ocp.cli import main

FIG05 = tether_ocp.load_scenario(Path(__file__).parents[1] / "scenarios" / "fig05_beta20_alphadot.toml")
TABLES = {"alpha_deg": "libration", "beta_deg": "libration", "alpha_dot_rad_s": "libration",
          "beta_dot_rad_s": "libration", "m2_kg": "satellites", "length_m": "tether"}
STEPS = {"alpha_deg": 1e-2, "beta_deg": 1e-3, "alpha_dot_rad_s": 1e-8, "beta_dot_rad_s": 3e-7,
         "m2_kg": 1e-3, "length_m": 1e-4}
"""Central-difference steps: truncation (h^2) and round-off (1/h) both below 1e-6 of each
derivative series (the rates' derivatives grow to 5.5 N per rad/s: the motion is very
nonlinear in them). The differences of the minimum have a floor of their own, ~3e-6 of
dT_min/dbeta_dot: each run's minimum is located to 1e-4 s (its value to ~T'' dt^2/2)."""


@pytest.fixture(scope="module")
def derivatives():
    return tension_sensitivity(FIG05, tuple(STEPS))


def _central_difference(name: str, h: float):
    nominal = FIG05.raw[TABLES[name]][name]
    runs = [tether_ocp.simulate(FIG05.updated({
        TABLES[name]: {name: nominal + sign * h},
        "propagation": {"integrator": "taylor", "rtol": 1e-15}}), on_slack="continue")
        for sign in (1.0, -1.0)]
    series = (runs[0].tension_N - runs[1].tension_N) / (2 * h)
    minimum = (runs[0].tension_minimum.tension_N - runs[1].tension_minimum.tension_N) / (2 * h)
    return series, minimum


@pytest.mark.parametrize("name", list(STEPS))
def test_derivatives_agree_with_central_differences(derivatives, name):
    """fig05 (3 orbits, 10 s outputs): dT(t_k)/dq at every output and dT_min/dq to 1e-5."""
    series, minimum = _central_difference(name, STEPS[name])
    ad = derivatives.derivatives[name]
    error = np.max(np.abs(ad - series)) / np.max(np.abs(series))
    error_min = abs(derivatives.minimum_derivatives[name] - minimum) / abs(minimum)
    print(f"{name}: series {error:.1e}, minimum {error_min:.1e} "
          f"(dTmin/dq = {derivatives.minimum_derivatives[name]:.6e})")
    assert error < 1e-5
    assert error_min < 1e-5


def test_idas_gives_the_same_derivatives(derivatives):
    """The other derivative integrator: IDAS's forward sensitivities of the DAE."""
    idas = tension_sensitivity(FIG05, ("alpha_dot_rad_s", "m2_kg"), integrator="idas")
    for name in ("alpha_dot_rad_s", "m2_kg"):
        cvodes = derivatives.derivatives[name]
        assert np.max(np.abs(idas.derivatives[name] - cvodes)) < 1e-6 * np.max(np.abs(cvodes))
        assert idas.minimum_derivatives[name] == pytest.approx(
            derivatives.minimum_derivatives[name], rel=1e-6)
    assert np.max(np.abs(idas.tension_N - derivatives.tension_N)) < 1e-7 * idas.tension_N.max()


def test_the_minimum_is_the_propagations(derivatives):
    """The sensitivity run's tension and minimum are those of the plain propagation."""
    plain = tether_ocp.simulate(FIG05)
    assert np.max(np.abs(derivatives.tension_N - plain.tension_N)) < 1e-7 * plain.tension_N.max()
    assert derivatives.minimum.tension_N == pytest.approx(plain.tension_minimum.tension_N,
                                                          rel=1e-8)
    assert derivatives.minimum.t_s == pytest.approx(plain.tension_minimum.t_s, abs=1e-3)


def test_an_unknown_value_is_a_one_line_error():
    with pytest.raises(tether_ocp.ScenarioError, match="'cd1' is not a value of this "
                       "scenario's model; valid: alpha_deg, .*m1_kg"):
        tension_sensitivity(FIG05, ("alpha_deg", "cd1"))


def test_cli_writes_the_exact_columns(tmp_path, capsys):
    out, png = tmp_path / "sens.csv", tmp_path / "sens.png"
    short = ["--set", "propagation.duration_s=600"]
    assert main(["sensitivity", str(FIG05.source), "--out", str(out), "--plot", str(png),
                 "--summary", *short]) == 0
    with out.open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t_s", "tension_N", "dT_dalpha_deg", "dT_dbeta_deg",
                       "dT_dalpha_dot_rad_s", "dT_dbeta_dot_rad_s"]
    assert len(rows) == 1 + 61
    assert png.stat().st_size > 10_000
    summary = __import__("json").loads(capsys.readouterr().out)
    assert {"tension_min_N", "dTmin_dalpha_deg", "dTmin_dbeta_dot_rad_s", "integrator"} <= set(
        summary)
    nc = tmp_path / "sens.nc"
    assert main(["sensitivity", str(FIG05.source), "--out", str(nc), "--wrt", "m1_kg",
                 *short]) == 0
    import xarray as xr

    with xr.open_dataset(nc) as table:
        assert list(table.data_vars) == ["tension_N", "dT_dm1_kg"]
        assert table["dT_dm1_kg"].attrs["units"] == "N per kg"


FIG07 = tether_ocp.load_scenario(Path(__file__).parents[1] / "scenarios"
                                 / "fig07_perturbed_baseline.toml").updated(
    {"propagation": {"duration_s": 6000.0}})


def test_perturbed_derivatives_agree_with_central_differences():
    """fig07 (GGM01C 12x12, Sun, Moon, SRP, drag; 6000 s): the derivatives are the full
    model's, although its propagations take the central-gravity twin's Newton matrix (the
    twin's derivatives are 3 % (alpha_dot) to 49 % (beta) off here). Differences of dop853
    runs at rtol 1e-14, whose round-off (tension ~1e-11) sets the steps: 10x fig05's. Over
    4 starts (the inclination moved by k ulps) on both libm paths the beta series agrees
    to 0.75e-6-3.3e-6 (at fig05's step 1e-5-1.7e-5, the differences' round-off), the
    alpha_dot series to 2e-8-4.4e-8."""
    wrt = ("alpha_deg", "beta_deg", "alpha_dot_rad_s", "beta_dot_rad_s")
    derivatives = tension_sensitivity(FIG07, wrt)
    for name in ("beta_deg", "alpha_dot_rad_s"):
        nominal, h = FIG07.raw["libration"][name], 10 * STEPS[name]
        runs = [tether_ocp.simulate(FIG07.updated({
            "libration": {name: nominal + sign * h},
            "propagation": {"integrator": "dop853", "rtol": 1e-14}}), on_slack="continue")
            for sign in (1.0, -1.0)]
        series = (runs[0].tension_N - runs[1].tension_N) / (2 * h)
        error = np.max(np.abs(derivatives.derivatives[name] - series)) / np.max(np.abs(series))
        print(f"fig07 {name}: series {error:.1e}")
        assert error < 1e-5


def test_a_seed_on_environment_data_is_refused_by_name():
    """Only the physical parameters are variables of the sensitivity equations: a seed on
    the ephemeris or the Earth orientation's data would be silently dropped otherwise."""
    from tether_ocp.dynamics.base import Scaling
    from tether_ocp.integrators.base import IntegratorSettings
    from tether_ocp.integrators.integration import GridIntegrator

    model, p, x0 = tether_ocp.prepare(FIG07.updated({"propagation": {"duration_s": 60.0}}))
    physical = set(model.params.physical_names)
    data = next(i for i, name in enumerate(model.params.names) if name not in physical)
    dp = np.zeros((p.size, 1))
    dp[data, 0] = 1.0
    integrator = GridIntegrator(model, IntegratorSettings("cvodes", 1e-10), [0.0, 60.0],
                                Scaling.at_initial_state(model, x0, p), directions=1)
    with pytest.raises(ValueError, match="physical parameters only .*m1_kg"):
        integrator.sensitivities(x0, p, np.zeros((12, 1)), dp)
