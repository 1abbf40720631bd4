"""The round-off spread of a figure: the same run from starts a few ulps apart.

A figure near the accuracy floor (a 12-h error at rtol 1e-14, a drift ratio) is a draw:
the last bits of libm (glibc's FMA code paths or not), BLAS and the compiler move it, by
orders of magnitude where a step happens to fall badly. Its honest statement is a spread
over starts that differ only in those last bits (DESIGN.md, "Numbers that hold on every
machine"): the benchmarks and the tests that assert such figures take their starts from
:func:`perturbed_starts` and report :func:`spread`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tether_ocp.simulation import Propagated, Propagator

ULPS = 4
"""The largest move of a component, in units in the last place."""


def perturbed_starts(x0: np.ndarray, count: int, ulps: int = ULPS,
                     seed: int = 0) -> Iterator[np.ndarray]:
    """``count`` initial states: x0 itself, then x0 with every component moved by an integer
    number of its ulps drawn uniformly from [-ulps, ulps] (the same starts for the same
    ``seed`` on every machine).

    Examples
    --------
    >>> starts = list(perturbed_starts(np.array([7e6, 10.0]), 3))
    >>> starts[0].tolist()
    [7000000.0, 10.0]
    >>> bool(np.all(np.abs(starts[2] - starts[0]) <= 4 * np.spacing(starts[0])))
    True
    """
    x0 = np.asarray(x0, dtype=float)
    generator = np.random.default_rng(seed)
    yield x0.copy()
    for _ in range(count - 1):
        yield x0 + generator.integers(-ulps, ulps + 1, size=x0.shape) * np.spacing(x0)


def spread(values: Iterable[float]) -> dict[str, float]:
    """``{"min", "median", "max"}`` of the values, as floats.

    Examples
    --------
    >>> spread([3.0, 1.0, 2.0])
    {'min': 1.0, 'median': 2.0, 'max': 3.0}
    """
    values = np.asarray(list(values), dtype=float)
    return {"min": float(values.min()), "median": float(np.median(values)),
            "max": float(values.max())}


def errors_over_starts(run: "Propagator", reference: "Propagator", count: int,
                       seed: int = 0) -> dict[str, list[float]]:
    """The errors of ``run`` against ``reference`` (the same scenario, e.g. at a tighter
    rtol), each integrating every one of :func:`perturbed_starts` of the scenario's initial
    state: ``"tension"``, the largest tension difference over the reference's peak tension
    (-), and ``"centre_of_mass_m"``, the largest distance between their centres of mass (m),
    one entry per start."""
    errors: dict[str, list[float]] = {"tension": [], "centre_of_mass_m": []}
    for x0 in perturbed_starts(run.x0, count, seed=seed):
        ours, theirs = run.run(x0), reference.run(x0)
        errors["tension"].append(float(np.max(np.abs(ours.tension_N - theirs.tension_N))
                                       / np.max(np.abs(theirs.tension_N))))
        errors["centre_of_mass_m"].append(float(np.max(np.linalg.norm(
            _centre_of_mass(run, ours) - _centre_of_mass(reference, theirs), axis=1))))
    return errors


def _centre_of_mass(propagator: "Propagator", run: "Propagated") -> np.ndarray:
    """(n, 3) the centre of mass of a run's states, m."""
    return np.asarray(propagator.model.to_relative(
        np.asarray(run.times, dtype=float)[None, :], run.states.T, propagator.p)).T[:, 0:3]
