"""Figures in the paper's style: tension (mN) and libration angles (deg) against time (h).

Every figure is built by a ``*_figure`` function that returns the matplotlib Figure (for
notebooks) and saved by :func:`save`. An axis whose values are constant to round-off is
drawn as constant, with the size of the round-off written on it, never magnified until
the noise looks like a signal (matplotlib's offset axis would show 1e-14 deg as a curve).
"""

from __future__ import annotations

import textwrap

from collections.abc import Sequence
from os import PathLike
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import ScalarFormatter  # noqa: E402

from tether_ocp.trajectory import Trajectory  # noqa: E402

if TYPE_CHECKING:
    from tether_ocp.scenario import Scenario

ANGLE_RESOLUTION_DEG = 1e-6
"""Angle variations below this (deg) are round-off or O(L/r) effects of no consequence:
the axis shows them as a constant."""

TENSION_RESOLUTION = 1e-7
"""Relative tension variations below this are drawn as a constant tension."""

DPI = 150


def save(fig: Figure, path: str | PathLike) -> None:
    """Write the figure as PNG and release it."""
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def trajectory_figure(trajectories: Sequence[Trajectory], titles: Sequence[str] | None = None,
                      title: str | None = None) -> Figure:
    """Tension (mN), alpha and beta (deg) against time (h), one column per trajectory."""
    columns = len(trajectories)
    fig, axes = plt.subplots(3, columns, sharex="col", figsize=(5.5 * columns + 1.5, 8),
                             squeeze=False)
    for column, trajectory in enumerate(trajectories):
        heading = titles[column] if titles else trajectory.info.get("scenario", "")
        _draw_histories(axes[:, column], trajectory, heading)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_trajectory(trajectory: Trajectory, path: str | PathLike, title: str | None = None) -> None:
    """Save the three-panel figure (tension, alpha, beta against time) of one run as PNG."""
    save(trajectory_figure([trajectory], title=title), path)


def libration_portrait_figure(trajectory: Trajectory, title: str | None = None) -> Figure:
    """beta against alpha (deg), the paper's Fig. 5 phase plot, beside the time histories."""
    fig = plt.figure(figsize=(12, 7))
    grid = fig.add_gridspec(3, 2, width_ratios=(1.6, 1))
    top = fig.add_subplot(grid[0, 0])
    histories = [top, *(fig.add_subplot(grid[row, 0], sharex=top) for row in (1, 2))]
    _draw_histories(histories, trajectory, "")
    portrait = fig.add_subplot(grid[:, 1])
    portrait.plot(_break_wraps(trajectory.alpha_deg), trajectory.beta_deg, lw=0.5)
    portrait.set_xlabel("alpha, in-plane (deg)")
    portrait.set_ylabel("beta, out-of-plane (deg)")
    portrait.set_title("beta against alpha", fontsize=9)
    portrait.grid(True, alpha=0.3)
    fig.suptitle(title or trajectory.info.get("scenario", ""))
    fig.tight_layout()
    return fig


def correction_figure(without: Trajectory, with_correction: Trajectory,
                      title: str | None = None) -> Figure:
    """The paper's Fig. 10 layout: tether length and its percent error, without (left) and
    with (right) state correction. On the right, dots mark the error just before each
    correction, the drift it removed."""
    fig, axes = plt.subplots(2, 2, sharex=True, figsize=(11, 7))
    axes[0, 1].sharey(axes[0, 0])  # lengths on one scale: the drift shows against none
    for column, trajectory in enumerate((without, with_correction)):
        hours = trajectory.t_s / 3600.0
        length = trajectory.length_m + trajectory.length_error_m
        percent = 100.0 * trajectory.length_error_m / trajectory.length_m
        label = trajectory.info.get("state_correction", "off")
        axes[0, column].plot(hours, trajectory.length_m, "k--", lw=0.8, label="desired")
        axes[0, column].plot(hours, length, lw=0.8, label="integrated")
        axes[0, column].yaxis.set_major_formatter(ScalarFormatter(useOffset=False))
        axes[0, column].set_title(f"state correction: {label}")
        axes[1, column].plot(hours, percent, lw=0.8, label="at the outputs")
        if trajectory.corrections is not None:
            before = trajectory.corrections["length_error_before_m"]
            mask = trajectory.corrections["newton_iterations"] > 0
            axes[1, column].plot(hours[mask], 100.0 * before[mask] / trajectory.length_m[mask],
                                 ".", ms=2, label="before each correction")
        axes[0, column].set_ylabel("tether length (m)")
        axes[1, column].set_ylabel("length error (%)")
        axes[1, column].set_xlabel("time (h)")
        for ax in axes[:, column]:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle(title or without.info.get("scenario", ""))
    fig.tight_layout()
    return fig


