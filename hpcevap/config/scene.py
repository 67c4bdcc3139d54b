"""The top-level scene schema. One table per system; a system whose table is absent does not exist."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from hpcevap.config.air import AirConfig
from hpcevap.config.base import (
    DT_MAX_S,
    Name,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    Section,
    Vec3,
)
from hpcevap.config.exchange import ExchangeConfig
from hpcevap.config.geometry import Rigid
from hpcevap.config.liquid import LiquidConfig
from hpcevap.config.surface import SurfaceConfig
from hpcevap.constants import GRAVITY
from hpcevap.thermo import SMITH_A_DEFAULT, SMITH_B_DEFAULT


class Domain(Section):
    """The simulated box. z is up; gravity points along -z unless gravity_m_s2 says otherwise."""

    origin_m: Vec3 = (0.0, 0.0, 0.0)
    size_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat]
    gravity_m_s2: Vec3 = (0.0, 0.0, -GRAVITY)


class TimeConfig(Section):
    dt_s: float = Field(gt=0.0, le=DT_MAX_S)
    """Time step (the upper bound when a system limits it by CFL); at most DT_MAX_S."""
    steps: PositiveInt | None = None
    """Default number of steps; --steps overrides."""
    stop_time_s: PositiveFloat | None = None
    """Stop when the simulated time reaches this; --stop-time overrides."""
    wall_time_limit_s: PositiveFloat | None = None
    """Checkpoint and stop after this much wall time (leave room before a Slurm limit)."""
    adaptive: bool | None = None
    """Limit dt by the systems' stability bounds (CFL, force, viscosity, surface tension), never above dt_s.
    Unset: on in every scene with liquid (explicit SPH is only stable below its bounds), off otherwise."""
    adaptive_every_steps: PositiveInt = 10
    """How often the bound is re-evaluated (a host read, outside the step)."""

    @model_validator(mode="after")
    def _has_stop(self) -> TimeConfig:
        if self.steps is None and self.stop_time_s is None:
            raise ValueError("one of steps or stop_time_s is required")
        return self


class OutputConfig(Section):
    diagnostics_every_steps: PositiveInt = 10
    diagnostics_write_every_s: NonNegativeFloat = 10.0
    """Wall-clock seconds between rewrites of diagnostics.nc; 0 = with every record. Records are taken every
    diagnostics_every_steps regardless and kept in the checkpoint; the file is also written at the first
    record, with every checkpoint, on a signal, a failure and at the end (a rewrite of 2000 records takes
    ~100 ms, more than ten GPU steps of the drop)."""
    checkpoint_every_steps: NonNegativeInt = 0
    """0 = only at the end and on SIGTERM/SIGUSR1."""
    fields_every_steps: NonNegativeInt = 0
    """Field snapshots (fields.nc); 0 = none."""
    frames_every_steps: NonNegativeInt = 0
    """Particle and texel frames (frames/, VTKHDF, what ``hpcevap render`` draws); 0 = none."""
    render_images: bool = False
    """Also ray-cast a picture of each frame during the run (render/, paper §7)."""
    nan_check_every_steps: PositiveInt = 10
    monitor_every_steps: NonNegativeInt = 0
    """Physical-bound monitors (hpcevap.monitors) between diagnostics records as well; 0 = with each
    diagnostics record only (they always run then, at the end and after a restore)."""

    @model_validator(mode="after")
    def _pictures_have_frames(self) -> OutputConfig:
        if self.render_images and self.frames_every_steps == 0:
            raise ValueError("render_images = true draws each frame: it needs frames_every_steps > 0")
        return self


class ThermoConfig(Section):
    saturation_formula: Literal["magnus", "iapws"] = "iapws"
    """magnus = paper Eq. 11; iapws = Wagner-Pruss, accurate to 0.01 % (see docs/physics.md)."""
    evaporation_a_kg_m2_s_Pa: PositiveFloat = SMITH_A_DEFAULT
    """Eq. 12 a: still-air coefficient (Carrier/ASHRAE, see hpcevap.thermo)."""
    evaporation_b_kg_m3_Pa: float = Field(default=SMITH_B_DEFAULT, ge=0.0)
    """Eq. 12 b: wind coefficient, per m s-1 of air speed; dropped for condensation (Eq. 17)."""


class SceneConfig(Section):
    name: Name
    """A name, not a path: it names the default run directory runs/<name>-<hash>."""
    description: str = ""
    seed: NonNegativeInt = 0
    domain: Domain
    time: TimeConfig
    output: OutputConfig = OutputConfig()
    thermo: ThermoConfig = ThermoConfig()
    rigid: list[Rigid] = Field(default_factory=list)
    rigid_particle_spacing_m: PositiveFloat | None = None
    """Sampling distance of rigid particles; default liquid.particle_spacing_m."""
    air: AirConfig | None = None
    liquid: LiquidConfig | None = None
    surface: SurfaceConfig | None = None
    exchange: ExchangeConfig | None = None

    @model_validator(mode="after")
    def _couplings_have_their_systems(self) -> SceneConfig:
        if any(r.texture is not None for r in self.rigid) and self.surface is None:
            raise ValueError("a rigid has a texture but the scene has no [surface] table")
        if self.surface is not None and not any(r.texture is not None for r in self.rigid):
            raise ValueError("[surface] needs at least one rigid with a texture table")
        if self.rigid and self.rigid_particle_spacing_m is None and self.liquid is None:
            raise ValueError("rigid_particle_spacing_m is required when rigids exist without [liquid]")
        if self.exchange is not None:
            if self.air is None:
                raise ValueError("[exchange] couples to the air, but the scene has no [air] table")
            if self.liquid is None and self.surface is None:
                raise ValueError("[exchange] needs [liquid] or [surface] to exchange with the air")
        return self
