"""The CLI on the default scene: a run, restart bit-identity, SIGTERM checkpoint, SIGKILL at any moment."""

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
import pytest
import xarray as xr

from hpcevap.output.variables import BUDGET_VARIABLES
from tests.foundation.test_ncfile import assert_netcdf_c_appends

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "configs" / "scenes" / "humid_box.toml"
SMALL = ["--set", "air.cell_size_m=0.05"]  # 10^3 cells: the loop, not the physics, is under test here


def _run(out: Path, *extra: str, check: bool = True) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "hpcevap.cli", "run", str(SCENE), "--device", "cpu", "--out", str(out)]
    proc = subprocess.run([*cmd, *SMALL, "--quiet", *extra], capture_output=True, text=True, cwd=ROOT)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def _state(out: Path) -> dict[str, np.ndarray]:
    with h5py.File(out / "checkpoint.h5", "r") as f:
        return {f"{s}/{k}": np.array(v) for s, g in f["systems"].items() for k, v in g.items()}


def test_run_writes_outputs_and_lists_phases(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _run(out, "--steps", "6")
    log = (out / "run.log").read_text()
    assert "phases: air." in log and "liquid" not in log.split("phases:")[1].splitlines()[0]
    ds = xr.open_dataset(out / "diagnostics.nc", decode_times=False)
    assert ds.attrs["status"] == "complete"
    assert int(ds["step"].values[-1]) == 6
    again = _run(out, "--steps", "6", check=False)
    assert again.returncode == 2 and "--overwrite" in again.stderr  # an earlier run is never clobbered


# the air advancing every 4 steps (air.update_dt_s): the split at step 6 is mid-cycle, the cycle in the state
@pytest.mark.parametrize("extra", [(), ("--set", "air.update_dt_s=0.08")], ids=["every_step", "multi_rate"])
def test_restart_bit_identical_through_cli(tmp_path: Path, extra: tuple[str, ...]) -> None:
    _run(tmp_path / "full", "--steps", "12", *extra)
    _run(tmp_path / "split", "--steps", "6", *extra)
    _run(tmp_path / "split", "--steps", "12", "--resume", *extra)
    a, b = _state(tmp_path / "full"), _state(tmp_path / "split")
    assert a.keys() == b.keys() and a
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    da = xr.open_dataset(tmp_path / "full" / "diagnostics.nc", decode_times=False)
    db = xr.open_dataset(tmp_path / "split" / "diagnostics.nc", decode_times=False)
    for name in da.data_vars:
        np.testing.assert_array_equal(da[name].values, db[name].values, err_msg=name)


def _start(out: Path, steps: int) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "hpcevap.cli",
        "run",
        str(SCENE),
        "--device",
        "cpu",
        "--out",
        str(out),
        *SMALL,
    ]
    cmd += ["--steps", str(steps), "--set", "output.checkpoint_every_steps=1", "--set",
            "output.diagnostics_every_steps=1"]  # fmt: skip
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    for line in proc.stdout:  # wait until the loop is about to start
        if line.startswith("set-up took"):
            break
    return proc


def _files_are_whole(out: Path) -> int:
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        steps = int(ds["step"].values[-1])
    with h5py.File(out / "checkpoint.h5", "r") as f:
        assert int(f.attrs["step"]) >= 0 and "systems" in f
    return steps


def test_sigkill_at_random_moments_leaves_whole_files(tmp_path: Path) -> None:
    rng = random.Random(20170728)
    seen = []
    for trial in range(3):
        out = tmp_path / f"kill{trial}"
        proc = _start(out, 100000)
        time.sleep(0.3 + rng.random() * 1.2)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if not (out / "diagnostics.nc").exists():
            # killed before the step-0 record; the first checkpoint comes after it, so none may exist
            assert not (out / "checkpoint.h5").exists()
            continue
        if (out / "checkpoint.h5").exists():
            seen.append(_files_are_whole(out))
            resumed = _run(out, "--steps", str(seen[-1] + 3), "--resume", check=False)
            assert resumed.returncode == 0, resumed.stderr
    assert seen, "no trial got far enough to write files; lengthen the sleeps"


def test_sigterm_checkpoints_and_exit_75(tmp_path: Path) -> None:
    out = tmp_path / "term"
    proc = _start(out, 100000)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode == 75, proc.stderr.read()
    step = _files_are_whole(out)
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        assert ds.attrs["status"] == "running"
    with h5py.File(out / "checkpoint.h5", "r") as f:
        assert int(f.attrs["step"]) == step
    _run(out, "--steps", str(step + 2), "--resume")
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        assert ds.attrs["status"] == "complete" and int(ds["step"].values[-1]) == step + 2


