"""Tracking benchmark: the TVLQR law of scenarios/deploy_10m.toml and its flights.

    python benchmarks/tracking.py [--runs 3] [--out benchmarks]

writes ``tracking.json`` and prints (medians of ``--runs``):
- the law: the step Jacobians along the reference as one map over the local cores'
  threads, as :func:`tether_ocp.deployment.tracking.design_law` evaluates them, against
  the baseline measured in the same run, the same Jacobians called one step at a time;
- a flight of the law, closed loop, on point-mass gravity (the design model) and on
  deploy_10m_perturbed's every force (the truth of a closed-loop Monte Carlo).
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

import casadi as ca
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import tether_ocp  # noqa: E402
from tether_ocp.deployment.dynamics import DeploymentDynamics  # noqa: E402
from tether_ocp.deployment.tracking import SpoolStep, design_law, fly  # noqa: E402

SCENARIOS = HERE.parent / "scenarios"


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
    start = law.reference[0] * law.step.scale
    flights = {}
    for name in ("deploy_10m", "deploy_10m_perturbed"):
        truth = SpoolStep(DeploymentDynamics(tether_ocp.load_scenario(SCENARIOS / f"{name}.toml")),
                          problem, profile, 1.0)
        flights[name], _ = _timed(lambda: fly(law, truth, start, problem), args.runs)
    results = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(), "casadi": ca.__version__},
        "instants": int(law.times_s.size),
        "law_s": law_s,
        "jacobians_one_at_a_time_s": baseline_s,
        "flight_s": flights,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tracking.json").write_text(json.dumps(results, indent=1) + "\n")
    print(f"law over {law.times_s.size} instants: {law_s:.2f} s (its Jacobians one step at a "
          f"time alone: {baseline_s:.2f} s, {baseline_s / law_s:.2f}x the whole law)")
    for name, seconds in flights.items():
        print(f"closed-loop flight, truth {name}: {seconds:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
