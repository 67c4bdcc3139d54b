"""The run loop on a trivial real system: budget, NetCDF layout, restart bit-identity, NaN abort, signals."""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import warp as wp
import xarray as xr

from hpcevap.config import load_scene
from hpcevap.errors import SimulationDiverged, UserInputError
from hpcevap.model import Model
from hpcevap.output.variables import BUDGET_VARIABLES
from hpcevap.simulation import Simulation
from tests.foundation.toy import ToyDiffusion

SCENE = """\
name = "loop"
[domain]
size_m = [1.0, 1.0, 1.0]
[time]
dt_s = 0.1
steps = 40
[output]
diagnostics_every_steps = 5
nan_check_every_steps = 1
"""

CONTRACT = [
    "vapor_mass", "liquid_mass", "texel_water_mass", "fog_water_mass", "total_water_mass",
    "boundary_water_inflow", "mass_error", "evaporation_rate", "condensation_rate", "particle_count",
    "mean_air_temperature", "mean_liquid_temperature", "mean_rigid_temperature", "front_position",
    "boundary_corrections", "pressure_iterations_mean", "pressure_iterations_max",
]  # fmt: skip


def _model(tmp_path: Path, overrides: tuple[str, ...] = ()) -> Model:
    path = tmp_path / "loop.toml"
    path.write_text(SCENE)
    model = Model.from_scene(load_scene(path, overrides), "cpu")
    model.extra.append(ToyDiffusion(model.launcher))
    return model


def test_no_system_is_built_that_the_scene_lacks(tmp_path: Path) -> None:
    model = _model(tmp_path)
    assert model.air is None and model.liquid is None and model.surface is None and model.exchange is None
    assert model.rigids is None
    Simulation(model, tmp_path / "run", stop_step=3).run()
    assert set(model.launcher.counts) == {"toy.flux", "toy.apply"}
    assert (
        model.launcher.count("air") == model.launcher.count("liquid") == model.launcher.count("surface") == 0
    )


@pytest.mark.parametrize("every_s", [0.0, 1.0e6])
def test_diagnostics_rewrites_follow_the_wall_clock_and_the_file_ends_the_same(
    tmp_path: Path, monkeypatch, every_s: float
) -> None:
    """``output.diagnostics_write_every_s``: 0 rewrites diagnostics.nc at every record; a long interval only
    at the first record, with each checkpoint and at the end. The finished file is the same."""
    import hpcevap.simulation as simulation

    written: list[int] = []
    real = simulation.write_dataset

    def counting(ds, path):
        written.append(ds.sizes["time"])
        real(ds, path)

    monkeypatch.setattr(simulation, "write_dataset", counting)
    model = _model(
        tmp_path, (f"output.diagnostics_write_every_s={every_s}", "output.checkpoint_every_steps=20")
    )
    out = tmp_path / f"run-{every_s}"
    Simulation(model, out).run()
    if every_s == 0.0:
        assert written == [
            1,
            2,
            3,
            4,
            5,
            5,
            6,
            7,
            8,
            9,
            9,
            9,
        ]  # each record, again at each checkpoint, the end
    else:
        assert written == [1, 5, 9, 9]  # the first record, the checkpoints at steps 20 and 40, the end
    with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
        assert ds.sizes["time"] == 9 and ds.attrs["status"] == "complete"
        np.testing.assert_array_equal(ds["step"].values, np.arange(0, 41, 5))


def test_diagnostics_file_has_the_contract(tmp_path: Path) -> None:
    model = _model(tmp_path)
    out = tmp_path / "run"
    Simulation(model, out).run()
    ds = xr.open_dataset(out / "diagnostics.nc")
    for name in CONTRACT:
        assert name in ds, name
        assert ds[name].attrs["units"] == BUDGET_VARIABLES[name]["units"]
        assert ds[name].attrs["long_name"]
    assert ds.attrs["Conventions"].startswith("CF-1.")
    assert ds.attrs["status"] == "complete"
    assert "loop" in ds.attrs["scene_text"] and len(ds.attrs["scene_sha256"]) == 64
    assert ds.sizes["time"] == 9  # step 0 and every 5 steps to 40
    assert np.issubdtype(ds["time"].dtype, np.datetime64)  # CF time decodes
    raw = xr.open_dataset(out / "diagnostics.nc", decode_times=False)
    np.testing.assert_allclose(raw["time"].values, np.arange(0, 41, 5) * 0.1, rtol=1e-12)
    # The toy row conserves its mass: the budget closes to round-off, and absent systems are zero.
    rel = np.abs(raw["mass_error"].values) / raw["total_water_mass"].values
    assert rel.max() < 1e-13
    assert np.all(raw["liquid_mass"].values == 0) and np.all(raw["texel_water_mass"].values == 0)
    assert np.all(np.isnan(raw["front_position"].values))  # no liquid.front_axis: NaN, not absent
    assert raw["toy_peak"].values[-1] < raw["toy_peak"].values[0]


