"""Figures of the sensitivity studies: derivatives against time, the safe region, the
distribution of the minimum tension. Each ``*_figure`` returns the Figure (for notebooks);
each ``plot_*`` saves it as PNG (:func:`tether_ocp.plots.save`)."""

from __future__ import annotations

from os import PathLike
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from tether_ocp.plots import plt, save

if TYPE_CHECKING:
    from tether_ocp.analysis.envelope import Envelope
    from tether_ocp.analysis.sensitivity import TensionSensitivity
    from tether_ocp.analysis.sweep import SweepResult


def sensitivity_figure(result: "TensionSensitivity") -> Figure:
    """The tension and each dT/dq against time (h), the minimum marked."""
    hours = result.t_s / 3600.0
    fig, axes = plt.subplots(1 + len(result.wrt), 1, sharex=True,
                             figsize=(8, 2.2 * (1 + len(result.wrt))))
    axes[0].plot(hours, result.tension_N * 1e3, lw=0.8)
    axes[0].plot(result.minimum.t_s / 3600.0, result.minimum.tension_N * 1e3, "v",
                 color="tab:red", label="minimum")
    axes[0].set_ylabel("tension (mN)")
    axes[0].legend(fontsize=8)
    for ax, name in zip(axes[1:], result.wrt):
        ax.plot(hours, result.derivatives[name] * 1e3, lw=0.8)
        ax.set_ylabel(f"dT/d{name}\n(mN per {result.units[name]})", fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (h)")
    fig.suptitle(f"{result.info.get('scenario', '')}: sensitivity of the tension")
    fig.tight_layout()
    return fig


def envelope_figure(envelope: "Envelope") -> Figure:
    """The safe region in the plane: the boundary point on each direction, joined and
    filled; a direction with no crossing is drawn to the scan limit (an open circle)."""
    first, second = envelope.names
    x, y = envelope.points(open_at=envelope.max_magnitude).T
    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.fill(x, y, color="tab:green", alpha=0.25, label=f"tension > {envelope.margin_N:g} N")
    ax.plot(np.append(x, x[0]), np.append(y, y[0]), color="tab:green", lw=1.0)
    open_ = ~np.isfinite(envelope.magnitude)
    if open_.any():
        ax.plot(x[open_], y[open_], "o", mfc="none", color="tab:gray",
                label=f"no crossing up to {envelope.max_magnitude:g} {envelope.unit}")
    ax.plot(x[~open_], y[~open_], ".", color="tab:green")
    ax.plot(*envelope.center, "k+", ms=10, label="scenario")
    ax.set_xlabel(f"{first} ({envelope.unit})")
    ax.set_ylabel(f"{second} ({envelope.unit})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{envelope.scenario}: safe initial {envelope.plane} "
                 f"({envelope.direction_deg.size} directions)", fontsize=10)
    fig.tight_layout()
    return fig


def sweep_figure(result: "SweepResult") -> Figure:
    """The histogram of the samples' minimum tension (mN), slack samples apart."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    evaluated = np.isfinite(result.tension_min_N)
    values, slack = result.tension_min_N[evaluated] * 1e3, result.slack[evaluated]
    title = f"{result.scenario}: {result.samples.size} samples, seed {result.info.get('seed')}"
    bins = np.histogram_bin_edges(values, bins="auto")
    ax.hist(values[~slack], bins=bins, color="tab:blue", alpha=0.8, label="taut")
    if slack.any():
        ax.hist(values[slack], bins=bins, color="tab:red", alpha=0.8,
                label=f"slack ({slack.sum()} of {slack.size})")
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlabel("minimum tension over the horizon (mN)")
    ax.set_ylabel("samples")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_sensitivity(result: "TensionSensitivity", path: str | PathLike) -> None:
    """Save :func:`sensitivity_figure` as PNG."""
    save(sensitivity_figure(result), path)


def plot_envelope(envelope: "Envelope", path: str | PathLike) -> None:
    """Save :func:`envelope_figure` as PNG."""
    save(envelope_figure(envelope), path)


def plot_sweep(result: "SweepResult", path: str | PathLike) -> None:
    """Save :func:`sweep_figure` as PNG."""
    save(sweep_figure(result), path)
