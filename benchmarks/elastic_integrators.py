"""Work and precision of each integrator on the elastic tether: which one ``"auto"`` should pick.

    TETHER_OCP_COMPILE=1 python benchmarks/elastic_integrators.py
        [--out benchmarks/elastic_integrators.json] [--runs 3] [--orbits 1] [--quick] [--cold]

The elastic line ([tether] model = "elastic": 15 states, the regime a state the events of
tether_ocp/events.py switch) on two cases, each over ``--orbits`` orbits (default 1):

* ``slack_snap``: scenarios/slack_snap_elastic.toml (retrograde swing, EA 2e4 N, zeta 0.05):
  slack at 618.28 s, then slack phases ended by snaps;
* ``taut``: scenarios/fig03_baseline_400km.toml with an elastic line of EA 2e4 N: taut
  throughout, no event.

Every integrator of the registry (idas, cvodes with Adams and with BDF, dop853, taylor) at
rtol 1e-8, 1e-10, 1e-12, 1e-14 (none is below a registry floor); one that refuses the model
or fails is recorded with its message. Errors against a reference run (taylor at 1e-16),
itself cross-checked against dop853 at 1e-16 (their difference is the resolution of every
error below):

* the largest tension error at the outputs relative to the reference's largest output
  tension, with where it is and the median over the taut outputs (on slack_snap the largest
  is at the output 0.5 s after the last snap, where the line still rings; relative to the
  snap peak instead it is ``tension_of_peak``);
* the peak tension's relative error and its time's (slack_snap: the summary's
  ``tension_peak_N``, refined between the samples by ``tether_ocp.simulate``; taut: the
  largest sample of the event scan, the tension being constant to its ripple, whose time
  means nothing);
* the first slack time's; the snap count (which must agree) and the largest error of any
  slack/retaut event time (when the events' kinds agree one for one);
* the largest centre-of-mass position error at the outputs.

Timing: our runs only, compiled (TETHER_OCP_COMPILE=1, forced here: users run compiled
code). For each setting a ``Propagator`` is built (``build_s``: compiled on a cold cache,
else loaded; reported apart, never in the timings), propagates once to warm up (its
outputs give the errors), then ``--runs`` times (``Propagated.wall_s``: the propagation
through the events and the output tension; the best reported, as the least disturbed by
whatever else the host runs; median and all kept). The ratio
``x auto`` is to the baseline measured in the same run: ``integrator = "auto"`` at its
default rtol (the scenario as shipped; which method that resolves to is read from
``trajectory.info["integrator"]`` on slack_snap, from the propagator's settings on taut).
``--cold`` uses a new, empty compiled-code cache (TETHER_OCP_CACHE) so that ``build_s``
is each setting's first compilation. Settings run one after another, never in parallel.

The answer per case and accuracy target (tension error <= 1e-6 and <= 1e-9 of the largest
output tension, the snap count right): each method's cheapest setting that meets it, and the
fastest method's lead over the others (``equal_accuracy`` in the JSON, the last tables
printed). The rtol grid is coarse: "cheapest setting" is the cheapest of those measured.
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

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE.parent / "scenarios"

CASES = {  # scenario file, changes to it (the duration is set by --orbits), summary peak
    "slack_snap": ("slack_snap_elastic.toml", {}, True),
    # no summary: the tension is constant to its ripple, so its peak's time means nothing
    "taut": ("fig03_baseline_400km.toml", {"tether": {"model": "elastic", "stiffness_N": 2.0e4}},
             False),
}
METHODS = ("idas", "cvodes-adams", "cvodes-bdf", "dop853", "taylor")
RTOLS = (1e-8, 1e-10, 1e-12, 1e-14)
QUICK_RTOLS = (1e-8, 1e-12)
REFERENCE = ("taylor", 1e-16)
CROSS_CHECK = ("dop853", 1e-16)
TARGETS = (1e-6, 1e-9)
"""Accuracy targets: the largest tension error at the outputs relative to the peak."""


def _settings(method: str, rtol: float | None) -> dict:
    """[propagation] changes for ``method`` ("cvodes-bdf": cvodes with BDF) at ``rtol``
    (None: the method's default)."""
    integrator, _, cvodes_method = method.partition("-")
    settings = {"integrator": integrator}
    if rtol is not None:
        settings["rtol"] = rtol
    return {**settings, "cvodes_method": cvodes_method} if cvodes_method else settings


def _scenario(tether_ocp, case: str, orbits: float):
    file, changes, _ = CASES[case]
    return tether_ocp.load_scenario(SCENARIOS / file).updated(
        {**changes, "propagation": {"duration_orbits": orbits}})


def _measure(tether_ocp, scenario, method: str, rtol: float | None, runs: int,
             summary: bool) -> dict:
    """One setting: a Propagator built (build_s, cache hit), one warm-up propagation (whose
    outputs give the errors), ``runs`` timed ones, and with ``summary`` the same run by
    ``tether_ocp.simulate`` for the summary's refined peak; {"error": message} if the
    method refuses the model or fails."""
    from tether_ocp.integrators.compiled import all_cached

    chosen = scenario.updated({"propagation": _settings(method, rtol)})
    start = time.perf_counter()
    try:
        propagator = tether_ocp.Propagator(chosen)
        propagator.build()
        build_s, cache_hit = propagator.build_s, all_cached(propagator.builds)
        first = propagator.run(propagator.x0)
        done = [propagator.run(propagator.x0) for _ in range(runs)]
        trajectory = tether_ocp.simulate(chosen) if summary else None
    except (tether_ocp.IntegrationError, tether_ocp.ScenarioError, ValueError) as err:
        return {"error": f"{type(err).__name__}: {err}",
                "failed_after_s": time.perf_counter() - start}
    walls = [run.wall_s for run in done]
    return {"run": first, "trajectory": trajectory,
            "runs": trajectory.info["integrator"] if summary else propagator.settings.method,
            "rtol": chosen.propagation.rtol, "wall_s": min(walls),
            "wall_median_s": statistics.median(walls), "walls_s": walls,
            "warm_up_wall_s": first.wall_s,
            "steps": done[-1].steps, "build_s": build_s, "cache_hit": cache_hit,
            "setting_s": time.perf_counter() - start}


def _peak(run) -> tuple[float, float]:
    """The largest sampled tension (N) of a propagation and its time (s): the samples between
    the outputs (8 per period of the line's mode) and the events."""
    k = int(np.argmax(run.samples.tension))
    return float(run.samples.tension[k]), float(run.samples.times[k])


def _errors(row: dict, reference: dict) -> dict:
    """The row's errors against the reference row's (see the module docstring)."""
    run, ref = row["run"], reference["run"]
    snaps, ref_snaps = (sum(e.kind == "retaut" for e in r.events) for r in (run, ref))
    out = {"snap_count": snaps, "snaps_agree": snaps == ref_snaps, "events": len(run.events),
           "tension": None, "centre_of_mass_m": None}
    if run.tension_N.shape == ref.tension_N.shape:
        error = np.abs(run.tension_N - ref.tension_N) / np.max(np.abs(ref.tension_N))
        out["tension"] = float(np.max(error))
        out["tension_t_s"] = float(run.times[np.argmax(error)])  # where the largest is
        out["tension_median"] = float(np.median(error[ref.tension_N > 0]))  # taut outputs
        out["centre_of_mass_m"] = float(np.max(np.linalg.norm(run.states[:, 0:3]
                                                              - ref.states[:, 0:3], axis=1)))
    (peak, peak_t), (ref_peak, ref_peak_t) = _peak(run), _peak(ref)
    out["peak_sampled"] = abs(peak - ref_peak) / ref_peak
    out["peak_sampled_t_s"] = abs(peak_t - ref_peak_t)
    if row["trajectory"] is not None and reference["trajectory"] is not None:
        s, r = row["trajectory"].summary(), reference["trajectory"].summary()
        out["peak"] = abs(s["tension_peak_N"] - r["tension_peak_N"]) / abs(r["tension_peak_N"])
        if out["tension"] is not None:  # the output tension's error relative to the snap peak
            out["tension_of_peak"] = float(out["tension"] * np.max(np.abs(ref.tension_N))
                                           / abs(r["tension_peak_N"]))
        out["peak_t_s"] = abs(s["tension_peak_t_s"] - r["tension_peak_t_s"])
        out["summary_snap_count"] = s["snap_count"]
    out["first_slack_t_s"] = run.slack_t_s
    out["first_slack_s"] = (None if run.slack_t_s is None or ref.slack_t_s is None
                            else abs(run.slack_t_s - ref.slack_t_s))
    kinds, ref_kinds = ([e.kind for e in r.events] for r in (run, ref))
    out["event_s"] = (float(max((abs(e.t_s - f.t_s) for e, f in zip(run.events, ref.events)),
                                default=0.0))
                      if kinds == ref_kinds else None)
    return out


def _public(row: dict) -> dict:
    return {key: value for key, value in row.items() if key not in ("run", "trajectory")}


def _fastest(rows: list[dict], target: float) -> dict:
    """Per method, the cheapest row with a tension error <= target and the snap count right;
    the winner and every method's time relative to it."""
    best = {}
    for row in rows:
        if row["label"] not in METHODS or "error" in row:
            continue
        e = row["errors"]
        if e["tension"] is None or e["tension"] > target or not e["snaps_agree"]:
            continue
        if row["label"] not in best or row["wall_s"] < best[row["label"]]["wall_s"]:
            best[row["label"]] = row
    if not best:
        return {"target": target, "winner": None, "methods": {}}
    winner = min(best.values(), key=lambda row: row["wall_s"])
    return {"target": target, "winner": winner["label"],
            "methods": {label: {"rtol": row["rtol"], "wall_s": row["wall_s"],
                                "tension": row["errors"]["tension"],
                                "ratio_to_winner": row["wall_s"] / winner["wall_s"]}
                        for label, row in sorted(best.items(), key=lambda kv: kv[1]["wall_s"])},
            "missing": [m for m in METHODS if m not in best]}


def _g(value, digits: int = 1) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    return f"{value:.{digits}e}"


def _table(case: str, rows: list[dict], reference: dict) -> str:
    lines = [f"### {case} (reference {REFERENCE[0]} {REFERENCE[1]:g}: "
             f"{reference['snap_count']} snaps; peak: {reference['peak']})", "",
             "| method | rtol | wall s | x auto | steps | build s | tension err (median) | "
             "peak err | peak t err s | first-slack err s | snaps | event t err s | "
             "centre of mass err m |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        name = (row["label"] if row["label"] in METHODS
                else f"{row['label']} ({row.get('runs', '?')})")
        if "error" in row:
            lines.append(f"| {name} | {row['rtol']:g} | failed: {row['error'][:150]} |"
                         + " |" * 10)
            continue
        e = row["errors"]
        lines.append(
            f"| {name} | {row['rtol']:g} | {row['wall_s']:.3f} | {row['ratio_to_auto']:.2f} | "
            f"{row['steps']} | {row['build_s']:.2f}{'' if row['cache_hit'] else ' (built)'} | "
            f"{_g(e['tension'])} ({_g(e.get('tension_median'))}) | "
            f"{_g(e.get('peak', e['peak_sampled']))} | "
            f"{_g(e.get('peak_t_s', e['peak_sampled_t_s']))} | "
            f"{_g(e['first_slack_s'])} | {e['snap_count']}{'' if e['snaps_agree'] else ' (!)'} | "
            f"{_g(e['event_s'])} | {_g(e['centre_of_mass_m'])} |")
    return "\n".join(lines)


def _equal_table(case: str, verdicts: list[dict]) -> str:
    lines = [f"### {case}: fastest at equal accuracy", "",
             "| tension err <= | method | rtol | wall s | x fastest | tension err |",
             "|---|---|---|---|---|---|"]
    for verdict in verdicts:
        for label, m in verdict["methods"].items():
            lines.append(f"| {verdict['target']:g} | {label} | {m['rtol']:g} | "
                         f"{m['wall_s']:.3f} | {m['ratio_to_winner']:.2f} | {m['tension']:.1e} |")
        for label in verdict.get("missing", []):
            lines.append(f"| {verdict['target']:g} | {label} | - | not reached | - | - |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "elastic_integrators.json")
    parser.add_argument("--runs", type=int, default=3, help="timed propagations per setting")
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--quick", action="store_true", help=f"rtol {QUICK_RTOLS} only")
    parser.add_argument("--cold", action="store_true",
                        help="a new empty compiled-code cache: build_s is each first compilation")
    args = parser.parse_args(argv)
    os.environ["TETHER_OCP_COMPILE"] = "1"  # compiled, as users run it (before the import)
    cold = tempfile.TemporaryDirectory(prefix="tether_ocp_elastic_") if args.cold else None
    if cold is not None:
        os.environ["TETHER_OCP_CACHE"] = cold.name
    import casadi
    import tether_ocp

    # loose tolerances are the point of a work-precision sweep; their errors are measured
    warnings.filterwarnings("ignore", category=tether_ocp.InaccurateRunWarning)
    rtols = QUICK_RTOLS if args.quick else RTOLS
    load_before, started = os.getloadavg()[0], time.perf_counter()
    cases = {}
    for case in args.cases:
        scenario = _scenario(tether_ocp, case, args.orbits)
        print(f"== {case}: {scenario.propagation.duration_s:.0f} s, outputs every "
              f"{scenario.propagation.output_step_s:g} s", flush=True)
        # the baseline: the scenario as shipped ("auto" at its default rtol)
        plan = [("auto", "auto", None), ("reference", *REFERENCE), ("cross-check", *CROSS_CHECK)]
        plan += [(method, method, rtol) for method in METHODS for rtol in rtols]
        rows, reference = [], None
        for label, method, rtol in plan:
            measured = _measure(tether_ocp, scenario, method, rtol, args.runs, CASES[case][2])
            row = {"label": label, "method": method,
                   "rtol": rtol if rtol is not None else scenario.propagation.rtol, **measured}
            if label == "reference":
                if "error" in row:
                    raise RuntimeError(f"{case}: the reference failed: {row['error']}")
                reference = row
            rows.append(row)
            if "error" in row:
                print(f"{case:10s} {label:12s} {method:12s} rtol {row['rtol']:.0e}: "
                      f"{row['error']}", flush=True)
        baseline = rows[0]["wall_s"]
        for row in rows:
            if "error" in row:
                continue
            row["ratio_to_auto"] = row["wall_s"] / baseline
            row["errors"] = _errors(row, reference)
            e = row["errors"]
            print(f"{case:10s} {row['label']:12s} {row['runs']:7s} rtol {row['rtol']:.0e}: "
                  f"{row['wall_s']:.3f} s ({row['ratio_to_auto']:.2f} x auto), {row['steps']} "
                  f"steps, tension {_g(e['tension'])}, peak "
                  f"{_g(e.get('peak', e['peak_sampled']))}, first slack "
                  f"{_g(e['first_slack_s'])} s, {e['snap_count']} snaps", flush=True)
        ref_run = reference["run"]
        ref_peak, ref_peak_t = _peak(ref_run)
        if reference["trajectory"] is not None:
            summary = reference["trajectory"].summary()
            ref_peak, ref_peak_t = summary["tension_peak_N"], summary["tension_peak_t_s"]
        cases[case] = {
            "scenario": CASES[case][0], "changes": CASES[case][1],
            "duration_s": scenario.propagation.duration_s,
            "output_step_s": scenario.propagation.output_step_s,
            "auto": {"runs": rows[0]["runs"], "rtol": rows[0]["rtol"]},
            "reference": {"method": REFERENCE[0], "rtol": REFERENCE[1],
                          "snap_count": sum(e.kind == "retaut" for e in ref_run.events),
                          "slack_t_s": ref_run.slack_t_s,
                          "tension_peak_N": ref_peak, "tension_peak_t_s": ref_peak_t,
                          "peak": ("summary (refined)" if reference["trajectory"] is not None
                                   else "largest sample"),
                          "tension_max_at_outputs_N": float(np.max(np.abs(ref_run.tension_N)))},
            "cross_check": {"method": CROSS_CHECK[0], "rtol": CROSS_CHECK[1],
                            "errors": rows[2].get("errors", rows[2].get("error"))},
            "rows": [_public(row) for row in rows],
            "equal_accuracy": [_fastest(rows, target) for target in TARGETS],
        }
    elapsed = time.perf_counter() - started
    sys.path.insert(0, str(HERE))
    from defaults import processor  # the host's description, as the defaults benchmark's

    results = {"host": {"python": platform.python_version(), "casadi": casadi.__version__,
                        "machine": platform.machine(), "processor": processor(),
                        "cpus": os.cpu_count(), "load_1min_before": load_before,
                        "load_1min_after": os.getloadavg()[0]},
               "package": {"path": str(Path(tether_ocp.__file__).parent),
                           "commit": _commit(Path(tether_ocp.__file__).parent)},
               "settings": {"runs": args.runs, "orbits": args.orbits, "rtols": list(rtols),
                            "cold_cache": args.cold, "TETHER_OCP_COMPILE": "1"},
               "benchmark_s": elapsed, "cases": cases}
    args.out.write_text(json.dumps(results, indent=1))
    print()
    for case, result in cases.items():
        rows = [row for row in result["rows"]]
        print(_table(case, rows, result["reference"]))
        print(f"\nauto runs {result['auto']['runs']} at rtol {result['auto']['rtol']:g}; "
              f"reference vs cross-check: {result['cross_check']['errors']}\n")
        print(_equal_table(case, result["equal_accuracy"]))
        print()
    print(f"benchmark {elapsed:.0f} s; wrote {args.out}")
    if cold is not None:
        cold.cleanup()
    return 0


def _commit(folder: Path) -> str | None:
    """The git commit of the package's checkout (with "+dirty" if its files differ)."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=folder,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


if __name__ == "__main__":
    sys.exit(main())
