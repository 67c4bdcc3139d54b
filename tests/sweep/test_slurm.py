"""The job scripts in jobs/ against a real single-node Slurm (jobs/slurm_local.sh: Debian's slurm-wlm and
munge on a private configuration). Where Slurm is not installed or does not start, the tests are skipped
with the reason, never passed."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr

from tests.sweep.helpers import PLATE_HUMIDITY, ROOT, manifest, write_spec

pytestmark = pytest.mark.xdist_group("slurm")  # its fixture runs once, on one xdist worker

JOBS = ROOT / "jobs"


def _free_port_pair() -> int:
    for _ in range(50):
        with socket.socket() as a:
            a.bind(("", 0))
            port = a.getsockname()[1]
        try:
            with socket.socket() as b:
                b.bind(("", port + 1))
            return port
        except OSError:
            continue
    raise RuntimeError("no two free consecutive ports")


@pytest.fixture(scope="module")
def slurm(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("slurm")
    conf_dir = base / "cluster"
    env = dict(os.environ, HPCEVAP_SLURM_PORT=str(_free_port_pair()))
    start = subprocess.run([str(JOBS / "slurm_local.sh"), "start", str(conf_dir)], capture_output=True,
                           text=True, env=env, timeout=120)  # fmt: skip
    if start.returncode != 0:
        pytest.skip(f"no single-node Slurm here: {start.stderr.strip() or start.stdout.strip()}")
    wrapper = base / "hpcevap"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m hpcevap.cli "$@"\n')
    wrapper.chmod(0o755)
    env.update(SLURM_CONF=str(conf_dir / "slurm.conf"), HPCEVAP=str(wrapper), HPCEVAP_PYTHON=sys.executable,
               PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")  # fmt: skip
    try:
        yield env, base
    finally:
        subprocess.run([str(JOBS / "slurm_local.sh"), "stop", str(conf_dir)], env=env, timeout=60)


def _sh(env, *cmd: str) -> str:
    # from the test's folder: a job without --output writes slurm-<id>.out into the submission folder
    cwd = Path(env["SLURM_CONF"]).parents[1]
    proc = subprocess.run(list(cmd), capture_output=True, text=True, env=env, cwd=cwd, timeout=60)
    assert proc.returncode == 0, f"{cmd}: {proc.stderr}"
    return proc.stdout.strip()


def _job(env, job: str) -> dict[str, str]:
    text = _sh(env, "scontrol", "show", "job", "-o", job).splitlines()[0]
    return dict(p.split("=", 1) for p in text.split() if "=" in p)


def _wait(env, job: str, states: set[str], timeout: float = 240.0) -> dict[str, str]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = _job(env, job)
        if info["JobState"] in states:
            return info
        time.sleep(0.5)
    raise AssertionError(f"job {job} still {info['JobState']} after {timeout} s: {info.get('Reason')}")


def test_mpi_job_checkpoints_on_sigterm_requeues_and_completes(slurm) -> None:
    env, base = slurm
    spec = write_spec(base / "mpi.toml", axes=PLATE_HUMIDITY.replace("[0.1, 0.9]", "[0.5]"), steps=30,
                      extra_set=["output.checkpoint_every_steps=6"], name="slurm_mpi")  # fmt: skip
    out = base / "mpi"
    log = base / "mpi.out"
    job = _sh(env, "sbatch", "--parsable", "--ntasks=2", f"--output={log}", str(JOBS / "sweep.sbatch"),
              str(spec), str(out))  # fmt: skip
    deadline = time.monotonic() + 300  # a loaded 2-core machine: job start, two Python start-ups, set-up
    while time.monotonic() < deadline:  # both ranks are inside an instance
        m = manifest(out) if (out / "sweep.json").exists() else {"instances": {}}
        running = [i for i, e in m["instances"].items() if e["status"] == "running"]
        if len(running) == 2 and all((out / "runs" / i / "diagnostics.nc").exists() for i in running):
            break
        time.sleep(0.2)
    else:
        raise AssertionError(f"the sweep job never ran both instances: {log.read_text()}")
    _sh(env, "scancel", "--signal=TERM", job)  # what --signal=TERM@120 sends to the tasks before the limit
    info = _wait(env, job, {"PENDING"})
    assert int(info["Restarts"]) == 1, info
    m = manifest(out)
    assert {e["status"] for e in m["instances"].values()} == {"interrupted"}
    assert all((out / "runs" / i / "checkpoint.h5").is_file() for i in m["instances"])
    # Start the requeued job at once instead of after its ~2 min BeginTime, but only once the node has
    # released the first run (idle): a job started while its previous batch step is still ending can be
    # charged with that step's end and marked FAILED.
    deadline = time.monotonic() + 120
    while _sh(env, "sinfo", "-h", "-N", "-o", "%t") != "idle" and time.monotonic() < deadline:
        time.sleep(0.5)
    time.sleep(1.0)
    _sh(env, "scontrol", "update", f"jobid={job}", "StartTime=now")
    info = _wait(env, job, {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT"})
    text = log.read_text()
    assert info["JobState"] == "COMPLETED" and info["ExitCode"] == "0:0", text
    m = manifest(out)
    assert {e["status"] for e in m["instances"].values()} == {"complete"}
    assert [inv["exit_status"] for inv in m["invocations"]] == [75, 0]
    assert {e["rank"] for e in m["instances"].values()} == {0, 1}
    assert "requeueing" in text and "exited 75" in text and "exited 0" in text
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert ds.sizes["instance"] == 2


def test_array_shards_then_dependent_aggregation(slurm) -> None:
    """An array range that does not start at 0 (1-2): task I of the range runs shard I of 2."""
    env, base = slurm
    spec = write_spec(base / "array.toml", axes=PLATE_HUMIDITY, steps=6, name="slurm_array")
    out = base / "array"
    said = _sh(env, str(JOBS / "submit_sweep.sh"), "array", str(spec), str(out), "--array=1-2", "--gpus=1",
               f"--output={base}/array-%a.out")  # fmt: skip
    sweep_job, agg_job = said.split()[2].rstrip(","), said.split()[5]
    info = _job(env, agg_job)
    assert info["Dependency"].startswith(f"afterok:{sweep_job}"), info
    done = _wait(env, agg_job, {"COMPLETED", "FAILED", "CANCELLED"})
    assert done["JobState"] == "COMPLETED", (base / "array-1.out").read_text()
    shards = [manifest(out, f"sweep.shard-{i}-of-2.json") for i in range(2)]
    ids = [set(s["instances"]) for s in shards]
    assert ids[0] and ids[1] and not ids[0] & ids[1] and len(ids[0] | ids[1]) == 4  # disjoint, all of them
    assert all(e["status"] == "complete" for s in shards for e in s["instances"].values())
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert sorted(ds["instance"].values) == sorted(ids[0] | ids[1])
        assert set(ds["relative_humidity"].values) == {0.1, 0.9}
