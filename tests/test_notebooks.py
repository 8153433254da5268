"""The notebooks in analysis/ execute top to bottom (they are stored without outputs)."""


import nbformat
import pytest
from conftest import REPO
from nbclient import NotebookClient

pytestmark = pytest.mark.slow

NOTEBOOKS = sorted((REPO / "analysis").glob("*.ipynb"))


def run_notebook(path, cwd):
    """Executes a notebook stored without outputs; returns it with its outputs."""
    nb = nbformat.read(path, as_version=4)
    assert all(not cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), "strip the outputs"
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}).execute()
    return nb


def images(nb):
    return [o for cell in nb.cells for o in cell.get("outputs", []) if "image/png" in o.get("data", {})]


@pytest.mark.parametrize("path", [p for p in NOTEBOOKS if not nbformat.read(p, as_version=4).metadata.get(
    "rllib_factored", {}).get("needs_results")], ids=lambda p: p.name)
def test_notebook_runs_and_is_stored_without_outputs(path, tmp_path, monkeypatch):
    monkeypatch.setenv("RLLIB_FACTORED_BUDGET", "8000")  # your_own_env's trainings: 2 iterations, not 15
    nb = run_notebook(path, tmp_path)
    assert len(images(nb)) >= 3  # the graph drawing, the mask, the robot drawing
