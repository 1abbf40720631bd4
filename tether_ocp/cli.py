"""Command line.

``tether-ocp run SCENARIO [--out PATH.csv|PATH.nc] [--plot PATH.png] [--summary]``
propagates a scenario; ``tether-ocp correction SCENARIO [--metric paper|mass]
[--plot PATH.png] [--summary]`` runs it without and with state correction and
plots the tether length and its error for both (the paper's Fig. 10);
``tether-ocp gallery DIR [--scenarios DIR] [--benchmark PATH.json]`` writes the key
figures as PNG; ``tether-ocp deploy SCENARIO [--out TRAJ.csv] [--profile PROFILE.csv]
[--plot PATH.png] [--baselines] [--closed-loop [--flight FLIGHT.csv]] [--summary]`` designs
the scenario's [deployment] with IPOPT and re-simulates it, and with ``--closed-loop`` flies
it open and closed loop on the scenario's own model.

Progress, messages and warnings (``tether-ocp: warning: ...``) go to stderr;
``--summary`` prints exactly one JSON object on stdout. Exit status: 0 done, 1 bad
input, failed integration or no deployment found, 3 the tether went slack and the run
stopped there (the trajectory up to that instant is still written), 4 the re-simulated
optimal deployment breaks a bound, or its tracked flight fails (its files are still
written).

The sensitivity studies: ``tether-ocp sensitivity SCENARIO [--out PATH.csv|PATH.nc]
[--plot PATH.png] [--summary]`` (dT/dq by forward sensitivities), ``tether-ocp envelope
SCENARIO --plane angles|rates [--margin-N X] [--directions K] [--out PATH.csv]
[--plot PATH.png]`` (the safe initial errors), ``tether-ocp sweep SCENARIO [--workers N]
[--scheduler tcp://HOST:PORT] [--out PATH.csv] [--plot PATH.png]`` (Monte Carlo over the
scenario's ``[uncertainty]``; its summary is always printed; exit status 130 when
interrupted, the rows so far kept for a rerun to resume).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from tether_ocp._version import __version__
from tether_ocp.analysis.envelope import PLANES
from tether_ocp.analysis.sensitivity import (DEFAULT_DERIVATIVE_INTEGRATOR, DEFAULT_WRT,
                                             DERIVATIVE_INTEGRATORS)
from tether_ocp.correction import CORRECTION_METRICS, CorrectionError
from tether_ocp.dynamics.knots import PROFILE_COLUMNS
from tether_ocp.deployment.verification import TRAJECTORY_COLUMNS
from tether_ocp.integrators.cache import CacheError
from tether_ocp.integrators.base import IntegrationError
from tether_ocp.scenario import ScenarioError, load_scenario, parse_override
from tether_ocp.scenario.build import deep_merge
from tether_ocp.simulation import SlackTetherError, compare_correction, simulate

EXIT_OK, EXIT_ERROR, EXIT_SLACK, EXIT_VIOLATED, EXIT_INTERRUPTED = 0, 1, 3, 4, 130
CACHE_ACTIONS = ("info", "prune", "clear")
OUTPUT_SUFFIXES = (".csv", ".nc")
_USER_ERRORS = (ScenarioError, SlackTetherError, IntegrationError, CorrectionError, CacheError)


def _user_errors() -> tuple[type[Exception], ...]:
    """The errors reported as a message (exit status 1), the sweep's among them: imported
    when an error is raised, not by every run (the sweep's executors import multiprocessing
    and concurrent.futures, 12 ms)."""
    from tether_ocp.analysis.executors import ExecutorError
    from tether_ocp.analysis.sweep import SweepError

    return (*_USER_ERRORS, SweepError, ExecutorError)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tether-ocp", description="Dynamics of short tethered satellite systems."
    )
    parser.add_argument("--version", action="version", version=f"tether-ocp {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="propagate a scenario file",
                              description="Propagate a scenario (TOML) and write its results.")
    run.add_argument("scenario", type=Path, help="scenario TOML file")
    run.add_argument("--out", type=Path, help="write the trajectory table (.csv or .nc)")
    run.add_argument("--summary", action="store_true",
                     help="print the summary as one JSON object on stdout")
    run.add_argument("--continue-on-slack", action="store_true",
                     help="propagate past a slack tether instead of stopping there")
    compare = commands.add_parser(
        "correction", help="compare a scenario without and with state correction",
        description="Run a scenario without and with state correction (paper Fig. 10).")
    compare.add_argument("scenario", type=Path, help="scenario TOML file")
    compare.add_argument("--metric", choices=CORRECTION_METRICS,
                         help="correction metric (default: the scenario's, else paper)")
    compare.add_argument("--summary", action="store_true",
                         help='print {"without": {...}, "with": {...}} as one JSON object')
    gallery = commands.add_parser(
        "gallery", help="write the gallery of key figures as PNG",
        description="Regenerate the key figures (the paper's Figs. 3-10 and the package's "
                    "own) as PNG files in DIR.")
    gallery.add_argument("directory", type=Path, help="where the PNG files go")
    gallery.add_argument("--scenarios", type=Path, default=Path("scenarios"),
                         help="the shipped scenario files (default: ./scenarios)")
    gallery.add_argument("--benchmark", type=Path,
                         default=Path("benchmarks") / "work_precision.json",
                         help="benchmark result to plot as the work-precision figure "
                              "(default: benchmarks/work_precision.json, skipped if absent)")
    gallery.add_argument("--only", nargs="+", metavar="NAME",
                         help="make only these figures (file stems, e.g. paper_fig05 deployment)")
    deploy = commands.add_parser(
        "deploy", help="design the optimal deployment of a scenario's [deployment] table",
        description="Design the deployment profile of the scenario's [deployment] table "
                    "with IPOPT and re-simulate it with the full model (IDAS).")
    deploy.add_argument("scenario", type=Path, help="scenario TOML file with [deployment]")
    deploy.add_argument("--out", type=Path, help="write the re-simulated deployment (.csv): "
                        + ", ".join(TRAJECTORY_COLUMNS))
    deploy.add_argument("--profile", type=Path, help="write the optimal knots (.csv), the "
                        "[tether] profile format: " + ", ".join(PROFILE_COLUMNS))
    deploy.add_argument("--baselines", action="store_true",
                        help="also propagate the constant-deceleration and tension-law "
                             "baselines over the horizon and report them (--plot implies it)")
    deploy.add_argument("--closed-loop", action="store_true",
                        help="also track the optimum with the [control] law and fly it open "
                             "and closed loop on the scenario's own model (the design on "
                             "[control] design_forces); exit 0 only if the closed loop "
                             "succeeds")
    deploy.add_argument("--flight", type=Path,
                        help="with --closed-loop, write the closed loop's flight (.csv): "
                             "t_s, length_m, length_rate_m_s, length_accel_m_s2, tension_N, "
                             "alpha_deg, beta_deg, alpha_dot_rad_s, beta_dot_rad_s, "
                             "correction_m_s3, saturated")
    deploy.add_argument("--summary", action="store_true",
                        help="print the summary as one JSON object on stdout")
    cache = commands.add_parser(
        "cache", help="the cache of compiled code: its size, or remove old or all entries",
        description="info: the cache's size, entries and oldest entry; prune: remove what "
                    "no current key can reach (older package builds, failed writes); "
                    "clear: remove everything. The cache keeps within "
                    "TETHER_OCP_CACHE_MAX_MB (default 1000) by itself.")
    cache.add_argument("action", choices=CACHE_ACTIONS)
    cache.add_argument("--summary", action="store_true",
                       help="print what was found or removed as one JSON object on stdout")
    for sub in (run, compare, deploy, *_analysis_parsers(commands)):
        sub.add_argument("--plot", type=Path, help="write the plot (PNG): tension and "
                         "libration for run, tether length and its error for correction, "
                         "length, rate, tension and alpha against the baselines for deploy, "
                         "the derivatives for sensitivity, the safe region for envelope, the "
                         "histogram of the minimum tension for sweep")
        sub.add_argument("--set", dest="overrides", action="append", default=[],
                         metavar="TABLE.KEY=VALUE",
                         help="override a scenario value, e.g. propagation.duration_s=3600 "
                              "(repeatable)")
    return parser


def _analysis_parsers(commands) -> list[argparse.ArgumentParser]:
    """The parsers of the sensitivity studies (sensitivity, envelope, sweep)."""
    sensitivity = commands.add_parser(
        "sensitivity", help="derivatives of the tension with respect to the initial libration",
        description="dT/dq at every output time and of the minimum tension, by forward "
                    "sensitivities of CVODES/IDAS.")
    sensitivity.add_argument("--out", type=Path, help="write the table (.csv or .nc)")
    sensitivity.add_argument("--summary", action="store_true",
                             help="print the summary as one JSON object on stdout")
    sensitivity.add_argument("--wrt", action="append", metavar="NAME",
                             help="a scenario value to differentiate with respect to, e.g. "
                                  "m2_kg (repeatable; default: " + ", ".join(DEFAULT_WRT) + ")")
    sensitivity.add_argument("--integrator", choices=DERIVATIVE_INTEGRATORS,
                             default=DEFAULT_DERIVATIVE_INTEGRATOR,
                             help="integrator of the derivatives (default: %(default)s)")
    envelope = commands.add_parser(
        "envelope", help="the safe envelope of initial libration errors",
        description="Along each direction of a plane about the scenario's libration, the "
                    "smallest error at which the minimum tension reaches the margin.")
    envelope.add_argument("--plane", choices=tuple(PLANES), required=True)
    envelope.add_argument("--margin-N", dest="margin_N", type=_non_negative, default=0.0,
                          metavar="X", help="tension margin, N (default 0: slack)")
    envelope.add_argument("--directions", type=_positive_int, default=36, metavar="K",
                          help="number of directions (default 36: every 10 deg)")
    envelope.add_argument("--max-magnitude", type=float, metavar="X",
                          help="scan each ray out to X (deg or rad/s; default 180 deg, 20 n)")
    envelope.add_argument("--scan-step", type=float, metavar="X",
                          help="scan step (deg or rad/s; default 5 deg, n/2)")
    envelope.add_argument("--out", type=Path, help="write the table (.csv)")
    envelope.add_argument("--summary", action="store_true",
                          help="print the summary as one JSON object on stdout")
    sweep = commands.add_parser(
        "sweep", help="Monte Carlo over the scenario's [uncertainty]",
        description="Propagate every sample of the scenario's [uncertainty] table; print the "
                    "distribution of the minimum tension and the probability of slack. On a "
                    "scenario with [deployment]: fly each sample open and closed loop "
                    "([control]) and print each loop's probability of success.")
    sweep.add_argument("--workers", type=_positive_int, metavar="N",
                       help="local worker processes (default: every local core)")
    sweep.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on this Dask distributed scheduler instead")
    sweep.add_argument("--out", type=Path,
                       help="write the rows (.csv) as samples finish; rerun to resume")
    parsers = [sensitivity, envelope, sweep]
    for sub in parsers:
        sub.add_argument("scenario", type=Path, help="scenario TOML file")
    return parsers


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text}: must be >= 0")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text}: must be >= 1")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tether-ocp`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    _say_what_is_built()
    plot = getattr(args, "plot", None)
    if plot is not None and plot.suffix != ".png":
        return _fail(f"--plot {plot}: must end in .png")
    with warnings.catch_warnings():
        warnings.showwarning = _warn  # one line each, without the source location
        try:
            return {"run": _run, "correction": _correction, "deploy": _deploy,
                    "sensitivity": _sensitivity, "envelope": _envelope, "sweep": _sweep,
                    "gallery": _gallery, "cache": _cache}[args.command](args)
        except _user_errors() as err:  # evaluated when an exception is raised
            return _fail(str(err))


def _load(args: argparse.Namespace):
    """The scenario with every ``--set`` merged in and validated together (a key that needs
    another, such as an elastic line's stiffness, may come in a later one)."""
    changes: dict = {}
    for text in args.overrides:
        deep_merge(changes, parse_override(text))
    return load_scenario(args.scenario, changes or None)


class _Progress(logging.Handler):
    """The package's log records as progress messages: one line each on stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        _progress(record.getMessage())


def _say_what_is_built() -> None:
    """The package's own log (what is being compiled, and how long it took) on stderr."""
    logger = logging.getLogger("tether_ocp")
    if not any(isinstance(handler, _Progress) for handler in logger.handlers):
        logger.addHandler(_Progress())
    logger.setLevel(logging.INFO)


def _progress(message: str) -> None:
    print(message, file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
    if not _suffix_ok(args.out, OUTPUT_SUFFIXES):
        return _unknown_output(args.out)
    scenario = _load(args)
    if scenario.deployment is not None and scenario.tether.profile is None:
        _progress(f"note: [deployment] is designed by `tether-ocp deploy`; run propagates the "
                  f"tether as [tether] gives it ({scenario.tether.length_m:g} m)")
    trajectory = simulate(scenario, on_slack="continue" if args.continue_on_slack else None,
                          progress=_progress)
    _write(args.out, trajectory.to_csv if _suffix_ok(args.out, (".csv",))
           else trajectory.to_netcdf)
    if args.plot is not None:
        from tether_ocp.plots import plot_trajectory

        _write(args.plot, lambda path: plot_trajectory(trajectory, path))
    print(trajectory.message, file=sys.stderr)
    if args.summary:
        print(json.dumps(trajectory.summary()))
    return EXIT_SLACK if trajectory.status == "slack" else EXIT_OK


def _correction(args: argparse.Namespace) -> int:
    scenario = _load(args)
    runs = compare_correction(scenario, args.metric, progress=_progress)
    if args.plot is not None:
        from tether_ocp.plots import plot_correction_comparison

        _write(args.plot, lambda path: plot_correction_comparison(runs["without"],
                                                                  runs["with"], path))
    for label, trajectory in runs.items():
        summary = trajectory.summary()
        print(f"{label} correction: max length error {summary['length_error_max_m']:.3g} m, "
              f"energy drift {summary['energy_rel_drift']}, wall {summary['wall_s']:.3f} s",
              file=sys.stderr)
    if args.summary:
        print(json.dumps({label: trajectory.summary() for label, trajectory in runs.items()}))
    return EXIT_OK


def _gallery(args: argparse.Namespace) -> int:
    from tether_ocp.gallery import make_gallery

    if not args.scenarios.is_dir():
        return _fail(f"--scenarios {args.scenarios}: not a directory (run from the project's "
                     "root, or name the folder of the shipped scenarios)")
    benchmark = args.benchmark if args.benchmark.is_file() else None
    if benchmark is None:
        print(f"{args.benchmark}: no benchmark result, work-precision figure skipped",
              file=sys.stderr)
    try:
        make_gallery(args.directory, args.scenarios, benchmark, progress=_progress,
                     only=args.only)
    except KeyError as err:
        return _fail(f"--only: {err.args[0]}")
    return EXIT_OK


def _cache(args: argparse.Namespace) -> int:
    from tether_ocp.integrators import cache

    if args.action == "clear":
        size = cache.info().size_bytes
        cache.clear()
        print(f"removed {cache.cache_dir()} ({size / 1e6:.1f} MB)", file=sys.stderr)
        summary = {"removed_bytes": size}
    elif args.action == "prune":
        before = cache.info().size_bytes
        removed = cache.prune()
        freed = before - cache.info().size_bytes
        print(f"removed {len(removed)} unreachable entries or folders ({freed / 1e6:.1f} MB) "
              f"from {cache.cache_dir()}", file=sys.stderr)
        summary = {"removed": [str(path) for path in removed], "removed_bytes": freed}
    else:
        found = cache.info()
        oldest = ("none" if found.oldest_use is None else time.strftime(
            "%Y-%m-%d %H:%M UTC", time.gmtime(found.oldest_use)))
        cap = ("no cap" if found.max_bytes == float("inf")
               else f"cap {found.max_bytes / 1e6:.0f} MB")
        print(f"{found.directory}: {found.size_bytes / 1e6:.1f} MB in {found.entries} "
              f"entries ({cap}); oldest entry last used {oldest}", file=sys.stderr)
        print(f"this package build: {found.current_build_bytes / 1e6:.1f} MB in "
              f"{found.current_build_entries} entries; {found.other_builds} other builds"
              + (" (`tether-ocp cache prune` removes them)" if found.other_builds else ""),
              file=sys.stderr)
        summary = {"directory": str(found.directory), "size_bytes": found.size_bytes,
                   "entries": found.entries, "oldest_use_s": found.oldest_use,
                   "current_build_bytes": found.current_build_bytes,
                   "current_build_entries": found.current_build_entries,
                   "other_builds": found.other_builds,
                   "max_bytes": None if found.max_bytes == float("inf") else found.max_bytes}
    if args.summary:
        print(json.dumps(summary))
    return EXIT_OK


def _sensitivity(args: argparse.Namespace) -> int:
    from tether_ocp.analysis.sensitivity import tension_sensitivity

    if not _suffix_ok(args.out, OUTPUT_SUFFIXES):
        return _unknown_output(args.out)
    result = tension_sensitivity(_load(args), args.wrt or DEFAULT_WRT,
                                 integrator=args.integrator, progress=_progress)
    _write(args.out, result.to_csv if _suffix_ok(args.out, (".csv",)) else result.to_netcdf)
    _plot(args.plot, "plot_sensitivity", result)
    print(f"minimum tension {result.minimum.tension_N:.6g} N at t = {result.minimum.t_s:.3f} s; "
          + ", ".join(f"dTmin/d{name} = {value:.4g}"
                      for name, value in result.minimum_derivatives.items()), file=sys.stderr)
    if args.summary:
        print(json.dumps(result.summary()))
    return EXIT_OK


def _envelope(args: argparse.Namespace) -> int:
    from tether_ocp.analysis.envelope import safe_envelope

    if not _suffix_ok(args.out, (".csv",)):
        return _fail(f"--out {args.out}: the envelope is written as .csv")
    envelope = safe_envelope(_load(args), args.plane, margin_N=args.margin_N,
                             directions=args.directions, max_magnitude=args.max_magnitude,
                             scan_step=args.scan_step, progress=True)
    _write(args.out, envelope.to_csv)
    _plot(args.plot, "plot_envelope", envelope)
    summary = envelope.summary()
    print(f"safe {args.plane}: limit {summary['magnitude_min']} to {summary['magnitude_max']} "
          f"{envelope.unit} over {args.directions} directions"
          + (f", none found up to {envelope.max_magnitude:g} {envelope.unit} along "
             f"{summary['open_directions_deg']} deg" if summary["open_directions_deg"] else ""),
          file=sys.stderr)
    if args.summary:
        print(json.dumps(summary))
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from tether_ocp.analysis.executors import DaskExecutor, LocalExecutor
    from tether_ocp.analysis.sweep import CONFIDENCE, run_sweep

    if not _suffix_ok(args.out, (".csv",)):
        return _fail(f"--out {args.out}: the sweep is written as .csv")
    if args.scheduler is not None and args.workers is not None:
        return _fail("--workers is for the local cores; a Dask cluster has its own workers")
    scenario = _load(args)
    if scenario.deployment is not None and args.plot is not None:
        return _fail("--plot: a deployment's closed-loop sweep has no plot; use --out")
    executor = (DaskExecutor(args.scheduler) if args.scheduler is not None
                else LocalExecutor(args.workers))
    if scenario.deployment is not None:
        return _closed_loop_sweep(args, scenario, executor)
    try:
        result = run_sweep(scenario, out=args.out, executor=executor, progress=True)
    except KeyboardInterrupt:
        kept = f"; the finished rows are in {args.out}: rerun to resume" if args.out else ""
        print(f"tether-ocp: interrupted{kept}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if isinstance(executor, DaskExecutor):
            executor.close()
    summary = result.summary()
    if args.out is not None:  # written as the samples finished
        print(f"wrote {args.out}", file=sys.stderr)
    _plot(args.plot, "plot_sweep", result)
    interval = summary[f"slack_probability_ci{round(100 * CONFIDENCE)}"]
    print(f"slack in {summary['slack_samples']} of {summary['evaluated']} samples: probability "
          f"{summary['slack_probability']:.4g} [{interval[0]:.4g}, {interval[1]:.4g}] "
          f"({round(100 * CONFIDENCE)} %)", file=sys.stderr)
    if result.failed:
        first = min(result.failed)
        print(f"tether-ocp: warning: {len(result.failed)} samples failed (tension_min_N nan), "
              f"e.g. sample {first}: {result.failed[first]}", file=sys.stderr)
    print(json.dumps(summary))
    return EXIT_OK


def _closed_loop_sweep(args: argparse.Namespace, scenario, executor) -> int:
    from tether_ocp.analysis.closed_loop_sweep import run_closed_loop_sweep
    from tether_ocp.analysis.executors import DaskExecutor
    from tether_ocp.analysis.sweep import CONFIDENCE
    from tether_ocp.deployment.closed_loop import DesignNotVerifiedError

    try:
        result = run_closed_loop_sweep(scenario, executor=executor, progress=True)
    except DesignNotVerifiedError as err:
        return _fail(str(err))
    finally:
        if isinstance(executor, DaskExecutor):
            executor.close()
    _write(args.out, result.to_csv)
    summary = result.summary()
    level = round(100 * CONFIDENCE)
    for loop in ("open", "closed"):
        figures = summary[loop]
        low, high = figures[f"success_probability_ci{level}"]
        print(f"{loop} loop: success in {figures['successes']} of {summary['samples']} samples: "
              f"probability {figures['success_probability']:.4g} [{low:.4g}, {high:.4g}] "
              f"({level} %)", file=sys.stderr)
    print(json.dumps(summary))
    return EXIT_OK


def _suffix_ok(path: Path | None, suffixes: tuple[str, ...]) -> bool:
    return path is None or path.suffix in suffixes


def _unknown_output(path: Path) -> int:
    return _fail(f"--out {path}: unknown file type {path.suffix!r}; use "
                 + " or ".join(OUTPUT_SUFFIXES))


def _write(path: Path | None, writer: Callable[[Path], None]) -> None:
    """writer(path) if a path was given, and say so on stderr."""
    if path is not None:
        writer(path)
        print(f"wrote {path}", file=sys.stderr)


def _plot(path: Path | None, name: str, *data) -> None:
    """tether_ocp.analysis.plots.<name>(*data, path) if a plot was asked for (matplotlib is
    imported only then)."""
    if path is not None:
        from tether_ocp.analysis import plots

        _write(path, lambda target: getattr(plots, name)(*data, target))


def _deploy(args: argparse.Namespace) -> int:
    from tether_ocp.deployment.baselines import evaluate_baselines
    from tether_ocp.deployment.solve import optimize_deployment

    for option, path in (("--out", args.out), ("--profile", args.profile),
                         ("--flight", args.flight)):
        if not _suffix_ok(path, (".csv",)):
            return _fail(f"{option} {path}: must end in .csv")
    if args.flight is not None and not args.closed_loop:
        return _fail("--flight needs --closed-loop")
    if args.closed_loop:
        return _closed_loop(args)
    result = optimize_deployment(_load(args), progress=_progress)
    summary = result.summary()
    if not result.solved:
        if args.summary:
            print(json.dumps(summary))
        return _fail(result.message)
    _write(args.profile, result.profile.to_csv)
    _write(args.out, result.to_csv)
    if args.baselines or args.plot is not None:
        baselines = evaluate_baselines(result.problem, progress=_progress)
        for baseline in baselines:
            print(baseline.message, file=sys.stderr)
        summary["baselines"] = [baseline.summary() for baseline in baselines]
        if args.plot is not None:
            from tether_ocp.deployment.plots import plot_deployment

            _write(args.plot, lambda path: plot_deployment(result, baselines, path))
    print(result.message, file=sys.stderr)
    if args.summary:
        print(json.dumps(summary))
    return EXIT_OK if result.status == "verified" else EXIT_VIOLATED


def _closed_loop(args: argparse.Namespace) -> int:
    from tether_ocp.deployment.closed_loop import DesignNotVerifiedError, fly_closed_loop

    try:
        result = fly_closed_loop(_load(args), progress=_progress)
    except DesignNotVerifiedError as err:
        return _fail(str(err))
    _write(args.profile, result.design.profile.to_csv)
    _write(args.out, result.design.to_csv)
    _write(args.flight, result.closed_loop.to_csv)
    print(result.design.message, file=sys.stderr)
    for line in (result.open_loop.message, result.closed_loop.message, result.solve_message):
        if line:
            print(line, file=sys.stderr)
    if args.summary:
        print(json.dumps({"design": result.design.summary(), **result.summary()}))
    return EXIT_OK if result.closed_loop.success else EXIT_VIOLATED


def _warn(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"tether-ocp: warning: {message}", file=sys.stderr)


def _fail(message: str) -> int:
    print(f"tether-ocp: error: {message}", file=sys.stderr)
    return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
