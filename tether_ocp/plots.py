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
