"""What the closed loop measures, and how the law uses it: noisy measurements, used directly.

The deployer measures the tether's length and length rate (the spool's encoder), the
tension (its load cell) and the relative position and velocity of the two satellites (a GPS
baseline, carrier-phase differential). Each is the truth plus white Gaussian noise of its
[control] ``noise_*`` standard deviation, drawn anew at every control instant. The centre
of mass's orbit (GPS too) is taken as known: its metres of error change the gravity
gradient the law linearises by parts in a million.

The estimator is direct use. The feedback takes the measured relative position and
velocity in place of d and d' (the libration angles and rates are functions of them,
:func:`tether_ocp.libration.libration_state`), the measured L and L' in place of the
spool's, and the commanded L'' as it is (the spool's own command). The saturation's tension
limit starts from the measured tension (eq 19 is affine in L''). There is no filter, so
what the noise does to a flight is the loop's own response to it.
"""

from __future__ import annotations

import numpy as np

from tether_ocp.scenario import MeasurementNoise

MEASURED = slice(6, 14)
"""The scaled states the sensors see with noise: d, d', L and L'."""


class Sensors:
    """The noisy measurements of one flight.

    Parameters
    ----------
    noise : the standard deviations.
    scale : (15,) the units of the scaled state z (:class:`~.tracking.SpoolStep`).
    seed : the flight's noise stream (a :class:`numpy.random.SeedSequence`): the same
        seed gives the same noise.
    """

    def __init__(self, noise: MeasurementNoise, scale: np.ndarray,
                 seed: np.random.SeedSequence):
        sd = np.zeros(15)
        sd[6:9], sd[9:12] = noise.baseline_m, noise.baseline_rate_m_s
        sd[12], sd[13] = noise.length_m, noise.length_rate_m_s
        self._state_sd = (sd / np.asarray(scale))[MEASURED]
        self._tension_sd = noise.tension_N
        self._random = np.random.Generator(np.random.PCG64(seed))

    def measure(self, z: np.ndarray, tension_N: float) -> tuple[np.ndarray, float]:
        """The scaled state and the tension (N) as measured: one draw of every sensor."""
        draws = self._random.standard_normal(9)
        seen = np.array(z, dtype=float)
        seen[MEASURED] += self._state_sd * draws[:8]
        return seen, tension_N + self._tension_sd * draws[8]
