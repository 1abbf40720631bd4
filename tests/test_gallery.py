"""The gallery: `tether-ocp gallery DIR` writes the key figures; the README shows exactly the
figures that command makes, from docs/gallery/."""

from __future__ import annotations

import re
from pathlib import Path

from tether_ocp.cli import EXIT_ERROR, EXIT_OK, main
from tether_ocp.gallery import gallery_figures

ROOT = Path(__file__).parents[1]
WORK_PRECISION = ROOT / "benchmarks" / "work_precision.json"


def test_the_command_writes_the_figures_it_is_asked_for(tmp_path, capsys):
    status = main(["gallery", str(tmp_path), "--scenarios", str(ROOT / "scenarios"),
                   "--benchmark", str(WORK_PRECISION),
                   "--only", "paper_fig03", "paper_fig10", "work_precision"])
    assert status == EXIT_OK
    written = sorted(p.name for p in tmp_path.glob("*.png"))
    assert written == ["paper_fig03.png", "paper_fig10.png", "work_precision.png"]
    assert all((tmp_path / name).stat().st_size > 20_000 for name in written)
    assert "wrote" in capsys.readouterr().err


def test_an_unknown_figure_is_one_line(tmp_path, capsys):
    assert main(["gallery", str(tmp_path), "--only", "paper_fig99"]) == EXIT_ERROR
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "paper_fig99" in lines[0] and "paper_fig05" in lines[0]


def test_the_readme_shows_the_gallery_as_the_command_makes_it():
    stems = set(gallery_figures(ROOT / "scenarios", WORK_PRECISION))
    committed = {p.stem for p in (ROOT / "docs" / "gallery").glob("*.png")}
    shown = set(re.findall(r"docs/gallery/([a-z0-9_]+)\.png", (ROOT / "README.md").read_text()))
    assert committed == stems
    assert shown == stems
