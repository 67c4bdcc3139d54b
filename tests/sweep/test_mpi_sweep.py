"""``mpiexec -n 2 hpcevap sweep`` on the CPU: both ranks compute, a second invocation runs nothing, and a
deleted and a truncated instance are exactly what a third one runs again."""

from __future__ import annotations

import shutil
from pathlib import Path

import xarray as xr

from tests.sweep.helpers import manifest, ran, run_sweep


def test_both_ranks_ran_and_second_invocation_runs_nothing(mpi_sweep) -> None:
    spec, out, proc = mpi_sweep
    assert proc.returncode == 0, proc.stdout + proc.stderr
    m = manifest(out)
    entries = m["instances"].values()
    assert len(m["instances"]) == 4 and {e["status"] for e in entries} == {"complete"}
    assert {e["rank"] for e in entries} == {0, 1}, "rank 0 computes too, and so does rank 1"
    assert all(e["device"] == "cpu" and e["steps"] == 12 and e["attempts"] == 1 for e in entries)
    assert sorted(ran(proc.stdout)) == sorted(m["instances"])
    for iid, e in m["instances"].items():
        with xr.open_dataset(out / "runs" / iid / "diagnostics.nc", decode_times=False) as ds:
            assert ds.attrs["status"] == "complete" and ds.attrs["sweep_instance_id"] == iid
            assert ds.attrs["sweep_param_plate_temperature_K"] == e["parameters"]["plate_temperature_K"]
            assert ds.attrs["sweep_param_relative_humidity"] == e["parameters"]["relative_humidity"]
            assert ds.attrs["scene_sha256"] and iid == ds.attrs["sweep_scene_sha256"][:12]
    again = run_sweep(spec, out, ranks=2)
    assert again.returncode == 0, again.stderr
    assert ran(again.stdout) == [] and "0 to run" in again.stdout
    assert all(e["attempts"] == 1 for e in manifest(out)["instances"].values())


def test_deleted_and_truncated_instances_run_again(mpi_sweep, tmp_path: Path) -> None:
    spec, done, proc = mpi_sweep
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "copy"
    shutil.copytree(done, out)
    ids = sorted(manifest(out)["instances"])
    shutil.rmtree(out / "runs" / ids[0])
    diag = out / "runs" / ids[1] / "diagnostics.nc"
    diag.write_bytes(diag.read_bytes()[:200])  # a file cut short (a full disk, a copy that broke off)
    third = run_sweep(spec, out, ranks=2)
    assert third.returncode == 0, third.stdout + third.stderr
    assert sorted(ran(third.stdout)) == ids[:2]
    m = manifest(out)
    assert {e["status"] for e in m["instances"].values()} == {"complete"}
    assert [m["instances"][i]["attempts"] for i in ids] == [2, 2, 1, 1]
    # the rerun instances are the same runs as the first time (same scene, same steps, CPU-deterministic)
    for iid in ids[:2]:
        a = xr.open_dataset(done / "runs" / iid / "diagnostics.nc", decode_times=False)
        b = xr.open_dataset(out / "runs" / iid / "diagnostics.nc", decode_times=False)
        for name in ("total_water_mass", "vapor_mass", "liquid_mass", "mean_liquid_temperature"):
            assert (a[name].values == b[name].values).all(), name