@pytest.mark.parametrize("bad", [["--resume"], ["--steps", "0"]])
def test_bad_run_requests(tmp_path: Path, bad: list[str]) -> None:
    proc = _run(tmp_path / "nothing", *bad, check=False)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "nothing").exists()


def test_humid_box_200_steps_at_default_resolution(tmp_path: Path) -> None:
    """Issue acceptance: `hpcevap run configs/scenes/humid_box.toml --steps 200` on the CPU."""
    out = tmp_path / "hb"
    cmd = [sys.executable, "-m", "hpcevap.cli", "run", str(SCENE), "--device", "cpu", "--steps", "200"]
    proc = subprocess.run([*cmd, "--out", str(out), "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    ds = xr.open_dataset(out / "diagnostics.nc", decode_times=False)
    assert ds.attrs["status"] == "complete" and int(ds["step"].values[-1]) == 200
    rel = np.abs(ds["mass_error"].values) / ds["total_water_mass"].values
    assert rel.max() < 1e-12
    assert (out / "fields.nc").is_file()
    fields = xr.open_dataset(out / "fields.nc", decode_times=False)
    assert {"vapor_density", "air_temperature", "relative_humidity"} <= set(fields.data_vars)
    assert fields["x"].attrs.get("units") == "m" and fields.sizes["time"] >= 2


def test_resume_with_other_physics_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    out = tmp_path / "r"
    _run(out, "--steps", "2")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc = _run(out, "--steps", "4", "--resume", "--set", "air.temperature_K=300", check=False)
    assert proc.returncode == 2 and "scene_sha256" in proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    # [output] and the stop criteria may change on resume
    _run(out, "--steps", "4", "--resume", "--set", "output.diagnostics_every_steps=1")


def test_coupled_scene_writes_fields_and_texture_images(tmp_path: Path) -> None:
    out = tmp_path / "drop"
    scene = ROOT / "configs" / "scenes" / "drop.toml"
    small = ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.002", "surface.texel_size_m=0.002"]
    cmd = [
        sys.executable,
        "-m",
        "hpcevap.cli",
        "run",
        str(scene),
        "--device",
        "cpu",
        "--steps",
        "3",
        "--quiet",
    ]
    for s in [*small, "output.fields_every_steps=1"]:
        cmd += ["--set", s]
    proc = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    with xr.open_dataset(out / "fields.nc", decode_times=False) as fields:
        assert {"cell_evaporated", "vapor_density"} <= set(fields.data_vars) and fields.sizes["time"] == 4
        assert fields["cell_evaporated"].values[-1].sum() > 0.0  # the drop evaporates into the cells
        untitled = [
            n for n, v in fields.data_vars.items() if not (v.attrs.get("units") and v.attrs.get("long_name"))
        ]
        assert not untitled, untitled
        # CF 4.3: the vertical coordinate (not in pressure units) says which way is up; CF 3.5 flags
        assert fields["z"].attrs["positive"] == "up" and "positive" not in fields["x"].attrs
        flag = fields["cell_flag"]
        assert list(flag.attrs["flag_values"]) == [0, 1, 2] and flag.attrs["flag_values"].dtype == flag.dtype
        assert flag.attrs["flag_meanings"] == "air solid liquid"
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:  # every system's CF metadata
        untitled = [
            n for n, v in ds.data_vars.items() if not (v.attrs.get("units") and v.attrs.get("long_name"))
        ]
        assert not untitled, untitled
        assert ds["boundary_water_inflow"].attrs == BUDGET_VARIABLES["boundary_water_inflow"]
    images = list((out / "images").iterdir())
    assert images and all(p.suffix == ".png" for p in images)  # the plate's water-mass texture
    for name in ("diagnostics.nc", "fields.nc"):  # a user's script may add to them with netCDF-C
        assert_netcdf_c_appends(out / name)


def test_only_rank_0_talks(tmp_path: Path) -> None:
    """Under mpiexec/srun every rank but 0 stays silent (the rank is read from the launcher's environment)."""
    cmd = [sys.executable, "-m", "hpcevap.cli", "run", str(SCENE), "--device", "cpu", "--steps", "2", *SMALL]
    quiet = subprocess.run(
        [*cmd, "--out", str(tmp_path / "r1")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(os.environ, PMI_RANK="1"),
    )
    loud = subprocess.run(
        [*cmd, "--out", str(tmp_path / "r0")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(os.environ, PMI_RANK="0"),
    )
    assert quiet.returncode == loud.returncode == 0
    assert quiet.stdout == "" and "phases:" in loud.stdout
    assert "phases:" in (tmp_path / "r1" / "run.log").read_text()  # the log file is still written
