"""Command line: ``tether-ocp run SCENARIO [--out PATH.csv|PATH.nc] [--plot PATH.png] [--summary]``.

Progress and messages go to stderr; ``--summary`` prints exactly one JSON object
on stdout. Exit status: 0 done, 1 bad input or failed integration, 3 the tether
went slack and the run stopped there (the trajectory up to that instant is still
written).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_OK, EXIT_ERROR, EXIT_SLACK = 0, 1, 3
OUTPUT_SUFFIXES = (".csv", ".nc")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tether-ocp", description="Dynamics of short tethered satellite systems."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="propagate a scenario file",
                              description="Propagate a scenario (TOML) and write its results.")
    run.add_argument("scenario", type=Path, help="scenario TOML file")
    run.add_argument("--out", type=Path, help="write the trajectory table (.csv or .nc)")
    run.add_argument("--plot", type=Path, help="write a PNG plot of tension and libration")
    run.add_argument("--summary", action="store_true",
                     help="print the summary as one JSON object on stdout")
    run.add_argument("--set", dest="overrides", action="append", default=[],
                     metavar="TABLE.KEY=VALUE",
                     help="override a scenario value, e.g. propagation.duration_s=3600 "
                          "(repeatable)")
    run.add_argument("--continue-on-slack", action="store_true",
                     help="propagate past a slack tether instead of stopping there")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tether-ocp`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    return _run(args)


def _run(args: argparse.Namespace) -> int:
    from tether_ocp.integration import IntegrationError
    from tether_ocp.scenario import ScenarioError, load_scenario, parse_override
    from tether_ocp.simulation import SlackTetherError, simulate

    if args.out is not None and args.out.suffix not in OUTPUT_SUFFIXES:
        return _fail(f"--out {args.out}: unknown file type {args.out.suffix!r}; use "
                     + " or ".join(OUTPUT_SUFFIXES))
    if args.plot is not None and args.plot.suffix != ".png":
        return _fail(f"--plot {args.plot}: must end in .png")
    try:
        scenario = load_scenario(args.scenario)
        for text in args.overrides:
            scenario = scenario.updated(parse_override(text))
        trajectory = simulate(
            scenario, on_slack="continue" if args.continue_on_slack else None,
            progress=lambda message: print(message, file=sys.stderr),
        )
    except (ScenarioError, SlackTetherError, IntegrationError) as err:
        return _fail(str(err))

    if args.out is not None:
        writer = trajectory.to_csv if args.out.suffix == ".csv" else trajectory.to_netcdf
        writer(args.out)
        print(f"wrote {args.out}", file=sys.stderr)
    if args.plot is not None:
        from tether_ocp.plots import plot_trajectory

        plot_trajectory(trajectory, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    print(trajectory.message, file=sys.stderr)
    if args.summary:
        print(json.dumps(trajectory.summary()))
    return EXIT_SLACK if trajectory.status == "slack" else EXIT_OK


def _fail(message: str) -> int:
    print(f"tether-ocp: error: {message}", file=sys.stderr)
    return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
