"""The safe envelope of initial libration errors: how far from the scenario's own initial
angles (or rates) the tether can start and stay taut with a margin.

Along each of K directions in the (alpha0, beta0) or (alpha_dot0, beta_dot0) plane, measured
from the first value's axis toward the second about the scenario's values, the envelope is
the smallest magnitude m at which f(m) = T_min(m) - margin reaches 0, T_min being the minimum
of the continuous tension over the horizon (:func:`tether_ocp.tension.minimum_tension`) of
the scenario's tether model (an elastic line's in its taut regime: exact up to its first
slack, and 0 beyond it as the line's own; :class:`~.sensitivity.SensitivityPropagator`). An
initial state that is already slack has T_min <= T(0) <= 0: it counts as reaching the
margin there, not as an error.

f need not be monotone along a ray (a fast enough spin is taut again, and the tether
upside down, alpha0 = 180 deg, is an equilibrium), so nothing is extrapolated: the ray is
scanned outward at a fixed step with f and f'(m) (the derivative of the minimum along the
ray, one forward sensitivity: :mod:`tether_ocp.analysis.sensitivity`), a scan interval
holding a local minimum of f (f' from - to +) is searched for the zero of f' to see whether
f dips to 0 inside it, and the first bracketed crossing is refined by Newton's method on
(f, f') safeguarded by bisection, to :data:`ANGLE_TOL_DEG` or :data:`RATE_RTOL`.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np

from tether_ocp.analysis.sensitivity import DEFAULT_DERIVATIVE_INTEGRATOR, SensitivityPropagator
from tether_ocp.analysis.values import StudyValues
from tether_ocp.constants import GM_EARTH_M3_S2
from tether_ocp.scenario import Scenario
from tether_ocp.tables import write_csv

PLANES = {"angles": ("alpha_deg", "beta_deg"), "rates": ("alpha_dot_rad_s", "beta_dot_rad_s")}
ANGLE_TOL_DEG = 1e-4
"""Accuracy of a limit in the angles plane, deg."""
RATE_RTOL = 1e-7
"""Relative accuracy of a limit in the rates plane."""
ANGLE_SCAN = (180.0, 5.0)
"""Default scan of the angles plane: out to 180 deg (upside down) in steps of 5 deg."""
RATE_SCAN = (20.0, 0.5)
"""Default scan of the rates plane, in units of the orbit's mean motion: out to 20 n in
steps of n/2."""


@dataclass
class Envelope:
    """The limits of safe initial errors along each direction of a plane.

    Attributes
    ----------
    scenario, plane : the scenario's name and ``"angles"`` or ``"rates"``.
    names, unit : the plane's two scenario values and their unit (``deg`` or ``rad/s``).
    center : (2,) the scenario's own values of them.
    margin_N : the tension margin, N.
    max_magnitude, scan_step : how far and how finely each ray was scanned, in ``unit``.
    direction_deg : (K,) the directions, from the first value's axis toward the second.
    magnitude : (K,) the limits, in ``unit``; inf where no crossing was found up to
        ``max_magnitude``.
    info : propagations (with one forward sensitivity each), wall_s, integrator, rtol.
    """

    scenario: str
    plane: str
    names: tuple[str, str]
    unit: str
    center: np.ndarray
    margin_N: float
    max_magnitude: float
    scan_step: float
    direction_deg: np.ndarray
    magnitude: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    def points(self, open_at: float = np.nan) -> np.ndarray:
        """(K, 2) the boundary points (the plane's two values there); where a direction is
        open, the point at magnitude ``open_at`` (default NaN)."""
        angle = np.radians(self.direction_deg)
        reach = np.where(np.isfinite(self.magnitude), self.magnitude, open_at)
        return self.center + reach[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])

    def columns(self) -> dict[str, np.ndarray]:
        """``direction_deg, magnitude`` and the boundary point's two values."""
        points = self.points()
        return {"direction_deg": self.direction_deg, "magnitude": self.magnitude,
                self.names[0]: points[:, 0], self.names[1]: points[:, 1]}

    def to_csv(self, path: str | PathLike) -> None:
        write_csv(path, self.columns())

    def summary(self) -> dict[str, Any]:
        """Key figures as a JSON-ready dict (the limits per direction are in the table)."""
        finite = self.magnitude[np.isfinite(self.magnitude)]
        open_ = self.direction_deg[~np.isfinite(self.magnitude)]
        return {
            "scenario": self.scenario, "plane": self.plane, "unit": self.unit,
            "center": dict(zip(self.names, map(float, self.center))),
            "margin_N": self.margin_N, "directions": int(self.direction_deg.size),
            "magnitude_min": float(finite.min()) if finite.size else None,
            "magnitude_min_direction_deg": (float(self.direction_deg[np.argmin(
                self.magnitude)]) if finite.size else None),  # open directions are inf
            "magnitude_max": float(finite.max()) if finite.size else None,
            "open_directions_deg": [float(d) for d in open_],
            "max_magnitude": self.max_magnitude, "scan_step": self.scan_step,
            **self.info,
        }


def safe_envelope(scenario: Scenario, plane: str = "angles", *, margin_N: float = 0.0,
                  directions: int = 36, max_magnitude: float | None = None,
                  scan_step: float | None = None,
                  integrator: str = DEFAULT_DERIVATIVE_INTEGRATOR,
                  progress: bool = False) -> Envelope:
    """The smallest initial error along each direction at which the tension reaches the margin.

    Parameters
    ----------
    scenario : the scenario; its horizon, output grid, rtol and libration (the centre).
    plane : ``"angles"`` (alpha_deg, beta_deg) or ``"rates"`` (alpha_dot_rad_s,
        beta_dot_rad_s).
    margin_N : the tension margin, N (>= 0; 0: slack).
    directions : K, the directions 0, 360/K, ... deg.
    max_magnitude, scan_step : the scan of each ray, in the plane's unit; defaults
        :data:`ANGLE_SCAN`, :data:`RATE_SCAN` (the rates in units of the mean motion).
        A crossing between scan points is found if f ends below 0 or dips through a local
        minimum there; a slack band that enters and leaves between two scan points without
        either is not.
    integrator : derivative integrator, ``"cvodes"`` or ``"idas"``.
    progress : show a progress bar over the directions on stderr.

    Returns
    -------
    Envelope
    """
    if plane not in PLANES:
        raise ValueError(f"plane {plane!r}: must be one of {', '.join(PLANES)}")
    if not margin_N >= 0.0:
        raise ValueError(f"margin {margin_N!r} N: must be >= 0")
    if directions < 1:
        raise ValueError(f"directions = {directions}: must be >= 1")
    start = time.perf_counter()
    propagator = SensitivityPropagator(scenario, 1, integrator=integrator)
    values = StudyValues(scenario, propagator.model)
    names = PLANES[plane]
    center = np.array([values.nominal(name) for name in names])
    if plane == "angles":
        unit, (default_max, default_step), tolerance = "deg", ANGLE_SCAN, _absolute(ANGLE_TOL_DEG)
    else:
        mean_motion = math.sqrt(GM_EARTH_M3_S2 / scenario.orbit.semi_major_axis_m**3)
        unit, tolerance = "rad/s", _relative(RATE_RTOL)
        default_max, default_step = (mean_motion * v for v in RATE_SCAN)
    max_magnitude = default_max if max_magnitude is None else float(max_magnitude)
    scan_step = default_step if scan_step is None else float(scan_step)
    if not 0 < scan_step <= max_magnitude:
        raise ValueError(f"scan step {scan_step:g} {unit}: must be in (0, max magnitude "
                         f"{max_magnitude:g} {unit}]")
    count = [0]

    def along(direction: np.ndarray) -> Callable[[float], tuple[float, float]]:
        def f(magnitude: float) -> tuple[float, float]:
            x0, p, dx0, dp = values.linearised(names, center + magnitude * direction)
            run = propagator(x0, p, dx0 @ direction, dp @ direction)
            count[0] += 1
            return run.minimum.tension_N - margin_N, float(run.minimum_derivatives[0])
        return f

    from tqdm import tqdm  # imported by the study, not by every command line run

    angles = 360.0 * np.arange(directions) / directions
    limits = []
    for angle in tqdm(angles, desc=f"envelope ({plane})", unit="direction", file=sys.stderr,
                      disable=not progress):
        direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
        limits.append(_first_crossing(along(direction), max_magnitude, scan_step, tolerance))
    return Envelope(
        scenario=scenario.name, plane=plane, names=names, unit=unit, center=center,
        margin_N=float(margin_N), max_magnitude=max_magnitude, scan_step=scan_step,
        direction_deg=angles, magnitude=np.array(limits),
        info={"propagations": count[0], "integrator": integrator,
              "rtol": propagator.settings.rtol, "wall_s": time.perf_counter() - start},
    )


Ray = Callable[[float], tuple[float, float]]
"""f(m) -> (T_min - margin (N), its derivative along the ray (N per unit))."""


def _absolute(tol: float) -> Callable[[float], float]:
    return lambda magnitude: tol


def _relative(rtol: float) -> Callable[[float], float]:
    return lambda magnitude: rtol * magnitude


def _first_crossing(f: Ray, max_magnitude: float, step: float,
                    tolerance: Callable[[float], float]) -> float:
    """The smallest m in [0, max_magnitude] with f(m) = 0 (0 if f(0) <= 0), inf if none."""
    low, f_low, d_low = 0.0, *f(0.0)
    if f_low <= 0.0:
        return 0.0
    while low < max_magnitude:
        high = min(low + step, max_magnitude)
        f_high, d_high = f(high)
        if f_high > 0.0 and d_low < 0.0 < d_high:  # a local minimum inside: below 0?
            dip = _lowest(f, low, high)
            if dip is not None:
                high, f_high, d_high = dip
        if f_high <= 0.0:
            return _refine(f, (low, f_low, d_low), (high, f_high, d_high), tolerance)
        low, f_low, d_low = high, f_high, d_high
    return math.inf


class _Crossed(Exception):
    def __init__(self, point: tuple[float, float, float]):
        self.point = point


def _lowest(f: Ray, low: float, high: float) -> tuple[float, float, float] | None:
    """(m, f, f') at the first point found with f <= 0 while the zero of f' in (low, high) is
    located (f' < 0 at low, > 0 at high), or None if f stays > 0 down to that minimum."""

    def slope(m: float) -> float:
        value, derivative = f(m)
        if value <= 0.0:
            raise _Crossed((m, value, derivative))
        return derivative

    from scipy.optimize import brentq  # 0.2-0.45 s to import: by the study only

    try:
        brentq(slope, low, high, xtol=1e-6 * (high - low))
    except _Crossed as crossed:
        return crossed.point
    return None


def _refine(f: Ray, low: tuple[float, float, float], high: tuple[float, float, float],
            tolerance: Callable[[float], float]) -> float:
    """The zero of f between low = (m, f, f') with f > 0 and high with f <= 0: Newton steps
    from the end nearer to it, a bisection instead whenever a step would leave the bracket
    or not be half the one before last (Numerical Recipes' rtsafe), to ``tolerance(m)``."""
    (lo, f_lo, d_lo), (hi, f_hi, d_hi) = low, high
    m, value, slope = (lo, f_lo, d_lo) if abs(f_lo) < abs(f_hi) else (hi, f_hi, d_hi)
    step = before = hi - lo
    for _ in range(200):
        newton = value / slope if slope != 0.0 else math.inf
        if lo < m - newton < hi and abs(2.0 * newton) <= abs(before):
            before, step = step, newton
            m -= newton
        else:
            before, step = step, 0.5 * (hi - lo)
            m = lo + step
        if abs(step) <= 0.25 * tolerance(m):
            return m
        value, slope = f(m)
        if value > 0.0:
            lo = m
        else:
            hi = m
        if hi - lo <= tolerance(m):
            return 0.5 * (lo + hi)
    raise RuntimeError(f"no convergence in [{lo}, {hi}]")  # 200 bisections cannot fail
