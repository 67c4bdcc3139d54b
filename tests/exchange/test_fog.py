"""The hot-pool box (issue 9): a 90 degC pool in a 20 degC box. Without bulk condensation the air held
several times its saturation vapour; with the saturation adjustment every air cell stays saturated at
most, fog forms, and the water budget over four reservoirs (vapour, liquid, texels, fog) closes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from hpcevap.config import load_scene
from hpcevap.model import Model
from hpcevap.simulation import Simulation

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
HOT_POOL = [
    "air.cell_size_m=0.0125",  # 8^3 cells (the scene header's quick-test knob)
    "surface.texel_size_m=0.006",  # 16^2 texels on the floor
    "rigid.0.temperature_K=363.15",  # the pool at 90 degC, the box air at 20 degC
    "output.diagnostics_every_steps=1",
]


def _run(tmp_path: Path, name: str, steps: int, extra: tuple[str, ...] = ()) -> xr.Dataset:
    scene = load_scene(SCENES / "pool_box.toml", [*HOT_POOL, *extra])
    out = tmp_path / name
    Simulation(Model.from_scene(scene, "cpu"), out, stop_step=steps).run()
    return xr.open_dataset(out / "diagnostics.nc", decode_times=False).load()


def test_hot_pool_makes_fog_and_never_supersaturates(tmp_path: Path) -> None:
    ds = _run(tmp_path, "fog", 40)  # 2 s of 0.05 s steps: the lowest cells saturate in the first steps
    assert ds.attrs["status"] == "complete"
    rh = ds["relative_humidity_max"].values
    # every record, every air cell: the adjustment leaves cells within ~1e-6 of saturation (float32 T)
    assert np.all(rh <= 1.001), rh.max()
    assert np.all(ds["bound_supersaturated_cells"].values == 0)
    fog = ds["fog_water_mass"].values
    assert fog[0] == 0.0 and fog[-1] > 0.0
    # the vapour that condensed is a real share of what the pool gave (not round-off)
    given = ds["texel_water_mass"].values[0] - ds["texel_water_mass"].values[-1]
    assert fog[-1] > 0.05 * given
    # released latent heat is paid at L ~ 2.4e6 J/kg per kg of net condensate
    net = ds["fog_condensed_mass"].values[-1] - ds["fog_evaporated_mass"].values[-1]
    assert np.isclose(net, fog[-1], rtol=1e-9)  # carried, not lost: a closed box keeps its fog
    latent = ds["fog_latent_heat_released"].values[-1] / net
    assert 2.3e6 < latent < 2.5e6  # L(T) between 20 and 60 degC (thermo.latent_heat_vaporization)
    # four reservoirs: (vapour + liquid + texel + fog - initial - inflow) / total at every record. The sums
    # are float64 over 512 cells and 256 texels (~1e-16 each); 1e-12 is the bound.
    total = ds["total_water_mass"].values
    parts = sum(ds[k].values for k in ("vapor_mass", "liquid_mass", "texel_water_mass", "fog_water_mass"))
    assert np.array_equal(total, parts)
    assert np.max(np.abs(ds["mass_error"].values) / total) < 1e-12


def test_without_saturation_adjustment_the_air_supersaturates(tmp_path: Path) -> None:
    """The paper's model (no bulk condensation): the regression of issue 9 (mean RH 3.66), now reported."""
    ds = _run(tmp_path, "nofog", 10, ("air.saturation_adjustment=false",))
    assert ds["relative_humidity_max"].values[-1] > 1.5
    assert ds["bound_supersaturated_cells"].values[-1] > 0  # the monitor counts it (a soft bound)
    assert np.all(ds["fog_water_mass"].values == 0.0)
    assert ds.attrs["status"] == "complete"
