"""Run ``hpcevap sweep`` as users do: a subprocess, serial or under ``mpiexec -n N``, always with a timeout
(a deadlocked MPI sweep fails the test instead of hanging the suite)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "configs" / "scenes"
TIMEOUT_S = 240
"""Generous for a 2-core machine shared with other work (a sweep here takes 10-30 s); a hang ends here."""

TEST_SET = ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.002", "output.diagnostics_every_steps=3"]
"""drop_notex at test resolution (16^3 grid, ~20 particles), as in configs/sweeps/drop_plate_humidity_test."""


def mpiexec() -> str:
    """The mpiexec of the MPI that mpi4py uses: the venv's (PyPI mpich), else one on PATH."""
    here = Path(sys.executable).parent / "mpiexec"
    found = str(here) if here.exists() else shutil.which("mpiexec")
    assert found, "no mpiexec: install the declared dependency mpich (pip install mpich) or a site MPI"
    return found


def write_spec(path: Path, *, axes: str, steps: int, extra_set: list[str] = (), name: str = "t") -> Path:
    sets = ", ".join(json.dumps(s) for s in [*TEST_SET, *extra_set])
    path.write_text(
        f'name = "{name}"\nscene = "{SCENES / "drop_notex.toml"}"\nset = [{sets}]\n\n{axes}\n'
        f"[stop]\nsteps = {steps}\n",
        encoding="utf-8",
    )
    return path


PLATE_HUMIDITY = """
[[axis]]
key = "rigid.0.temperature_K"
name = "plate_temperature_K"
values = [313.15, 473.15]

[[axis]]
key = "air.relative_humidity"
name = "relative_humidity"
values = [0.1, 0.9]
"""


def sweep_cmd(spec: Path, out: Path, *args: str, ranks: int = 0) -> list[str]:
    cmd = [
        sys.executable,
        "-m",
        "hpcevap.cli",
        "sweep",
        str(spec),
        "--out",
        str(out),
        "--device",
        "cpu",
        *args,
    ]
    return [mpiexec(), "-n", str(ranks), *cmd] if ranks else cmd


def env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")


def run_sweep(spec: Path, out: Path, *args: str, ranks: int = 0) -> subprocess.CompletedProcess:
    return subprocess.run(
        sweep_cmd(spec, out, *args, ranks=ranks),
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env(),
        timeout=TIMEOUT_S,
    )


def manifest(out: Path, name: str = "sweep.json") -> dict:
    return json.loads((out / name).read_text())


def ran(stdout: str) -> list[str]:
    """Instance ids the log says started running."""
    return [line.split(" running ")[1].split()[0] for line in stdout.splitlines() if " running " in line]
