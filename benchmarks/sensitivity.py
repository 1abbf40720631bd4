"""Benchmark of the sensitivity layer: the four derivatives against one propagation, and a
1000-sample Monte Carlo sweep of fig07 on the local cores.

    python benchmarks/sensitivity.py [--cases fig05,fig07] [--sweep-samples 1000]
                                     [--repeats 9] [--out benchmarks/results]

writes ``sensitivity.json`` and prints the ratios. Compiled, warm cache (a first pass
builds and loads everything; builds are not timed).

- Derivatives: the wall time of the four forward sensitivities (alpha_deg, beta_deg,
  alpha_dot_rad_s, beta_dot_rad_s) with everything ``tension_sensitivity`` computes after its
  build (the integration with sensitivities, dT(t_k)/dq, the minimum and its derivative),
  against one propagation of the same scenario as ``simulate`` runs it (``Propagator.run``:
  the integration, the tension, the slack check) plus its minimum tension, with the
  scenario's integrator (``auto``: taylor on fig05, dop853 on fig07), with IDAS and with
  CVODES; medians of ``--repeats`` runs, interleaved.
- Sweep: ``tether-ocp sweep``'s ``run_sweep`` of ``scenarios/monte_carlo_perturbed_baseline``
  (fig07, 12 h, every perturbation, with the issue's uncertainty table) on two local worker
  processes, the wall time of the whole sweep (worker start-up, model builds and cache loads
  included), and its CPU time (this process and the workers), which on a shared machine
  tells what the wall time would be on two free cores.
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

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE.parent / "scenarios"
CASES = {"fig05": "fig05_beta20_alphadot.toml", "fig07": "fig07_perturbed_baseline.toml"}
SWEEP = "monte_carlo_perturbed_baseline.toml"
"""fig07 with the issue's uncertainty table."""


def derivative_cost(name: str, repeats: int) -> dict:
    import tether_ocp
    from tether_ocp.analysis.sensitivity import DEFAULT_WRT, SensitivityPropagator
    from tether_ocp.analysis.values import StudyValues
    from tether_ocp.simulation import Propagator
    from tether_ocp.tension import minimum_tension

    scenario = tether_ocp.load_scenario(SCENARIOS / CASES[name])
    derivatives = SensitivityPropagator(scenario, len(DEFAULT_WRT))
    x0, p, dx0, dp = StudyValues(scenario, derivatives.model).linearised(DEFAULT_WRT)
    propagators = {"default": Propagator(scenario),
                   **{integrator: Propagator(scenario.updated({"propagation": {
                       "integrator": integrator}})) for integrator in ("idas", "cvodes")}}

    def propagate(propagator):
        start = time.perf_counter()
        run = propagator.run(x0, p)
        minimum_tension(propagator.model, p, run.times, run.states, run.advance, run.tension_N)
        return time.perf_counter() - start, run.steps

    def differentiate():
        start = time.perf_counter()
        run = derivatives(x0, p, dx0, dp)
        return time.perf_counter() - start, run.steps

    runs = {"sensitivities": differentiate,
            **{f"propagation_{k}": (lambda k=k: propagate(propagators[k])) for k in propagators}}
    for run in runs.values():  # builds and loads
        run()
    walls = {key: [] for key in runs}
    steps = {}
    for _ in range(repeats):
        for key, run in runs.items():
            wall, steps[key] = run()
            walls[key].append(wall)
    median = {key: statistics.median(values) for key, values in walls.items()}
    return {
        "wall_s": median, "steps": steps, "repeats": repeats,
        "ratio_to_scenario_propagation": median["sensitivities"] / median["propagation_default"],
        "scenario_integrator": propagators["default"].settings.method,
        "ratio_to_idas_propagation": median["sensitivities"] / median["propagation_idas"],
        "ratio_to_cvodes_propagation": median["sensitivities"] / median["propagation_cvodes"],
        "derivative_integrator": derivatives.settings.method,
    }


def sweep_cost(samples: int) -> dict:
    import tether_ocp
    from tether_ocp.analysis.executors import LocalExecutor
    from tether_ocp.analysis.sweep import run_sweep

    scenario = tether_ocp.load_scenario(SCENARIOS / SWEEP).updated(
        {"uncertainty": {"samples": samples}})
    run_sweep(scenario.updated({"uncertainty": {"samples": 2}}), executor=LocalExecutor(1))
    before = _cpu_s()
    start = time.perf_counter()
    result = run_sweep(scenario, executor=LocalExecutor(2), progress=True)
    wall = time.perf_counter() - start
    cpu = _cpu_s() - before
    summary = result.summary()
    return {"samples": samples, "workers": 2, "wall_s": wall, "cpu_s": cpu,
            "wall_s_if_alone": cpu / 2, "samples_per_s": samples / wall,
            "slack_samples": summary["slack_samples"], "tension_min_N": summary["tension_min_N"]}


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children (the sweep's workers): what the
    sweep costs whatever else the shared machine runs; over 2 cores, its wall time alone."""
    import resource

    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                           resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="fig05,fig07")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--sweep-samples", type=int, default=1000, help="0: no sweep")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    args = parser.parse_args()
    os.environ.setdefault("TETHER_OCP_COMPILE", "1")
    results = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                           "python": sys.version.split()[0],
                           "load_average_at_start": os.getloadavg()},
               "derivatives": {}}
    for name in args.cases.split(","):
        results["derivatives"][name] = cost = derivative_cost(name, args.repeats)
        print(f"{name}: four sensitivities {cost['wall_s']['sensitivities']:.4f} s, "
              f"propagation {cost['scenario_integrator']} (the scenario's) "
              f"{cost['wall_s']['propagation_default']:.4f} s "
              f"(x{cost['ratio_to_scenario_propagation']:.2f}), idas "
              f"{cost['wall_s']['propagation_idas']:.4f} s "
              f"(x{cost['ratio_to_idas_propagation']:.2f}), cvodes "
              f"{cost['wall_s']['propagation_cvodes']:.4f} s "
              f"(x{cost['ratio_to_cvodes_propagation']:.2f}); steps {cost['steps']}", flush=True)
    if args.sweep_samples:
        results["sweep_fig07"] = sweep = sweep_cost(args.sweep_samples)
        print(f"sweep fig07: {sweep['samples']} samples on 2 workers in {sweep['wall_s']:.1f} s "
              f"({sweep['samples_per_s']:.1f} samples/s), {sweep['cpu_s']:.1f} CPU s: "
              f"{sweep['wall_s_if_alone']:.1f} s on 2 free cores", flush=True)
    results["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sensitivity.json").write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out / 'sensitivity.json'}")


if __name__ == "__main__":
    main()
