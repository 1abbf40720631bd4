"""The notebooks run top to bottom (their own assertions check the numbers they discuss),
and are committed without outputs so they never go stale."""

from __future__ import annotations

import shutil
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_top_to_bottom(path, tmp_path, monkeypatch, shared_cache):
    copy = tmp_path / path.name
    shutil.copy(path, copy)
    monkeypatch.setenv("TETHER_OCP_SCENARIOS", str(ROOT / "scenarios"))
    notebook = nbformat.read(copy, as_version=4)
    if notebook.metadata.get("tether_ocp", {}).get("compiled"):  # too slow interpreted
        monkeypatch.setenv("TETHER_OCP_COMPILE", "1")
        monkeypatch.setenv("TETHER_OCP_CACHE", str(shared_cache))
    NotebookClient(notebook, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [output for cell in notebook.cells if cell.cell_type == "code"
              for output in cell.outputs if output.output_type == "error"]
    assert not errors


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_committed_notebook_has_no_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, \
                f"{path.name}: strip the outputs before committing"


def test_there_are_notebooks():
    assert {p.stem[:2] for p in NOTEBOOKS} >= {"01"}
