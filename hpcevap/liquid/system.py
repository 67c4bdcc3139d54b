"""The SPH liquid and the rigid particles' heat (paper §3.2, §3.3, §4.1; Algorithm 1 phase 1).

One step, in Algorithm 1 order:
  liquid.move        line 2: symplectic Euler with the accelerations of the last step; park inactive slots
  liquid.neighbours  line 3: hash grid of the liquid (rigids: a second grid, built once), SPH density
  liquid.heat        line 4: Cleary & Monaghan 1999 conduction, liquid-liquid, liquid-rigid, rigid-rigid
  liquid.forces      line 5: gravity, viscosity, boundary friction, Akinci 2013 surface tension / adhesion
  liquid.pressure    line 6: PCISPH, fixed launch count, on-device convergence flag
  liquid.area        Orthmann 2013 particle surface areas for phase 3 (evaporation)
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import warp as wp

from hpcevap import hashgrid
from hpcevap.config import LoadedScene
from hpcevap.errors import SceneError
from hpcevap.geometry.shapes_device import DeviceShapes
from hpcevap.launch import KernelLauncher, item_lanes, padded
from hpcevap.liquid import heat_cleary_monaghan1999 as heat
from hpcevap.liquid import pcisph
from hpcevap.liquid.boundary_akinci2012 import boundary_psi_kernel, layered_boundary
from hpcevap.liquid.boundary_safeguard import safeguard_kernel
from hpcevap.liquid.initial import initial_particles, lattice_sum
from hpcevap.liquid.kernels import SphParams
from hpcevap.liquid.motion import MOTION_EXTREMA_SIZE, motion_extrema_kernel, move_kernel, rigid_volume_kernel
from hpcevap.liquid.neighbor_list import (
    OVERFLOWS,
    SEARCHES,
    build_density_kernel,
    grid_dims,
    list_radius,
    make_boundary_cells,
    make_lists,
)
from hpcevap.liquid.pressure_solvers import PRESSURE_SOLVERS
from hpcevap.liquid.surface_area_orthmann2013 import flat_surface_alpha, surface_area_kernel
from hpcevap.liquid.surface_tension_akinci2013 import SurfaceTensionAkinci2013, cohesion_accel_bound
from hpcevap.liquid.viscosity_monaghan2005 import nonpressure_accel_kernel
from hpcevap.system import System

SAFEGUARD_CLEARANCE = 0.05
"""The safeguard puts a particle this many spacings outside the rigid it was found in."""

GRID_DIM = 128
"""Most hash grid cells per axis (positions hash modulo this, so the grid need not cover the domain;
``neighbor_list.grid_dims`` gives a small domain fewer). The liquid's cells are R wide, the rigids' h."""


class LiquidSystem(System):
    name: ClassVar[str] = "liquid"
    phases: ClassVar[tuple[str, ...]] = (
        "liquid.move",
        "liquid.neighbours",
        "liquid.heat",
        "liquid.forces",
        "liquid.pressure",
        "liquid.area",
    )
    # particle_count, mean_liquid_temperature, front_position, boundary_corrections and the pressure
    # iteration tallies have their metadata in output.variables.BUDGET_VARIABLES
    variables: ClassVar[dict[str, dict[str, str]]] = {
        "max_density_error": {
            "units": "1",
            "long_name": "max compression (rho - rho0) / rho0, last PCISPH iteration",
        },
        "mean_density_error": {
            "units": "1",
            "long_name": "mean compression max(rho - rho0, 0) / rho0, PCISPH",
        },
        "pressure_iterations": {"units": "1", "long_name": "PCISPH iterations in the last step"},
        "divergence_iterations": {
            "units": "1",
            "long_name": "DFSPH divergence-free pass iterations in the last step (0 under PCISPH)",
        },
        "liquid_kinetic_energy": {"units": "J", "long_name": "kinetic energy of the liquid"},
        "liquid_surface_area": {"units": "m2", "long_name": "liquid-air surface area (Orthmann 2013)"},
        "neighbour_overflows": {
            "units": "1",
            "long_name": "neighbours left out of full neighbour lists since the previous record",
        },
        "neighbour_searches": {
            "units": "1",
            "long_name": "PCISPH density evaluations whose predicted displacement exceeded the neighbour "
            "lists' skin (grid searches) since the previous record",
        },
    }

    def __init__(self, scene: LoadedScene, launcher: KernelLauncher, rigids: Any | None = None) -> None:
        super().__init__(launcher)
        cfg = scene.config.liquid
        if cfg is None:
            raise SceneError("LiquidSystem needs a [liquid] table", file=str(scene.path), key="liquid")
        self.cfg = cfg
        dev = self.device
        s = cfg.particle_spacing_m
        h = cfg.support_radius_m
        self.spacing = s
        self.support_radius = h
        self.list_radius = list_radius(h)
        """R: the neighbour lists' radius and the liquid hash grid's cell width [m]"""
        self.liquid_density = cfg.rest_density_kg_m3
        self.liquid_heat_capacity = cfg.heat_capacity_J_kg_K
        self.liquid_conductivity = cfg.conductivity_W_m_K
        # a full lattice at spacing s has exactly rest density (cubic spline: lattice_sum * s^3 ~ 1 - 3e-5)
        self.base_mass = cfg.rest_density_kg_m3 / lattice_sum(s, h)
        self.gravity = wp.vec3(*scene.config.domain.gravity_m_s2)

        init = initial_particles(scene, cfg, h)
        x0, v0, t0, self.wall_clearance = init.x, init.v, init.temperature, init.clearance
        self.initial_count = len(x0)
        self.capacity = max(int(np.ceil(self.initial_count * cfg.capacity_factor)), cfg.min_capacity, 1)
        cap, n0 = self.capacity, self.initial_count
        self.lanes = item_lanes(dev, cap)
        """threads per particle of the kernels that split its neighbour loop (``launch.item_lanes``)"""
        dom = scene.config.domain
        self.park_origin = wp.vec3(*(np.asarray(dom.origin_m) + np.asarray(dom.size_m) + 100.0))

        def full(values: np.ndarray, fill: float, dtype: Any) -> wp.array:
            out = np.full((cap, *values.shape[1:]), fill, dtype=np.float64)
            out[:n0] = values
            return wp.array(out, dtype=dtype, device=dev)

        active = np.zeros(cap, np.int32)
        active[:n0] = 1
        self.particle_x = full(x0, 0.0, wp.vec3)
        self.particle_v = full(v0, 0.0, wp.vec3)
        self.particle_mass = full(np.full(n0, self.base_mass), 0.0, wp.float64)
        self.particle_temperature = full(t0, float(t0.mean()) if n0 else 293.15, float)
        self.particle_active = wp.array(active, dtype=wp.int32, device=dev)
        self.particle_area = wp.zeros(cap, dtype=float, device=dev)
        self.particle_density = wp.full(cap, cfg.rest_density_kg_m3, dtype=float, device=dev)
        self.particle_pressure = full(init.pressure, 0.0, float)
        """PCISPH pressure [Pa], state (warm start of the next step)"""
        self.particle_pressure_next = wp.zeros(cap, dtype=float, device=dev)
        """PCISPH candidate pressures of an iteration [Pa], scratch (pcisph.py)"""
        self.particle_accel = wp.zeros(cap, dtype=wp.vec3, device=dev)
        """non-pressure acceleration of the last step [m s-2], state (applied by the next move)"""
        self.particle_pressure_accel = wp.zeros(cap, dtype=wp.vec3, device=dev)
        """pressure acceleration of the last step [m s-2], state"""
        self.particle_x_pred = wp.zeros(cap, dtype=wp.vec3, device=dev)
        self.particle_heat_power = wp.zeros(cap, dtype=float, device=dev)
        self.solver_state = wp.zeros(pcisph.SOLVER_STATE_SIZE, dtype=wp.int32, device=dev)
        self.solver_error = wp.zeros(pcisph.SOLVER_ERROR_SIZE, dtype=float, device=dev)
        self.particle_solver_measure = wp.zeros(cap, dtype=float, device=dev)
        """a pressure pass's per-particle measure (compression, displacement) for its block reduction,
        scratch (reductions.py)"""
        self.solver_not_done = wp.zeros(1, dtype=wp.int32, device=dev)
        """PCISPH loop condition (``wp.capture_while``)"""
        self.motion_extrema = wp.zeros(MOTION_EXTREMA_SIZE, dtype=float, device=dev)
        self.pressure_dt = wp.array(np.array([np.inf]), dtype=wp.float64, device=dev)
        """the pressure solver's dt bound [s] (``_pressure_dt_bound``), state"""
        self.grid_dims = grid_dims(dom.size_m, h, GRID_DIM)
        self.grid = wp.HashGrid(*self.grid_dims, device=dev)
        hashgrid.build(self.grid, self.particle_x, self.list_radius)

        self._setup_rigids(rigids, scene)
        rigid_spacing = rigids.spacing_m if self.rigid_count else None
        self.neighbours = make_lists(cap, s, rigid_spacing, h, dev)
        """this step's liquid and boundary neighbours of every particle (neighbor_list.py)"""
        self.boundary_cells = make_boundary_cells(
            self.boundary_x.numpy() if self.rigid_count else None, h, dev
        )
        """static rows of the boundary particles near each cell (neighbor_list.py)"""
        self.neighbour_overflows = wp.zeros(2, dtype=wp.int32, device=dev)
        """since the last record: neighbours left out of full lists, pressure-pass grid searches"""
        self.params = SphParams()
        self.params.h = h
        self.params.rest_density = cfg.rest_density_kg_m3
        self.params.base_mass = self.base_mass
        self.params.has_rigid = 1 if self.rigid_count > 0 else 0
        if self.rigid_count > 0:
            launcher.launch(
                "liquid.setup",
                boundary_psi_kernel,
                self.rigid_count,
                [self.rigid_grid.id, self.rigid_x, self.params, self.rigid_psi],
            )
            launcher.launch(
                "liquid.setup",
                boundary_psi_kernel,
                self.boundary_count,
                [self.boundary_grid.id, self.boundary_x, self.params, self.boundary_psi],
            )
            launcher.launch(
                "liquid.setup",
                rigid_volume_kernel,
                self.rigid_count,
                [self.rigid_psi, self.params, self.rigid_volume],
            )
        self.pressure_solver = PRESSURE_SOLVERS[cfg.pressure_solver](self)
        self.delta_dt2 = pcisph.pcisph_delta(s, h, cfg.rest_density_kg_m3, self.base_mass)
        self.inv_alpha = 1.0 / flat_surface_alpha(s, h, self.base_mass / cfg.rest_density_kg_m3)
        self.surface_tension = SurfaceTensionAkinci2013(cfg.surface_tension, cfg.adhesion, cap, dev)
        self.accel_floor = max(
            float(np.linalg.norm(scene.config.domain.gravity_m_s2)),
            cohesion_accel_bound(cfg.surface_tension, s, h, self.base_mass),
        )
        """acceleration [m s-2] the force bound of dt assumes at least (gravity, Akinci cohesion)"""
        g = float(np.linalg.norm(scene.config.domain.gravity_m_s2))
        depth = (
            float(np.ptp(x0 @ (np.asarray(scene.config.domain.gravity_m_s2) / g))) + s
            if g > 0 and n0
            else 0.0
        )
        self.velocity_floor = float(np.sqrt(2.0 * g * depth))
        """speed [m s-1] the CFL bound assumes at least: free fall over the liquid's initial depth, the
        velocity scale of a column (Monaghan 1994 takes the same sqrt(2 g H) for the flow speed); a deep
        column at rest has v ~ 0 and |a| ~ g, so no other bound binds, and at the ~2 ms those allow PCISPH
        blew up (glass, hydrostatic tank at 2.5 mm)"""
        self.artificial_viscosity = cfg.artificial_viscosity * h * self.velocity_floor
        """Monaghan 1992 artificial viscosity as a kinematic viscosity [m2 s-1] between approaching pairs:
        alpha h c_s / 10 with the numerical sound speed c_s = 10 sqrt(2 g H) (Monaghan 1994: density
        fluctuations ~1 %, the PCISPH tolerance). PCISPH stopped at a 1 % mean compression behaves like a
        weakly compressible fluid; at water's viscosity nothing damps its pressure noise, and a deep column
        at rest gains kinetic energy (a 62 mm column in a glass or a box tank: 0.4 m/s rms in 0.3 s)."""

    def _setup_rigids(self, rigids: Any | None, scene: LoadedScene) -> None:
        dev = self.device
        self.rigids = rigids
        self.rigid_count = int(rigids.count) if rigids is not None else 0
        self.rigid_grid = wp.HashGrid(*self.grid_dims, device=dev)
        if self.rigid_count > 0:
            self.rigid_x = rigids.rigid_x
            self.rigid_temperature = rigids.rigid_temperature
            self.rigid_fixed = rigids.rigid_fixed
            self.rigid_density = rigids.rigid_density
            self.rigid_heat_capacity = rigids.rigid_heat_capacity
            self.rigid_conductivity = rigids.rigid_conductivity
            self.rigid_fixed_host = rigids.rigid_fixed.numpy().astype(bool)
        else:  # one dummy particle far away, never queried (has_rigid = 0)
            self.rigid_x = wp.array([self.park_origin], dtype=wp.vec3, device=dev)
            self.rigid_temperature = wp.zeros(1, dtype=float, device=dev)
            self.rigid_fixed = wp.ones(1, dtype=wp.int32, device=dev)
            self.rigid_density = wp.ones(1, dtype=float, device=dev)
            self.rigid_heat_capacity = wp.ones(1, dtype=float, device=dev)
            self.rigid_conductivity = wp.ones(1, dtype=float, device=dev)
            self.rigid_fixed_host = np.ones(1, bool)
        if self.rigid_count > 0:
            bx = layered_boundary(
                rigids.x_host,
                rigids.normal_host,
                rigids.body_host,
                list(scene.config.rigid),
                scene.directory,
                rigids.spacing_m,
                self.support_radius,
            )
            self.boundary_x = wp.array(bx.astype(np.float32), dtype=wp.vec3, device=dev)
        else:
            self.boundary_x = self.rigid_x
        self.boundary_count = self.boundary_x.shape[0] if self.rigid_count > 0 else 0
        """boundary particles of the pressure solve: the surface samples and the inner layers under them"""
        self.boundary_psi = wp.zeros(max(self.boundary_count, 1), dtype=float, device=dev)
        """Akinci 2012 psi_b = rho0 V_b of the layered boundary [kg]"""
        self.boundary_grid = wp.HashGrid(*self.grid_dims, device=dev)
        hashgrid.build(self.boundary_grid, self.boundary_x, self.support_radius)
        self.shapes = DeviceShapes(list(scene.config.rigid), scene.directory, str(dev))
        dom = scene.config.domain
        self.domain_lo = wp.vec3(*dom.origin_m)
        self.domain_hi = wp.vec3(*(np.asarray(dom.origin_m) + np.asarray(dom.size_m)))
        self.corrections = wp.zeros(1, dtype=wp.int32, device=dev)
        """liquid particles the position safeguard moved since the last record"""
        n = max(self.rigid_count, 1)
        self.rigid_psi = wp.zeros(n, dtype=float, device=dev)
        """Akinci 2012 psi_b = rho0 V_b of the surface samples alone [kg] (adhesion, heat and areas)"""
        self.rigid_volume = wp.zeros(n, dtype=float, device=dev)
        """V_b = 1 / sum_k W_bk [m3]"""
        self.rigid_heat_power = wp.zeros(n, dtype=float, device=dev)
        hashgrid.build(self.rigid_grid, self.rigid_x, self.support_radius)

    # -- stepping ------------------------------------------------------------------------------------------
    def step_hash_grids(self) -> list[hashgrid.StepGrid]:
        return [hashgrid.StepGrid(self.grid, self.particle_x, self.list_radius)]  # update_density

    def step(self, dt: float) -> None:
        L, n, p = self.launcher, self.capacity, self.params
        dt = float(dt)
        self.last_dt = dt
        L.launch(
            "liquid.move",
            move_kernel,
            n,
            [
                self.particle_active,
                self.particle_accel,
                self.particle_pressure_accel,
                dt,
                self.park_origin,
                3.0 * self.support_radius,
                self.particle_x,
                self.particle_v,
                self.particle_mass,
            ],
        )
        self.safeguard()
        self.update_density()
        self._heat(dt)
        self.pressure_solver.before_forces(dt)
        self._forces()
        self._pressure(dt)
        L.launch(
            "liquid.area",
            surface_area_kernel,
            n,
            [
                self.neighbours,
                self.rigid_count,
                self.particle_x,
                self.particle_mass,
                self.particle_active,
                self.rigid_x,
                self.rigid_volume,
                p,
                self.inv_alpha,
                self.particle_area,
            ],
        )

    def safeguard(self) -> None:
        """Keep every particle out of the rigids and inside the domain (counted, boundary_safeguard.py)."""
        self.launcher.launch(
            "liquid.move",
            safeguard_kernel,
            self.capacity,
            [
                self.particle_active,
                self.shapes.shapes,
                self.shapes.count,
                self.domain_lo,
                self.domain_hi,
                SAFEGUARD_CLEARANCE * self.spacing,
                0.1 * self.spacing,
                self.support_radius,
                self.particle_x,
                self.particle_v,
                self.corrections,
            ],
        )

    def update_density(self) -> None:
        """Algorithm 1 line 3: rebuild the liquid hash grid and the SPH densities (also used at start-up)."""
        hashgrid.build(self.grid, self.particle_x, self.list_radius)
        self.launcher.launch(
            "liquid.neighbours",
            build_density_kernel,
            self.capacity,
            [
                self.grid.id,
                self.particle_x,
                self.particle_mass,
                self.particle_active,
                self.boundary_x,
                self.boundary_psi,
                self.params,
                self.boundary_cells,
                self.neighbours,
                self.neighbour_overflows,
                self.particle_density,
            ],
        )

    def _forces(self) -> None:
        self.launcher.launch(
            "liquid.forces",
            nonpressure_accel_kernel,
            (self.capacity, self.lanes),
            [
                self.neighbours,
                self.particle_x,
                self.particle_v,
                self.particle_mass,
                self.particle_density,
                self.particle_active,
                self.boundary_x,
                self.boundary_psi,
                self.params,
                self.gravity,
                self.cfg.viscosity_m2_s,
                self.artificial_viscosity,
                self.cfg.boundary_viscosity_m2_s,
                self.particle_accel,
            ],
            block_dim=self.lanes,
        )
        self.surface_tension.apply(self.launcher, self, self.particle_accel)

    def _heat(self, dt: float) -> None:
        heat.conduct(self, dt)

    def _pressure(self, dt: float) -> None:
        self.pressure_solver.solve(dt)

    # -- host reads ------------------------------------------------------------------------------------------
    def _active_host(self) -> np.ndarray:
        return self.particle_active.numpy().astype(bool)

    def max_stable_dt(self) -> float | None:
        """min of CFL (cfl s / max|v|), force (0.25 sqrt(h / a), Monaghan 1992), viscous (0.125 h^2 / nu) and
        conductive (0.1 rho C h^2 / k) limits [s]. a is the largest of the last step's accelerations,
        |g| and the a-priori cohesion bound (``cohesion_accel_bound``): before the first step the measured
        accelerations are zero, and a first step at the scene's dt_s is where a drop blew up. With no
        particle yet (a dry mirror whose texels will emit) the same bounds hold for a particle at rest:
        particles can appear in any step before the next evaluation, and the first ones emitted at the
        scene's 5 ms dt into a dry sca_logo mirror were thrown 45 mm up by their own pressure."""
        h, s, cfg = self.support_radius, self.spacing, self.cfg
        bounds = [0.1 * self.liquid_density * self.liquid_heat_capacity * h * h / self.liquid_conductivity]
        vmax, amax = self.velocity_floor, self.accel_floor
        self.motion_extrema.zero_()
        self.launcher.launch(
            "liquid.dt_bound",
            motion_extrema_kernel,
            padded(self.capacity),
            [self.particle_active, self.particle_v, self.particle_accel, self.particle_pressure_accel],
            [self.motion_extrema],
        )
        v2max, a2max, any_active = (float(x) for x in self.motion_extrema.numpy())
        if any_active:
            vmax = max(math.sqrt(v2max), vmax)
            amax = max(math.sqrt(a2max), amax)
        if vmax > 0:
            bounds.append(cfg.cfl_factor * s / vmax)
        if amax > 0:
            bounds.append(0.25 * np.sqrt(h / amax))
        nu = max(cfg.viscosity_m2_s + self.artificial_viscosity, cfg.boundary_viscosity_m2_s)
        if nu > 0:
            bounds.append(0.125 * h * h / nu)
        bounds.append(self._pressure_dt_bound())
        return float(min(bounds))

    def _pressure_dt_bound(self) -> float:
        """A bound from the pressure solver's effort since the last evaluation, after Ihmsen et al. 2010
        (adaptive time stepping for PCISPH): a deep column at rest has |a| ~ g and v ~ 0, so no explicit
        bound binds, yet at a few ms PCISPH stops converging and the liquid blows up within ~10 steps
        (hydrostatic tank, s = 2.5 mm, dt = 2 ms). When a step needed half the maximum iterations, the bound
        halves the dt that step ran at; while steps converge in at most min + 1 iterations it relaxes by
        2^(1/4) per evaluation. State (checkpointed): ``pressure_dt``, infinite when it does not bind."""
        state = self.solver_state.numpy()
        worst = int(state[pcisph.DT_TALLY_MAX])
        state[pcisph.DT_TALLY_MAX] = 0
        self.solver_state.assign(state)
        bound = float(self.pressure_dt.numpy()[0])
        cfg = self.cfg
        if worst >= max(cfg.pressure_max_iterations // 2, cfg.pressure_min_iterations + 2):
            bound = 0.5 * min(bound, self.last_dt)
        elif worst <= cfg.pressure_min_iterations + 1 and np.isfinite(bound):
            bound *= 2.0**0.25
            if bound > 1.0:
                bound = np.inf
        self.pressure_dt.assign(np.array([bound], np.float64))
        return bound

    def water_mass(self) -> float:
        return float(np.sum(self.particle_mass.numpy(), dtype=np.float64))

    def front_position(self) -> float:
        """Foremost extent of the liquid along ``front_axis`` minus ``front_wall_m`` [m] (host read)."""
        act = self._active_host()
        if self.cfg.front_axis is None or not act.any():
            return float("nan")
        axis = "xyz".index(self.cfg.front_axis)
        # a particle stands for a cube of edge s: the liquid reaches s / 2 beyond the foremost centre
        lead = float(self.particle_x.numpy()[act, axis].max()) + 0.5 * self.spacing
        return lead - self.cfg.front_wall_m

    def should_stop(self) -> bool:
        reach = self.cfg.stop_when_front_reaches_m
        return reach is not None and self.front_position() >= reach

    def diagnostics(self) -> dict[str, float]:
        act = self._active_host()
        m = self.particle_mass.numpy()[act]
        v = self.particle_v.numpy()[act].astype(np.float64)
        t = self.particle_temperature.numpy()[act].astype(np.float64)
        state, err = self.solver_state.numpy(), self.solver_error.numpy()
        overflows = self.neighbour_overflows.numpy()
        steps = int(state[pcisph.TALLY_STEPS])
        out = {
            "particle_count": float(act.sum()),
            "mean_liquid_temperature": float(np.sum(m * t) / np.sum(m)) if act.any() else float("nan"),
            "max_density_error": float(err[pcisph.LAST_MAX]),
            "mean_density_error": float(err[pcisph.LAST_MEAN]),
            "pressure_iterations": float(state[pcisph.ITERATIONS]),
            "divergence_iterations": self.pressure_solver.divergence_iterations(),
            "pressure_iterations_mean": float(state[pcisph.TALLY_SUM]) / steps if steps else float(state[0]),
            "pressure_iterations_max": float(state[pcisph.TALLY_MAX]) if steps else float(state[0]),
            "boundary_corrections": float(self.corrections.numpy()[0]),
            "neighbour_overflows": float(overflows[OVERFLOWS]),
            "neighbour_searches": float(overflows[SEARCHES]),
            "liquid_kinetic_energy": float(0.5 * np.sum(m * np.sum(v * v, axis=1))),
            "liquid_surface_area": float(np.sum(self.particle_area.numpy()[act], dtype=np.float64)),
        }
        if self.cfg.front_axis is not None:
            out["front_position"] = self.front_position()
        return out

    def reset_tallies(self) -> None:
        """Start the per-record counts (PCISPH iterations, safeguard corrections) afresh after a record."""
        state = self.solver_state.numpy()
        state[pcisph.TALLY_SUM : pcisph.DT_TALLY_MAX] = 0
        self.solver_state.assign(state)
        self.corrections.zero_()
        self.neighbour_overflows.zero_()

    def heat_content(self) -> float:
        """sum m_i C_i T_i over liquid and non-fixed rigid particles [J], float64 (conservation checks)."""
        m = self.particle_mass.numpy()
        q = float(
            np.sum(m * self.liquid_heat_capacity * self.particle_temperature.numpy().astype(np.float64))
        )
        if self.rigid_count > 0:
            free = ~self.rigid_fixed_host
            c = (
                self.rigid_density.numpy().astype(np.float64)
                * self.rigid_volume.numpy()
                * self.rigid_heat_capacity.numpy()
            )
            q += float(np.sum((c * self.rigid_temperature.numpy())[free]))
        return q

    def checkpoint_arrays(self) -> dict[str, wp.array]:
        out = {
            "particle_x": self.particle_x,
            "particle_v": self.particle_v,
            "particle_mass": self.particle_mass,
            "particle_temperature": self.particle_temperature,
            "particle_active": self.particle_active,
            "particle_accel": self.particle_accel,
            "particle_pressure_accel": self.particle_pressure_accel,
            "particle_pressure": self.particle_pressure,
            "solver_state": self.solver_state,
            "pressure_dt": self.pressure_dt,
            "boundary_corrections": self.corrections,
            "neighbour_counts": self.neighbour_overflows,
        }
        if self.rigid_count > 0 and not self.rigid_fixed_host.all():
            out["rigid_temperature"] = self.rigid_temperature
        out.update(self.pressure_solver.checkpoint_arrays())
        return out
