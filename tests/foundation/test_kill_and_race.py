"""Processes against the run directory (issue 9): signals from the first instruction, a closed stdout,
20 random SIGKILLs with a resume after each, two runs started together into one directory, and the
batch script's requeue. Each test failed on feddaee (exit 143/138 in set-up, exit 1 on a closed pipe,
two runs exiting 0 with mixed files)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import xarray as xr

from hpcevap.config import load_scene
from hpcevap.output.checkpoint import read_checkpoint
from hpcevap.output.rundir import ASIDE_PREFIX, LOCK_NAME

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "configs" / "scenes" / "humid_box.toml"
SMALL = ["--set", "air.cell_size_m=0.05"]  # 10^3 cells: the processes, not the physics, are under test
EVERY_STEP = ["--set", "output.checkpoint_every_steps=1", "--set", "output.diagnostics_every_steps=1"]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def _cmd(out: Path, *extra: str) -> list[str]:
    run = [sys.executable, "-m", "hpcevap.cli", "run", str(SCENE), "--device", "cpu", "--out", str(out)]
    return [*run, *SMALL, *extra]


def _start(out: Path, *extra: str, stdout=subprocess.DEVNULL) -> subprocess.Popen:
    return subprocess.Popen(
        _cmd(out, *extra), stdout=stdout, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV
    )


def _wait_for_lock(out: Path, proc: subprocess.Popen, timeout: float = 60.0) -> bool:
    """True once ``proc`` holds the run directory's lock (main() has started and loaded the scene)."""
    deadline = time.monotonic() + timeout
    mark = f"pid {proc.pid},"
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if mark in (out / LOCK_NAME).read_text():
                return True
        except FileNotFoundError:
            pass
        time.sleep(0.002)
    return False


def _wait_for_loop(proc: subprocess.Popen) -> bool:
    """True once ``proc`` has finished set-up and is about to step (its log says so on stdout)."""
    for line in proc.stdout:
        if line.startswith("set-up took"):
            return True
    return False


