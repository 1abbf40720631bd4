"""Deployment benchmark: designing scenarios/deploy_10m.toml with IPOPT, and the mesh study.

    python benchmarks/deployment.py [--runs 3] [--refinement] [--out benchmarks/results]

writes ``deployment.json`` and prints:
- the design: IPOPT's wall time and iterations from the built-in start (median of
  ``--runs``), the rest of the design (the NLP's symbolic graph, ``nlpsol`` with its SX
  expansion and derivatives, the guess) and the re-simulation of the optimum (IDAS through
  ``simulate``, compiled unless TETHER_OCP_COMPILE=0); the target is <= 60 s for the solve;
- the baseline measured in the same run: the same first NLP with the derivatives CasADi
  derives from the whole expanded graph instead of those assembled from one interval's
  (``SolverOptions(assembled_derivatives=False)``), one run; the ratios say what the
  assembly buys in set-up and in solve time;
- with ``--refinement``: the refined design from a starting mesh of 80 intervals as well
  as the scenario's 40: each solve's mesh, t_f, miss and IPOPT time, the wall time.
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

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import tether_ocp  # noqa: E402
from tether_ocp.deployment.solve import SolverOptions  # noqa: E402
from tether_ocp.deployment.transcription import Transcription  # noqa: E402

SCENARIO = HERE.parent / "scenarios" / "deploy_10m.toml"


def _design(scenario, solver: SolverOptions, transcription=None) -> dict:
    """One design without re-simulation: IPOPT's time, the rest, the iterations."""
    began = time.perf_counter()
    result = tether_ocp.optimize_deployment(scenario, transcription, solver,
                                            verify_optimum=False)
    total = time.perf_counter() - began
    solve = sum(attempt.solve_s for attempt in result.attempts)
    return {"status": result.ipopt_status, "iterations": result.attempts[-1].iterations,
            "starts": len(result.attempts), "solve_s": solve, "setup_s": total - solve,
            "t_f_s": result.solution.t_f_s}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--refinement", action="store_true",
                        help="also refine from 80 intervals")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    args = parser.parse_args(argv)
    scenario = tether_ocp.load_scenario(SCENARIO)
    results: dict = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                                 "python": platform.python_version(),
                                 "casadi": ca.__version__,
                                 "load_average": os.getloadavg()}}
    runs = [_design(scenario, SolverOptions()) for _ in range(args.runs)]
    solve = statistics.median(run["solve_s"] for run in runs)
    results["design"] = {"runs": runs, "solve_s_median": solve,
                         "setup_s_median": statistics.median(run["setup_s"] for run in runs)}
    print(f"deploy_10m: {runs[0]['status']} in {runs[0]['iterations']} iterations, "
          f"IPOPT {solve:.2f} s (median of {args.runs}), the rest "
          f"{results['design']['setup_s_median']:.2f} s, t_f = {runs[0]['t_f_s']:.3f} s",
          flush=True)
    began = time.perf_counter()
    verified = tether_ocp.optimize_deployment(scenario)
    results["design_and_verification_s"] = time.perf_counter() - began
    summary = verified.summary()
    results["verification"] = {key: summary[key] for key in (
        "status", "t_f_s", "verified_tension_min_N", "verified_final_alpha_deg",
        "verified_final_alpha_dot_rad_s", "tension_difference_rel", "length_max_m",
        "initial_intervals", "intervals", "refinements")}
    print(f"refined and re-simulated: {results['design_and_verification_s']:.2f} s, "
          f"{verified.message}", flush=True)
    baseline = _design(scenario, SolverOptions(assembled_derivatives=False))
    results["baseline_casadi_derivatives"] = baseline
    results["ratio_setup"] = baseline["setup_s"] / results["design"]["setup_s_median"]
    results["ratio_solve"] = baseline["solve_s"] / solve
    print(f"baseline, CasADi's derivatives of the expanded NLP: {baseline['iterations']} "
          f"iterations, set-up {baseline['setup_s']:.2f} s ({results['ratio_setup']:.1f}x), "
          f"IPOPT {baseline['solve_s']:.2f} s ({results['ratio_solve']:.2f}x)", flush=True)
    if args.refinement:
        began = time.perf_counter()
        result = tether_ocp.optimize_deployment(scenario, Transcription(intervals=80))
        summary = result.summary()
        results["refinement_from_80"] = {"wall_s": time.perf_counter() - began,
                                         **{key: summary[key] for key in (
                                             "status", "t_f_s", "verified_tension_min_N",
                                             "intervals", "refinements")}}
        print(f"from 80 intervals: {results['refinement_from_80']['wall_s']:.1f} s, "
              f"{result.message}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "deployment.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {args.out / 'deployment.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
