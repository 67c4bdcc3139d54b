"""``hpcevap sweep --pack K``: K instances at once in one process, interleaved step by step (on a GPU one CUDA
stream each). On the CPU: every instance computes exactly what it computes alone (bit-identical
diagnostics), a diverging instance fails alone, and SIGTERM checkpoints every running instance."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import xarray as xr

from hpcevap.cli import main
from tests.sweep.helpers import (
    PLATE_HUMIDITY,
    manifest,
    ran,
    run_sweep,
    signal_when_running,
    sweep_cmd,
    write_spec,
)
from tests.sweep.test_failures import CONDUCTIVITY


def _diagnostics(run: Path) -> xr.Dataset:
    with xr.open_dataset(run / "diagnostics.nc", decode_times=False) as ds:
        return ds.load()


def _assert_same_runs(a: Path, b: Path, ids: list[str]) -> None:
    for iid in ids:
        x, y = _diagnostics(a / "runs" / iid), _diagnostics(b / "runs" / iid)
        assert x.attrs["status"] == y.attrs["status"] == "complete"
        assert set(x.data_vars) == set(y.data_vars)
        for name in x.data_vars:
            np.testing.assert_array_equal(x[name].values, y[name].values, err_msg=f"{iid}: {name}")


def _status_lines(stdout: str) -> list[str]:
    return [w for line in stdout.splitlines() for w in ("running", "complete", "failed") if f") {w} " in line]


def test_packed_instances_run_together_and_equal_the_serial_sweep(tmp_path: Path, capsys) -> None:
    spec = write_spec(tmp_path / "spec.toml", axes=PLATE_HUMIDITY, steps=12)
    serial, packed = tmp_path / "serial", tmp_path / "packed"
    assert main(["sweep", str(spec), "--out", str(serial), "--device", "cpu"]) == 0
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(packed), "--device", "cpu", "--pack", "3"]) == 0
    log = capsys.readouterr().out
    # three start before any ends (they share the process), the fourth takes the first free slot
    assert _status_lines(log)[:4] == ["running", "running", "running", "complete"], log
    assert sorted(ran(log)) == sorted(manifest(serial)["instances"])
    m = manifest(packed)
    assert all(e["status"] == "complete" and e["steps"] == 12 for e in m["instances"].values())
    assert m["invocations"][-1]["pack"] == 3 and "3 at once per rank" in log
    _assert_same_runs(serial, packed, list(m["instances"]))
    with xr.open_dataset(serial / "sweep.nc") as s, xr.open_dataset(packed / "sweep.nc") as p:
        np.testing.assert_array_equal(s["evaporated_mass"].values, p["evaporated_mass"].values)


def test_a_diverging_instance_in_a_pack_fails_alone(tmp_path: Path, capsys) -> None:
    spec = write_spec(tmp_path / "spec.toml", axes=CONDUCTIVITY, steps=6,
                      extra_set=["output.nan_check_every_steps=1"])  # fmt: skip
    out = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(out), "--device", "cpu", "--pack", "3"]) == 1
    by_k = {e["parameters"]["conductivity"]: e for e in manifest(out)["instances"].values()}
    assert by_k[1.0e20]["status"] == "failed" and by_k[1.0e20]["reason"].startswith("diverged:")
    assert by_k[0.598]["status"] == by_k[0.6]["status"] == "complete"
    assert by_k[0.598]["steps"] == by_k[0.6]["steps"] == 6


def test_pack_must_be_positive(tmp_path: Path, capsys) -> None:
    spec = write_spec(tmp_path / "spec.toml", axes=PLATE_HUMIDITY, steps=3)
    done = run_sweep(spec, tmp_path / "out", "--pack", "0")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "--pack" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


def test_sigterm_checkpoints_every_packed_instance_and_the_rerun_equals_an_uninterrupted_one(
    tmp_path: Path,
) -> None:
    axes = PLATE_HUMIDITY.replace("[0.1, 0.9]", "[0.5]")
    every = ["output.checkpoint_every_steps=6"]
    spec = write_spec(tmp_path / "spec.toml", axes=axes, steps=30, extra_set=every)
    whole = tmp_path / "whole"
    assert run_sweep(spec, whole).returncode == 0
    out = tmp_path / "split"
    proc, _ = signal_when_running(sweep_cmd(spec, out, "--pack", "2"), out, 2, signal.SIGTERM)
    assert proc.returncode == 75, proc.stdout + proc.stderr
    m = manifest(out)
    for iid, entry in m["instances"].items():
        if entry["status"] == "complete":  # it may have finished in the step the signal came in
            continue
        assert entry["status"] == "interrupted" and "SIGTERM" in entry["reason"], entry
        assert (out / "runs" / iid / "checkpoint.h5").is_file()
    assert any(e["status"] == "interrupted" for e in m["instances"].values())
    second = run_sweep(spec, out, "--pack", "2")
    assert second.returncode == 0, second.stdout + second.stderr
    _assert_same_runs(whole, out, list(m["instances"]))


def test_packs_on_two_mpi_ranks_equal_the_unpacked_mpi_sweep(mpi_sweep, tmp_path: Path) -> None:
    spec, reference, first = mpi_sweep
    assert first.returncode == 0, first.stderr
    out = tmp_path / "packed"
    done = run_sweep(spec, out, "--pack", "2", ranks=2)
    assert done.returncode == 0, done.stdout + done.stderr
    m = manifest(out)
    assert {e["status"] for e in m["instances"].values()} == {"complete"}
    assert {e["rank"] for e in m["instances"].values()} == {0, 1}, "both ranks run a pack"
    _assert_same_runs(reference, out, list(m["instances"]))


def test_sigusr1_checkpoints_every_packed_instance_and_the_sweep_goes_on(tmp_path: Path) -> None:
    """Without the pack's own SIGUSR1 handler the signal's default action killed the sweep."""
    axes = PLATE_HUMIDITY.replace("[0.1, 0.9]", "[0.5]")
    spec = write_spec(tmp_path / "spec.toml", axes=axes, steps=30)
    out = tmp_path / "sweep"
    proc, running = signal_when_running(sweep_cmd(spec, out, "--pack", "2"), out, 2, signal.SIGUSR1)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    m = manifest(out)
    assert {e["status"] for e in m["instances"].values()} == {"complete"}
    for iid in running:
        assert "SIGUSR1: checkpoint written" in (out / "runs" / iid / "run.log").read_text()
