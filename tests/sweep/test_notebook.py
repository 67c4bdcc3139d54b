"""postprocess/notebooks/mass_budget.ipynb runs headless (nbclient) on a small real sweep and writes its
figures, so that it cannot rot."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from tests.sweep.helpers import ROOT

NOTEBOOK = ROOT / "postprocess" / "notebooks" / "mass_budget.ipynb"
FIGURES = ["closure.png", "net_evaporation.png", "rates.png", "reservoirs.png"]


def _execute(target: Path, figures: Path, monkeypatch) -> None:
    monkeypatch.setenv("HPCEVAP_SWEEP", str(target))
    monkeypatch.setenv("HPCEVAP_FIGURES", str(figures))
    monkeypatch.setenv("PYTHONPATH", str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(
        nb, timeout=180, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
    ).execute()
    assert sorted(p.name for p in figures.glob("*.png")) == FIGURES
    assert all((figures / f).stat().st_size > 5000 for f in FIGURES)  # drawn, not empty canvases


def test_notebook_on_a_sweep(mpi_sweep, tmp_path: Path, monkeypatch) -> None:
    _, out, proc = mpi_sweep
    assert proc.returncode == 0, proc.stderr
    _execute(out, tmp_path / "figures", monkeypatch)