def _files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# -- signals from the first instruction --------------------------------------------------------------------
def test_sigterm_during_setup_exits_75_and_restores_what_was_there(tmp_path: Path) -> None:
    fresh = tmp_path / "fresh"
    proc = _start(fresh, "--steps", "50", "--quiet")
    assert _wait_for_lock(fresh, proc)
    proc.send_signal(signal.SIGTERM)  # during Model.from_scene: no step has run
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 75, err
    assert "SIGTERM during set-up" in _one_line(err)
    assert not fresh.exists()  # nothing to resume: the batch script starts the run again

    earlier = tmp_path / "earlier"
    subprocess.run(_cmd(earlier, "--steps", "2", "--quiet"), check=True, cwd=ROOT, capture_output=True)
    before = _files(earlier)
    proc = _start(earlier, "--steps", "50", "--quiet", "--overwrite")
    assert _wait_for_lock(earlier, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 75, err
    assert _files(earlier) == before  # --overwrite had not yet replaced the earlier run


def test_sigusr1_during_setup_checkpoints_at_the_first_step(tmp_path: Path) -> None:
    out = tmp_path / "usr1"
    proc = _start(out, "--steps", "3", "--quiet")
    assert _wait_for_lock(out, proc)
    proc.send_signal(signal.SIGUSR1)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "SIGUSR1: checkpoint written at step 1" in (out / "run.log").read_text()


def test_batch_script_requeues_on_75_and_resumes_from_a_checkpoint(tmp_path: Path) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "hpcevap"
    fake.write_text(f'#!/bin/sh\necho "$@" > {tmp_path}/args\nexit ${{FAKE_STATUS}}\n')
    (bin_dir / "scontrol").write_text(f'#!/bin/sh\necho "$@" > {tmp_path}/scontrol\n')
    for p in bin_dir.iterdir():
        p.chmod(0o755)
    out = tmp_path / "out"
    env = dict(os.environ, HPCEVAP=str(fake), PATH=f"{bin_dir}:{os.environ['PATH']}", SLURM_JOB_ID="77")
    script = ["bash", str(ROOT / "jobs" / "run_scene.sbatch"), str(SCENE), str(out)]
    proc = subprocess.run(script, env={**env, "FAKE_STATUS": "75"}, capture_output=True, text=True)
    assert proc.returncode == 0 and (tmp_path / "scontrol").read_text().split() == ["requeue", "77"]
    assert "--resume" not in (tmp_path / "args").read_text()  # SIGTERM in set-up: start over
    (tmp_path / "scontrol").unlink()
    out.mkdir()
    (out / "checkpoint.h5").write_bytes(b"")
    proc = subprocess.run(script, env={**env, "FAKE_STATUS": "2"}, capture_output=True, text=True)
    assert proc.returncode == 2 and not (tmp_path / "scontrol").exists()
    assert "--resume" in (tmp_path / "args").read_text()


def test_batch_script_overwrite_requeued_in_setup_does_not_resume_the_earlier_run(tmp_path: Path) -> None:
    """``--overwrite`` and a SIGTERM during set-up: hpcevap restores the earlier run and exits 75; the
    requeued segment (SLURM_RESTART_COUNT = 1) finds the earlier run's checkpoint.h5 and must start this
    job's run again with --overwrite, not resume the earlier one; once this job's run has replaced
    diagnostics.nc, the next segment resumes it."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "hpcevap"
    # FAKE_REPLACE: the run got past its first record (a new diagnostics.nc, as hpcevap writes it: renamed
    # over the old name); otherwise it leaves the directory as it was (an earlier run moved aside and back)
    fake.write_text(
        f'#!/bin/sh\necho "$@" > {tmp_path}/args\n'
        'if [ -n "$FAKE_REPLACE" ]; then echo new > "$FAKE_OUT/.d.tmp" && mv "$FAKE_OUT/.d.tmp" '
        '"$FAKE_OUT/diagnostics.nc"; echo new > "$FAKE_OUT/checkpoint.h5"; fi\n'
        "exit ${FAKE_STATUS}\n"
    )
    (bin_dir / "scontrol").write_text(f'#!/bin/sh\necho "$@" >> {tmp_path}/scontrol\n')
    for p in bin_dir.iterdir():
        p.chmod(0o755)
    out = tmp_path / "out"
    out.mkdir()
    (out / "diagnostics.nc").write_text("earlier")
    (out / "checkpoint.h5").write_text("earlier")
    env = dict(os.environ, HPCEVAP=str(fake), PATH=f"{bin_dir}:{os.environ['PATH']}", SLURM_JOB_ID="77")
    env["FAKE_OUT"] = str(out)
    env.pop("SLURM_RESTART_COUNT", None)
    script = ["bash", str(ROOT / "jobs" / "run_scene.sbatch"), str(SCENE), str(out), "--overwrite"]

    def segment(restart: int | None, status: int, replace: bool = False) -> list[str]:
        e = {**env, "FAKE_STATUS": str(status), "FAKE_REPLACE": "1" if replace else ""}
        if restart is not None:
            e["SLURM_RESTART_COUNT"] = str(restart)
        proc = subprocess.run(script, env=e, capture_output=True, text=True)
        assert proc.returncode == (0 if status == 75 else status), proc.stderr
        return (tmp_path / "args").read_text().split()

    args = segment(None, 75)  # SIGTERM in set-up: the earlier run is back
    assert "--overwrite" in args and "--resume" not in args
    args = segment(1, 75)  # again in set-up on the requeue: still this job's fresh start
    assert "--overwrite" in args and "--resume" not in args
    assert (out / "checkpoint.h5").read_text() == "earlier"
    args = segment(2, 75, replace=True)  # past the first record, then the time limit: a checkpoint of ours
    assert "--overwrite" in args and "--resume" not in args
    args = segment(3, 0)
    assert "--resume" in args and "--overwrite" not in args
    assert (tmp_path / "scontrol").read_text().split() == ["requeue", "77"] * 3
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.h5", "diagnostics.nc"]  # no note left


# -- a closed stdout -----------------------------------------------------------------------------------------
def test_a_closed_stdout_never_fails_the_run(tmp_path: Path) -> None:
    """``hpcevap run ... | head -1``, with a SIGUSR1 after the pipe closed (its log line goes nowhere)."""
    out = tmp_path / "pipe"
    proc = _start(out, "--steps", "30", "--set", "output.diagnostics_every_steps=1", stdout=subprocess.PIPE)
    assert proc.stdout.readline().startswith("hpcevap ")
    proc.stdout.close()
    deadline = time.monotonic() + 60
    while not (out / "diagnostics.nc").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    if proc.poll() is None:
        proc.send_signal(signal.SIGUSR1)
    err = proc.stderr.read()
    proc.wait(timeout=120)
    assert proc.returncode == 0, err
    assert err == ""  # no BrokenPipeError, not even at interpreter exit
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        assert ds.attrs["status"] == "complete" and int(ds["step"].values[-1]) == 30


# -- kill and race ----------------------------------------------------------------------------------------
def _state(out: Path) -> dict[str, np.ndarray]:
    with h5py.File(out / "checkpoint.h5", "r") as f:
        return {f"{s}/{k}": np.array(v) for s, g in f["systems"].items() for k, v in g.items()}


def _whole(out: Path) -> int:
    """Whatever a SIGKILL left must open: no half-written diagnostics or checkpoint. The checkpoint's step."""
    if (out / "diagnostics.nc").exists():
        with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
            assert ds.sizes["time"] >= 1
    if (out / "checkpoint.h5").exists():
        return read_checkpoint(out / "checkpoint.h5").step  # verifies every checksum
    return -1


def test_twenty_sigkills_then_resume_equal_an_uninterrupted_run(tmp_path: Path) -> None:
    rng = random.Random(20171209)
    steps = ["--steps", "40", *EVERY_STEP]
    ref, out = tmp_path / "ref", tmp_path / "killed"
    subprocess.run(_cmd(ref, *steps), check=True, cwd=ROOT, capture_output=True)
    reached = []
    for _ in range(20):
        again = "--resume" if (out / "checkpoint.h5").exists() else "--overwrite"
        proc = _start(out, *steps, again, stdout=subprocess.PIPE)
        if rng.random() < 0.3:  # in set-up (or the imports before it)
            if _wait_for_lock(out, proc):
                time.sleep(rng.uniform(0.0, 0.5))
        elif _wait_for_loop(proc):  # in the first record, a step, or its writes
            time.sleep(rng.uniform(0.0, 0.8))
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
        reached.append(_whole(out))
    print("checkpoint step after each SIGKILL:", reached)
    assert len(set(reached)) >= 4  # the kills fell at many moments of the run, not all in one place
    again = "--resume" if (out / "checkpoint.h5").exists() else "--overwrite"
    proc = subprocess.run(_cmd(out, *steps, again), capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    a, b = _state(ref), _state(out)
    assert a.keys() == b.keys() and a
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    with xr.open_dataset(ref / "diagnostics.nc", decode_times=False) as da:
        with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as db:
            assert set(da.data_vars) == set(db.data_vars) and db.attrs["status"] == "complete"
            for name in da.data_vars:
                np.testing.assert_array_equal(da[name].values, db[name].values, err_msg=name)
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name or p.name.startswith(ASIDE_PREFIX)]


def test_two_runs_into_one_directory_one_wins_nothing_mixes(tmp_path: Path) -> None:
    out = tmp_path / "both"
    temps = ("293.15", "300.0")
    procs = [_start(out, "--steps", "8", "--quiet", "--set", f"air.temperature_K={t}") for t in temps]
    errs = [p.communicate(timeout=180)[1] for p in procs]
    codes = [p.returncode for p in procs]
    assert sorted(codes) == [0, 2], errs
    winner = codes.index(0)
    loser_says = _one_line(errs[1 - winner])
    assert "another run is writing here (host " in loser_says or "already holds a run" in loser_says
    scene = load_scene(SCENE, ["air.cell_size_m=0.05", f"air.temperature_K={temps[winner]}"])
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        assert f"air.temperature_K={temps[winner]}" in ds.attrs["scene_text"]
        assert f"air.temperature_K={temps[1 - winner]}" not in ds.attrs["scene_text"]
    assert read_checkpoint(out / "checkpoint.h5").scene_sha256 == scene.physics_sha256
    assert (out / "run.log").read_text().count("hpcevap ") == 1
