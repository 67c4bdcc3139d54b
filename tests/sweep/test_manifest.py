"""The manifest across invocations (every recorded field of an instance survives), its one-line failure
reasons, ``--dry-run`` against an existing DIR, and the swept-parameter coordinates of ``sweep.nc``
(serial sweeps on the CPU, in this process)."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path

import h5py
import pytest
import xarray as xr

from hpcevap.cli import main
from tests.sweep.helpers import PLATE_HUMIDITY, manifest, ran, write_spec

TWO = PLATE_HUMIDITY.replace("[0.1, 0.9]", "[0.5]").replace('name = "relative_humidity"', 'name = "rh"')
"""Two instances (plate 313.15 K and 473.15 K at humidity 0.5); the humidity axis named ``rh``, a name that
carries no unit (sweep.nc takes it from the key, air.relative_humidity)."""


def _sweep(spec: Path, out: Path, *args: str) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["sweep", str(spec), "--out", str(out), "--device", "cpu", *args])
    return code, buf.getvalue()


@pytest.fixture(scope="module")
def done(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("manifest_sweep")
    spec = write_spec(base / "spec.toml", axes=TWO, steps=3)
    out = base / "sweep"
    code, log = _sweep(spec, out)
    assert code == 0, log
    return spec, out


def _copy(done: tuple[Path, Path], tmp_path: Path) -> tuple[Path, Path]:
    spec, out = done
    shutil.copy(spec, tmp_path / "spec.toml")
    shutil.copytree(out, tmp_path / "sweep")
    return tmp_path / "spec.toml", tmp_path / "sweep"


def test_a_later_invocation_keeps_every_recorded_field(done, tmp_path: Path) -> None:
    spec, out = _copy(done, tmp_path)
    first = manifest(out)["instances"]
    for iid, e in first.items():
        assert e["status"] == "complete" and e["id"] == iid and e["started"] and e["ended"] and e["host"]
    code, log = _sweep(spec, out)  # nothing to run: the manifest's instances stay exactly as recorded
    assert code == 0 and ran(log) == [], log
    assert manifest(out)["instances"] == first
    # --retry-failed: the complete instance keeps every field; the failed one runs again and gets new values
    m = manifest(out)
    failed, kept = sorted(m["instances"])
    old = "2000-01-01T00:00:00+00:00"
    m["instances"][failed].update(
        status="failed", exit_status=3, reason="diverged: test", started=old, ended=old, note="kept"
    )
    (out / "sweep.json").write_text(json.dumps(m))
    shutil.rmtree(out / "runs" / failed)
    code, log = _sweep(spec, out, "--retry-failed")
    assert code == 0 and ran(log) == [failed], log
    after = manifest(out)["instances"]
    assert after[kept] == first[kept]
    again = after[failed]
    assert again["status"] == "complete" and again["exit_status"] == 0 and again["attempts"] == 2
    assert (
        again["started"] > old and again["ended"] >= again["started"] and again["reason"] != "diverged: test"
    )
    assert again["note"] == "kept" and again["id"] == failed  # a field this version does not know survives


def test_a_long_failure_reason_keeps_its_step_and_time() -> None:
    from hpcevap.errors import PhysicalBoundError
    from hpcevap.sweep.runner import _one_line

    at = "at step 1234, t = 0.0123457 s"
    bound = (
        "liquid held by the position safeguard, not the pressure boundary (boundary_corrections): 5123 "
        "corrections in 10 step(s) of 40213 particles, 1.27 % of particle-steps (allowed: 0.5 %; a fixed "
        "time.dt_s above the stable step?) and the same for a few more words to pass three hundred "
        f"characters of one line\nwith a line break {at}"
    )
    assert len(bound) > 300
    assert _one_line(PhysicalBoundError(bound)) == " ".join(bound.split())  # the whole line, step and time
    from hpcevap.sweep.runner import REASON_LIMIT

    huge = "head " + "x" * (3 * REASON_LIMIT) + " " + at
    short = _one_line(RuntimeError(huge))
    assert (
        len(short) <= REASON_LIMIT and short.startswith("head x") and short.endswith(at) and "[...]" in short
    )


def test_dry_run_shows_the_manifest_status_and_that_a_changed_spec_is_refused(done, tmp_path: Path) -> None:
    from hpcevap.errors import UserInputError
    from hpcevap.sweep.runner import Options, plan
    from hpcevap.sweep.spec import resolve

    spec, out = _copy(done, tmp_path)
    ids = sorted(manifest(out)["instances"])
    code, listing = _sweep(spec, tmp_path / "empty", "--dry-run")
    assert code == 0 and "status" not in listing and "refused" not in listing
    assert not (tmp_path / "empty").exists()
    code, listing = _sweep(spec, out, "--dry-run")
    assert code == 0 and "refused" not in listing
    rows = {line.split()[1]: line.split()[4] for line in listing.splitlines() if line.split()[1:2][0] in ids}
    assert rows == dict.fromkeys(ids, "complete")
    # one more humidity value: the real run is refused without --force; the dry run says so in one line
    spec.write_text(spec.read_text().replace("[0.5]", "[0.5, 0.7]"))
    with pytest.raises(UserInputError, match="spec_sha256"):
        plan(resolve(spec), Options(spec=spec, out=out))
    code, listing = _sweep(spec, out, "--dry-run")
    assert code == 0
    said = [line for line in listing.splitlines() if "refused" in line]
    assert len(said) == 1 and "--force" in said[0] and "sweep.json" in said[0], listing
    states = [line.split()[4] for line in listing.splitlines()[3:]]
    assert sorted(states) == ["complete", "complete", "new", "new"], listing  # a product: 2 x 2
    code, listing = _sweep(spec, out, "--dry-run", "--force")
    assert code == 0 and "refused" not in listing and "with --force the real run keeps the 2" in listing
    assert manifest(out)["instances"].keys() == set(ids)  # a dry run writes nothing
    # the disk, not only the manifest: a truncated diagnostics.nc is shown as what the real run does to it
    diag = out / "runs" / ids[0] / "diagnostics.nc"
    diag.write_bytes(diag.read_bytes()[:100])
    code, listing = _sweep(spec, out, "--dry-run", "--force")
    rows = {line.split()[1]: line.split()[4] for line in listing.splitlines() if line.split()[1:2][0] in ids}
    assert code == 0 and rows == {ids[0]: "rerun", ids[1]: "complete"}, listing
    assert "rerun: 1 instance(s) complete in the manifest but not on disk" in listing


def test_sweep_nc_parameters_have_units_from_their_keys(done) -> None:
    _, out = done
    with xr.open_dataset(out / "sweep.nc") as ds:
        plate, rh = ds["plate_temperature_K"].attrs, ds["rh"].attrs
        seen = {name: dict(ds[name].attrs) for name in ds.coords}
    assert plate["units"] == "K" and "scene key rigid.0.temperature_K" in plate["long_name"]
    assert rh["units"] == "1" and "scene key air.relative_humidity" in rh["long_name"]
    assert "units" not in seen["instance"]
    with h5py.File(out / "sweep.nc", "r") as f:  # CF: no missing values in coordinates, so no _FillValue
        for name in seen:
            assert "_FillValue" not in f[name].attrs, name
        assert "_FillValue" in f["evaporated_mass"].attrs  # data variables keep theirs (NaN: no record)
    with xr.open_dataset(out / "runs" / sorted(manifest(out)["instances"])[0] / "diagnostics.nc") as one:
        assert json.loads(one.attrs["sweep_axes"]) == {
            "plate_temperature_K": "rigid.0.temperature_K",
            "rh": "air.relative_humidity",
        }


def test_a_second_sweep_into_a_running_one_is_refused(done, tmp_path: Path, capsys) -> None:
    """While a sweep runs into DIR (its rank 0 holds DIR/.sweep.lock), another invocation is refused in one
    line and leaves the manifest alone (it took the running instances for dead and deleted their runs)."""
    from hpcevap.sweep.runner import sweep_lock

    spec, out = _copy(done, tmp_path)
    before = (out / "sweep.json").read_bytes()
    lock = sweep_lock(out, None)
    try:
        assert main(["sweep", str(spec), "--out", str(out), "--device", "cpu"]) == 2
    finally:
        lock.release()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "another sweep is running into this directory (host " in err, err
    assert (out / "sweep.json").read_bytes() == before
    code, log = _sweep(spec, out)  # once it has ended, the same command runs
    assert code == 0, log


def test_a_shorter_stop_reruns_what_went_past_it(done, tmp_path: Path) -> None:
    """[stop] steps 3 -> 2 with --force: the 3-step runs cannot be cut back, so each instance runs afresh
    and ends at step 2 (resumed from its step-3 checkpoint it said "complete" at step 3)."""
    spec, out = _copy(done, tmp_path)
    spec.write_text(spec.read_text().replace("steps = 3", "steps = 2"))
    code, log = _sweep(spec, out, "--force")
    assert code == 0, log
    entries = manifest(out)["instances"].values()
    assert len(ran(log)) == 2 and all(e["status"] == "complete" and e["steps"] == 2 for e in entries), log
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert list(ds["steps"].values) == [2, 2]
