"""The optimal deployment against the baselines: length, rate, tension and in-plane angle."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from os import PathLike

import numpy as np
from matplotlib.figure import Figure

from tether_ocp.deployment.baselines import BaselineResult
from tether_ocp.deployment.solve import DeploymentResult
from tether_ocp.deployment.verification import ProfileRun
from tether_ocp.plots import plt, save


def deployment_figure(result: DeploymentResult, baselines: Sequence[BaselineResult]) -> Figure:
    """Four panels: L (m), L' (m/s), tension (mN, log scale, with the margin) and alpha (deg,
    with the final bound) against time (h), the re-simulated optimum (to t_f) and each
    baseline (over the horizon)."""
    s = result.problem.settings
    runs: list[tuple[str, ProfileRun, dict]] = []
    if result.verification is not None:
        runs.append((f"optimum (t_f = {result.solution.t_f_s:.0f} s)", result.verification.run,
                     {"color": "k", "lw": 1.4}))
    for baseline, color in zip(baselines, ("tab:orange", "tab:blue")):
        if baseline.run is not None:
            runs.append((baseline.name, baseline.run, {"color": color, "lw": 0.9}))
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(9, 10))
    for label, run, style in runs:
        table = run.columns()
        hours = table["t_s"] / 3600.0
        axes[0].plot(hours, table["length_m"], label=label, **style)
        axes[1].plot(hours, table["length_rate_m_s"], **style)
        axes[2].semilogy(hours, np.maximum(table["tension_N"], 1e-12) * 1e3, **style)
        axes[3].plot(hours, table["alpha_deg"], **style)
    axes[2].axhline(s.tension_margin_N * 1e3, color="tab:red", ls="--", lw=0.8,
                    label="tension margin")
    if s.max_tension_N is not None:
        axes[2].axhline(s.max_tension_N * 1e3, color="tab:purple", ls="--", lw=0.8,
                        label="tension ceiling")
    bound = math.degrees(s.final_alpha_max_rad)
    axes[3].axhspan(-bound, bound, color="tab:green", alpha=0.15, label="final bound")
    labels = ("length L (m)", "rate L' (m/s)", "tension (mN)", "alpha, in-plane (deg)")
    for ax, label in zip(axes, labels):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[2].legend(fontsize=8)
    axes[3].legend(fontsize=8)
    axes[-1].set_xlabel("time (h)")
    fig.suptitle(textwrap.fill(f"{result.problem.scenario.name}: {result.message}", 150),
                 fontsize=8)
    fig.tight_layout()
    return fig


def plot_deployment(result: DeploymentResult, baselines: Sequence[BaselineResult],
                    path: str | PathLike) -> None:
    """Save :func:`deployment_figure` as PNG."""
    save(deployment_figure(result, baselines), path)
