"""Figures in the paper's style: tension (mN) and libration angles (deg) against time (h)."""

from __future__ import annotations

from os import PathLike

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tether_ocp.trajectory import Trajectory  # noqa: E402


def plot_trajectory(trajectory: Trajectory, path: str | PathLike, title: str | None = None) -> None:
    """Save a three-panel figure (tension, alpha, beta against time) as PNG."""
    hours = trajectory.t_s / 3600.0
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    panels = (
        (trajectory.tension_N * 1e3, "tension (mN)"),
        (_break_wraps(trajectory.alpha_deg), "alpha, in-plane (deg)"),
        (trajectory.beta_deg, "beta, out-of-plane (deg)"),
    )
    for ax, (values, label) in zip(axes, panels):
        ax.plot(hours, values, lw=0.8)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if trajectory.slack_t_s is not None:
            ax.axvline(trajectory.slack_t_s / 3600.0, color="tab:red", ls="--", lw=0.8)
    if trajectory.slack_t_s is not None:
        axes[0].axhline(0.0, color="tab:red", lw=0.5)
        axes[0].set_title(trajectory.message, fontsize=9, color="tab:red")
    axes[-1].set_xlabel("time (h)")
    fig.suptitle(title or trajectory.info.get("scenario", ""))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _break_wraps(angle_deg: np.ndarray) -> np.ndarray:
    """The angle with NaN where it wraps by 360 deg, so no line is drawn across."""
    broken = np.array(angle_deg, dtype=float)
    broken[1:][np.abs(np.diff(angle_deg)) > 180.0] = np.nan
    return broken


def plot_correction_comparison(without: Trajectory, with_correction: Trajectory,
                               path: str | PathLike, title: str | None = None) -> None:
    """Save the paper's Fig. 10 layout: tether length and its percent error, without
    (left) and with (right) state correction. On the right, dots mark the error just
    before each correction, the drift it removed."""
    fig, axes = plt.subplots(2, 2, sharex=True, figsize=(11, 7))
    axes[0, 1].sharey(axes[0, 0])  # lengths on one scale: the drift shows against none
    for column, trajectory in enumerate((without, with_correction)):
        hours = trajectory.t_s / 3600.0
        length = trajectory.length_m + trajectory.length_error_m
        percent = 100.0 * trajectory.length_error_m / trajectory.length_m
        label = trajectory.info.get("state_correction", "off")
        axes[0, column].plot(hours, trajectory.length_m, "k--", lw=0.8, label="desired")
        axes[0, column].plot(hours, length, lw=0.8, label="integrated")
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
    fig.savefig(path, dpi=120)
    plt.close(fig)
