"""Work-precision benchmark: our integrators against SciPy (and heyoka) on the same model.

    python benchmarks/run.py [--quick] [--cases CASE ...] [--starts] [--out benchmarks/results]

writes ``work_precision.json`` and ``work_precision.png`` (error against wall time, log-log)
and prints the speed ratios. Cases: fig05 with point-mass gravity for 12 h, fig07 (GGM01C
12x12, Sun, Moon, SRP, drag) for 12 h. Error: max relative tension error and max satellite
position error against a reference at the tightest setting, cross-checked against other
methods (all printed and stored): point mass, heyoka's Taylor method in 80-bit long double at
tol 1e-19 (without heyoka: our dop853 at 1e-15), checked against our dop853 at 1e-15, SciPy's
DOP853 at 2.3e-14 (its floor), IDAS and CVODES-Adams at 1e-13 and heyoka (double) at 1e-16;
fig07, our dop853 at 1e-15, checked against dop853 at 1e-14, IDAS and CVODES-Adams at 1e-13 and
SciPy's DOP853 at 1e-12.
Wall time: median of at least 5 runs after a warm-up; one-time builds are reported apart,
with fig07's warm start (``tether-ocp run`` in a fresh process, median of 5) and its build for
a new output step, duration and rtol (``--starts`` measures only these).
Our integrators run compiled (warm cache); the peers are in benchmarks/numpy_model.py and
benchmarks/heyoka_model.py. On the point mass, our taylor and heyoka are also timed
alternately in one loop (``heyoka_parity``: both see the same load), with their tension
errors over 32 starts a few ulps apart (the spread of round-off at the accuracy floor).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import tether_ocp  # noqa: E402
from tether_ocp.plots import save, work_precision_figure  # noqa: E402
import numpy_model  # noqa: E402

SCENARIOS = HERE.parent / "scenarios"
CASES = {  # scenario, overrides, reference (method, rtol), cross-checks, peer tolerances
    "fig05_point_mass_12h": ("fig05_beta20_alphadot.toml", {"duration_s": 43200.0},
                             ("heyoka-longdouble", 1e-19),
                             (("dop853", 1e-15), ("scipy-DOP853", 2.3e-14), ("idas", 1e-13),
                              ("cvodes-adams", 1e-13), ("heyoka", 1e-16)),
                             {"DOP853": [1e-8, 1e-10, 1e-12, 1e-13], "Radau": [1e-8, 1e-10]}),
    "fig07_perturbed_12h": ("fig07_perturbed_baseline.toml", {},
                            ("dop853", 1e-15),
                            (("dop853", 1e-14), ("idas", 1e-13), ("cvodes-adams", 1e-13),
                             ("scipy-DOP853", 1e-12)),
                            {"DOP853": [1e-8, 1e-10, 1e-12], "Radau": [1e-8]}),
}
OURS = {"idas": ("idas", "adams"), "cvodes-adams": ("cvodes", "adams"),
        "cvodes-bdf": ("cvodes", "bdf"), "dop853": ("dop853", "adams"),
        "taylor": ("taylor", "adams")}
TIGHTER = {"dop853": [1e-14, 1e-15],  # beyond SUNDIALS' range; taylor 3e-14: order 17
           "taylor": [3e-14, 1e-14, 1e-15, 1e-16, 1e-17, 1e-18]}


def _scenario(case: str):
    file, propagation = CASES[case][:2]
    return tether_ocp.load_scenario(SCENARIOS / file).updated({"propagation": propagation})


def _errors(tension, r1, r2, reference) -> tuple[float, float]:
    t_err = float(np.max(np.abs(tension - reference["tension"])) / np.max(np.abs(reference["tension"])))
    p_err = float(max(np.max(np.linalg.norm(r1 - reference["r1"], axis=1)),
                      np.max(np.linalg.norm(r2 - reference["r2"], axis=1))))
    return t_err, p_err


def _ours(scenario, method: str, rtol: float, runs: int) -> dict:
    integrator, cvodes_method = OURS[method]
    sc = scenario.updated({"propagation": {"integrator": integrator, "cvodes_method": cvodes_method,
                                           "rtol": rtol}})
    first = tether_ocp.simulate(sc)  # builds or loads the compiled integrator
    warm = tether_ocp.simulate(sc)  # warm-up
    walls = [tether_ocp.simulate(sc).wall_s for _ in range(runs)]
    return {"trajectory": warm, "wall_s": statistics.median(walls), "walls": walls,
            "build_s": first.build_s, "warm_build_s": warm.build_s,
            "cache_hit_first": first.summary()["cache_hit"], "steps": warm.steps}


def _scipy(scenario, method: str, rtol: float, runs: int, grid, warm_up: bool = True) -> dict:
    rhs, y0 = numpy_model.build_rhs(scenario)
    scales = np.abs(y0).reshape(4, 3).max(axis=1).repeat(3)
    scales[6:] = np.maximum(scales[6:], 1e-3)
    options = dict(method=method, t_eval=grid, rtol=rtol, atol=rtol * scales,
                   vectorized=method == "Radau")
    if warm_up:
        solve_ivp(rhs, (grid[0], grid[-1]), y0, **options)
    walls, solution = [], None
    for _ in range(runs):
        start = time.perf_counter()
        solution = solve_ivp(rhs, (grid[0], grid[-1]), y0, **options)
        walls.append(time.perf_counter() - start)
    if not solution.success:
        raise RuntimeError(f"{method} rtol {rtol}: {solution.message}")
    y = solution.y
    tension = np.asarray(rhs.__self__.tension(grid, y)).ravel()
    return {"y": y.T, "tension": tension, "wall_s": statistics.median(walls), "walls": walls,
            "nfev": int(solution.nfev)}


def _solution(scenario, method: str, rtol: float, grid) -> dict:
    """Tension and satellite positions of one run (for references and cross-checks)."""
    if method.startswith(("heyoka", "scipy-")):
        if method.startswith("heyoka"):
            import heyoka_model

            run = heyoka_model.propagate(scenario, grid, rtol,
                                         long_double=method.endswith("longdouble"))
        else:
            run = _scipy(scenario, method.removeprefix("scipy-"), rtol, 1, grid, warm_up=False)
        r1, r2 = _satellites(run["y"], scenario.satellites.m1_kg, scenario.satellites.m2_kg)
        return {"tension": run["tension"], "r1": r1, "r2": r2}
    trajectory = _ours(scenario, method, rtol, 1)["trajectory"]
    return {"tension": trajectory.tension_N, "r1": trajectory.r1_m, "r2": trajectory.r2_m}


def _satellites(y, m1, m2):
    mu = m2 / (m1 + m2)
    return y[:, 0:3] - mu * y[:, 6:9], y[:, 0:3] + (1 - mu) * y[:, 6:9]


def _fig07_in_fresh_process(propagation: dict, report: str, cache: str | None = None) -> list[str]:
    """Simulate fig07 with the given [propagation] changes in a new Python process and return
    the words that ``report`` (an expression of the trajectory t) prints; ``cache``: the
    compiled-code cache directory to use."""
    code = ("import tether_ocp; from pathlib import Path; "
            f"s = tether_ocp.load_scenario(Path({str(SCENARIOS)!r}) / 'fig07_perturbed_baseline.toml')"
            f".updated({{'propagation': {propagation!r}}}); t = tether_ocp.simulate(s); "
            f"print({report})")
    env = {**os.environ, **({"TETHER_OCP_CACHE": cache} if cache else {})}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env=env).stdout.split()


def _peak_memory_fig07_1s() -> dict:
    """Peak resident memory of a warm (cache hit) fig07 run with 1 s outputs, MiB.

    Read from the process's own VmHWM: ``ru_maxrss`` would report this (large) benchmark
    process instead, since Linux carries the high-water mark of the image that called exec
    into the child (measured: 502 MiB for a 184 MiB run)."""
    report = ("len(t.t_s), next(line.split()[1] for line in open('/proc/self/status') "
              "if line.startswith('VmHWM')), t.summary()['cache_hit']")
    for _ in range(3):  # the first run may compile; measure a warm one
        outputs, kib, hit = _fig07_in_fresh_process({"output_step_s": 1.0}, report)
        if hit == "True":
            break
    else:
        raise RuntimeError("fig07 with 1 s outputs never loaded from the compiled-code cache")
    return {"outputs": int(outputs), "peak_rss_MiB": int(kib) / 1024, "cache_hit": True}


def _cold_builds_fig07() -> dict:
    """Build time (s) of the fig07 model with an empty compiled-code cache, per integrator (all
    a run builds: its integrators and the tension function), the warm start (cache hit) of the
    same, and (IDAS) the build for a new output step, duration and rtol once the model is
    cached: which cache files that added (none: nothing was compiled). Each in a fresh
    process."""
    out = {}
    report = "t.build_s, t.summary()['cache_hit']"
    with tempfile.TemporaryDirectory() as cache:
        for integrator in ("idas", "dop853"):
            cold, warm = (_fig07_in_fresh_process({"integrator": integrator}, report, cache)
                          for _ in range(2))
            out[integrator] = {"cold_build_s": float(cold[0]), "cold_cache_hit": cold[1],
                               "warm_build_s": float(warm[0]), "warm_cache_hit": warm[1]}
            print(f"fig07 {integrator}: cold build {out[integrator]['cold_build_s']:.1f} s, warm "
                  f"{out[integrator]['warm_build_s']:.2f} s", flush=True)
        before = set(os.listdir(cache))
        other = _fig07_in_fresh_process({"integrator": "idas", "output_step_s": 20.0,
                                         "duration_s": 21600.0, "rtol": 1e-11}, report, cache)
        added = sorted(set(os.listdir(cache)) - before - {"scratch"})
        out["idas_new_grid"] = {"output_step_s": 20.0, "duration_s": 21600.0, "rtol": 1e-11,
                                "build_s": float(other[0]), "cache_hit": other[1],
                                "new_cache_files": added}
        print(f"fig07 idas, new output step, duration and rtol: build {float(other[0]):.2f} s, "
              f"new cache files {added}", flush=True)
    return out


def _warm_start_fig07(runs: int = 5) -> dict:
    """``tether-ocp run`` on fig07 in a fresh process with a warm cache, ``runs`` times: the
    process's wall time (s, median and all), the integration's (``wall_s`` of the summary)
    and the rest, which is the start (imports, scenario, model, cache load) and the
    post-processing of the outputs. The package's bytecode is cached as an installed
    package's is (this host sets PYTHONDONTWRITEBYTECODE, which would compile its sources
    again in every process)."""
    command = [sys.executable, "-c", "import sys; from tether_ocp.cli import main; sys.exit(main())",
               "run", str(SCENARIOS / "fig07_perturbed_baseline.toml"), "--summary"]
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    walls, summaries = [], []
    for k in range(runs + 1):  # the first run may compile; measure the warm ones
        start = time.perf_counter()
        summary = json.loads(subprocess.run(command, capture_output=True, text=True,
                                            check=True, env=env).stdout)
        if k:
            walls.append(time.perf_counter() - start)
            summaries.append(summary)
    total = statistics.median(walls)
    integration = statistics.median(s["wall_s"] for s in summaries)
    out = {"process_s": total, "process_s_all": walls, "integration_s": integration,
           "overhead_s": total - integration,
           "build_s": statistics.median(s["build_s"] for s in summaries),
           "cache_hit": all(s["cache_hit"] for s in summaries), "load_average": os.getloadavg()}
    print(f"fig07 warm `tether-ocp run`: {total:.2f} s (median of {runs}), of which "
          f"integration {integration:.2f} s", flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer tolerances and runs")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    parser.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    parser.add_argument("--starts", action="store_true",
                        help="only fig07's builds (cold, warm, new grid), warm command-line "
                             "run and peak memory; the cases of earlier runs are kept")
    args = parser.parse_args(argv)
    if args.starts:
        args.cases = []
    # the loose tolerances are the point of a work-precision sweep; their errors are measured
    warnings.filterwarnings("ignore", category=tether_ocp.InaccurateRunWarning)
    runs = 5
    rtols = [1e-8, 1e-10, 1e-12] if args.quick else [1e-6, 1e-8, 1e-10, 1e-11, 1e-12, 1e-13]
    args.out.mkdir(parents=True, exist_ok=True)
    previous = args.out / "work_precision.json"  # cases run earlier are kept
    results = json.loads(previous.read_text()) if previous.exists() else {"cases": {}}
    results["machine"] = {"cpus": os.cpu_count(), "platform": platform.platform(),
                          "processor": platform.processor(), "python": sys.version.split()[0]}
    for case in args.cases:
        scenario = _scenario(case)
        m1, m2 = scenario.satellites.m1_kg, scenario.satellites.m2_kg
        print(f"== {case}", flush=True)
        grid = tether_ocp.simulation.output_grid(scenario.propagation.duration_s,
                                                 scenario.propagation.output_step_s)
        _, _, (ref_method, ref_rtol), checks, peers = CASES[case]
        import heyoka_model

        if ref_method.startswith("heyoka") and not heyoka_model.available():
            print("heyoka not installed: the reference is the first cross-check")
            (ref_method, ref_rtol), checks = checks[0], checks[1:]
        checks = [c for c in checks if not c[0].startswith("heyoka") or heyoka_model.available()]
        reference = _solution(scenario, ref_method, ref_rtol, grid)
        rows = []
        cross = {}
        for method, rtol in checks:
            check = _solution(scenario, method, rtol, grid)
            cross[f"{method} {rtol:g}"] = _errors(check["tension"], check["r1"], check["r2"],
                                                  reference)
        print(f"reference {ref_method} {ref_rtol:g}; cross-checks (tension, position m): "
              f"{cross}", flush=True)
        for method in OURS:
            if method == "taylor" and scenario.forces.perturbed:
                continue  # refused: the perturbed model has piecewise terms
            for rtol in rtols + ([] if args.quick else TIGHTER.get(method, [])):
                run = _ours(scenario, method, rtol, runs)
                tr = run["trajectory"]
                t_err, p_err = _errors(tr.tension_N, tr.r1_m, tr.r2_m, reference)
                rows.append({"method": method, "rtol": rtol, "wall_s": run["wall_s"],
                             "tension_error": t_err, "position_error_m": p_err,
                             "steps": run["steps"], "build_s": run["build_s"],
                             "warm_build_s": run["warm_build_s"]})
                print(f"{method:13s} rtol {rtol:.0e}: {run['wall_s']:.4f} s, tension error "
                      f"{t_err:.1e}, position error {p_err:.1e} m", flush=True)
        for method, peer_rtols in peers.items():
            for rtol in peer_rtols if not args.quick else peer_rtols[:1]:
                run = _scipy(scenario, method, rtol, runs, grid)
                t_err, p_err = _errors(run["tension"], *_satellites(run["y"], m1, m2), reference)
                rows.append({"method": f"scipy-{method}", "rtol": rtol, "wall_s": run["wall_s"],
                             "tension_error": t_err, "position_error_m": p_err,
                             "nfev": run["nfev"]})
                print(f"scipy-{method:7s} rtol {rtol:.0e}: {run['wall_s']:.4f} s, tension error "
                      f"{t_err:.1e}, position error {p_err:.1e} m", flush=True)
        parity = None
        if case.startswith("fig05"):
            rows += _heyoka_rows(scenario, grid, reference, m1, m2, runs)
            if heyoka_model.available() and ref_method == "heyoka-longdouble":
                parity = _heyoka_parity(scenario, grid, reference, 5 if args.quick else 21,
                                        4 if args.quick else 32)
        results["cases"][case] = {"reference": f"{ref_method} {ref_rtol:g}",
                                  "reference_cross_checks": cross, "rows": rows,
                                  "ratios": _ratios(rows)}
        if parity is not None:
            results["cases"][case]["heyoka_parity"] = parity
        print(f"ratios: {results['cases'][case]['ratios']}", flush=True)
    if "fig07_perturbed_12h" in args.cases or args.starts:
        results["peak_memory_fig07_12h_1s_output"] = _peak_memory_fig07_1s()
        results["builds_fig07"] = _cold_builds_fig07()
        results["warm_start_fig07"] = _warm_start_fig07()
    for data in results["cases"].values():  # cases kept from earlier runs: same definition
        data["ratios"] = _ratios(data["rows"])
    (args.out / "work_precision.json").write_text(json.dumps(results, indent=1))
    if results["cases"]:  # none with --starts into an empty directory
        save(work_precision_figure(results), args.out / "work_precision.png")
    print(f"wrote {args.out / 'work_precision.json'} and work_precision.png")
    return 0


def _heyoka_rows(scenario, grid, reference, m1, m2, runs) -> list[dict]:
    import heyoka_model

    if not heyoka_model.available():
        print("heyoka not installed: skipped (pip install heyoka)")
        return []
    rows = []
    for tol in (1e-9, 1e-11, 1e-13, 1e-15):
        walls, out = [], None
        heyoka_model.propagate(scenario, grid, tol)  # warm-up (and JIT)
        for _ in range(runs):
            out = heyoka_model.propagate(scenario, grid, tol)
            walls.append(out["wall_s"])
        t_err, p_err = _errors(out["tension"], *_satellites(out["y"], m1, m2), reference)
        rows.append({"method": "heyoka", "rtol": tol, "wall_s": statistics.median(walls),
                     "tension_error": t_err, "position_error_m": p_err})
        print(f"heyoka        tol {tol:.0e}: {statistics.median(walls):.4f} s, tension error "
              f"{t_err:.1e}, position error {p_err:.1e} m", flush=True)
    return rows


PARITY_RTOLS = (1e-13, 3e-14, 1e-14, 1e-15, 1e-16)  # taylor orders 16, 17, 18, 19, 20
PARITY_TOLS = (1e-13, 1e-14, 1e-15, 1e-16)  # heyoka orders 16, 18, 19, 20


def _heyoka_parity(scenario, grid, reference, runs: int, starts: int) -> dict:
    """Our taylor against heyoka on the point mass, at equal accuracy.

    Times: every setting of both timed in turn within one loop, ``runs`` times (median and
    min): on a shared machine both then see the same load, which sequential sweeps do not.
    Each side's integrator is built once and run again (a Propagator's run, heyoka's
    propagate_grid), as a sweep runs them: the first run of a new Propagator (a fresh
    ``simulate``) takes fig05 at rtol 1e-13 longer (measured 2.44 ms against 2.28).
    Each timed run follows an untimed one of the same setting, so that it finds its code and
    data in the caches as a sweep does (alternating settings run for run cost ours 10 %).
    Errors: the max relative tension error of each setting from ``starts`` initial states,
    alpha_dot moved by k ulps (k = 0..starts-1, k = 0 the scenario), each against its own
    long-double reference. Near the floor the error of a single run is a draw from the
    spread of round-off (4e-13 to 3e-11 for both at 12 h), so the criteria are evaluated
    for the scenario's start (``error``) and for the median over the starts."""
    import heyoka_model

    m1, m2 = scenario.satellites.m1_kg, scenario.satellites.m2_kg
    ours = {rtol: {"integrator": "taylor", "rtol": rtol} for rtol in PARITY_RTOLS}
    # each side's integrator built once and run again, its integration call timed
    built = {rtol: tether_ocp.Propagator(scenario.updated({"propagation": ours[rtol]}))
             for rtol in ours}
    heyoka = {tol: heyoka_model.build(scenario, tol) for tol in PARITY_TOLS}
    settings = [("taylor", rtol) for rtol in ours] + [("heyoka", tol) for tol in heyoka]

    def wall(method, tol):
        if method == "taylor":
            return built[tol].run(built[tol].x0).wall_s
        return heyoka[tol].propagate(grid)["wall_s"]

    walls = {key: [] for key in settings}
    for _ in range(runs):
        for key in settings:
            wall(*key)  # builds at first, then warms the caches for the timed run
            walls[key].append(wall(*key))
    errors = {key: [] for key in settings}
    rate = scenario.raw["libration"]["alpha_dot_rad_s"]
    for k in range(starts):
        start = scenario.updated({"libration": {"alpha_dot_rad_s": rate + k * np.spacing(rate)}})
        truth = reference if k == 0 else _solution(start, "heyoka-longdouble", 1e-19, grid)
        for method, tol in settings:
            if method == "taylor":
                run = tether_ocp.simulate(start.updated({"propagation": ours[tol]}))
                r1, r2, tension = run.r1_m, run.r2_m, run.tension_N
            else:
                run = heyoka_model.propagate(start, grid, tol)
                (r1, r2), tension = _satellites(run["y"], m1, m2), run["tension"]
            errors[(method, tol)].append(_errors(tension, r1, r2, truth)[0])
    rows = []
    for method, tol in settings:
        times, error = walls[(method, tol)], errors[(method, tol)]
        rows.append({"method": method, "rtol": tol, "wall_s": statistics.median(times),
                     "wall_s_min": min(times), "tension_error": error[0],
                     "tension_error_median": statistics.median(error),
                     "tension_error_max": max(error), "tension_error_min": min(error)})
    for row in rows:
        print(f"parity {row['method']:6s} {row['rtol']:.0e}: {row['wall_s']:.4f} s "
              f"(min {row['wall_s_min']:.4f}), tension error {row['tension_error']:.1e}, over "
              f"{starts} starts median {row['tension_error_median']:.1e} "
              f"[{row['tension_error_min']:.1e}, {row['tension_error_max']:.1e}]", flush=True)
    out = {"runs": runs, "starts": starts, "rows": rows,
           "criteria": {error: _parity_criteria(rows, error)
                        for error in ("tension_error", "tension_error_median")}}
    print(f"parity criteria: {out['criteria']}", flush=True)
    return out


