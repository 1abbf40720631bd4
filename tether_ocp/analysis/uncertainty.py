"""The Monte Carlo uncertainty model: sample k of a sweep, drawn from the seed and k alone.

Each uncertain value of sample k has its own random stream, NumPy's PCG64 seeded by
``SeedSequence(seed, spawn_key=(k, position))`` (position: the value's place in
:data:`~tether_ocp.analysis.values.LIBRATION_VALUES`). A sample is therefore the same on any
executor, worker or order of evaluation, and a value's draws do not change when another
value is made uncertain or certain. The ejection errors of a deployment come after them
(:func:`draw_release`), the cone's azimuth last.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from tether_ocp.analysis.values import LIBRATION_VALUES
from tether_ocp.scenario import Distribution, Uncertainty
from tether_ocp.scenario.types import RELEASE_VALUES


def draw(uncertainty: Uncertainty, nominal: Mapping[str, float], index: int) -> dict[str, float]:
    """The initial libration of sample ``index`` (scenario keys and units): each uncertain
    value drawn from its distribution (a normal about the scenario's own value), the others
    the scenario's ``nominal`` ones."""
    sample = {}
    for position, name in enumerate(LIBRATION_VALUES):
        distribution = uncertainty.distributions.get(name)
        if distribution is None:
            sample[name] = float(nominal[name])
            continue
        stream = np.random.SeedSequence(uncertainty.seed, spawn_key=(index, position))
        sample[name] = _draw_one(distribution, float(nominal[name]),
                                 np.random.Generator(np.random.PCG64(stream)))
    return sample


def _draw_one(distribution: Distribution, mean: float, generator: np.random.Generator) -> float:
    if distribution.dist == "normal":
        return mean + distribution.sd * float(generator.standard_normal())
    return float(generator.uniform(distribution.low, distribution.high))


def draw_release(uncertainty: Uncertainty, speed_m_s: float, index: int
                 ) -> tuple[float, float, float]:
    """The ejection of sample ``index``: its speed (m/s, a normal about ``speed_m_s`` or
    uniform), the angle of the ejection velocity off the tether line (rad, the absolute
    value of the ``ejection_direction_deg`` draw; 0 if not uncertain) and that angle's
    azimuth about the line (rad, uniform; from the local vertical's along-track side)."""
    values = []
    for position, (name, nominal) in enumerate(zip(RELEASE_VALUES, (speed_m_s, 0.0)),
                                               start=len(LIBRATION_VALUES)):
        distribution = uncertainty.distributions.get(name)
        if distribution is None:
            values.append(float(nominal))
            continue
        stream = np.random.SeedSequence(uncertainty.seed, spawn_key=(index, position))
        values.append(_draw_one(distribution, float(nominal),
                                np.random.Generator(np.random.PCG64(stream))))
    stream = np.random.SeedSequence(uncertainty.seed,
                                    spawn_key=(index, len(LIBRATION_VALUES) + len(RELEASE_VALUES)))
    azimuth = float(np.random.Generator(np.random.PCG64(stream)).uniform(0.0, 2 * np.pi))
    return values[0], abs(math.radians(values[1])), azimuth


def noise_seed(uncertainty: Uncertainty, index: int) -> np.random.SeedSequence:
    """The stream of sample ``index``'s measurement noise (after its release's draws)."""
    return np.random.SeedSequence(
        uncertainty.seed, spawn_key=(index, len(LIBRATION_VALUES) + len(RELEASE_VALUES) + 1))
