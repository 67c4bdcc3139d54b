"""The air phase (paper §3.1, §4.2; Algorithm 1 phase 2) on a uniform MAC grid.

One step: the velocity step, then the scalar step (Stam 1999's order), so that vapour and heat are always
moved by a velocity that is discretely divergence-free for the cells and boundary conditions of this step:

7.  classify cells: static solids (from rigid particles, set once) plus liquid cells from active particles
    (a scene without liquid keeps the static flags: ``flags_static``);
8.  boundary conditions (no flow through walls, solids, liquids; nozzle inflow);
8.  forces: buoyancy (Eq. 5, with the up vector) and vorticity confinement, then the BCs again;
9a. velocity: semi-Lagrangian RK2 self-advection, then the BCs again;
11. pressure projection by PCG, warm-started from the last pressure;
9b. scalars: vapour mass and heat content moved by the conservative MUSCL flux form with the velocity just
    projected (a uniform field stays uniform, and the total changes only through open and nozzle faces,
    accumulated in ``boundary_inflow``), in as many sub-steps as the Courant number asks for, planned on the
    device (``advection.py``), so that any dt is stable;
10. implicit (backward Euler) diffusion of vapour and heat, applied as face fluxes (exact conservation).

Relation to Algorithm 1 lines 7-11 (classify, BCs + forces, advection, diffusion, projection): the paper
lists the projection last, after advecting everything with the velocity of the previous step. Here the
projection is moved ahead of the scalar advection (line 9 is split into its velocity and scalar halves),
because the flux form has a discrete maximum principle only for a divergence-free field (``advection.py``):
the BCs of line 8 close the faces of cells that turned liquid since the last projection and open the nozzle
faces at step 1, and a field so changed piled heat content and vapour next to a newly closed face (a
humid_channel cell went 303 -> 354 K in one step, 390 K after step 1). The velocity itself sees the same
operations in the same order as before (forces, self-advection, projection), at the cost of one solve.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import warp as wp

from hpcevap.air import kernels as K
from hpcevap.air.advection import ScalarAdvection
from hpcevap.air.diagnostics import AirDiagnosticsMixin
from hpcevap.air.grid import SOLID, GridGeometry, face_types, open_face_count
from hpcevap.air.initial import initial_state, static_solid_cells
from hpcevap.air.multigrid import Multigrid
from hpcevap.air.pcg import PCG
from hpcevap.air.update_cycle import AirUpdateCycle
from hpcevap.config import LoadedScene
from hpcevap.constants import AIR_CONDUCTIVITY, AIR_DENSITY, AIR_HEAT_CAPACITY, R_DRY_AIR, R_WATER_VAPOR
from hpcevap.launch import KernelLauncher, padded
from hpcevap.system import System


class AirSystem(AirDiagnosticsMixin, System):
    """Air grid: velocity, temperature and vapour mass; see the module docstring for one step."""

    name: ClassVar[str] = "air"
    phases: ClassVar[tuple[str, ...]] = (
        "air.classify",
        "air.boundary",
        "air.forces",
        "air.advect_velocity",
        "air.project",
        "air.advect_scalars",
        "air.diffuse",
    )

    def __init__(self, scene: LoadedScene, launcher: KernelLauncher, rigids: Any = None, liquid: Any = None):
        super().__init__(launcher)
        cfg = scene.config
        if cfg.air is None:
            raise ValueError("AirSystem needs an [air] table in the scene")
        self.scene = scene
        self.cfg = air = cfg.air
        self.liquid = liquid
        dev = self.device
        self.geometry = geom = GridGeometry.from_domain(
            cfg.domain.origin_m, cfg.domain.size_m, air.cell_size_m
        )
        self.shape = geom.shape
        self.cell_size = h = geom.h
        self.cell_volume = h**3
        self.grid_origin = wp.vec3(*geom.origin)
        self.air_density = AIR_DENSITY
        self.air_heat_capacity = AIR_HEAT_CAPACITY
        self.air_conductivity = AIR_CONDUCTIVITY
        self.formula = cfg.thermo.saturation_formula

        # Eq. 5 coefficients and the up vector (module forces.py explains the signs).
        g = np.asarray(cfg.domain.gravity_m_s2, dtype=np.float64)
        gmag = float(np.linalg.norm(g))
        self.up = wp.vec3(*(-g / gmag)) if gmag > 0.0 else wp.vec3(0.0, 0.0, 0.0)
        self.ambient_temperature = air.temperature_K
        self.buoyancy_beta = air.buoyancy_beta if air.buoyancy_beta is not None else gmag / air.temperature_K
        default_alpha = -(R_WATER_VAPOR / R_DRY_AIR - 1.0) * gmag / AIR_DENSITY  # M_air / M_w - 1 = 0.6078
        self.buoyancy_alpha = air.buoyancy_alpha if air.buoyancy_alpha is not None else default_alpha

        # Boundaries: face types, open-face counts of the pressure solve, nozzle data.
        types = face_types(geom, air)
        self.face_type = [wp.array(t, dtype=wp.int32, device=dev) for t in types]
        self.open_count = wp.array(open_face_count(geom, types), dtype=wp.int32, device=dev)
        init = initial_state(geom, air, self.formula)
        self.ambient_vapor_density = init.ambient_vapor_density
        self.nozzle_velocity = wp.array(init.nozzle_velocity, dtype=wp.float32, device=dev)
        self.nozzle_vapor_density = wp.array(init.nozzle_vapor_density, dtype=wp.float64, device=dev)
        self.nozzle_temperature = wp.array(init.nozzle_temperature, dtype=wp.float64, device=dev)

        # Cells: static solids once, the per-step flag, state.
        self.static_flag = wp.array(
            static_solid_cells(scene, geom, rigids, launcher), dtype=wp.int32, device=dev
        )
        self.cell_flag = wp.clone(self.static_flag)
        self.flags_static = liquid is None or getattr(liquid, "capacity", 0) == 0
        """No liquid particle can mark a cell: ``cell_flag`` is ``static_flag`` for the whole run (a
        checkpoint holds neither, so a restore changes nothing here), and the step does not classify; what
        depends on the flags alone (the multigrid levels here, the exchange's surfel pairs) is built once at
        set-up, not every step."""
        solid = self.static_flag.numpy() == SOLID
        self.cell_vapor = wp.array(np.where(solid, 0.0, init.vapor_mass), dtype=wp.float64, device=dev)
        self.cell_temperature = wp.array(init.temperature, dtype=wp.float32, device=dev)
        fs = [geom.face_shape(a) for a in range(3)]
        self.face_u, self.face_v, self.face_w = (wp.zeros(s, dtype=wp.float32, device=dev) for s in fs)
        self.pressure = wp.zeros(geom.shape, dtype=wp.float64, device=dev)
        self.extrapolate_pressure = air.pressure_guess == "extrapolated"
        self.pressure_previous = wp.zeros(
            geom.shape if self.extrapolate_pressure else (1, 1, 1), dtype=wp.float64, device=dev
        )
        """The solution before the last, with ``air.pressure_guess = "extrapolated"`` (``pressure_rhs``)."""
        self.pressure_solves = wp.zeros(1, dtype=wp.int32, device=dev)
        """Pressure solutions so far, up to 2 (``project_faces``)."""
        self.boundary_inflow = wp.zeros(2, dtype=wp.float64, device=dev)
        """Cumulative net water (vapour and fog) in through open and nozzle faces [kg]: [running sum, its
        compensation]; the total is their sum (``inflow_total``, ``transport.fold_step_inflow``)."""

        # Scratch, allocated once.
        self.faces = (self.face_u, self.face_v, self.face_w)
        self.corners = tuple(n + 1 for n in geom.shape)
        """Launch size of the kernels that do the faces of all three axes (``grid.face_exists``)."""
        self.faces_old = tuple(wp.zeros(s, dtype=wp.float32, device=dev) for s in fs)
        self.flux = tuple(wp.zeros(s, dtype=wp.float64, device=dev) for s in fs)
        self.donor = wp.zeros(geom.shape, dtype=wp.float64, device=dev)
        self.heat = wp.zeros(geom.shape, dtype=wp.float64, device=dev)
        self.q_start = wp.zeros(geom.shape, dtype=wp.float64, device=dev)
        self.rhs = wp.zeros(geom.shape, dtype=wp.float64, device=dev)
        self.cell_velocity = wp.zeros(geom.shape, dtype=wp.vec3, device=dev)
        self.omega = wp.zeros(geom.shape, dtype=wp.vec3, device=dev)
        self.force = wp.zeros(geom.shape, dtype=wp.vec3, device=dev)
        self.scratch = wp.zeros(geom.shape, dtype=wp.float32, device=dev)
        mg = None
        if air.pcg_preconditioner == "multigrid":
            mg = Multigrid(
                launcher,
                "air.project",
                types,
                self.static_flag.numpy().copy(),
                sweeps=air.multigrid_sweeps,
                flags_static=self.flags_static,
                fused_cells=air.multigrid_fused_cells,
            )
            if self.flags_static:  # the levels of the pressure operator, once (``Multigrid.prepare``)
                mg.prepare(self.cell_flag, self.open_count, **self.pressure_operator())
        self.pressure_solver = PCG(launcher, "air.project", geom.shape, air.pcg_loop, mg)
        self.diffusion_solver = PCG(launcher, "air.diffuse", geom.shape, air.pcg_loop)
        self.advection = ScalarAdvection(self)
        self.plane_threads = []
        nx, ny, nz = geom.shape
        for axis in range(3):
            n1, n2 = geom.shape[(axis + 1) % 3], geom.shape[(axis + 2) % 3]
            self.plane_threads.append(padded(2 * n1 * n2))
        self.last_dt = float(cfg.time.dt_s)
        self.initial_vapor_mass = self.water_mass()
        self.cycle = AirUpdateCycle(air.update_dt_s)
        """Which coupled steps advance the air (``air.update_dt_s``; ``update_cycle.py``)."""

    def pressure_operator(self) -> dict[str, Any]:
        """The pressure solve's operator c0 + c1 Lap with Dirichlet open faces (independent of dt)."""
        return {"c0": 0.0, "c1": 1.0 / self.cell_size**2, "dirichlet": True}

    # -- phases --------------------------------------------------------------------------------------------
    def _classify(self) -> None:
        if self.flags_static:
            return  # cell_flag is static_flag from set-up on (``flags_static``)
        L, liq = self.launcher, self.liquid
        L.launch("air.classify", K.reset_flags, self.shape, [self.static_flag, self.cell_flag])
        L.launch(
            "air.classify",
            K.mark_liquid,
            liq.capacity,
            [liq.particle_x, liq.particle_active, self.grid_origin, self.cell_size, self.cell_flag],
        )

    def _boundary(self, phase: str) -> None:
        inputs = [*self.faces, *self.face_type, self.cell_flag, self.nozzle_velocity]
        self.launcher.launch(phase, K.enforce_velocity_bc, self.corners, inputs)

    def _forces(self, dt: float) -> None:
        L = self.launcher
        eps = self.cfg.vorticity_epsilon
        if eps > 0.0:
            self.advection.measure_courant("air.forces", dt, 3)  # confinement's bound (forces.py)
            L.launch("air.forces", K.cell_center_velocity, self.shape, [*self.faces, self.cell_velocity])
            L.launch(
                "air.forces", K.vorticity, self.shape, [self.cell_velocity, 1.0 / self.cell_size, self.omega]
            )
        L.launch(
            "air.forces",
            K.cell_forces,
            self.shape,
            [
                self.omega,
                self.cell_flag,
                self.cell_temperature,
                self.cell_vapor,
                1.0 / self.cell_volume,
                self.ambient_temperature,
                self.ambient_vapor_density,
                self.buoyancy_alpha,
                self.buoyancy_beta,
                self.up,
                eps,
                self.cell_size,
                int(eps > 0.0),
                self.advection.courant,
                self.advection.cfl,
                self.force,
            ],
        )
        inputs = [*self.faces, self.cell_flag, self.force, dt]
        L.launch("air.forces", K.apply_face_force, self.corners, inputs)
        self._boundary("air.forces")

    def _advect_velocity(self, dt: float) -> None:
        for src, dst in zip(self.faces_old, self.faces, strict=True):
            wp.copy(src, dst)
        inputs = [*self.faces_old, self.cell_flag, self.grid_origin, self.cell_size, dt, *self.faces]
        self.launcher.launch("air.advect_velocity", K.advect_velocity, self.corners, inputs)
        self._boundary("air.advect_velocity")

    def _project(self, dt: float) -> None:
        L = self.launcher
        L.launch(
            "air.project",
            K.pressure_rhs,
            self.shape,
            [
                *self.faces,
                self.cell_flag,
                self.air_density / (dt * self.cell_size),
                int(self.extrapolate_pressure),
                self.pressure_solves,
                self.pressure,
                self.pressure_previous,
                self.rhs,
            ],
        )
        self.pressure_solver.solve(
            self.pressure,
            self.rhs,
            self.cell_flag,
            self.open_count,
            **self.pressure_operator(),
            tol=self.cfg.pcg_tolerance,
            max_iterations=self.cfg.pcg_max_iterations,
        )
        scale = dt / (self.air_density * self.cell_size)
        inputs = [*self.faces, *self.face_type, self.cell_flag, self.pressure, scale, self.pressure_solves]
        L.launch("air.project", K.project_faces, self.corners, inputs)

    def advance_by(self, dt: float) -> float:
        return self.cycle.advance_by(dt)

    def hold(self) -> None:
        """A step the air sits out still marks the liquid's cells, which the exchange pairs by."""
        self._classify()

    def max_stable_dt(self) -> float | None:
        bound = super().max_stable_dt()
        self.cycle.bound = math.inf if bound is None else bound  # the air's time at once stays within it
        return bound

    def step(self, dt: float) -> None:
        """Advance the air by dt [s] (kernel launches only; see the module docstring for the order)."""
        self.last_dt = float(dt)
        self._classify()  # line 7
        self._boundary("air.boundary")  # line 8 (BCs)
        if self.cfg.solve_flow:
            self._forces(dt)  # line 8
            self._advect_velocity(dt)  # line 9, velocity
            # Line 11 ahead of the scalars: the flux form is bounded only for a field that is divergence-free
            # with this step's cell flags and nozzle faces (module docstring).
            self._project(dt)
        V = self.cell_volume
        self.launcher.launch(
            "air.advect_scalars", K.temperature_to_heat, self.shape, [self.cell_temperature, V, self.heat]
        )
        self.advection.advance(dt)  # line 9, scalars: CFL sub-steps planned on the device (advection.py)
        self.advection.diffuse(dt)  # line 10
        self.launcher.launch(
            "air.diffuse",
            K.heat_to_temperature,
            self.shape,
            [self.heat, self.cell_flag, 1.0 / V, self.cell_temperature],
        )

    # -- state ---------------------------------------------------------------------------------------------
    def checkpoint_arrays(self) -> dict[str, wp.array]:
        return {
            "cell_vapor": self.cell_vapor,
            "cell_temperature": self.cell_temperature,
            "face_u": self.face_u,
            "face_v": self.face_v,
            "face_w": self.face_w,
            "pressure": self.pressure,
            **self._extrapolation_arrays(),
            "boundary_inflow": self.boundary_inflow,
        } | self._cycle_arrays()

    def _extrapolation_arrays(self) -> dict[str, wp.array]:
        """The pressure guess's history, where it extrapolates (``velocity.pressure_rhs``)."""
        if not self.extrapolate_pressure:
            return {}
        return {"pressure_previous": self.pressure_previous, "pressure_solves": self.pressure_solves}

    def _cycle_arrays(self) -> dict[str, wp.array]:
        """The multi-rate cycle's host state, where there is one (``update_cycle.py``)."""
        if self.cycle.update_dt is None:
            return {}
        return {"update_cycle": wp.array(self.cycle.state(), device=self.device)}

    def restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        super().restore_arrays(arrays)
        if self.cycle.update_dt is not None:
            self.cycle.restore(arrays["update_cycle"])

    def inflow_total(self) -> float:
        """Cumulative net water in through open and nozzle faces [kg] (a host read, outside the step)."""
        hi, lo = self.boundary_inflow.numpy()
        return float(hi) + float(lo)

    def water_mass(self) -> float:
        """Total vapour [kg], summed in float64 on the host (outside the step)."""
        return float(np.sum(self.cell_vapor.numpy(), dtype=np.float64))
