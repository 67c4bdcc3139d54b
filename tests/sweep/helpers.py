"""Run ``hpcevap sweep`` as users do: a subprocess, serial or under ``mpiexec -n N``, always with a timeout
(a deadlocked MPI sweep fails the test instead of hanging the suite)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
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


def signal_when_running(
    cmd: list[str], out: Path, count: int, signum: int, timeout_s: float = 180.0
) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Start the sweep ``cmd``, send ``signum`` once ``count`` instances are running and have written their
    first record, and wait for it to end. Returns the ended process and the ids that were running."""

    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env()
    )
    try:
        deadline = time.monotonic() + timeout_s
        running: list[str] = []
        while time.monotonic() < deadline:
            m = manifest(out) if (out / "sweep.json").exists() else {"instances": {}}
            running = [i for i, e in m["instances"].items() if e["status"] == "running"]
            if len(running) >= count and all((out / "runs" / i / "diagnostics.nc").exists() for i in running):
                break
            time.sleep(0.05)
        else:
            raise AssertionError(f"the sweep never ran {count} instance(s) at once")
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr), running
