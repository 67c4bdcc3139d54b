from __future__ import annotations

from pathlib import Path

import pytest

from tests.sweep.helpers import PLATE_HUMIDITY, run_sweep, write_spec


@pytest.fixture(scope="session")
def mpi_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, object]:
    """A complete 2 x 2 drop sweep of 12 steps per instance, run by ``mpiexec -n 2`` on the CPU."""
    base = tmp_path_factory.mktemp("mpi_sweep")
    spec = write_spec(base / "spec.toml", axes=PLATE_HUMIDITY, steps=12, name="drop_test")
    out = base / "sweep"
    proc = run_sweep(spec, out, ranks=2)
    return spec, out, proc
