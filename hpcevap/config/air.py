"""[air]: the Eulerian air grid (paper §3.1, §4.2).

Keys of the boundary and of the inflow nozzles name domain faces ``x_min``, ``x_max``, ``y_min``, ``y_max``,
``z_min``, ``z_max`` (TOML keys cannot hold ``x-`` without quoting).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from hpcevap.config.base import (
    Fraction,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    Section,
    TemperatureK,
    Vec3,
)
from hpcevap.constants import AIR_THERMAL_DIFFUSIVITY, VAPOR_DIFFUSIVITY_AIR, ZERO_CELSIUS_K

FaceName = Literal["x_min", "x_max", "y_min", "y_max", "z_min", "z_max"]
FACE_NAMES: tuple[str, ...] = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
BoundaryKind = Literal["wall", "open"]


class Boundaries(Section):
    """Per domain face: ``wall`` (closed) or ``open`` (outflow: pressure 0, zero-gradient scalars)."""

    x_min: BoundaryKind = "wall"
    x_max: BoundaryKind = "wall"
    y_min: BoundaryKind = "wall"
    y_max: BoundaryKind = "wall"
    z_min: BoundaryKind = "wall"
    z_max: BoundaryKind = "wall"


class Nozzle(Section):
    """A rectangular inflow patch on a domain face with prescribed normal speed, temperature and humidity."""

    face: FaceName
    center_m: tuple[float, float]
    """Patch centre in the two tangential coordinates, in axis order (x_min face: (y, z))."""
    half_size_m: tuple[PositiveFloat, PositiveFloat]
    speed_m_s: PositiveFloat
    """Speed into the domain, normal to the face."""
    temperature_K: TemperatureK = ZERO_CELSIUS_K + 20.0
    relative_humidity: Fraction = 0.5


class Blob(Section):
    """An initial region of air with its own temperature and relative humidity (humid_box)."""

    shape: Literal["sphere", "box"] = "sphere"
    center_m: Vec3
    radius_m: PositiveFloat | None = None
    """Sphere radius (shape = sphere)."""
    half_extents_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat] | None = None
    """Box half extents (shape = box)."""
    temperature_K: TemperatureK
    relative_humidity: Fraction

    @model_validator(mode="after")
    def _has_size(self) -> Blob:
        if self.shape == "sphere" and self.radius_m is None:
            raise ValueError("a sphere blob needs radius_m")
        if self.shape == "box" and self.half_extents_m is None:
            raise ValueError("a box blob needs half_extents_m")
        return self


class AirConfig(Section):
    cell_size_m: PositiveFloat
    temperature_K: TemperatureK = ZERO_CELSIUS_K + 20.0
    """Ambient temperature T_amb (initial air and the buoyancy reference of Eq. 5)."""
    relative_humidity: Fraction = 0.5
    """Ambient relative humidity (initial air, and what enters through open faces on backflow)."""

    buoyancy_alpha: float | None = None
    """Eq. 5 alpha [m4 kg-1 s-2] per kg m-3 of vapour above ambient; default -(R_v / R_d - 1) g / rho_air
    (-0.6078 g / rho_air)."""
    buoyancy_beta: float | None = None
    """Eq. 5 beta [m s-2 K-1]; default g / T_amb (Boussinesq expansion of an ideal gas)."""
    vorticity_epsilon: NonNegativeFloat = 0.1
    """Fedkiw et al. 2001 confinement strength (dimensionless, force = eps h (N x omega)); 0 = off."""
    thermal_diffusivity_m2_s: NonNegativeFloat = AIR_THERMAL_DIFFUSIVITY
    vapor_diffusivity_m2_s: NonNegativeFloat = VAPOR_DIFFUSIVITY_AIR

    saturation_adjustment: bool = True
    """Bulk condensation: vapour above saturation in an air cell becomes fog (cell condensate, carried with
    the air, re-evaporating when the cell is sub-saturated) and releases its latent heat into the cell
    (hpcevap.air.saturation_adjustment; not in the paper). False: the paper's model, where supersaturated air
    keeps its vapour."""
    solve_flow: bool = True
    """False: a frozen wind field (no forces, velocity advection or projection); scalars are still moved."""
    update_dt_s: PositiveFloat | None = None
    """Multi-rate coupling: the air advances at most this long at once [s]. Where the coupled dt is shorter
    (the liquid's force bound), the air sits out the steps in between and then advances once by their summed
    time, N = floor(update_dt_s / dt) steps (at least 1; fewer while its own Courant bound is shorter), the
    exchange adding every step's vapour and heat to the cells meanwhile (air/update_cycle.py). None: every
    step."""
    advection_substeps: PositiveInt = 1
    """Least number of sub-steps of the scalar flux-form advection per step (more are taken on the device
    when the Courant number asks for them, see advection_cfl)."""
    advection_cfl: float = Field(0.9, gt=0.0, le=1.0)
    """Sub-step bound on nu = (dt_sub / h) sum over a cell's six faces of |u|: nu <= 1 keeps each stage of the
    MUSCL flux form a convex combination of neighbours (a maximum principle); 0.9 leaves room for the
    residual divergence of the projection."""
    advection_max_substeps: PositiveInt = 256
    """Cap on the sub-steps of one step; past it the scalars move by this many stable sub-steps only (a
    fraction of dt, diagnostic advection_time_fraction): bounded and conserved, but lagging the flow."""
    advection_loop: Literal["auto", "capture_while", "fixed"] = "auto"
    """auto = wp.capture_while over the planned sub-steps; fixed = advection_max_substeps sub-steps whose
    kernels return at once after the planned count (graph without conditional nodes)."""

    pcg_tolerance: PositiveFloat = 1.0e-6
    """Pressure solve: stop when ||r|| <= tol ||b||."""
    pcg_max_iterations: PositiveInt = 300
    pressure_guess: Literal["extrapolated", "last"] = "extrapolated"
    """The pressure solve's first guess: 2 p_n - p_(n-1), the last two solutions extrapolated (the first
    residual O(dt^2): 5.4 -> 2.4 PCG iterations a step in the drop at 64^3, 6.9 -> 4.0 in SCA Logo Tex), or
    the last pressure. Either way the solve stops at the same pcg_tolerance."""
    pcg_preconditioner: Literal["jacobi", "multigrid"] = "multigrid"
    """Pressure solve: diagonal (Jacobi) or a geometric multigrid V-cycle (MGPCG, McAdams et al. 2010)."""
    multigrid_sweeps: PositiveInt = 2
    """Red-black Gauss-Seidel sweeps before and after the coarse correction on each level. Two: the PCG then
    needs 7 iterations where one sweep needed 12 (SCA Logo Tex at 64^3, the mirror's thin gap), 6 for 9
    (Drop), for fewer level-0 passes and launches in all (docs/performance.md)."""
    multigrid_fused_cells: NonNegativeInt = 512
    """The multigrid's levels below the finest of at most this many cells run as one kernel of one block
    (a block synchronisation between their passes, the same arithmetic: the same result to the bit); 0: each
    pass of each level is its own launch. 512 fuses 8^3 and below; 4,096 fuses 16^3 too, a few launches
    fewer a V-cycle for a longer single-block kernel (docs/performance.md)."""
    diffusion_scheme: Literal["auto", "implicit"] = "auto"
    """auto: a scalar whose dt D / h^2 is at most 1/12 diffuses by forward Euler (the Fick fluxes of the cells
    themselves, no solve: every coefficient of the update positive and every mode decaying), a larger one by
    backward Euler (a PCG solve); implicit: always backward Euler (air/advection.py, ``diffuse``)."""
    diffusion_tolerance: PositiveFloat = 1.0e-10
    """Implicit diffusion solves: relative residual (well below the O(h^2) discretisation error)."""
    diffusion_max_iterations: PositiveInt = 100
    pcg_loop: Literal["auto", "capture_while", "fixed"] = "auto"
    """auto = wp.capture_while (graph conditional node on CUDA, host-tested loop on CPU); fixed = always
    max_iterations iterations whose kernels become no-ops once converged."""

    boundary: Boundaries = Boundaries()
    inflow: list[Nozzle] = Field(default_factory=list)
    blob: list[Blob] = Field(default_factory=list)

    @model_validator(mode="after")
    def _inflow_can_leave(self) -> AirConfig:
        """Air blown in must be able to go somewhere: the projection of an incompressible flow in a closed
        box has no solution with a net inflow (the pressure solve diverges), and a frozen still-air field
        piles the inflow up in the first cells without bound."""
        if not self.inflow:
            return self
        if all(getattr(self.boundary, face) == "wall" for face in FACE_NAMES):
            raise ValueError(
                "air.inflow blows air into a closed box: set at least one face of [air.boundary] to "
                '"open" for it to leave through'
            )
        if not self.solve_flow:
            raise ValueError(
                "air.inflow needs the flow solved: with solve_flow = false the air stays still and the "
                "inflow piles up at the nozzle; set solve_flow = true or remove the inflow"
            )
        return self