def _parity_criteria(rows: list[dict], error: str) -> dict:
    """Ours over heyoka's time (median and min walls) at a tension error <= 1e-10, and at
    heyoka's best accuracy (its smallest ``error``): each side's fastest setting meeting it."""

    def fastest(method, target):
        meeting = [r for r in rows if r["method"] == method and r[error] <= target]
        return min(meeting, key=lambda r: r["wall_s"]) if meeting else None

    best = min((r for r in rows if r["method"] == "heyoka"), key=lambda r: r[error])
    out = {}
    for name, target in (("1e-10", 1e-10), ("heyoka_best", best[error])):
        mine, theirs = fastest("taylor", target), fastest("heyoka", target)
        out[name] = {"target": target, "taylor_rtol": mine and mine["rtol"],
                     "heyoka_tol": theirs and theirs["rtol"],
                     "ours_over_heyoka": mine and theirs and mine["wall_s"] / theirs["wall_s"],
                     "ours_over_heyoka_min": mine and theirs and (mine["wall_s_min"]
                                                                  / theirs["wall_s_min"])}
    return out


def _ratios(rows: list[dict]) -> dict:
    """For each tension-error target, the fastest wall time of each family that meets it."""
    out = {}
    for target in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
        best = {}
        for row in rows:
            family = "ours" if not row["method"].startswith(("scipy", "heyoka")) else row["method"]
            if 0 < row["tension_error"] <= target:  # 0: the reference itself
                best[family] = min(best.get(family, np.inf), row["wall_s"])
        if "ours" in best:
            out[f"{target:.0e}"] = {
                "ours_s": best["ours"],
                **{f"{k}_over_ours": best[k] / best["ours"] for k in best if k != "ours"}}
    return out


if __name__ == "__main__":
    sys.exit(main())
