"""Run a scene at test resolution through its systems and record the water budget every step."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpcevap.config import load_scene
from hpcevap.model import Model
from hpcevap.simulation import quantised_dt

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"

TEST_RESOLUTION = {
    "drop": ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001", "surface.texel_size_m=0.002"],
    "drop_notex": ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001"],
    "pool_box": ["air.cell_size_m=0.0125"],
    "sca_logo_tex": ["air.cell_size_m=0.01", "rigid_particle_spacing_m=0.002", "surface.texel_size_m=0.001"],
    "sca_logo": [
        "air.cell_size_m=0.01",
        "rigid_particle_spacing_m=0.002",
        "surface.texel_size_m=0.001",
        "liquid.particle_spacing_m=0.002",
    ],
    "glass": [
        "air.cell_size_m=0.014",
        "liquid.particle_spacing_m=0.004",
        "rigid_particle_spacing_m=0.004",
        "surface.texel_size_m=0.003",
    ],
}
"""The knobs each scene's header documents for its test resolution."""


@dataclass
class Budget:
    model: Model
    initial: float = 0.0
    errors: list[float] = field(default_factory=list)
    vapor: list[float] = field(default_factory=list)
    liquid: list[float] = field(default_factory=list)
    texel: list[float] = field(default_factory=list)
    fog: list[float] = field(default_factory=list)
    minima: list[float] = field(default_factory=list)

    def parts(self) -> tuple[float, float, float, float, float]:
        m = self.model
        vap = m.air.water_mass()
        liq = m.liquid.water_mass() if m.liquid is not None else 0.0
        tex = m.surface.water_mass() if m.surface is not None else 0.0
        fog = sum(s.water_mass() for s in m.extra if s.budget_variable == "fog_water_mass")
        inflow = m.air.inflow_total()
        return vap, liq, tex, fog, inflow

    def record(self) -> None:
        vap, liq, tex, fog, inflow = self.parts()
        total = vap + liq + tex + fog
        self.errors.append((total - self.initial - inflow) / max(total, 1e-300))
        self.vapor.append(vap)
        self.liquid.append(liq)
        self.texel.append(tex)
        self.fog.append(fog)
        lows = [self.model.air.cell_vapor.numpy().min()]
        lows += [s.cell_fog.numpy().min() for s in self.model.extra if s.name == "fog"]
        if self.model.liquid is not None:
            lows.append(self.model.liquid.particle_mass.numpy().min())
        if self.model.surface is not None:
            lows.append(self.model.surface.texel_mass.numpy().min())
            over = self.model.surface.texel_mass.numpy() - self.model.surface.texel_max_mass.numpy()
            lows.append(-max(over.max(), 0.0))
        self.minima.append(min(lows))


def run(name: str, steps: int, extra: list[str] | tuple[str, ...] = (), dt: float | None = None) -> Budget:
    scene = load_scene(SCENES / f"{name}.toml", [*TEST_RESOLUTION.get(name, []), *extra])
    model = Model.from_scene(scene, "cpu")
    cfg = scene.config.time
    # as Simulation does: the scene's adaptive dt (on by default with liquid) unless the test fixes one
    adaptive = dt is None and (cfg.adaptive if cfg.adaptive is not None else scene.config.liquid is not None)
    dt = dt if dt is not None else cfg.dt_s
    b = Budget(model)
    vap, liq, tex, fog, inflow = b.parts()
    b.initial = vap + liq + tex + fog - inflow
    for k in range(steps):
        if adaptive and k % cfg.adaptive_every_steps == 0:
            bounds = [x for s in model.systems if (x := s.max_stable_dt()) is not None]
            dt = quantised_dt(cfg.dt_s, min([cfg.dt_s, *bounds]))
        for s in model.systems:
            s.step(dt)
        b.record()
    return b


def relative_humidity(model: Model) -> np.ndarray:
    """Per air cell: vapour density over saturation density at the cell temperature."""
    from hpcevap import thermo

    a = model.air
    t = a.cell_temperature.numpy().astype(np.float64)
    rho = a.cell_vapor.numpy() / a.cell_volume
    sat = thermo.saturation_vapor_density(t, model.scene.config.thermo.saturation_formula)
    return np.where(a.cell_flag.numpy() == 0, rho / sat, np.nan)
