"""Failure isolation and resume (serial sweeps on the CPU): a diverging instance fails alone; SIGTERM leaves
a manifest and checkpoints and the next invocation ends with what an uninterrupted sweep gives."""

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

# Explicit heat conduction among liquid particles with a conductivity of 1e20 W m-1 K-1: the adaptive dt
# bound drops to ~1e-19 s and the temperatures overflow within the first step (NaN, SimulationDiverged).
CONDUCTIVITY = """
[[axis]]
key = "liquid.conductivity_W_m_K"
name = "conductivity"
values = [0.598, 1.0e20, 0.6]
"""


class _Done:
    def __init__(self, returncode: int, captured) -> None:
        self.returncode, self.stdout, self.stderr = returncode, captured.out, captured.err


def _in_process(capsys, spec: Path, out: Path, *args: str) -> _Done:
    """The serial sweep in this process (the same code path as the command, without a Python start-up)."""
    code = main(["sweep", str(spec), "--out", str(out), "--device", "cpu", *args])
    return _Done(code, capsys.readouterr())


def test_a_diverging_instance_fails_alone(tmp_path: Path, capsys) -> None:
    extra = ["output.nan_check_every_steps=1"]
    spec = write_spec(tmp_path / "spec.toml", axes=CONDUCTIVITY, steps=6, extra_set=extra)
    out = tmp_path / "sweep"
    first = _in_process(capsys, spec, out)
    assert first.returncode == 1, first.stdout + first.stderr  # 1: the sweep ended, some instance failed
    m = manifest(out)
    by_k = {e["parameters"]["conductivity"]: e for e in m["instances"].values()}
    bad = by_k[1.0e20]
    assert bad["status"] == "failed" and bad["exit_status"] == 3 and bad["reason"].startswith("diverged:")
    assert "nan" in bad["reason"] and "\n" not in bad["reason"]
    assert by_k[0.598]["status"] == by_k[0.6]["status"] == "complete"
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert sorted(ds["conductivity"].values) == [0.598, 0.6]  # only complete instances are aggregated
    again = _in_process(capsys, spec, out)  # failed stays failed: nothing runs, the status still says so
    assert again.returncode == 1 and ran(again.stdout) == []
    retry = _in_process(capsys, spec, out, "--retry-failed")
    assert retry.returncode == 1 and ran(retry.stdout) == [
        next(i for i, e in m["instances"].items() if e is bad)
    ]
    assert manifest(out)["instances"][ran(retry.stdout)[0]]["attempts"] == 2
    # a changed spec is refused in one line (exit 2) unless --force
    spec.write_text(spec.read_text().replace("0.6]", "0.7]"))
    changed = run_sweep(spec, out)  # the command itself: one line on stderr, exit status 2
    assert changed.returncode == 2 and changed.stdout == ""
    assert (
        changed.stderr.count("\n") == 1
        and "sweep.json: spec_sha256:" in changed.stderr
        and "--force" in changed.stderr
    )
    forced = _in_process(capsys, spec, out, "--force")
    assert forced.returncode == 1 and len(ran(forced.stdout)) == 1  # only the new instance (0.7) runs
    assert sorted(e["parameters"]["conductivity"] for e in manifest(out)["instances"].values()) == [
        0.598,
        0.7,
        1e20,
    ]
    with xr.open_dataset(out / "sweep.nc") as ds:  # 0.6's run stays on disk, not in the aggregate
        assert list(ds["conductivity"].values) == [0.598, 0.7] and ds.attrs["instances_total"] == 3


def test_an_instance_too_large_for_the_device_fails_alone(tmp_path: Path, capsys) -> None:
    """The memory estimate is checked per instance, as `hpcevap run` does, before anything is allocated:
    a 0.25 mm air grid (~42 GiB here) is recorded failed with the estimate's line, the other completes
    (without the check the largest instance ran first and the kernel's OOM killer took the sweep)."""
    axes = '[[axis]]\nkey = "air.cell_size_m"\nname = "cell"\nvalues = [0.008, 0.00025]\n'
    spec = write_spec(tmp_path / "spec.toml", axes=axes, steps=3)
    out = tmp_path / "sweep"
    done = _in_process(capsys, spec, out)
    assert done.returncode == 1, done.stdout + done.stderr
    by_cell = {e["parameters"]["cell"]: e for e in manifest(out)["instances"].values()}
    big = by_cell[0.00025]
    assert big["status"] == "failed" and big["exit_status"] == 2, big
    assert big["reason"].startswith("set-up: ") and "memory estimate" in big["reason"], big["reason"]
    assert by_cell[0.008]["status"] == "complete"
    assert not (out / "runs" / big["id"] / "diagnostics.nc").exists()


