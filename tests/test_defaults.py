"""What a user who names no integrator gets: the accuracy of the defaults (issue 10).

The shipped paper cases name no integrator, so they run at the defaults (``"auto"`` at
rtol 1e-14: taylor on point-mass gravity, dop853 on the perturbed model). Against the
package's best references over 12 h:

* fig07 (GGM01C 12x12, Sun, Moon, SRP, Harris-Priester drag): dop853 at rtol 1e-15;
* fig05 (point mass, the tumbling tether): taylor at rtol 1e-16, itself checked against
  dop853 at 1e-15 (the two methods share no code but the model).

Required: fig07 centre of mass within 5 mm and tension within 1e-9 of its peak; fig05
tension within 1e-9 (IDAS at its 3e-13 misses both: 5 cm and 1.7e-7; README table). These
errors sit near round-off, where one start is a draw (before dop853 stepped onto the
atmosphere's kinks, fig07's was 2.2e-9 on one libm path and 9e-12 on the other), so each
bound is asserted for the worst of 16 starts a few ulps apart, each against the reference
from the same start (:mod:`tether_ocp.analysis.roundoff`); run the suite under both libm
paths (README, Development) to cover both. fig07 runs compiled, as a user runs it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tether_ocp
from tether_ocp.analysis.roundoff import errors_over_starts, spread
from tether_ocp.cli import EXIT_OK, main

SCENARIOS = Path(__file__).parents[1] / "scenarios"
TWELVE_HOURS = {"propagation": {"duration_s": 43200.0}}
STARTS = 16


def _propagator(name: str, **propagation) -> tether_ocp.Propagator:
    scenario = tether_ocp.load_scenario(SCENARIOS / f"{name}.toml").updated(TWELVE_HOURS)
    return tether_ocp.Propagator(scenario.updated({"propagation": propagation}))


def _worst(name: str, default, reference) -> dict[str, float]:
    errors = errors_over_starts(default, reference, STARTS)
    for key, values in errors.items():
        print(f"\n{name} 12 h default ({default.settings.method} rtol "
              f"{default.settings.rtol:g}) over {STARTS} starts: {key} {spread(values)}")
    return {key: max(values) for key, values in errors.items()}


def test_fig07_default_against_dop853_at_1e_15(compiling):
    default = _propagator("fig07_perturbed_baseline")
    reference = _propagator("fig07_perturbed_baseline", integrator="dop853", rtol=1e-15)
    assert default.settings.method == "dop853"
    worst = _worst("fig07", default, reference)
    assert worst["centre_of_mass_m"] <= 5e-3
    assert worst["tension"] <= 1e-9


def test_fig05_default_against_taylor_at_1e_16():
    default = _propagator("fig05_beta20_alphadot")
    reference = _propagator("fig05_beta20_alphadot", integrator="taylor", rtol=1e-16)
    check = _propagator("fig05_beta20_alphadot", integrator="dop853", rtol=1e-15)
    assert default.settings.method == "taylor"
    agreement = errors_over_starts(check, reference, 1)["tension"][0]
    print(f"\nfig05 12 h reference against dop853 at 1e-15: {agreement:.1e}")
    assert agreement <= 1e-9  # the reference is good to the level tested
    assert _worst("fig05", default, reference)["tension"] <= 1e-9


def test_the_command_line_runs_the_default_and_says_which(capsys):
    path = SCENARIOS / "fig07_perturbed_baseline.toml"
    assert main(["run", str(path), "--summary", "--set", "propagation.duration_s=600"]) == EXIT_OK
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert (summary["integrator"], summary["integrator_requested"], summary["rtol"]) == (
        "dop853", "auto", 1e-14)
    assert "dop853 (auto) rtol 1e-14" in captured.err


@pytest.mark.parametrize(("integrator", "expected"), [("idas", "idas"), ("cvodes", "cvodes")])
def test_sundials_stay_selectable(integrator, expected):
    scenario = tether_ocp.load_scenario(SCENARIOS / "fig03_baseline_400km.toml")
    run = tether_ocp.simulate(scenario.updated({"propagation": {"integrator": integrator,
                                                                "duration_s": 600.0}}))
    assert run.info["integrator"] == expected and run.info["rtol"] == 3e-13
