"""Rigid bodies of a scene: the shapes that are boundary particles (liquid), solid cells (air) and textured
surfaces (surface). Rigids are static, as in all of the paper's scenes."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from hpcevap.config.base import NonNegativeFloat, PositiveFloat, Section, TemperatureK, Vec3
from hpcevap.constants import ZERO_CELSIUS_K


class Material(Section):
    """Thermal properties of a rigid (defaults: glass, Incropera et al. 2007, Table A.3)."""

    density_kg_m3: PositiveFloat = 2500.0
    heat_capacity_J_kg_K: PositiveFloat = 750.0
    conductivity_W_m_K: PositiveFloat = 1.4


class TextureConfig(Section):
    """A water-mass texture on this rigid's surface (paper §4.3). Needs a [surface] table in the scene."""

    texel_size_m: PositiveFloat | None = None
    """Edge length of a texel; default from [surface].texel_size_m."""
    max_water_mass_kg_m2: NonNegativeFloat = 0.05
    """m_max_t per unit area where the mask image (if any) is white."""
    mask_image: str | None = None
    """Greyscale PNG scaling m_max_t (white = full, black = min_fraction), relative to the scene file."""
    mask_min_fraction: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    initial_water_mass_kg_m2: NonNegativeFloat = 0.0
    emit_particles: bool = False
    """Texels emit liquid particles at Poisson-disk seeding positions (paper §6.3)."""


class Wetting(Section):
    """Contact angles of the rendered liquid surface on this rigid (paper §7, Eqs. 22, 23; rendering only).

    The paper gives no values: 90 degrees is what its extruded footprint (Eq. 21) alone gives, and
    A = 45 deg (m s-1)^(-1/3) turns a drop sliding at 0.1 m s-1 to 69 (receding) and 111 (advancing) degrees.
    """

    static_contact_angle_deg: Annotated[float, Field(gt=0.0, lt=180.0)] = 90.0
    """alpha_base [deg]"""
    advancing_coefficient_deg: NonNegativeFloat = 45.0
    """A_adv [deg (m s-1)^(-1/3)]: alpha_adv(v) = 90 deg + A_adv |v|^(1/3)"""
    receding_coefficient_deg: NonNegativeFloat = 45.0
    """A_rec [deg (m s-1)^(-1/3)]: alpha_rec(v) = 90 deg - A_rec |v|^(1/3)"""


class RigidBase(Section):
    name: str = "rigid"
    temperature_K: TemperatureK = ZERO_CELSIUS_K + 20.0
    fixed_temperature: bool = True
    """Hold the temperature (a hot plate, a cold mirror) instead of letting it evolve by conduction."""
    material: Material = Material()
    texture: TextureConfig | None = None
    wetting: Wetting = Wetting()


class Plane(RigidBase):
    shape: Literal["plane"]
    point_m: Vec3
    normal: Vec3
    half_size_m: tuple[PositiveFloat, PositiveFloat]
    """In-plane extent of the sampled patch."""
    thickness_m: PositiveFloat | None = None

    @model_validator(mode="after")
    def _normal_nonzero(self) -> Plane:
        if sum(c * c for c in self.normal) == 0.0:
            raise ValueError("normal must be a non-zero vector")
        return self


class Box(RigidBase):
    shape: Literal["box"]
    center_m: Vec3
    half_extents_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class Sphere(RigidBase):
    shape: Literal["sphere"]
    center_m: Vec3
    radius_m: PositiveFloat


class Glass(RigidBase):
    """An open cylinder with a bottom; axis along +z from the bottom centre."""

    shape: Literal["glass"]
    bottom_center_m: Vec3
    radius_m: PositiveFloat
    """Outer radius."""
    height_m: PositiveFloat
    wall_thickness_m: PositiveFloat

    @model_validator(mode="after")
    def _wall_fits(self) -> Glass:
        if self.wall_thickness_m >= self.radius_m:
            raise ValueError("wall_thickness_m must be smaller than radius_m")
        return self


class Mesh(RigidBase):
    """A closed triangle mesh (OBJ, PLY or STL), path relative to the scene file."""

    shape: Literal["mesh"]
    path: str
    scale: PositiveFloat = 1.0
    translate_m: Vec3 = (0.0, 0.0, 0.0)


Rigid = Annotated[Plane | Box | Sphere | Glass | Mesh, Field(discriminator="shape")]
SHAPES = ("plane", "box", "sphere", "glass", "mesh")
