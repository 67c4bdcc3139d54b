"""Run-directory and I/O discipline (issue 9): lock, safe --overwrite, failed writes, checked checkpoints,
resume at the stop step, stale temporaries, scene names. Each test failed on feddaee.

Most runs go through ``hpcevap.cli.main`` in this process (Warp is loaded once); what needs a process of
its own (a lock held by another process, a real death, signals, a closed pipe) uses ``python -m``.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

from hpcevap.cli import main
from hpcevap.output.checkpoint import read_checkpoint
from hpcevap.output.rundir import ASIDE_PREFIX, LOCK_NAME

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "configs" / "scenes" / "humid_box.toml"
SMALL = ["--set", "air.cell_size_m=0.05"]  # 10^3 cells: the run directory, not the physics, is under test
NOZZLE_OFF_GRID = 'air.inflow=[{face="x_min", center_m=[5.0,5.0], half_size_m=[0.01,0.01], speed_m_s=0.1}]'


def _run(out: Path | None, *extra: str) -> int:
    argv = ["run", str(SCENE), "--device", "cpu", *SMALL, "--quiet", *extra]
    return main(argv + (["--out", str(out)] if out is not None else []))


def _files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def _status(out: Path) -> str:
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        return str(ds.attrs["status"])


def _one_line(err: str) -> str:
    """The one error line; the up-front warnings of hpcevap/estimate.py (e.g. outputs larger than the free
    disk) may come before it."""
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("hpcevap: warning:")]
    assert len(lines) == 1, err
    return lines[0]


def _no_temporaries(out: Path) -> None:
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name or p.name.startswith(ASIDE_PREFIX)]


# -- 1. --overwrite ----------------------------------------------------------------------------------------
def test_overwrite_keeps_the_earlier_run_when_setup_fails(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "3") == 0
    (out / "images").mkdir()
    (out / "images" / "old.png").write_bytes(b"an earlier picture")
    before = _files(out)
    capsys.readouterr()
    # validates (an open face for the inflow), but set-up refuses the nozzle: on feddaee the earlier run was
    # already deleted here
    off_grid = ["--set", NOZZLE_OFF_GRID, "--set", 'air.boundary.x_max="open"']
    assert _run(out, "--steps", "3", "--overwrite", *off_grid) == 2
    assert "nozzle" in _one_line(capsys.readouterr().err)
    assert _files(out) == before
    _no_temporaries(out)
    # a successful --overwrite replaces the whole earlier run, pictures included
    assert _run(out, "--steps", "2", "--overwrite") == 0
    assert not (out / "images").exists() and _status(out) == "complete"
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        assert int(ds["step"].values[-1]) == 2
    _no_temporaries(out)


def test_overwrite_restores_the_earlier_run_when_the_first_step_dies(tmp_path: Path, monkeypatch) -> None:
    from hpcevap.simulation import Simulation

    out = tmp_path / "run"
    assert _run(out, "--steps", "3") == 0
    before = _files(out)

    def out_of_memory(self, *args, **kwargs):
        raise MemoryError("cannot allocate")

    monkeypatch.setattr(Simulation, "collect", out_of_memory)
    with pytest.raises(MemoryError):
        _run(out, "--steps", "3", "--overwrite")
    assert _files(out) == before  # the new run.log went with the failed run
    _no_temporaries(out)


_DIES = """
import os, sys
import hpcevap.simulation as s
def dies(self, *args, **kwargs):
    os._exit(137)  # as SIGKILL: no finally, no handler
s.Simulation.{method} = dies
from hpcevap.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _python_dying_in(method: str, out: Path, *extra: str) -> subprocess.CompletedProcess:
    argv = ["run", str(SCENE), "--device", "cpu", *SMALL, "--quiet", "--out", str(out), *extra]
    code = _DIES.format(method=method)
    return subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT)


