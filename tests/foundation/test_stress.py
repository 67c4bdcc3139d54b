"""Issue 11, stability map: the suite's small grid, and the classifier shown to catch what it must.

The small grid (hpcevap/validation/stress.py, ``cases("small")``) runs one case at the far end of each axis
(8x dt with and without the adaptive bound, a 0 and a 200 degC plate, 10 m/s inflow, texels coarser than the
air cells, the air advanced once every 8 steps), each through the CLI in a subprocess with a timeout. None
may end in a silent NaN, a hang, a crash or a ``complete`` whose state breaks a physical bound. The
classifier is then fed a real run's outputs with one bound broken at a time, so that "stable" cannot come
from checks that look at nothing.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from hpcevap.validation import stress

pytestmark = pytest.mark.xdist_group("stress")  # its fixture runs once, on one xdist worker

TIMEOUT_S = 240.0
"""Per case: the slowest small case takes ~25 s on a loaded 2-core CPU; ten times that is a hang."""


@pytest.fixture(scope="module")
def small_map(tmp_path_factory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("stress")
    return out, stress.stress(out, size="small", device="cpu", timeout=TIMEOUT_S)


KNOWN_OPEN: dict[str, str] = {}
"""Cases the map shows failing today, each for a bug owned elsewhere. Remove an entry when its fix lands:
the case must then classify as stable or clear_abort, and an entry whose case passes fails this test."""


def test_small_map_has_no_silent_failure(small_map) -> None:
    out, rows = small_map
    assert len(rows) == len(stress.cases("small")) >= 7
    bad = {r["name"]: f"{r['cls']}: {r['cause']}" for r in rows if r["cls"] in stress.FAILURES}
    assert set(bad) - set(KNOWN_OPEN) == set(), bad
    fixed = set(KNOWN_OPEN) - set(bad)
    assert not fixed, f"fixed now, remove from KNOWN_OPEN: {sorted(fixed)}"
    assert (out / "stress.json").is_file() and (out / "stress_map.png").stat().st_size > 1000
    for r in rows:
        if r["cls"] == "stable":  # the checks measured something
            assert "budget_error" in r["values"] and r["values"]["budget_error"] <= stress.BUDGET_TOL


def _copy_run(small_map, name: str, tmp_path: Path) -> tuple[Path, stress.Case]:
    out, rows = small_map
    row = next(r for r in rows if r["name"] == name)
    assert row["cls"] == "stable", row
    dst = tmp_path / name
    shutil.copytree(out / "runs" / name, dst)
    case = next(c for c in stress.cases("small") if c.name == name)
    return dst, case


def _check(run: Path, case: stress.Case) -> dict:
    overrides = [*stress.RESOLUTION.get(case.scene, []), *case.overrides]
    return stress.check_outputs(run, stress.SCENES / f"{case.scene}.toml", overrides)["failed"]


LIQUID = "dt_hydrostatic__8x"
AIR = "inflow_humid_channel__10_m_s"


def test_checks_see_particles_through_walls_and_out_of_the_domain(small_map, tmp_path: Path) -> None:
    run, case = _copy_run(small_map, LIQUID, tmp_path)
    assert _check(run, case) == {}
    with h5py.File(run / "checkpoint.h5", "r+") as f:
        x = f["systems/liquid/particle_x"]
        keep = x[0].copy()
        x[0] = np.array([0.03, 0.02, -0.004], dtype=x.dtype)  # 4 mm below the tank floor (z = 0)
    assert set(_check(run, case)) == {"wall"}
    with h5py.File(run / "checkpoint.h5", "r+") as f:  # just under the floor's 1 cm slab: went through it
        f["systems/liquid/particle_x"][0] = np.array([0.03, 0.02, -0.0115])
    assert set(_check(run, case)) == {"wall"}
    with h5py.File(run / "checkpoint.h5", "r+") as f:
        f["systems/liquid/particle_x"][0] = np.array([0.03, 0.02, 500.0])
    assert "domain" in _check(run, case)
    with h5py.File(run / "checkpoint.h5", "r+") as f:
        f["systems/liquid/particle_x"][0] = keep
        f["systems/liquid/particle_mass"][1] = -1e-9
    assert set(_check(run, case)) == {"negative"}


def test_checks_see_nan_budget_humidity_and_temperature(small_map, tmp_path: Path) -> None:
    run, case = _copy_run(small_map, AIR, tmp_path)
    assert _check(run, case) == {}
    diag = run / "diagnostics.nc"
    # edited through h5py: netCDF-C refuses append mode on a file built in memory (docs/outputs.md)
    with h5py.File(diag, "r+") as ds:
        ds["mean_air_temperature"][-1] = np.nan
    assert "nan" in _check(run, case)
    with h5py.File(diag, "r+") as ds:
        ds["mean_air_temperature"][-1] = 293.15
        ds["mass_error"][-1] = 1e-6 * float(ds["total_water_mass"][-1])
    assert set(_check(run, case)) == {"budget"}
    with h5py.File(diag, "r+") as ds:
        ds["mass_error"][-1] = 0.0
        ds["relative_humidity_max"][-1] = 1.5
    assert set(_check(run, case)) == {"humidity"}
    with h5py.File(diag, "r+") as ds:
        ds["relative_humidity_max"][-1] = 0.9
    with h5py.File(run / "checkpoint.h5", "r+") as f:
        t = f["systems/air/cell_temperature"]
        t[0, 0, 0] = 305.0  # the inflow is 303.15 K, the air 293.15 K: nothing makes 305 K
    assert set(_check(run, case)) == {"temperature"}


def test_hang_and_clear_abort_are_classified(tmp_path: Path) -> None:
    slow = stress.Case("probe", "humid_box", "hang", ["air.cell_size_m=0.03125"])
    assert stress.run_case(slow, tmp_path, device="cpu", steps=100000, timeout=3.0)["cls"] == "hang"
    refused = stress.Case("probe", "humid_box", "refused", ["time.dt_s=true"])
    row = stress.run_case(refused, tmp_path, device="cpu", steps=2, timeout=TIMEOUT_S)
    assert row["cls"] == "clear_abort" and "time.dt_s" in row["cause"], row
