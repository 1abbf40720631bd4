"""Propagation results: per-satellite states, tension and libration on the output grid."""

from __future__ import annotations

from dataclasses import dataclass, field
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np

from tether_ocp.integrators.registry import AUTO, default_rtol
from tether_ocp.libration import libration_angles
from tether_ocp.tables import write_csv, write_netcdf
from tether_ocp.events import find_snaps, slack_intervals
from tether_ocp.tension import (Advance, TensionMinimum, TensionSamples, tension_extreme,
                                tension_series)

if TYPE_CHECKING:
    from tether_ocp.dynamics.base import TetherDynamics
    from tether_ocp.scenario import Scenario

COLUMNS = (
    "t_s", "x1_m", "y1_m", "z1_m", "vx1_m_s", "vy1_m_s", "vz1_m_s",
    "x2_m", "y2_m", "z2_m", "vx2_m_s", "vy2_m_s", "vz2_m_s",
    "tension_N", "length_m", "alpha_deg", "beta_deg",
)
"""Names of the output table's first columns (CSV) and variables (netCDF), in order; the
tether model's own columns follow (``columns``: the rigid line's constraint errors
``length_error_m``, ``rate_error_m_s``; the elastic line's ``stretch_m``)."""

UNITS = {
    "t_s": "s", "tension_N": "N", "length_m": "m", "alpha_deg": "degree",
    "beta_deg": "degree",
}


