"""What a newcomer waits for: every verb's first run on an empty cache, its warm run, and the
peak memory of either.

    python benchmarks/first_run.py [--out benchmarks/first_run.json] [--only VERB ...]

Each case is the command a user types, run as a process of its own: cold with
``TETHER_OCP_CACHE`` pointing at a new empty directory, then warm (the same command again on
the cache the cold run filled). Wall time is the whole process's, imports and IPOPT
included; the peak memory is the largest sum of the resident memory of the process and all
its children (the C compiler, the sweep's workers), sampled every 20 ms with psutil.
The targets are the issue's: deploy 60 s cold and 5 s warm, run 10 s, sensitivity 30 s,
envelope 60 s, the 100-sample sweep 60 s cold; 1.5 GB peak for all.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE.parent / "scenarios"

CASES = {  # verb: (arguments after tether-ocp, cold target s, warm target s)
    "run": (["run", str(SCENARIOS / "fig07_perturbed_baseline.toml"), "--summary"], 10.0, None),
    "correction": (["correction", str(SCENARIOS / "fig10_state_correction.toml"), "--summary"],
                   None, None),
    "deploy": (["deploy", str(SCENARIOS / "deploy_10m.toml"), "--summary"], 60.0, 5.0),
    "sensitivity": (["sensitivity", str(SCENARIOS / "fig07_perturbed_baseline.toml"),
                     "--summary"], 30.0, None),
    "envelope": (["envelope", str(SCENARIOS / "fig03_baseline_400km.toml"), "--plane", "angles",
                  "--summary"], 60.0, None),
    "sweep": (["sweep", str(SCENARIOS / "monte_carlo_perturbed_baseline.toml"),
               "--set", "uncertainty.samples=100"], 60.0, None),
}
PEAK_TARGET_MB = 1500.0
SAMPLE_S = 0.02


def measure(arguments: list[str], cache: Path) -> dict:
    """Wall time (s), peak memory of the process tree (MB), exit status and the longest
    silence on stderr (s: between the start, each message and the end) of one command."""
    env = {**os.environ, "TETHER_OCP_CACHE": str(cache)}
    env.pop("TETHER_OCP_COMPILE", None)
    start = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "tether_ocp.cli", *arguments], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               bufsize=1)
    messages: list[tuple[float, str]] = []
    reader = threading.Thread(target=lambda: messages.extend(
        (time.perf_counter(), line.rstrip()) for line in iter(process.stderr.readline, "")))
    reader.start()
    root, peak = psutil.Process(process.pid), 0
    while process.poll() is None:
        try:
            tree = [root, *root.children(recursive=True)]
            peak = max(peak, sum(_rss(member) for member in tree))
        except psutil.NoSuchProcess:
            pass
        time.sleep(SAMPLE_S)
    wall = time.perf_counter() - start
    reader.join()
    times = [start, *(t for t, _ in messages), start + wall]
    gaps = [later - earlier for earlier, later in zip(times, times[1:])]
    longest = max(range(len(gaps)), key=gaps.__getitem__)
    return {"wall_s": wall, "peak_mb": peak / 1e6, "exit": process.returncode,
            "longest_silence_s": gaps[longest],
            "silent_after": messages[longest - 1][1] if longest else "(the start)",
            "last_message": messages[-1][1] if messages else ""}


def _rss(process: psutil.Process) -> int:
    try:
        return process.memory_info().rss
    except psutil.NoSuchProcess:
        return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "first_run.json")
    parser.add_argument("--only", nargs="+", choices=tuple(CASES), metavar="VERB")
    args = parser.parse_args(argv)
    rows = {}
    for verb in args.only or CASES:
        arguments, cold_target, warm_target = CASES[verb]
        with tempfile.TemporaryDirectory(prefix="tether_ocp_first_run_") as folder:
            cold = measure(arguments, Path(folder))
            warm = measure(arguments, Path(folder))
        rows[verb] = {"command": "tether-ocp " + " ".join(Path(a).name if a.endswith(".toml")
                                                          else a for a in arguments),
                      "cold": cold, "warm": warm, "cold_target_s": cold_target,
                      "warm_target_s": warm_target, "peak_target_mb": PEAK_TARGET_MB}
        print(f"{verb:12s} cold {cold['wall_s']:6.1f} s {cold['peak_mb']:6.0f} MB  warm "
              f"{warm['wall_s']:6.1f} s {warm['peak_mb']:6.0f} MB  (exit {cold['exit']}, "
              f"{warm['exit']}); longest silence cold {cold['longest_silence_s']:.1f} s after "
              f"{cold['silent_after'][:60]!r}", flush=True)
    results = {"host": {"python": platform.python_version(), "machine": platform.machine(),
                        "cpus": os.cpu_count(), "load_1min": os.getloadavg()[0]},
               "cases": rows}
    if args.only is None:
        args.out.write_text(json.dumps(results, indent=1))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
