"""The phantom notebook runs headless on small images and writes its figures (no outputs committed: test_figures)."""

from pathlib import Path

import nbformat
import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "phantom.ipynb"

pytestmark = [pytest.mark.slow, pytest.mark.integration]


def test_notebook_runs_small_and_writes_figures(tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("ANGIONAV_NB_SMALL", "1")
    monkeypatch.setenv("ANGIONAV_FIG_DIR", str(tmp_path))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    monkeypatch.setenv("NO_ALBUMENTATIONS_UPDATE", "1")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOK.parent)}}
    )
    client.execute()
    assert (tmp_path / "phantom_grid.png").stat().st_size > 0
    assert (tmp_path / "phantom_ground_truth.png").stat().st_size > 0
    assert (tmp_path / "phantom_crossings_hist.png").stat().st_size > 0
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "crossings_mean" in text
    arcade = NOTEBOOK.parents[1].parent / "shared" / "data" / "arcade"
    assert (tmp_path / "phantom_vs_arcade_widths.png").exists() == arcade.exists()