@dataclass
class Trajectory:
    """A propagated trajectory; arrays have one row per output time.

    Attributes
    ----------
    t_s : (n,) time since the epoch, s.
    r1_m, v1_m_s, r2_m, v2_m_s : (n, 3) inertial states of satellites 1 and 2.
    tension_N : (n,) tether tension, N (negative: the rigid model pushes, a real tether is slack).
    tension_minimum, tension_peak : the minimum and the maximum of the continuous tension over
        the horizon (:func:`tether_ocp.tension.tension_extreme`), beyond the samples' where
        it dips or peaks between them.
    length_m : (n,) prescribed (for an elastic line the unstretched) tether length L(t), m.
    alpha_deg, beta_deg : (n,) libration angles (in (-180, 180] and [-90, 90]).
    extra : the tether model's own columns (name -> (n,)), also attributes of the
        trajectory (``trajectory.length_error_m``, ``trajectory.stretch_m``).
    drift : (n,) the model's judged invariant's error (relative to L where it is a length;
        |d| - L for the rigid line, |u| - 1 for the elastic one), and ``drift_limit`` its
        limit.
    energy_J : (n,) total energy, or None if a force is not conservative or L varies.
    angular_momentum : (n, 3) total angular momentum about the Earth's centre, kg m^2/s.
    status : ``"completed"`` or ``"slack"`` (the rigid line stopped at the first slack
        instant).
    message : one line for the user.
    slack_t_s : first time the tension reaches zero, s, or None.
    events : a line that carries on through slack: its slack and retaut events
        (:class:`tether_ocp.events.Event`), in time order; ``snaps`` its retauts with each
        taut phase's peak tension (:class:`tether_ocp.events.Snap`).
    tether_model : the model's name (``[tether] model``); ``through_slack`` whether it carries
        on through slack (its slack and retaut are events) rather than ending there.
    steps, wall_s, build_s : integrator steps, integration and set-up wall times (s);
        ``build_s`` includes compiling or loading the compiled functions.
    corrections : with state correction, per output: ``newton_iterations``,
        ``length_error_before_m``, ``rate_error_before_m_s`` (the constraint errors the
        correction removed), ``cm_shift_m`` (how far it moved the centre of mass) and
        ``energy_change_J`` (what it changed the energy by; 0 if not conservative).
    r_cm_m : (n, 3) inertial position of the centre of mass, m (the model's own, not
        formed from r1 and r2).
    """

    t_s: np.ndarray
    r1_m: np.ndarray
    v1_m_s: np.ndarray
    r2_m: np.ndarray
    v2_m_s: np.ndarray
    tension_N: np.ndarray
    tension_minimum: TensionMinimum
    tension_peak: TensionMinimum
    length_m: np.ndarray
    alpha_deg: np.ndarray
    beta_deg: np.ndarray
    extra: dict[str, np.ndarray]
    extra_units: dict[str, str]
    drift: np.ndarray
    drift_limit: float
    energy_J: np.ndarray | None
    angular_momentum: np.ndarray
    conserves_angular_momentum: bool
    status: str
    message: str
    slack_t_s: float | None
    steps: int
    wall_s: float
    build_s: float
    corrections: dict[str, np.ndarray] | None = None
    info: dict[str, Any] = field(default_factory=dict)
    r_cm_m: np.ndarray | None = None
    events: list = field(default_factory=list)
    snaps: list = field(default_factory=list)
    tether_model: str = "rigid"
    through_slack: bool = False

    def __getattr__(self, name: str) -> np.ndarray:
        """The tether model's own columns as attributes (``length_error_m``, ``stretch_m``)."""
        extra = self.__dict__.get("extra", {})
        if name in extra:
            return extra[name]
        raise AttributeError(f"{type(self).__name__!r} of a {self.__dict__.get('tether_model')} "
                             f"tether has no attribute {name!r}")

    @classmethod
    def from_states(cls, model: "TetherDynamics", p: np.ndarray, t_s: np.ndarray,
                    states: np.ndarray, *, scenario: "Scenario", advance: Advance,
                    slack_t_s: float | None,
                    stopped_at_slack: bool, steps: int, wall_s: float,
                    build_s: float,
                    corrections: dict[str, np.ndarray] | None = None,
                    cache_hit: bool | None = None,
                    tension_N: np.ndarray | None = None,
                    integrator: str | None = None,
                    events: list | None = None,
                    samples: TensionSamples | None = None) -> "Trajectory":
        """Evaluate every output quantity of the model's states (n, n_x) at times t_s;
        ``advance`` integrates between outputs (for the extremes of the continuous tension),
        ``tension_N`` (n,), N, if the caller has it already (the most costly of them);
        ``integrator`` the method that ran (default: the scenario's; it resolves "auto");
        ``events`` and ``samples`` those of a line with regime events
        (:class:`tether_ocp.simulation.Propagated`)."""
        # each Function called once on all outputs (its inputs stacked side by side):
        # Function.map(n) costs 0.07-0.1 s to make with fig07's 380 parameters
        xs, ts = states.T, np.asarray(t_s, dtype=float)[None, :]
        sats = np.asarray(model.to_satellites(ts, xs, p)).T
        rel = np.asarray(model.to_relative(ts, xs, p)).T
        r_cm, v_cm, d, d_dot = rel[:, 0:3], rel[:, 3:6], rel[:, 6:9], rel[:, 9:12]
        tension = (tension_series(model, t_s, states, p) if tension_N is None
                   else np.asarray(tension_N, dtype=float))
        length = np.asarray(model.length(ts, p)[0]).ravel()
        extra = {name: np.asarray(value).ravel() for (name, _), value in
                 zip(model.columns, _outputs(model.extra_columns(ts, xs, p)))}
        judged = [(invariant, np.asarray(value).ravel()) for invariant, value in
                  zip(model.invariants, _outputs(model.invariant_errors(ts, xs, p)))
                  if np.isfinite(invariant.limit)]
        (invariant, errors), = judged
        drift = np.abs(errors) / (length if invariant.per_length else 1.0)
        alpha, beta = libration_angles(r_cm, v_cm, d)
        par = dict(zip(model.params.names, p))
        m1, m2 = par["m1_kg"], par["m2_kg"]
        m, m_red = m1 + m2, m1 * m2 / (m1 + m2)
        energy = None
        if model.energy is not None:
            energy = np.asarray(model.energy(ts, xs, p)).ravel()
        momentum = m * np.cross(r_cm, v_cm) + m_red * np.cross(d, d_dot)
        prop = scenario.propagation
        events = list(events or [])
        if samples is None:
            samples = TensionSamples.at_outputs(t_s, states, tension)
        peak = tension_extreme(model, p, samples, advance, largest=True)
        snapped = find_snaps(model, p, events, samples, advance, float(t_s[-1])) if events else []
        if stopped_at_slack:
            status, message = "slack", f"tether goes slack at t = {slack_t_s:.3f} s"
        elif not model.slack_is_terminal and slack_t_s is not None:
            status = "completed"
            message = (f"completed {t_s[-1]:.3f} s; slack from t = {slack_t_s:.3f} s, "
                       f"{len(snapped)} snaps taut again, peak tension {peak.tension_N:.4g} N at "
                       f"t = {peak.t_s:.3f} s")
        elif slack_t_s is not None:
            status = "completed"
            message = (f"tether goes slack at t = {slack_t_s:.3f} s; continued with the rigid "
                       "model (negative tension is compression no tether can carry)")
        else:
            status, message = "completed", f"completed {t_s[-1]:.3f} s, tether taut throughout"
        return cls(
            t_s=np.asarray(t_s, dtype=float), r1_m=sats[:, 0:3], v1_m_s=sats[:, 3:6],
            r2_m=sats[:, 6:9], v2_m_s=sats[:, 9:12], tension_N=tension,
            tension_minimum=tension_extreme(model, p, samples, advance), tension_peak=peak,
            length_m=length, alpha_deg=alpha, beta_deg=beta, extra=extra,
            extra_units=dict(model.columns), drift=drift, drift_limit=invariant.limit,
            energy_J=energy, angular_momentum=momentum,
            conserves_angular_momentum=model.central_forces_only,
            status=status, message=message, slack_t_s=slack_t_s, steps=steps,
            wall_s=wall_s, build_s=build_s, corrections=corrections,
            info={"scenario": scenario.name, "integrator": integrator or prop.integrator,
                  "integrator_requested": prop.integrator,
                  "cvodes_method": prop.cvodes_method, "rtol": prop.rtol,
                  "layout": prop.layout, "state_correction": prop.state_correction,
                  "cache_hit": cache_hit},
            r_cm_m=r_cm, events=events, snaps=snapped, tether_model=model.name,
            through_slack=not model.slack_is_terminal,
        )

    # ------------------------------------------------------------------ tables
    def columns(self) -> dict[str, np.ndarray]:
        """The output table: :data:`COLUMNS` then the model's own, name -> (n,)."""
        table = {"t_s": self.t_s}
        for i, (r, v) in enumerate(((self.r1_m, self.v1_m_s), (self.r2_m, self.v2_m_s)), 1):
            for j, axis in enumerate("xyz"):
                table[f"{axis}{i}_m"] = r[:, j]
            for j, axis in enumerate("xyz"):
                table[f"v{axis}{i}_m_s"] = v[:, j]
        table.update(tension_N=self.tension_N, length_m=self.length_m,
                     alpha_deg=self.alpha_deg, beta_deg=self.beta_deg)
        return {**{name: table[name] for name in COLUMNS}, **self.extra}

    def to_csv(self, path: str | PathLike) -> None:
        """Write the output table as CSV with a header row of column names."""
        write_csv(path, self.columns())

    def to_netcdf(self, path: str | PathLike) -> None:
        """Write the output table as netCDF (xarray with scipy's netCDF3 writer); a line that
        carries on through slack adds its events (``event_t_s``, ``event_retaut``: 1 retaut,
        0 slack) and slack intervals (``slack_start_s``, ``slack_end_s``, nan if open)."""
        table = self.columns()
        units = {**self.extra_units, **UNITS}
        others = {}
        if self.through_slack:
            intervals = np.array([[start, np.nan if end is None else end]
                                  for start, end in self.slack_intervals()]).reshape(-1, 2)
            others = {"event_t_s": ("event", np.array([e.t_s for e in self.events]), "s"),
                      "event_retaut": ("event", np.array([int(e.kind == "retaut")
                                                          for e in self.events]), "1"),
                      "slack_start_s": ("slack_interval", intervals[:, 0], "s"),
                      "slack_end_s": ("slack_interval", intervals[:, 1], "s")}
        write_netcdf(path, table, {name: units.get(name, _unit_of(name)) for name in table},
                     {"summary": self.summary(), "message": self.message}, others)

    # ----------------------------------------------------------------- summary
    def summary(self) -> dict[str, Any]:
        """Key figures as a JSON-ready dict (None where a figure does not apply)."""
        energy_drift = None
        if self.energy_J is not None:
            energy_drift = float(np.max(np.abs(self.energy_J - self.energy_J[0]))
                                 / abs(self.energy_J[0]))
        momentum_drift = None
        if self.conserves_angular_momentum:
            h0 = self.angular_momentum[0]
            momentum_drift = float(np.max(np.linalg.norm(self.angular_momentum - h0, axis=1))
                                   / np.linalg.norm(h0))
        return {
            "scenario": self.info.get("scenario"),
            "status": self.status,
            "message": self.message,
            "tension_min_N": self.tension_minimum.tension_N,
            "tension_min_t_s": self.tension_minimum.t_s,
            "tension_max_N": float(self.tension_N.max()),
            "tension_mean_N": float(self.tension_N.mean()),
            "alpha_min_deg": float(self.alpha_deg.min()),
            "alpha_max_deg": float(self.alpha_deg.max()),
            "beta_min_deg": float(self.beta_deg.min()),
            "beta_max_deg": float(self.beta_deg.max()),
            "tether_model": self.tether_model,
            "tension_peak_N": self.tension_peak.tension_N,
            "tension_peak_t_s": self.tension_peak.t_s,
            **self._line_summary(),
            "accuracy_warning": self.accuracy_warning(),
            "energy_rel_drift": energy_drift,
            "angular_momentum_rel_drift": momentum_drift,
            "slack_t_s": None if self.slack_t_s is None else float(self.slack_t_s),
            "slack_intervals_s": self.slack_intervals(),
            "snap_count": len(self.snaps) if self.through_slack else None,
            "snaps": None if not self.through_slack else [
                {"t_s": snap.t_s, "speed_m_s": snap.speed_m_s, "tension_peak_N": snap.peak_N,
                 "tension_peak_t_s": snap.peak_t_s} for snap in self.snaps],
            **self._correction_summary(),
            "t_end_s": float(self.t_s[-1]),
            "steps": self.steps,
            "wall_s": self.wall_s,
            "build_s": self.build_s,
            **{k: v for k, v in self.info.items() if k != "scenario"},
        }

    def slack_intervals(self) -> list[list[float | None]]:
        """[start, end] (s) of each slack phase, end None if still slack at the end; a rigid
        line's validity ends at its first slack, so it has at most one, open."""
        if not self.through_slack or not self.events:
            return [] if self.slack_t_s is None else [[float(self.slack_t_s), None]]
        return slack_intervals(self.events, float(self.t_s[-1]))

    def length_drift(self) -> float:
        """The largest drift of the model's judged invariant (:attr:`drift`), before any
        correction: for the rigid line | |d| - L(t) | / L(t) (-)."""
        if self.corrections is None:
            return float(np.max(self.drift))
        error = self.corrections["length_error_before_m"]
        return float(np.max(np.abs(error) / self.length_m[: len(error)]))

    def accuracy_warning(self) -> str | None:
        """Why the run's numbers cannot be trusted, or None: the tether's invariant drifted by
        more than its limit (for the rigid line 1e-4 of L)."""
        drift = self.length_drift()
        if drift <= self.drift_limit:
            return None
        what = ("the tether length drifted from L(t) by up to " + f"{drift:.1e} of L"
                if self.tether_model == "rigid" else
                f"the line's direction drifted from a unit vector by up to {drift:.1e}")
        return (f"{what} (limit {self.drift_limit:g}) with {self.info.get('integrator')} rtol "
                f"{self.info.get('rtol'):g}: the tension and libration are not reliable"
                + ("" if self.slack_t_s is None else
                   f", nor the slack tether at t = {self.slack_t_s:.3f} s")
                + "; tighten [propagation] rtol (default "
                + f"{default_rtol(self.info.get('integrator', AUTO)):g})")

    def _line_summary(self) -> dict[str, Any]:
        """The rigid line's constraint errors, the elastic line's stretch (None for the other)."""
        largest = {name: float(np.max(np.abs(values))) for name, values in self.extra.items()}
        stretch = self.extra.get("stretch_m")
        return {"length_error_max_m": largest.get("length_error_m"),
                "constraint_rate_error_max_m_s": largest.get("rate_error_m_s"),
                "stretch_min_m": None if stretch is None else float(stretch.min()),
                "stretch_max_m": None if stretch is None else float(stretch.max())}

    def _correction_summary(self) -> dict[str, Any]:
        names = {"correction_newton_iters_max": "newton_iterations",
                 "length_error_before_correction_max_m": "length_error_before_m",
                 "rate_error_before_correction_max_m_s": "rate_error_before_m_s",
                 "correction_cm_shift_max_m": "cm_shift_m",
                 "correction_energy_change_max_J": "energy_change_J"}
        if self.corrections is None:
            return dict.fromkeys(names)
        summary = {key: float(np.max(np.abs(self.corrections[name])))
                   for key, name in names.items()}
        summary["correction_newton_iters_max"] = int(summary["correction_newton_iters_max"])
        return summary


def _unit_of(name: str) -> str:
    return "m s-1" if name.endswith("_m_s") else "m"




def _outputs(result) -> tuple:
    """A Function call's outputs as a tuple (one output comes back bare)."""
    return result if isinstance(result, tuple) else (result,)
