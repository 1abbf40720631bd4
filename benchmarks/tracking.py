"""Tracking benchmark: the TVLQR law of scenarios/deploy_10m.toml and its flights.

    python benchmarks/tracking.py [--runs 3] [--out benchmarks]

writes ``tracking.json`` and prints (medians of ``--runs``, compiled as users run it):
- the law: the step Jacobians along the reference as one map over the local cores'
  threads, as :func:`tether_ocp.deployment.tracking.design_law` evaluates them, against
  the baseline measured in the same run, the same Jacobians called one step at a time;
- a flight of the law, closed loop, with the one-step map as the package flies it (RK4,
  compiled) against the baseline measured in the same run, CVODES restarted on every
  step at a tolerance of 1e-10 on the same ODE, on point-mass gravity (the design model)
  and on deploy_10m_perturbed's every force (the truth of deploy_10m_closed_loop's Monte
  Carlo); and on deploy_10m_perturbed with an elastic line (EA 2e4 N, damping ratio 0.05:
  no baseline, its line's mode is stiff for CVODES's Adams steps).
The optimum is designed once, first, and not timed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
os.environ["TETHER_OCP_COMPILE"] = "1"  # as users run it (before the import)

import casadi as ca  # noqa: E402

import tether_ocp  # noqa: E402
from tether_ocp.deployment.dynamics import DeploymentDynamics  # noqa: E402
from tether_ocp.deployment.tracking import SpoolStep, design_law, fly  # noqa: E402

SCENARIOS = HERE.parent / "scenarios"
ELASTIC = {"tether": {"model": "elastic", "stiffness_N": 2e4, "damping_ratio": 0.05}}
TRUTHS = {"deploy_10m": ("deploy_10m", {}), "deploy_10m_perturbed": ("deploy_10m_perturbed", {}),
          "deploy_10m_perturbed_elastic": ("deploy_10m_perturbed", ELASTIC)}


class CvodesTruth:
    """The baseline one-step map: CVODES over the step's own ODE (``SpoolStep.dae``),
    restarted on every step, with the step's outputs; what :func:`fly` needs of a truth."""

    def __init__(self, step: SpoolStep):
        self.scale, self._step = step.scale, step
        self._map = ca.integrator("cvodes_step", "cvodes", step.dae, 0.0, 1.0,
                                  {"reltol": 1e-10, "abstol": 1e-10, "max_num_steps": 100_000})

    def tracked(self, t_s, z):
        return self._step.tracked(t_s, z)

    def observed(self, t_s, z):
        return self._step.observed(t_s, z)

    def advance(self, z, u, t_s, step_s):
        z_next = self._map(x0=z, p=[u, t_s, step_s])["xf"].full().ravel()
        return (z_next, *self.tracked(t_s + step_s, z_next),
                self.observed(t_s + step_s, z_next))


def _timed(work, runs: int) -> tuple[float, object]:
    times, value = [], None
    for _ in range(runs):
        start = time.perf_counter()
        value = work()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def _one_at_a_time(law) -> float:
    """The baseline: the law's Jacobians evaluated step by step (s)."""
    start = time.perf_counter()
    steps = np.diff(law.times_s)
    for k in range(steps.size):
        law.step.jacobians(law.reference[k], 0.0, law.times_s[k], steps[k])
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--out", type=Path, default=HERE)
    args = parser.parse_args(argv)
    scenario = tether_ocp.load_scenario(SCENARIOS / "deploy_10m.toml")
    design = tether_ocp.optimize_deployment(scenario)
    problem, profile, t_f = design.problem, design.profile, design.solution.t_f_s
    law_s, law = _timed(lambda: design_law(problem, profile, t_f, 1.0), args.runs)
    baseline_s = statistics.median(_one_at_a_time(law) for _ in range(args.runs))
    s = problem.settings
    flights = {}
    for name, (file, changes) in TRUTHS.items():
        truth_scenario = tether_ocp.load_scenario(SCENARIOS / f"{file}.toml").updated(changes)
        dynamics = DeploymentDynamics(truth_scenario, "scenario")
        truth = SpoolStep(dynamics, problem, profile, 1.0)
        start = law.start(dynamics, s.initial_length_m, s.initial_rate_m_s)
        fly(law, truth, start, problem)  # compiles the map: not timed
        seconds, run = _timed(lambda: fly(law, truth, start, problem), args.runs)
        flights[name] = {"substeps": truth.substeps, "rk4_s": seconds,
                         "final_alpha_deg": float(np.degrees(run.tracked[-1, 0]))}
        if dynamics.line_period_s(s.initial_length_m) is None:
            cvodes_s, baseline = _timed(lambda: fly(law, CvodesTruth(truth), start, problem),
                                        args.runs)
            flights[name].update(cvodes_s=cvodes_s, final_alpha_cvodes_deg=float(
                np.degrees(baseline.tracked[-1, 0])))
    results = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(), "casadi": ca.__version__},
        "instants": int(law.times_s.size),
        "law_s": law_s,
        "jacobians_one_at_a_time_s": baseline_s,
        "flights": flights,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tracking.json").write_text(json.dumps(results, indent=1) + "\n")
    print(f"law over {law.times_s.size} instants: {law_s:.2f} s (its Jacobians one step at a "
          f"time alone: {baseline_s:.2f} s, {baseline_s / law_s:.2f}x the whole law)")
    for name, figures in flights.items():
        line = (f"closed-loop flight, truth {name} ({figures['substeps']} RK4 substeps a "
                f"step): {figures['rk4_s']:.2f} s")
        if "cvodes_s" in figures:
            line += (f"; CVODES restarted each step {figures['cvodes_s']:.2f} s "
                     f"({figures['cvodes_s'] / figures['rk4_s']:.1f}x); final alpha "
                     f"{figures['final_alpha_deg']:.6f} vs "
                     f"{figures['final_alpha_cvodes_deg']:.6f} deg")
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