def test_sigterm_then_resume_equals_an_uninterrupted_sweep(tmp_path: Path) -> None:
    spec = write_spec(tmp_path / "spec.toml", axes=PLATE_HUMIDITY.replace("[0.1, 0.9]", "[0.5]"), steps=30,
                      extra_set=["output.checkpoint_every_steps=6"])  # fmt: skip
    whole = tmp_path / "whole"
    reference = run_sweep(spec, whole)
    assert reference.returncode == 0, reference.stderr
    out = tmp_path / "split"
    proc, running = signal_when_running(sweep_cmd(spec, out), out, 1, signal.SIGTERM)
    first = running[0]
    stdout, stderr = proc.stdout, proc.stderr
    assert proc.returncode == 75, stdout + stderr
    m = manifest(out)
    assert m["instances"][first]["status"] == "interrupted" and "SIGTERM" in m["instances"][first]["reason"]
    assert (out / "runs" / first / "checkpoint.h5").is_file()
    assert [e["status"] for i, e in m["instances"].items() if i != first] == ["pending"]
    assert m["invocations"][-1]["exit_status"] == 75
    with xr.open_dataset(out / "runs" / first / "diagnostics.nc", decode_times=False) as ds:
        assert ds.attrs["status"] == "running" and int(ds["step"].values[-1]) < 30
    second = run_sweep(spec, out)
    assert second.returncode == 0, second.stdout + second.stderr
    assert sorted(ran(second.stdout)) == sorted(m["instances"])
    for iid in m["instances"]:
        a = xr.open_dataset(whole / "runs" / iid / "diagnostics.nc", decode_times=False).load()
        b = xr.open_dataset(out / "runs" / iid / "diagnostics.nc", decode_times=False).load()
        assert a.attrs["status"] == b.attrs["status"] == "complete"
        assert set(a.data_vars) == set(b.data_vars)
        for (
            name
        ) in a.data_vars:  # bit-identical restart (tests/foundation/test_cli_run.py), through the sweep
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    with xr.open_dataset(out / "sweep.nc") as s, xr.open_dataset(whole / "sweep.nc") as w:
        np.testing.assert_array_equal(s["evaporated_mass"].values, w["evaporated_mass"].values)


def test_an_instance_whose_process_died_twice_is_recorded_failed(mpi_sweep, tmp_path: Path) -> None:
    """A rank killed outright (OOM killer, SIGKILL) leaves its instance 'running' in the manifest: the next
    invocation runs it again, and after the second death records it failed (137) instead of dying forever."""
    import json
    import shutil

    from hpcevap.sweep.runner import Options, plan
    from hpcevap.sweep.spec import resolve

    spec, done, proc = mpi_sweep
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "copy"
    shutil.copytree(done, out)
    m = manifest(out)
    first, second = sorted(m["instances"])[:2]
    for iid, deaths in ((first, 0), (second, 1)):
        m["instances"][iid].update(status="running", deaths=deaths)
        shutil.rmtree(out / "runs" / iid)  # it died before it wrote anything
    (out / "sweep.json").write_text(json.dumps(m))
    new, work = plan(resolve(spec), Options(spec=spec, out=out))
    assert work == [(first, "fresh")]
    assert new["instances"][first]["status"] == "pending" and new["instances"][first]["deaths"] == 1
    dead = new["instances"][second]
    assert dead["status"] == "failed" and dead["exit_status"] == 137 and dead["reason"].startswith("killed:")


def test_sigterm_during_an_instance_set_up_interrupts_it_after_one_step(tmp_path: Path) -> None:
    """A SIGTERM caught while the model is built (before the run loop has its handler) is not lost: the
    instance checkpoints after its first step instead of running to its end past Slurm's time limit."""
    from hpcevap.simulation import run_to_end
    from hpcevap.sweep.runner import instance_steps
    from hpcevap.sweep.spec import resolve

    sw = resolve(write_spec(tmp_path / "spec.toml", axes=PLATE_HUMIDITY, steps=30))
    steps = instance_steps(sw, sw.instances[0], tmp_path / "out", "cpu", "fresh", [int(signal.SIGTERM)])
    update = run_to_end(steps)
    assert update["status"] == "interrupted" and update["exit_status"] == 75 and update["steps"] == 1
    assert (tmp_path / "out" / "runs" / sw.instances[0].id / "checkpoint.h5").is_file()
