"""Monte Carlo sweeps of the initial libration: every sample propagated, its minimum and peak
tension and slack time recorded, the distribution and the probability of slack reported.

A sample is drawn from the scenario's seed and its index alone (:mod:`.uncertainty`) and
propagated by a worker's :class:`~tether_ocp.simulation.Propagator`, built once per worker
process and reused for all its samples (the compiled integrators take each sample's state
scales as parameters), exactly as :func:`tether_ocp.simulate` would propagate the scenario
with the sample's libration: the same settings, the scenario's ``on_slack``, the minimum of
the continuous tension and its maximum (:func:`tether_ocp.tension.tension_extreme`; for a
line that carries on through slack, a snap's peak and the total time slack). A rigid
tether slack at release is slack at t = 0 with its initial tension as minimum. Results are
therefore bit-identical on any executor and worker count (for workers that run the same
build: same CasADi, compiler and cache).

Rows are appended to the ``out`` CSV as samples finish; ``out.sweep.json`` records the
scenario, its fingerprint and the seed, so a rerun with the same ``out`` computes only the
missing samples (and checks that the finished ones are those samples), and refuses a file
written for another scenario or seed. At the end the file is rewritten in sample order.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tether_ocp.analysis.executors import LocalExecutor
from tether_ocp.analysis.uncertainty import draw
from tether_ocp.analysis.values import LIBRATION_VALUES, StudyValues, nominal_libration
from tether_ocp.correction import CorrectionError
from tether_ocp.events import slack_time
from tether_ocp.integrators.base import IntegrationError
from tether_ocp.scenario import Scenario
from tether_ocp.simulation import Propagator

COLUMNS = ("sample", *LIBRATION_VALUES, "tension_min_N", "slack_t_s", "tension_peak_N",
           "slack_total_s")
"""The sweep table's columns: ``slack_t_s`` is nan for a sample that stays taut, the tensions
nan for one whose integration failed, ``slack_total_s`` (the time slack in all) nan for the
rigid line, whose run ends at its first slack."""

CONFIDENCE = 0.95
"""Level of the interval given for the probability of slack (Clopper-Pearson, exact)."""


class SweepError(RuntimeError):
    """The sweep cannot run: no uncertainty model, or an ``out`` file it must not touch."""


@dataclass(frozen=True)
class SweepJob:
    """What a worker needs: the scenario and its fingerprint (its cache key)."""

    scenario: Scenario
    fingerprint: str


@dataclass(frozen=True)
class SampleResult:
    """One sample: its index, initial libration (scenario units), minimum tension (N), first
    slack time (s, None if taut), peak tension (N) and time slack in all (s, nan for the
    rigid line); ``error`` says why its integration failed."""

    sample: int
    values: dict[str, float]
    tension_min_N: float
    slack_t_s: float | None
    tension_peak_N: float = math.nan
    slack_total_s: float = math.nan
    error: str | None = None

    def row(self) -> list[str]:
        numbers = [*(self.values[name] for name in LIBRATION_VALUES), self.tension_min_N,
                   math.nan if self.slack_t_s is None else self.slack_t_s,
                   self.tension_peak_N, self.slack_total_s]
        return [str(self.sample), *(f"{value:.17g}" for value in numbers)]


class _SampleModel:
    """A worker's model of one scenario: its propagator and its study values."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.propagator = Propagator(scenario)
        self.values = StudyValues(scenario, self.propagator.model)
        self.nominal = nominal_libration(scenario)

    def evaluate(self, index: int) -> SampleResult:
        values = draw(self.scenario.uncertainty, self.nominal, index)
        model, propagator = self.propagator.model, self.propagator
        x0, p = self.values.initial(values)
        tension0 = float(model.tension(0.0, x0, p))
        if model.slack_is_terminal and not tension0 > 0:
            return SampleResult(index, values, tension0, 0.0, tension0)
        try:
            run = propagator.run(x0, p, on_slack=self.scenario.propagation.on_slack)
        except (IntegrationError, CorrectionError) as err:
            return SampleResult(index, values, math.nan, None, error=str(err))
        slack = (math.nan if model.slack_is_terminal
                 else slack_time(run.events, float(run.times[-1])))
        return SampleResult(index, values, run.tension_extreme(model, p).tension_N,
                            run.slack_t_s, run.tension_extreme(model, p, largest=True).tension_N,
                            slack)


_WORKER = threading.local()  # each worker thread keeps the model of its last scenario


def evaluate_sample(job: SweepJob, index: int) -> SampleResult:
    """Sample ``index`` of the job's sweep, on the model this worker built for it."""
    cached = getattr(_WORKER, "model", None)
    if cached is None or cached[0] != job.fingerprint:
        _WORKER.model = (job.fingerprint, _SampleModel(job.scenario))
    return _WORKER.model[1].evaluate(index)


