"""The analysis notebooks run top to bottom (nbclient, a real kernel), on the
built-in default scenario and on the smoke campaign."""

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

# Three real kernels, each compiling the planner (about 2.3 min each): run by CI with -m slow.
pytestmark = pytest.mark.slow

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


@pytest.mark.parametrize(
    "name, figures",
    [("01_single_capture.ipynb", 5), ("02_campaign_analysis.ipynb", 5), ("03_tuning.ipynb", 2)],
)
def test_notebook_runs_top_to_bottom(name, figures, tmp_path, monkeypatch):
    monkeypatch.delenv("JAXPLAN_RESULTS", raising=False)
    monkeypatch.delenv("JAXPLAN_SCENARIO", raising=False)
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    # Committed without outputs (small diffs, no stale figures).
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
    assert any("parameters" in c.metadata.get("tags", []) for c in nb.cells)
    NotebookClient(
        nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}
    ).execute()
    images = sum(
        1 for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})
    )
    assert images >= figures, f"only {images} figures rendered"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    if os.environ.get("JAXPLAN_KEEP_NOTEBOOKS"):
        nbformat.write(nb, Path(os.environ["JAXPLAN_KEEP_NOTEBOOKS"]) / name)