def test_overwrite_killed_before_the_first_record_is_restored_by_the_next_run(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "3") == 0
    before = _files(out)
    assert _python_dying_in("write_diagnostics", out, "--steps", "3", "--overwrite").returncode == 137
    assert [p.name for p in out.iterdir() if p.name.startswith(ASIDE_PREFIX)]  # the earlier run, aside
    assert _run(out, "--steps", "5", "--resume") == 0  # the next run puts it back, then resumes it
    after = _files(out)
    assert set(after) == set(before)
    assert _status(out) == "complete" and read_checkpoint(out / "checkpoint.h5").step == 5
    _no_temporaries(out)


# -- 2. lock, default --out, scene names ------------------------------------------------------------------
def test_a_locked_run_directory_is_refused_naming_the_holder(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    out.mkdir()
    with open(out / LOCK_NAME, "w") as held:
        held.write("host nodeA, pid 4242, since 2026-01-01T00:00:00Z\n")
        held.flush()
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert _run(out, "--steps", "2") == 2
        line = _one_line(capsys.readouterr().err)
        assert "host nodeA, pid 4242" in line
        assert [p.name for p in out.iterdir()] == [LOCK_NAME]  # nothing written
    assert _run(out, "--steps", "2") == 0  # released: the next run goes ahead
    assert (out / LOCK_NAME).read_text() == ""  # at rest the lock names nobody


def test_default_out_depends_on_the_overrides(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert _run(None, "--steps", "2") == 0
    assert _run(None, "--steps", "2", "--set", "air.temperature_K=300") == 0  # a job array without --out
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all(r.startswith("humid_box-") for r in runs)
    # the stop criteria are not physics: a later stop resumes the same default directory
    assert _run(None, "--steps", "4", "--resume") == 0
    assert len(list((tmp_path / "runs").iterdir())) == 2


@pytest.mark.parametrize("name", ["../x", "/abs", "a/b", "..", ".hidden", "a\\b", ""])
def test_a_scene_name_is_not_a_path(tmp_path: Path, monkeypatch, capsys, name: str) -> None:
    monkeypatch.chdir(tmp_path)
    assert _run(None, "--steps", "2", "--set", f"name={name!r}".replace("'", '"')) == 2
    assert "name" in _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []  # nothing written, inside runs/ or anywhere else


def test_a_newline_in_an_override_adds_no_toml_to_scene_text(tmp_path: Path) -> None:
    from hpcevap.config import load_scene
    from hpcevap.errors import SceneError

    injected = 'description="x\n[liquid]\nparticle_spacing_m = 0.01"'
    try:
        scene = load_scene(SCENE, [injected])
    except SceneError:
        return  # refusing the value is as good as storing it safely
    assert tomllib.loads(scene.text) == tomllib.loads(SCENE.read_text())
    assert scene.text.count("\n") == SCENE.read_text().count("\n") + 1


# -- 3. a write that fails ---------------------------------------------------------------------------------
def test_a_full_disk_mid_run_ends_with_one_line_and_an_intact_checkpoint(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    """Fault injection below the atomic writer: the third checkpoint meets ENOSPC half-way."""
    import postprocess.ncfile as ncfile  # the one module that writes to the disk

    real = ncfile._write_all
    seen = {"checkpoint": 0}

    def full_disk(fd: int, data: memoryview) -> None:
        target = os.readlink(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd") else ""
        if ".checkpoint.h5.tmp-" in target:
            seen["checkpoint"] += 1
            if seen["checkpoint"] == 3:
                real(fd, data[: len(data) // 2])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, data)

    monkeypatch.setattr(ncfile, "_write_all", full_disk)
    out = tmp_path / "run"
    code = _run(out, "--steps", "20", "--set", "output.checkpoint_every_steps=2")
    err = capsys.readouterr().err
    if seen["checkpoint"] == 0:
        pytest.skip("no /proc/self/fd to tell the files apart")
    assert code == 74
    assert "checkpoint.h5: cannot write: No space left on device (ENOSPC)" in _one_line(err)
    assert _status(out) == "failed"
    assert read_checkpoint(out / "checkpoint.h5").step == 4  # the last good one, verified
    _no_temporaries(out)
    monkeypatch.setattr(ncfile, "_write_all", real)
    assert _run(out, "--steps", "8", "--resume") == 0 and _status(out) == "complete"


def test_out_below_a_regular_file_is_one_line(tmp_path: Path, capsys) -> None:
    (tmp_path / "file").write_text("not a folder")
    assert _run(tmp_path / "file" / "run", "--steps", "2") == 2
    assert "not a directory" in _one_line(capsys.readouterr().err)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a folder without write permission")
def test_no_write_permission_is_one_line(tmp_path: Path, capsys) -> None:
    parent = tmp_path / "locked"
    parent.mkdir(mode=0o500)
    try:
        assert _run(parent / "run", "--steps", "2") == 74
        assert "Permission denied" in _one_line(capsys.readouterr().err)
    finally:
        parent.chmod(0o700)


def _can_mount() -> bool:
    return os.geteuid() == 0 and shutil.which("mount") is not None


@pytest.fixture
def tmpfs(tmp_path: Path):
    """A 2 MiB tmpfs (needs root; skipped elsewhere, where the fault injection above still runs)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if not _can_mount():
        pytest.skip("mounting a tmpfs needs root")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_read_only_mount_is_one_line(tmpfs: Path) -> None:
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    cmd = [sys.executable, "-m", "hpcevap.cli", "run", str(SCENE), "--device", "cpu", *SMALL, "--steps", "2"]
    proc = subprocess.run([*cmd, "--out", str(tmpfs / "run")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 74
    assert "Read-only file system" in _one_line(proc.stderr)


def test_a_real_full_filesystem_does_not_crash(tmpfs: Path) -> None:
    """On feddaee: exit 139 (h5py/HDF5 crash), ~340 lines of stderr, a .tmp file, status running."""
    out = tmpfs / "run"
    cmd = [sys.executable, "-m", "hpcevap.cli", "run", str(SCENE), "--device", "cpu", *SMALL, "--quiet"]
    cmd += ["--out", str(out), "--steps", "100000", "--set", "output.checkpoint_every_steps=1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    filler = tmpfs / "filler"
    try:
        deadline = time.monotonic() + 120
        while not (out / "checkpoint.h5").exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        with open(filler, "wb", buffering=0) as f:  # take every byte that is left
            try:
                while f.write(b"\0" * 65536):
                    pass
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 74, err
    assert "No space left on device (ENOSPC)" in _one_line(err)
    _no_temporaries(out)
    step = read_checkpoint(out / "checkpoint.h5").step
    filler.unlink()
    assert _run(out, "--steps", str(step + 2), "--resume") == 0 and _status(out) == "complete"


# -- 4. checkpoints that open but cannot be resumed --------------------------------------------------------
def _damage(path: Path, how: str) -> None:
    with h5py.File(path, "r+") as f:
        group = f["systems/air"]
        key = max(sorted(group), key=lambda k: group[k].size)  # a field array, not a scalar
        if how == "missing array":
            del group[key]
        elif how == "flipped bit":
            data = np.array(group[key])
            raw = data.view(np.uint8).reshape(-1)
            raw[raw.size // 2] ^= 0x10
            group[key][...] = data
        elif how == "wrong shape":
            from hpcevap.output.checkpoint import array_sha256

            data = np.array(group[key]).reshape(-1)[:-1]
            sha = array_sha256(data)
            del group[key]
            group.create_dataset(key, data=data).attrs["sha256"] = sha
        elif how == "missing attribute":
            del f.attrs["step"]
        elif how == "no checksums":
            f.attrs["format"] = "hpcevap-checkpoint-1"
        elif how == "missing group":
            del f["records"]


@pytest.mark.parametrize(
    ("how", "says"),
    [
        ("missing array", "lacks the array systems/air/"),
        ("flipped bit", "fails its sha256 checksum"),
        ("wrong shape", "this scene needs"),
        ("missing attribute", "lacks the attribute step"),
        ("no checksums", "without per-array checksums"),
        ("missing group", "lacks the group records"),
    ],
)
def test_a_damaged_checkpoint_is_one_line(tmp_path: Path, capsys, how: str, says: str) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "2") == 0
    _damage(out / "checkpoint.h5", how)
    before = _files(out)
    capsys.readouterr()
    assert _run(out, "--steps", "4", "--resume") == 2
    assert says in _one_line(capsys.readouterr().err)
    assert _files(out) == before


# -- 7. resume at or past the stop step --------------------------------------------------------------------
def _diagnostics(out: Path) -> dict[str, np.ndarray]:
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        return {k: ds[k].values.copy() for k in ds.data_vars}


def test_resume_at_or_past_the_stop_step_keeps_every_variable(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "6") == 0
    first = _diagnostics(out)
    assert np.isnan(first["mean_liquid_temperature"]).all()  # no liquid in this scene: NaN, and kept
    for stop in ("6", "3"):
        assert _run(out, "--steps", stop, "--resume") == 0
        again = _diagnostics(out)
        assert again.keys() == first.keys()
        for k in first:
            np.testing.assert_array_equal(again[k], first[k], err_msg=k)
    from postprocess.plot_budget import main as plot_budget

    assert plot_budget([str(out)]) == 0


def test_killed_after_the_final_checkpoint_resumes_to_the_same_state(tmp_path: Path) -> None:
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert _run(whole, "--steps", "6") == 0
    assert _python_dying_in("write_images", killed, "--steps", "6").returncode == 137
    assert _status(killed) == "running"
    assert _run(killed, "--steps", "6", "--resume") == 0 and _status(killed) == "complete"
    a, b = _diagnostics(whole), _diagnostics(killed)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# -- 8. stale temporary files ------------------------------------------------------------------------------
def test_temporaries_of_dead_runs_are_removed_at_start(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "2") == 0
    (out / "fields").mkdir(exist_ok=True)
    stale = [out / ".checkpoint.h5.tmp-999999", out / "fields" / ".fields_00000002.nc.tmp-999998"]
    for p in stale:
        p.write_bytes(b"half a file")
    assert _run(out, "--steps", "3", "--resume") == 0
    assert not any(p.exists() for p in stale)


def test_texture_pictures_are_replaced_atomically(tmp_path: Path, monkeypatch) -> None:
    """A picture whose write fails keeps the previous one whole (feddaee wrote PNGs in place)."""
    import postprocess.ncfile as ncfile  # the one module that writes to the disk
    from hpcevap.errors import OutputWriteError
    from hpcevap.surface.images import write_grey_png

    path = tmp_path / "surface_000_plate.png"
    write_grey_png(np.eye(8), path)
    before = path.read_bytes()

    def full_disk(fd: int, data: memoryview) -> None:
        os.write(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(ncfile, "_write_all", full_disk)
    with pytest.raises(OutputWriteError, match="ENOSPC"):
        write_grey_png(np.ones((8, 8)), path)
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == [path.name]


def test_leftovers_with_this_processes_pid_are_stale_too(tmp_path: Path) -> None:
    """A container reuses pids: an earlier run moved aside under our own pid is still recovered."""
    out = tmp_path / "run"
    assert _run(out, "--steps", "2") == 0
    before = _files(out)
    aside = out / f"{ASIDE_PREFIX}{os.getpid()}"
    aside.mkdir()
    for name in ("diagnostics.nc", "checkpoint.h5"):
        os.rename(out / name, aside / name)  # as a run with this pid killed right after moving aside
    (out / f".diagnostics.nc.tmp-{os.getpid()}").write_bytes(b"half")
    assert _run(out, "--steps", "3", "--resume") == 0
    assert set(_files(out)) == set(before)
    _no_temporaries(out)