def fingerprint(scenario: Scenario) -> str:
    """What makes two sweeps the same: the validated scenario but its description and the
    number of samples (a sweep can be extended), hashed."""
    raw = {key: value for key, value in scenario.raw.items() if key != "description"}
    raw["uncertainty"] = {k: v for k, v in raw["uncertainty"].items() if k != "samples"}
    return hashlib.sha256(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class SweepResult:
    """All samples of a sweep, in sample order.

    Attributes
    ----------
    scenario : the scenario's name.
    samples : (n,) sample indices.
    values : name -> (n,) the initial libration of each sample (scenario units).
    tension_min_N : (n,) minimum tension, N (nan: the integration failed).
    slack_t_s : (n,) first slack time, s (nan: taut).
    tension_peak_N : (n,) peak tension, N.
    slack_total_s : (n,) time slack in all, s (nan for the rigid line).
    failed : sample -> why its integration failed.
    info : seed, computed (this run), resumed (from the file), executor, workers, wall_s.
    """

    scenario: str
    samples: np.ndarray
    values: dict[str, np.ndarray]
    tension_min_N: np.ndarray
    slack_t_s: np.ndarray
    tension_peak_N: np.ndarray
    slack_total_s: np.ndarray
    failed: dict[int, str] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def slack(self) -> np.ndarray:
        """(n,) whether each sample went slack."""
        return np.isfinite(self.slack_t_s)

    def summary(self) -> dict[str, Any]:
        """The distributions of the minimum and peak tension (and of the time slack, for a
        line that carries on through slack) and the probability of slack with its
        :data:`CONFIDENCE` interval, as a JSON-ready dict."""
        ok = np.isfinite(self.tension_min_N)
        slack = self.slack[ok]
        n, k = int(ok.sum()), int(slack.sum())
        low, high = binomial_interval(k, n)
        through = bool(np.any(np.isfinite(self.slack_total_s[ok])))
        return {
            "scenario": self.scenario, "samples": int(self.samples.size), "evaluated": n,
            "failed": sorted(self.failed), "tension_min_N": _distribution(self.tension_min_N[ok]),
            "tension_peak_N": _distribution(self.tension_peak_N[ok]),
            "slack_total_s": _distribution(self.slack_total_s[ok]) if through else None,
            "slack_samples": k, "slack_probability": k / n if n else None,
            f"slack_probability_ci{round(100 * CONFIDENCE)}": [low, high],
            "slack_t_s_min": float(self.slack_t_s[self.slack].min()) if k else None,
            **self.info,
        }


def _distribution(values: np.ndarray) -> dict[str, float] | None:
    """Mean, standard deviation, extremes and quantiles of the values (None if there are none)."""
    if values.size == 0:
        return None
    quantiles = (0.01, 0.05, 0.5, 0.95, 0.99)
    return {"mean": float(values.mean()),
            "std": float(values.std(ddof=1)) if values.size > 1 else 0.0,
            "min": float(values.min()), "max": float(values.max()),
            **{f"p{round(100 * q):02d}": float(np.quantile(values, q)) for q in quantiles}}


def binomial_interval(hits: int, samples: int, confidence: float = CONFIDENCE
                      ) -> tuple[float | None, float | None]:
    """Clopper-Pearson interval of a binomial probability: ``hits`` of ``samples``."""
    from scipy.stats import beta as beta_distribution  # slow to import: only when needed

    if samples == 0:
        return None, None
    tail = 0.5 * (1.0 - confidence)
    low = 0.0 if hits == 0 else float(beta_distribution.ppf(tail, hits, samples - hits + 1))
    high = (1.0 if hits == samples
            else float(beta_distribution.ppf(1.0 - tail, hits + 1, samples - hits)))
    return low, high


def run_sweep(scenario: Scenario, *, out: str | os.PathLike | None = None,
              executor: Any = None, progress: bool = False) -> SweepResult:
    """Propagate every sample of the scenario's ``[uncertainty]``.

    Parameters
    ----------
    scenario : a scenario with an ``[uncertainty]`` table.
    out : CSV file of the rows, written as samples finish (see the module docstring for
        resuming); None keeps them in memory only.
    executor : :class:`~.executors.LocalExecutor` (default: every local core) or
        :class:`~.executors.DaskExecutor`.
    progress : show a progress bar on stderr.

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepError : no ``[uncertainty]``, or ``out`` belongs to another sweep.
    """
    uncertainty = scenario.uncertainty
    if uncertainty is None:
        raise SweepError(f"{scenario.source}: no [uncertainty] table: add one, e.g. samples = "
                         '1000, seed = 1, alpha_deg = { dist = "normal", sd = 5.0 }')
    start = time.perf_counter()
    executor = executor or LocalExecutor()
    job = SweepJob(scenario, fingerprint(scenario))
    table = _SweepFile(Path(out), job) if out is not None else None
    finished = table.resume() if table is not None else {}
    todo = [k for k in range(uncertainty.samples) if k not in finished]
    results = dict(finished)
    if todo:  # compiled (or loaded) here once, where it says so, for the workers to load
        Propagator(scenario).build()
    from tqdm import tqdm  # imported by the study, not by every command line run

    bar = tqdm(total=uncertainty.samples, initial=len(finished), unit="sample", file=sys.stderr,
               disable=not progress, desc=scenario.name)
    try:
        for result in executor.map_unordered(evaluate_sample, job, todo):
            results[result.sample] = result
            if table is not None:
                table.append(result)
            bar.update()
    finally:
        bar.close()
        if table is not None:
            table.close()
    order = sorted(k for k in results if k < uncertainty.samples)
    if table is not None:
        table.rewrite_sorted([results[k] for k in sorted(results)])
    return SweepResult(
        scenario=scenario.name, samples=np.array(order, dtype=int),
        values={name: np.array([results[k].values[name] for k in order])
                for name in LIBRATION_VALUES},
        tension_min_N=np.array([results[k].tension_min_N for k in order]),
        slack_t_s=np.array([math.nan if results[k].slack_t_s is None else results[k].slack_t_s
                            for k in order]),
        tension_peak_N=np.array([results[k].tension_peak_N for k in order]),
        slack_total_s=np.array([results[k].slack_total_s for k in order]),
        failed={k: results[k].error for k in order if results[k].error is not None},
        info={"seed": uncertainty.seed, "computed": len(todo), "resumed": len(finished),
              "executor": executor.name, "workers": executor.workers,
              "wall_s": time.perf_counter() - start},
    )


class _SweepFile:
    """The sweep's CSV and its record ``<out>.sweep.json``."""

    def __init__(self, path: Path, job: SweepJob):
        self.path, self.job = path, job
        self.record_path = path.with_name(path.name + ".sweep.json")
        scenario = job.scenario
        self.record = {"scenario": scenario.name, "source": scenario.source,
                       "fingerprint": job.fingerprint, "seed": scenario.uncertainty.seed,
                       "columns": list(COLUMNS)}
        self._handle = None

    def resume(self) -> dict[int, SampleResult]:
        """The samples already in the file (checked against the sweep), after making the
        file ready to append to; {} for a new file."""
        if not self.path.exists():
            self._start()
            return {}
        record = self._read_record()
        if record.get("fingerprint") != self.job.fingerprint:
            raise SweepError(
                f"{self.path}: written by a sweep of {record.get('scenario')!r} "
                f"(seed {record.get('seed')}, fingerprint {record.get('fingerprint')}), not of "
                f"{self.job.scenario.name!r} (seed {self.job.scenario.uncertainty.seed}, "
                f"fingerprint {self.job.fingerprint}): choose another --out or remove it")
        text = self.path.read_text()
        complete = text[: text.rfind("\n") + 1]  # a row cut off by a kill is dropped
        if complete != text:
            self.path.write_text(complete)
        lines = complete.splitlines()
        if not lines or lines[0].split(",") != list(COLUMNS):
            raise SweepError(f"{self.path}: not a sweep table (header {lines[:1]}): choose "
                             "another --out or remove it")
        results = {}
        nominal = nominal_libration(self.job.scenario)
        for number, row in enumerate(csv.reader(lines[1:]), start=2):
            try:
                result = _parse(row)
            except ValueError:
                raise SweepError(f"{self.path}: line {number} is not a row of a sweep table "
                                 f"({','.join(row)[:60]}): choose another --out or remove it"
                                 ) from None
            expected = draw(self.job.scenario.uncertainty, nominal, result.sample)
            if expected != result.values:
                raise SweepError(f"{self.path}: sample {result.sample} is not that sample of "
                                 "this sweep (its values differ): choose another --out or "
                                 "remove it")
            results[result.sample] = result
        self._handle = self.path.open("a", newline="")
        return results

    def _read_record(self) -> dict:
        try:
            return json.loads(self.record_path.read_text())
        except (OSError, ValueError):
            raise SweepError(f"{self.path} exists but is not a tether-ocp sweep (no readable "
                             f"{self.record_path.name}): choose another --out or remove it"
                             ) from None

    def _start(self) -> None:
        self.record_path.write_text(json.dumps(self.record, indent=1) + "\n")
        self._handle = self.path.open("w", newline="")
        csv.writer(self._handle, lineterminator="\n").writerow(COLUMNS)
        self._handle.flush()

    def append(self, result: SampleResult) -> None:
        csv.writer(self._handle, lineterminator="\n").writerow(result.row())
        self._handle.flush()

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def rewrite_sorted(self, results: list[SampleResult]) -> None:
        """The whole table again, in sample order (atomically: a kill leaves the old one)."""
        partial = self.path.with_name(self.path.name + ".tmp")
        with partial.open("w", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(COLUMNS)
            writer.writerows(result.row() for result in results)
        partial.replace(self.path)


def _parse(row: list[str]) -> SampleResult:
    """A row written by :meth:`SampleResult.row`; ValueError if it is not one."""
    if len(row) != len(COLUMNS):
        raise ValueError(f"{len(row)} fields")
    numbers = [float(value) for value in row[1:]]
    values = dict(zip(LIBRATION_VALUES, numbers[:4]))
    slack = None if math.isnan(numbers[5]) else numbers[5]
    error = "failed in an earlier run" if math.isnan(numbers[4]) else None
    return SampleResult(int(row[0]), values, numbers[4], slack, numbers[6], numbers[7], error)
