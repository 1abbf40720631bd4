"""Accuracy and time of each integrator at its default tolerance, 12 h of fig07 and fig05.

    python benchmarks/defaults.py [--out benchmarks/defaults.json] [--starts 16]

The table behind the choice of ``integrator = "auto"`` (README, "Choosing an integrator"):
for each integrator at the rtol a scenario that names none runs it at, the largest
centre-of-mass position error and the largest tension error relative to the peak, against
the package's best reference for the case (fig07: dop853 at rtol 1e-15; fig05: taylor at
rtol 1e-16, cross-checked against dop853 at 1e-15), and the wall time (median of 5 warm
compiled runs from the scenario's start).

The errors sit near round-off, where one run is a draw: each is measured from ``--starts``
initial states a few ulps apart (:func:`tether_ocp.analysis.roundoff.perturbed_starts`),
each against the reference from the same start, and on both of glibc's libm paths (the
script runs itself again with ``GLIBC_TUNABLES`` forcing the code a processor without FMA
takes); the table gives min, median and max over all of them, and per path.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import tether_ocp  # noqa: E402
from run import _ours  # noqa: E402  (the work-precision benchmark's timing of our runs)
from tether_ocp.analysis.roundoff import errors_over_starts, spread  # noqa: E402
from tether_ocp.integrators.registry import default_rtol  # noqa: E402

SCENARIOS = HERE.parent / "scenarios"
CASES = {  # scenario, reference (method, rtol), methods at their defaults
    "fig07_perturbed_12h": ("fig07_perturbed_baseline", ("dop853", 1e-15),
                            ("auto", "idas", "cvodes-adams", "dop853")),
    "fig05_point_mass_12h": ("fig05_beta20_alphadot", ("taylor", 1e-16),
                             ("auto", "idas", "cvodes-adams", "dop853", "taylor")),
}
CROSS_CHECK = ("dop853", 1e-15)
NO_FMA = "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-FMA4"
"""GLIBC_TUNABLES: libm's code paths of a processor without FMA (DESIGN.md)."""


def _settings(method: str, rtol: float) -> dict:
    integrator, _, cvodes_method = method.partition("-")
    settings = {"integrator": integrator, "rtol": rtol}
    return {**settings, "cvodes_method": cvodes_method} if cvodes_method else settings


def _rows(name: str, reference_method, methods) -> list[tuple[str, str, float]]:
    """(label, method, rtol) of each row: the methods at their default rtol, the cross-check."""
    rows = [(m, m, default_rtol(m.split("-")[0])) for m in methods]
    if reference_method != CROSS_CHECK:
        rows.append(("cross-check", *CROSS_CHECK))
    return rows


def _errors(starts: int) -> dict:
    """{case: {label: {"tension": [...], "centre_of_mass_m": [...]}}} on this process's libm."""
    out = {}
    for case, (name, reference_method, methods) in CASES.items():
        scenario = tether_ocp.load_scenario(SCENARIOS / f"{name}.toml").updated(
            {"propagation": {"duration_s": 43200.0}})
        reference = tether_ocp.Propagator(scenario.updated(
            {"propagation": _settings(*reference_method)}))
        out[case] = {}
        for label, method, rtol in _rows(name, reference_method, methods):
            chosen = scenario if method == "auto" else scenario.updated(
                {"propagation": _settings(method, rtol)})
            out[case][label] = errors_over_starts(tether_ocp.Propagator(chosen), reference,
                                                  starts)
            print(f"{case:22s} {label:12s}: tension {spread(out[case][label]['tension'])}",
                  file=sys.stderr, flush=True)
    return out


def _other_path(starts: int) -> dict:
    """:func:`_errors` from this script run again on libm's non-FMA path."""
    done = subprocess.run([sys.executable, __file__, "--errors-only", "--starts", str(starts)],
                          env={**os.environ, "GLIBC_TUNABLES": NO_FMA}, check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "defaults.json")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--starts", type=int, default=16)
    parser.add_argument("--errors-only", action="store_true",
                        help="print the errors of this libm path as JSON and stop")
    args = parser.parse_args(argv)
    if args.errors_only:
        print(json.dumps(_errors(args.starts)))
        return 0
    paths = {"host": _errors(args.starts), "no FMA": _other_path(args.starts)}
    cases = {}
    for case, (name, reference_method, methods) in CASES.items():
        scenario = tether_ocp.load_scenario(SCENARIOS / f"{name}.toml").updated(
            {"propagation": {"duration_s": 43200.0}})
        rows = []
        for label, method, rtol in _rows(name, reference_method, methods):
            if method == "auto":
                chosen = tether_ocp.simulate(scenario).info["integrator"]
                timed = _ours(scenario, chosen, rtol, args.runs)
            else:
                chosen, timed = method, _ours(scenario, method, rtol, args.runs)
            row = {"method": label, "runs": chosen, "rtol": rtol, "wall_s": timed["wall_s"],
                   "steps": timed["steps"], "starts": args.starts}
            for key in ("tension", "centre_of_mass_m"):
                per_path = {path: errors[case][label][key] for path, errors in paths.items()}
                row[key] = {"all": spread(sum(per_path.values(), [])),
                            **{path: spread(values) for path, values in per_path.items()}}
            rows.append(row)
            print(f"{case:22s} {label:12s} ({chosen:12s} rtol {rtol:.0e}): "
                  f"{timed['wall_s']:.4f} s, tension {row['tension']['all']}, "
                  f"centre of mass {row['centre_of_mass_m']['all']}", flush=True)
        cases[case] = {"reference": {"method": reference_method[0],
                                     "rtol": reference_method[1]}, "rows": rows}
    results = {"host": {"python": platform.python_version(), "machine": platform.machine(),
                        "processor": processor(), "no_fma_path": NO_FMA},
               "cases": cases}
    args.out.write_text(json.dumps(results, indent=1))
    print(f"wrote {args.out}")
    return 0


def processor() -> str:
    """The host's processor model and whether it has FMA (glibc's libm path)."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.processor()
    names = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")]
    flags = next((line for line in lines if line.startswith("flags")), "")
    return f"{names[0] if names else platform.processor()}, FMA {' fma ' in flags + ' '}"


if __name__ == "__main__":
    sys.exit(main())