def test_no_system_redefines_a_budget_or_monitor_variable() -> None:
    """The budget's and the monitors' CF metadata belong to the contract (output/variables.py); a system's
    own table is merged over them, so a key it repeats would silently replace their long_name."""
    from hpcevap.air.saturation_adjustment import SaturationAdjustment
    from hpcevap.air.system import AirSystem
    from hpcevap.exchange.system import ExchangeSystem
    from hpcevap.liquid.system import LiquidSystem
    from hpcevap.output.variables import MONITOR_VARIABLES
    from hpcevap.surface.system import SurfaceSystem

    shared = set(BUDGET_VARIABLES) | set(MONITOR_VARIABLES)
    for cls in (AirSystem, SaturationAdjustment, LiquidSystem, SurfaceSystem, ExchangeSystem):
        assert not shared & set(cls.variables), (cls.__name__, shared & set(cls.variables))
        for name, meta in cls.variables.items():
            assert meta.get("units") and meta.get("long_name"), (cls.__name__, name)


def test_restart_is_bit_identical(tmp_path: Path) -> None:
    full = _model(tmp_path)
    Simulation(full, tmp_path / "full", stop_step=40).run()
    first = _model(tmp_path)
    Simulation(first, tmp_path / "split", stop_step=20).run()
    second = _model(tmp_path)
    sim = Simulation(second, tmp_path / "split", stop_step=40)
    sim.resume()
    assert sim.step_count == 20
    sim.run()
    np.testing.assert_array_equal(full.extra[0].cell_vapor.numpy(), second.extra[0].cell_vapor.numpy())
    a = xr.open_dataset(tmp_path / "full" / "diagnostics.nc", decode_times=False)
    b = xr.open_dataset(tmp_path / "split" / "diagnostics.nc", decode_times=False)
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_resume_refuses_another_scene(tmp_path: Path) -> None:
    Simulation(_model(tmp_path), tmp_path / "r", stop_step=5).run()
    other = _model(tmp_path, ("time.dt_s=0.05",))
    with pytest.raises(UserInputError, match="scene_sha256"):
        Simulation(other, tmp_path / "r").resume()


def test_nan_aborts_naming_quantity_step_and_time(tmp_path: Path) -> None:
    model = _model(tmp_path)
    toy = model.extra[0]
    sim = Simulation(model, tmp_path / "nan", stop_step=40)
    original = toy.step

    def poisoned(dt: float) -> None:
        original(dt)
        if sim.step_count == 6:  # the step being taken is the 7th
            v = toy.cell_vapor.numpy()
            v[3] = math.nan
            toy.cell_vapor.assign(wp.array(v, dtype=wp.float64, device="cpu"))

    toy.graph_capturable = False  # a Python step: not a graph
    toy.step = poisoned
    with pytest.raises(SimulationDiverged, match=r"vapor_mass|toy_peak") as info:
        sim.run()
    assert "step 7" in str(info.value) and "t = 0.7" in str(info.value)
    ds = xr.open_dataset(tmp_path / "nan" / "diagnostics.nc", decode_times=False)
    assert ds.attrs["status"] == "failed"


def test_sigterm_writes_checkpoint_and_stops(tmp_path: Path) -> None:
    model = _model(tmp_path)
    toy = model.extra[0]
    original = toy.step
    calls = {"n": 0}

    def step(dt: float) -> None:
        original(dt)
        calls["n"] += 1
        if calls["n"] == 12:
            os.kill(os.getpid(), signal.SIGTERM)

    toy.graph_capturable = False  # a Python step: not a graph
    toy.step = step
    result = Simulation(model, tmp_path / "term", stop_step=40).run()
    assert result.status == "interrupted" and result.step == 12
    resumed = _model(tmp_path)
    sim = Simulation(resumed, tmp_path / "term", stop_step=40)
    sim.resume()
    assert sim.step_count == 12
    np.testing.assert_array_equal(resumed.extra[0].cell_vapor.numpy(), toy.cell_vapor.numpy())


def test_wall_time_limit_checkpoints_and_resumes(tmp_path: Path) -> None:
    # 1 s: the limit counts from the start, the first record and its write included (~0.1-0.3 s when the
    # suite loads both cores), and the steps after it take 10 ms each
    model = _model(tmp_path, ("time.wall_time_limit_s=1.0", "time.steps=10000000"))
    toy = model.extra[0]
    original = toy.step

    def slow(dt: float) -> None:
        original(dt)
        time.sleep(0.01)

    toy.graph_capturable = False  # a Python step: not a graph
    toy.step = slow
    result = Simulation(model, tmp_path / "wall").run()
    assert result.status == "interrupted" and "wall-time" in result.reason
    assert 5 <= result.step < 1000
    again = _model(tmp_path, ("time.wall_time_limit_s=1.0", "time.steps=10000000"))
    sim = Simulation(again, tmp_path / "wall", stop_step=result.step + 3)
    sim.resume()
    assert sim.run().status == "complete" and sim.step_count == result.step + 3