def plot_correction_comparison(without: Trajectory, with_correction: Trajectory,
                               path: str | PathLike, title: str | None = None) -> None:
    """Save :func:`correction_figure` as PNG."""
    save(correction_figure(without, with_correction, title), path)


def snap_figure(rigid: Trajectory, elastic: Trajectory, scenario: "Scenario",
                title: str | None = None) -> Figure:
    """Left: the tension (mN, logarithmic above the outputs' largest) of the rigid line,
    which ends at its slack, and of the elastic line through its slack intervals (shaded),
    with each snap's peak. Right: each snap's peak against v sqrt(k m_red) (v the speed it
    is pulled taut at, k = EA / L, m_red the reduced mass) and the closed form
    (:func:`~tether_ocp.dynamics.elastic.snap_peak_ratio`); ``scenario`` the elastic run's."""
    from tether_ocp.dynamics.elastic import snap_peak_ratio

    tether, sats = scenario.tether, scenario.satellites
    stiffness_N, damping_ratio = tether.stiffness_N, tether.damping_ratio

    fig, (history, peaks) = plt.subplots(1, 2, figsize=(13, 4.8),
                                         gridspec_kw={"width_ratios": [1.6, 1]})
    for start, end in elastic.slack_intervals():
        history.axvspan(start / 3600.0, (elastic.t_s[-1] if end is None else end) / 3600.0,
                        color="tab:red", alpha=0.15, lw=0)
    history.plot(elastic.t_s / 3600.0, elastic.tension_N * 1e3, lw=0.8,
                 label=f"elastic (EA = {stiffness_N:g} N, zeta = {damping_ratio:g})")
    history.plot(rigid.t_s / 3600.0, rigid.tension_N * 1e3, lw=1.2, color="k",
                 label=f"rigid: {rigid.message}")
    snaps = elastic.snaps
    history.plot([snap.peak_t_s / 3600.0 for snap in snaps],
                 [snap.peak_N * 1e3 for snap in snaps], "^", color="tab:purple", ms=4,
                 label=f"{len(snaps)} snap peaks")
    history.plot([], [], color="tab:red", alpha=0.15, lw=6, label="elastic line slack")
    history.set_yscale("symlog", linthresh=float(np.max(np.abs(elastic.tension_N))) * 1e3)
    history.set_xlabel("time (h)")
    history.set_ylabel("tension (mN)")
    history.grid(True, alpha=0.3)
    history.legend(fontsize=8, loc="upper right")
    m_red = sats.m1_kg * sats.m2_kg / (sats.m1_kg + sats.m2_kg)
    scale = np.array([snap.speed_m_s for snap in snaps]) * np.sqrt(
        stiffness_N / tether.length_m * m_red)
    peaks.loglog(scale, [snap.peak_N for snap in snaps], "^", color="tab:purple", ms=4,
                 label="snaps")
    line = np.array([scale.min(), scale.max()])
    peaks.loglog(line, line, "k:", lw=0.8, label="undamped: v sqrt(k m_red)")
    peaks.loglog(line, snap_peak_ratio(damping_ratio) * line, "k-", lw=0.8,
                 label=f"closed form, zeta = {damping_ratio:g}")
    peaks.set_xlabel("v sqrt(k m_red) (N)")
    peaks.set_ylabel("snap peak tension (N)")
    peaks.grid(True, which="both", alpha=0.3)
    peaks.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def work_precision_figure(results: dict) -> Figure:
    """Tension error against wall time for every method of each benchmark case
    (``benchmarks/run.py``'s result: ``cases -> rows`` of method, rtol, wall_s, tension_error)."""
    cases = results["cases"]
    fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 5), squeeze=False)
    for ax, (case, data) in zip(axes[0], cases.items()):
        methods = dict.fromkeys(row["method"] for row in data["rows"])
        for method in methods:
            rows = sorted((r for r in data["rows"]  # the reference itself has error 0
                           if r["method"] == method and r["tension_error"] > 0),
                          key=lambda r: -r["rtol"])  # along the tolerance sweep
            ax.loglog([r["wall_s"] for r in rows], [r["tension_error"] for r in rows],
                      "o-", label=method, ms=4)
        ax.set_xlabel("wall time (s), median of 5")
        ax.set_ylabel("max relative tension error (-)")
        ax.set_title(case)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _draw_histories(axes, trajectory: Trajectory, heading: str) -> None:
    """Tension (mN), alpha and beta (deg) against time (h) on three axes, the minimum of the
    continuous tension marked, a slack instant drawn and named; a line that carries on
    through slack has its slack intervals shaded and its peak (a snap's, between the
    outputs) marked, on a tension axis that is logarithmic above the outputs' largest."""
    hours = trajectory.t_s / 3600.0
    tension_mN = trajectory.tension_N * 1e3
    panels = (
        (tension_mN, "tension (mN)", TENSION_RESOLUTION * np.max(np.abs(tension_mN)), "mN"),
        (_break_wraps(trajectory.alpha_deg), "alpha, in-plane (deg)", ANGLE_RESOLUTION_DEG,
         "deg"),
        (trajectory.beta_deg, "beta, out-of-plane (deg)", ANGLE_RESOLUTION_DEG, "deg"),
    )
    for ax, (values, label, resolution, unit) in zip(axes, panels):
        ax.plot(hours, values, lw=0.8)
        _honest_limits(ax, values, resolution, unit)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if trajectory.through_slack:
            for start, end in trajectory.slack_intervals():
                ax.axvspan(start / 3600.0, (trajectory.t_s[-1] if end is None else end) / 3600.0,
                           color="tab:red", alpha=0.15, lw=0)
        elif trajectory.slack_t_s is not None:
            ax.axvline(trajectory.slack_t_s / 3600.0, color="tab:red", ls="--", lw=0.8)
    minimum = trajectory.tension_minimum
    axes[0].plot(minimum.t_s / 3600.0, minimum.tension_N * 1e3, "v", color="tab:red", ms=5,
                 label=f"minimum {minimum.tension_N * 1e3:.4g} mN")
    if trajectory.through_slack:
        peak, largest = trajectory.tension_peak, float(np.max(tension_mN))
        axes[0].plot(peak.t_s / 3600.0, peak.tension_N * 1e3, "^", color="tab:purple", ms=5,
                     label=f"peak {peak.tension_N * 1e3:.4g} mN")
        if trajectory.slack_intervals():
            axes[0].plot([], [], color="tab:red", alpha=0.15, lw=6, label="slack")
        if peak.tension_N * 1e3 > 10 * largest > 0:  # a snap far above the outputs
            axes[0].set_yscale("symlog", linthresh=largest)
    axes[0].legend(fontsize=8, loc="upper right")
    slack = trajectory.slack_t_s is not None
    message = textwrap.fill(trajectory.message, 100)
    axes[0].set_title(heading + (f"\n{message}" if slack else ""), fontsize=9,
                      color="tab:red" if slack else "k")
    axes[-1].set_xlabel("time (h)")


def _honest_limits(ax, values: np.ndarray, resolution: float, unit: str) -> None:
    """If ``values`` vary by no more than ``resolution``, show them as the constant they are:
    limits of +-5 % (+-1 deg about 0 for angles) and a note of the variation's size."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return
    spread = float(np.ptp(finite))
    if spread > resolution:
        return
    centre = float(np.mean(finite))
    half = 0.05 * abs(centre) if unit == "mN" else 1.0
    ax.set_ylim(centre - half, centre + half)
    ax.yaxis.set_major_formatter(ScalarFormatter(useOffset=False))
    ax.text(0.02, 0.9, f"constant: varies by {spread:.1e} {unit}", transform=ax.transAxes,
            fontsize=8, color="0.3", va="top")


def _break_wraps(angle_deg: np.ndarray) -> np.ndarray:
    """The angle with NaN where it wraps by 360 deg, so no line is drawn across."""
    broken = np.array(angle_deg, dtype=float)
    broken[1:][np.abs(np.diff(angle_deg)) > 180.0] = np.nan
    return broken
