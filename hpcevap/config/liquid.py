"""[liquid]: SPH liquid particles (paper §3.2, §3.3, §4.1).

Material defaults are liquid water at 20 degC (hpcevap.constants). Fluid starts as blocks (boxes, spheres)
filled with particles on a cubic lattice of spacing ``particle_spacing_m``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from hpcevap.config.base import (
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    Section,
    TemperatureK,
    Vec3,
)
from hpcevap.constants import WATER_CONDUCTIVITY, WATER_DENSITY, WATER_HEAT_CAPACITY, ZERO_CELSIUS_K
from hpcevap.liquid.pressure_solvers import PRESSURE_SOLVERS


class FluidBlockBase(Section):
    temperature_K: TemperatureK = ZERO_CELSIUS_K + 20.0
    velocity_m_s: Vec3 = (0.0, 0.0, 0.0)


class FluidBox(FluidBlockBase):
    """An axis-aligned box of liquid, ``min_m`` to ``max_m``."""

    shape: Literal["box"]
    min_m: Vec3
    max_m: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> FluidBox:
        if any(hi <= lo for lo, hi in zip(self.min_m, self.max_m, strict=True)):
            raise ValueError("max_m must exceed min_m on every axis")
        return self


class FluidSphere(FluidBlockBase):
    """A ball of liquid (a drop)."""

    shape: Literal["sphere"]
    center_m: Vec3
    radius_m: PositiveFloat


class FluidCylinder(FluidBlockBase):
    """An upright (+z) cylinder of liquid from ``bottom_center_m`` up ``height_m``: a filled glass. It starts
    with hydrostatic pressures (it is meant to rest on what holds it)."""

    shape: Literal["cylinder"]
    bottom_center_m: Vec3
    radius_m: PositiveFloat
    height_m: PositiveFloat


FluidBlock = Annotated[FluidBox | FluidSphere | FluidCylinder, Field(discriminator="shape")]


class LiquidConfig(Section):
    particle_spacing_m: PositiveFloat
    """Lattice spacing s of the initial particles; a particle of weight 1 stands for s^3 of water."""
    support_radius_factor: Annotated[float, Field(ge=1.5, le=4.0)] = 2.0
    """SPH support h = factor * s (2 = the usual 4 particle radii, about 30 neighbours)."""
    rest_density_kg_m3: PositiveFloat = WATER_DENSITY
    heat_capacity_J_kg_K: PositiveFloat = WATER_HEAT_CAPACITY
    conductivity_W_m_K: PositiveFloat = WATER_CONDUCTIVITY
    viscosity_m2_s: NonNegativeFloat = 1.0e-6
    """Kinematic viscosity (Monaghan 2005 SPH viscosity, liquid-liquid); water at 20 degC is 1.0e-6."""
    artificial_viscosity: NonNegativeFloat = 0.0
    """alpha of Monaghan's (1992) artificial viscosity between approaching particles, nu = alpha h c_s / 10
    with c_s = 10 sqrt(2 g H) (H the liquid's initial depth); 0 = off. A deep column needs it (glass)."""
    boundary_viscosity_m2_s: NonNegativeFloat = 1.0e-6
    """Friction with rigid particles (Akinci et al. 2012 boundary viscosity); 0 = free slip."""
    surface_tension: NonNegativeFloat = 0.0
    """gamma of Akinci et al. 2013 (cohesion + curvature); the method's own coefficient, not sigma in N/m."""
    adhesion: NonNegativeFloat = 0.0
    """beta of Akinci et al. 2013 (attraction to rigid particles)."""
    pressure_solver: Literal[tuple(PRESSURE_SOLVERS)] = "pcisph"  # type: ignore[valid-type]
    """"pcisph" (Solenthaler & Pajarola 2009) or "dfsph" (Bender & Koschier 2015: divergence-free and
    constant-density passes, liquid/dfsph.py)."""
    pressure_tolerance: Annotated[float, Field(gt=0.0, lt=0.5)] = 0.01
    """The pressure solve stops once the mean compression max(rho - rho0, 0) / rho0 (PCISPH: of the predicted
    positions; DFSPH: of its predicted densities) is below this (after the minimum)."""
    divergence_tolerance: Annotated[float, Field(gt=0.0, lt=0.5)] = 1.0e-3
    """DFSPH's divergence-free pass stops once the mean max(D rho / Dt, 0) dt / rho0 is below this (Bender &
    Koschier's 0.1 %; at least one iteration, at most pressure_max_iterations). Unused by PCISPH."""
    pressure_min_iterations: PositiveInt = 3
    pressure_max_iterations: PositiveInt = 50
    cfl_factor: Annotated[float, Field(gt=0.0, le=1.0)] = 0.4
    """dt <= cfl * s / max|v| (max_stable_dt)."""
    capacity_factor: Annotated[float, Field(ge=1.0, le=100.0)] = 1.5
    """Particle slots = initial count * factor (room for condensed particles)."""
    min_capacity: NonNegativeInt = 0
    """At least this many slots (a scene that starts dry and condenses needs room without initial liquid)."""
    wall_clearance_factor: NonNegativeFloat | None = None
    """Initial particles closer than factor * s to a rigid surface are dropped; None = the distance at which
    a particle above a sampled plane has rest density (computed at start-up, see liquid/initial.py)."""
    blocks: list[FluidBlock] = Field(default_factory=list)
    front_axis: Literal["x", "y", "z"] | None = None
    """Diagnose ``front_position``: the liquid's largest coordinate along this axis minus front_wall_m."""
    front_wall_m: float = 0.0
    stop_when_front_reaches_m: float | None = None
    """should_stop() is true once front_position reaches this [m] (needs front_axis)."""

    @property
    def support_radius_m(self) -> float:
        """SPH support radius h = support_radius_factor * particle_spacing_m [m]."""
        return self.support_radius_factor * self.particle_spacing_m

    @model_validator(mode="after")
    def _consistent(self) -> LiquidConfig:
        if self.pressure_min_iterations > self.pressure_max_iterations:
            raise ValueError("pressure_min_iterations must not exceed pressure_max_iterations")
        if self.stop_when_front_reaches_m is not None and self.front_axis is None:
            raise ValueError("stop_when_front_reaches_m needs front_axis")
        return self
