"""The gallery: the paper's result figures (Figs. 3-10) from the shipped scenarios, in the
paper's layout (tension in mN, angles in deg, time in h), and the package's own key figures.

``tether-ocp gallery DIR`` writes them all as PNG; ``docs/gallery/`` holds the copy the
README shows. :func:`paper_figure` gives one figure and the runs behind it (the notebook
``notebooks/01_reproduce_paper.ipynb`` sets each beside the paper's statement).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from tether_ocp.plots import (correction_figure, libration_portrait_figure, save, snap_figure,
                              trajectory_figure, work_precision_figure)
from tether_ocp.scenario import load_scenario
from tether_ocp.simulation import compare_correction, simulate
from tether_ocp.trajectory import Trajectory

@dataclass(frozen=True)
class PaperFigure:
    """One result figure of the paper.

    key : ``"fig03"`` ... ``"fig10"``.
    scenarios : the shipped scenarios (file stems) it shows, one column each.
    layout : ``"histories"`` (tension, alpha, beta against time), ``"portrait"`` (the same
        with beta against alpha) or ``"correction"`` (length and its error without and with
        state correction).
    claim : what the paper says of it, in its words.
    """

    key: str
    scenarios: tuple[str, ...]
    layout: str
    claim: str


PAPER_FIGURES = {figure.key: figure for figure in (
    PaperFigure("fig03", ("fig03_baseline_400km",), "histories",
                "Note the tension value of 0.144 millinewtons confirms the value found by "
                "equation (1) of 0.1439 millinewtons."),
    PaperFigure("fig04", ("fig04_alpha20", "fig04_beta20"), "histories",
                "As has been established by previous studies, the out-of-plane libration "
                "induces an in-plane libration. In both cases the tension never goes below "
                "0.1 millinewtons, but does vary up to 0.2 millinewtons."),
    PaperFigure("fig05", ("fig05_beta20_alphadot",), "portrait",
                "An obvious near-periodic motion has been established between the in-plane "
                "and out-of-plane motions."),
    PaperFigure("fig06", ("fig06_alphadot", "fig06_betadot"), "histories",
                "In both cases the tension fluctuates significantly but the tether remains "
                "taut."),
    PaperFigure("fig07", ("fig07_perturbed_baseline",), "histories",
                "The tension in the tether is maintained even in the presence of these "
                "primary perturbations."),
    PaperFigure("fig08", ("fig08_perturbed_fig5",), "portrait",
                "The nearly periodic behavior between the in-plane and out-of-plane motion is "
                "still present, although now not as well defined. [...] However, tether "
                "tension is still maintained."),
    PaperFigure("fig09", ("fig09_baseline_900km", "fig09_perturbed_900km"), "histories",
                "The tether tension is slightly reduced as expected. While not shown, with "
                "perturbations active the tether tension remains above 0.1 millinewtons."),
    PaperFigure("fig10", ("fig10_state_correction",), "correction",
                "When state correction was used, an order of magnitude improvement was "
                "realized."),
)}


def paper_figure(key: str, scenarios: str | Path,
                 progress: Callable[[str], None] | None = None
                 ) -> tuple[Figure, dict[str, Trajectory]]:
    """The paper's figure ``key`` from the scenario files in ``scenarios`` and the runs it
    shows (by scenario stem; for ``fig10`` by ``"without"`` and ``"with"`` correction)."""
    if key not in PAPER_FIGURES:
        raise KeyError(f"unknown paper figure {key!r}; valid: {', '.join(PAPER_FIGURES)}")
    spec = PAPER_FIGURES[key]
    loaded = {stem: load_scenario(Path(scenarios) / f"{stem}.toml") for stem in spec.scenarios}
    title = f"AIAA 2004-5311 Fig. {int(key[3:])}"
    if spec.layout == "correction":
        (scenario,) = loaded.values()
        runs = compare_correction(scenario, progress=progress)
        return correction_figure(runs["without"], runs["with"], title), runs
    runs = {stem: simulate(scenario, progress=progress) for stem, scenario in loaded.items()}
    if spec.layout == "portrait":
        (trajectory,) = runs.values()
        return libration_portrait_figure(trajectory, f"{title}: {trajectory.info['scenario']}"), runs
    return trajectory_figure(list(runs.values()), titles=list(runs), title=title), runs


def _paper_figures(scenarios: Path) -> dict[str, Callable[[], Figure]]:
    return {f"paper_{key}": (lambda key=key: paper_figure(key, scenarios)[0])
            for key in PAPER_FIGURES}


def _manoeuvre_figure(scenarios: Path, name: str) -> Figure:
    """The optimal length manoeuvre of a shipped scenario (deploy_10m, retrieve_10m,
    damp_libration_10m), refined and re-simulated, against its baselines."""
    from tether_ocp.deployment.baselines import evaluate_baselines
    from tether_ocp.deployment.plots import deployment_figure
    from tether_ocp.deployment.solve import optimize_deployment

    result = optimize_deployment(load_scenario(scenarios / f"{name}.toml"))
    return deployment_figure(result, evaluate_baselines(result.problem))


def _envelope_figure(scenarios: Path, plane: str) -> Figure:
    """The safe initial errors of the baseline at 400 km (point mass, 3300 s: past the
    retrograde half of an in-plane libration)."""
    from tether_ocp.analysis.envelope import safe_envelope
    from tether_ocp.analysis.plots import envelope_figure

    baseline = load_scenario(scenarios / "fig03_baseline_400km.toml").updated(
        {"propagation": {"duration_s": ENVELOPE_HORIZON_S}})
    return envelope_figure(safe_envelope(baseline, plane))


def _snap_figure(scenarios: Path) -> Figure:
    """The retrograde swing: the rigid line ending at its slack, the elastic one
    (slack_snap_elastic) carrying on through its slack phases and snaps."""
    elastic = load_scenario(scenarios / "slack_snap_elastic.toml")
    rigid = simulate(load_scenario(scenarios / "slack_retrograde_alphadot.toml"))
    return snap_figure(rigid, simulate(elastic), elastic, "slack and snap: slack_snap_elastic")


def _sweep_figure(scenarios: Path) -> Figure:
    """The Monte Carlo histogram of the shipped sweep (fig07 with deployment errors)."""
    from tether_ocp.analysis.plots import sweep_figure
    from tether_ocp.analysis.sweep import run_sweep

    return sweep_figure(run_sweep(load_scenario(scenarios / "monte_carlo_perturbed_baseline.toml")))


ENVELOPE_HORIZON_S = 3300.0
"""Horizon of the gallery's envelopes, s: longer than half an in-plane libration period
(3207 s), so a tether released at -alpha0 reaches its retrograde swing too."""


def gallery_figures(scenarios: str | Path, work_precision: str | Path | None = None
                    ) -> dict[str, Callable[[], Figure]]:
    """Every gallery figure by file stem, each a function that computes and draws it."""
    scenarios = Path(scenarios)
    figures = {
        **_paper_figures(scenarios),
        "deployment": lambda: _manoeuvre_figure(scenarios, "deploy_10m"),
        "retrieve": lambda: _manoeuvre_figure(scenarios, "retrieve_10m"),
        "damp_libration": lambda: _manoeuvre_figure(scenarios, "damp_libration_10m"),
        "envelope_angles": lambda: _envelope_figure(scenarios, "angles"),
        "envelope_rates": lambda: _envelope_figure(scenarios, "rates"),
        "monte_carlo": lambda: _sweep_figure(scenarios),
        "slack_snap": lambda: _snap_figure(scenarios),
    }
    if work_precision is not None:
        results = json.loads(Path(work_precision).read_text())
        figures["work_precision"] = lambda: work_precision_figure(results)
    return figures


def make_gallery(directory: str | Path, scenarios: str | Path,
                 work_precision: str | Path | None = None,
                 progress: Callable[[str], None] | None = None,
                 only: Sequence[str] | None = None) -> list[Path]:
    """Write the gallery figures as PNG into ``directory``; return the files written.

    ``work_precision``: a result file of ``benchmarks/run.py`` (JSON) to plot, if given;
    ``only``: the figures' stems to make (default: all; see :func:`gallery_figures`).
    """
    say = progress or (lambda message: None)
    figures = gallery_figures(scenarios, work_precision)
    unknown = sorted(set(only or ()) - set(figures))
    if unknown:
        raise KeyError(f"unknown gallery figure(s) {', '.join(unknown)}; valid: "
                       + ", ".join(figures))
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, draw in figures.items():
        if only and stem not in only:
            continue
        written.append(directory / f"{stem}.png")
        save(draw(), written[-1])
        say(f"wrote {written[-1]}")
    return written
