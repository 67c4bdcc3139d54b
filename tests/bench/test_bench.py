"""``hpcevap bench`` on the CPU at tiny sizes: the records, the Table 1 columns, and the phase clock."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from hpcevap import benchmark
from hpcevap.cli import main

DEVICES = ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() > 0 else [])
TINY = {
    "humid_box": ["air.cell_size_m=0.0625"],  # 8^3 cells
    "drop_notex": ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.002"],  # 16^3 cells, ~20 particles
}


def test_paper_table_1_rows_are_the_papers_step_times() -> None:
    # §8 text: Drop (no tex) "grid solver 65 ms ... particle simulation 18 ms ... coupling 9 ms" = 92 ms;
    # SCA Logo Tex 60 + 31; SCA Logo 60 + 56 + 13; Glass 210 + 31 + 95. For Drop the text says the coupling
    # "increased to 53 ms", but the table's Neigh, Heat and Eva (11, 6, 26) sum to 43: the table is used.
    expected = {"drop_notex": 92, "drop": 18 + 65 + 43, "sca_logo_tex": 91, "sca_logo": 129, "glass": 336}
    assert {n: benchmark.paper_step_ms(n) for n in expected} == expected


def test_phase_clock_attributes_wall_time_to_the_right_column(monkeypatch) -> None:
    # The host clock is replaced by one the test advances, so the attribution is checked exactly (a real
    # sleep on a loaded 2-core machine overran any slack).
    now = [100.0]
    monkeypatch.setattr(benchmark.time, "perf_counter", lambda: now[0])
    clock = benchmark.PhaseClock(wp.get_device("cpu"))
    clock.start()
    for phase, seconds in (("liquid.move", 0.03), ("air.project", 0.01), ("liquid.pressure", 0.02)):
        clock(phase)
        now[0] += seconds
    clock("exchange.neighbors")
    clock.stop()
    ms = clock.columns_ms()
    assert ms == pytest.approx({"Ptcl": 50.0, "Grid": 10.0, "Neigh": 0.0}, abs=1e-9)
    assert abs(sum(ms.values()) - clock.total_ms()) < 1e-9  # every interval is counted once


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", sorted(TINY))
def test_bench_writes_a_record_per_scene(tmp_path: Path, name: str, device: str, capsys) -> None:
    out = tmp_path / "bench.json"
    args = ["bench", name, "--device", device, "--steps", "3", "--warmup", "1", "--out", str(out)]
    assert main([*args, *(x for s in TINY[name] for x in ("--set", s))]) == 0
    (rec,) = json.loads(out.read_text())
    assert rec["device"] == device and rec["steps"] == 3 and rec["launches_per_step"] > 0
    if device != "cpu":  # the phases come from events inside the replayed graph
        assert rec["phase_method"] == "cuda events in graph"
    assert rec["step_ms_min"] <= rec["step_ms_median"] <= rec["step_ms_max"]
    columns = set(rec["phase_ms_median"])
    its = rec["iterations"]
    assert 1 <= its["pressure_pcg"]["max"] <= 300  # converged within pcg_max_iterations
    if name == "humid_box":  # air only: nothing in the particle, neighbour or heat columns (the bulk
        # condensation of the air's vapour, hpcevap/air/saturation_adjustment.py, is Eva)
        assert columns == {"Grid", "Eva"} and rec["paper"] is None and rec["speedup"] is None
    else:
        assert columns == set(benchmark.COLUMNS) and 1 <= its["pcisph"]["min"]
        assert rec["speedup"] == pytest.approx(92.0 / rec["step_ms_median"])
    assert name in capsys.readouterr().out


def test_bench_writes_netcdf_for_a_nc_file(tmp_path: Path) -> None:
    """``--out FILE.nc``: one CF dataset over the scenes, the same numbers as the JSON record, NaN or the
    fill value where a scene has nothing (humid_box: no liquid, no Ptcl column, no paper row)."""
    import xarray as xr

    out = tmp_path / "bench.nc"
    # one override for both scenes: 8^3 cells in the box, 2^3 around the drop (its liquid as shipped)
    args = ["bench", "humid_box", "drop_notex", "--device", "cpu", "--steps", "2", "--warmup", "1"]
    assert main([*args, "--out", str(out), "--set", TINY["humid_box"][0]]) == 0
    with xr.open_dataset(out) as ds:
        assert list(ds["scene"].values) == ["humid_box", "drop_notex"]
        assert list(ds["column"].values) == list(benchmark.COLUMNS)
        box, drop = ds.sel(scene="humid_box"), ds.sel(scene="drop_notex")
        phase = box["phase_ms_median"]
        assert np.isnan(phase.sel(column="Ptcl")) and phase.sel(column="Grid") > 0
        assert np.isnan(box["speedup"]) and np.isnan(box["paper_step_ms"])
        assert int(box["liquid_particles"].fillna(benchmark.MISSING_COUNT)) == benchmark.MISSING_COUNT
        assert int(drop["liquid_particles"]) > 0 and float(drop["paper_step_ms"]) == 92.0
        assert float(drop["speedup"]) == pytest.approx(92.0 / float(drop["step_ms_median"]))
        assert float(drop["paper_phase_ms"].sel(column="Grid")) == 65.0
        assert 1 <= float(box["iterations_max"].sel(solver="pressure_pcg")) <= 300
        assert float(drop["iterations_min"].sel(solver="pcisph")) >= 1
        assert np.isnan(box["iterations_max"].sel(solver="pcisph"))  # no liquid: no PCISPH
        assert drop["step_ms_min"] <= drop["step_ms_median"] <= drop["step_ms_max"]
        assert ds.attrs["Conventions"].startswith("CF-") and str(drop["device"].values) == "cpu"
        assert list(box["air_cells"].values) == [8, 8, 8] and list(drop["air_cells"].values) == [2, 2, 2]


def test_bench_bad_scene_leaves_the_last_record_alone(tmp_path: Path) -> None:
    out = tmp_path / "bench.nc"
    out.write_bytes(b"the last record")
    assert main(["bench", "no_such_scene", "--device", "cpu", "--out", str(out)]) == 2
    assert out.read_bytes() == b"the last record"


def test_bench_times_whole_air_cycles_with_the_multi_rate_coupling(tmp_path: Path) -> None:
    """With ``air.update_dt_s`` a step's time and launches are its cycle's mean: the air's ~100 launches
    come once per cycle, so the mean launches a step fall towards the liquid's own."""
    records = {}
    for label, extra in (("every", []), ("multi", ["air.update_dt_s=0.004"])):
        out = tmp_path / f"{label}.json"
        args = ["bench", "drop_notex", "--device", "cpu", "--steps", "4", "--warmup", "2", "--out", str(out)]
        assert main([*args, *(x for s in TINY["drop_notex"] + extra for x in ("--set", s))]) == 0
        (records[label],) = json.loads(out.read_text())
    every, multi = records["every"], records["multi"]
    n = multi["air_steps_per_update"]
    assert every["air_steps_per_update"] == 1 and n == int(0.004 / multi["dt_s"])
    assert multi["steps"] % n == 0 and multi["steps"] >= 4
    assert multi["launches_per_step"] < every["launches_per_step"]
    assert set(multi["phase_ms_median"]) == set(benchmark.COLUMNS)


def test_unknown_scene_is_one_line_and_exit_2(capsys) -> None:
    assert main(["bench", "no_such_scene", "--device", "cpu"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no_such_scene" in err and "humid_box" in err and len(err.splitlines()) == 1


def test_liquid_profile_books_the_step_to_its_kernels() -> None:
    """postprocess.liquid_profile times each kernel launch: with the step captured as a graph (which Warp
    does on the CPU too) no launch went through wp.launch and the whole step was "Python between launches"."""
    from postprocess.liquid_profile import profile

    acc, total, n, iterations = profile(steps=3, warmup=1, dt=0.00025, spacing=0.005)
    assert n == 684 and iterations >= 1
    assert {"build_density_kernel", "pcisph_pressure_kernel", "move_kernel"} <= acc.keys(), sorted(acc)
    assert 0.0 < sum(acc.values()) <= total
