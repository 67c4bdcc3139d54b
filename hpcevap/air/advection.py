"""Scalar advection at any dt: SSP-RK2 flux-form sub-steps whose count is planned on the device.

Why sub-steps. The MUSCL flux form (``transport.py``) is explicit: a step with more than a cell's worth of
air through the faces is unstable. Positivity alone (the donor limiter) does not stop it: heat content
T V stays positive but is piled into a cell from several neighbours, so temperatures leave the initial
range (a 12^3 humid_box at dt = 0.5 s reached 170-1040 K in 5 steps), buoyancy (Eq. 5) turns the error into
speed, and the run blows up. Velocity self-advection (semi-Lagrangian) and diffusion (backward Euler) are
unconditionally stable; the scalars are the only explicit part, so they alone are sub-stepped.

The bound. For each cell, nu = (dt / h) sum_{6 faces} |u_f|. With the MC-limited face values (each lies
between the two cells of its face) one forward-Euler stage can be written, for a divergence-free field,
as q_i' = q_i + sum_k w_k (q_k - q_i) with w_k >= 0 and sum_k w_k <= nu (Harten 1983's incremental form;
LeVeque 2002, §6.12, §20.6). So nu <= 1 makes each stage a convex combination of the cell and its
neighbours: a discrete maximum principle, hence also positivity, and the donor limiter does not act (a
cell's outflow is at most twice its content times the out-faces' nu, about nu / 2). SSP-RK2 averages two
such stages, so the bound carries over (Shu & Osher 1988). A residual divergence d (PCG tolerance, float32
faces) adds the term -dt d q_i: concentrations stay within [min, max] up to a factor 1 +- dt |d| per step.

The plan, on the device (nothing read on the host): one kernel takes the block maxima of nu (one atomic
per block), a one-thread kernel sets n = max(ceil(nu_max / cfl), n_min) and sub_dt = dt / n, and
the sub-steps run in a ``wp.capture_while`` loop (a conditional graph node on CUDA) or, with
``advection_loop = "fixed"``, as n_max sub-steps whose kernels return at once after the n-th. Past n_max
sub-steps the scalars are moved by n_max sub-steps of the stable size only (a fraction of dt, reported as
``advection_time_fraction``): less accurate, never unbounded.
"""

from __future__ import annotations

from typing import Any

import warp as wp

from hpcevap.air.grid import padded_cell
from hpcevap.air.transport import (
    Transported,
    add_limited_fluxes,
    advective_fluxes,
    apply_limited_fluxes,
    boundary_net_inflow,
    diffusive_fluxes,
    donor_scales,
    fold_step_inflow,
)
from hpcevap.launch import BLOCK, padded


@wp.kernel
def courant_max(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    dt_over_h: float,
    nx: int,
    ny: int,
    nz: int,
    courant: wp.array(dtype=float),
    slot: int,
):
    """courant[slot] = max over cells of (dt / h) sum of |u| over the cell's six faces (block max, one atomic
    from lane 0 of each block; on the CPU a block is one thread, so every thread is its own lane 0)."""
    t = wp.tid()
    nu = 0.0
    c = padded_cell(t, nx, ny, nz)
    if c[0] >= 0:
        i = c[0]
        j = c[1]
        k = c[2]
        s = wp.abs(u[i, j, k]) + wp.abs(u[i + 1, j, k]) + wp.abs(v[i, j, k]) + wp.abs(v[i, j + 1, k])
        nu = dt_over_h * (s + wp.abs(w[i, j, k]) + wp.abs(w[i, j, k + 1]))
    m = wp.tile_max(wp.tile(nu))
    if t % wp.block_dim() == 0:
        wp.atomic_max(courant, slot, m[0])


@wp.kernel
def plan_substeps(
    dt: wp.float64,
    cfl: float,
    n_min: int,
    n_max: int,
    courant: wp.array(dtype=float),
    substep: wp.array(dtype=wp.int32),
    sub_dt: wp.array(dtype=wp.float64),
    not_done: wp.array(dtype=wp.int32),
):
    """n = max(ceil(nu_max / cfl), n_min) sub-steps of dt / n. Past n_max, n_max sub-steps of the bounded
    size dt cfl / nu_max: the scalars then lag the flow (courant[2] < 1 is the fraction of dt they moved),
    but they stay bounded, positive and conserved. courant[1] keeps nu_max of this step for the
    diagnostics; courant[0] and courant[3] (nu of the faces the forces saw, system.py) are cleared for the
    next step; a non-finite nu moves nothing."""
    nu = courant[0]
    n = n_min
    h = dt / wp.float64(n_min)
    if not wp.isfinite(nu):
        n = 0
        h = wp.float64(0.0)
    elif nu > cfl * float(n_min):
        if nu <= cfl * float(n_max):
            n = wp.max(n_min, int(wp.ceil(nu / cfl)))
            h = dt / wp.float64(n)
        else:
            n = n_max
            h = dt * wp.float64(cfl) / wp.float64(nu)
    courant[1] = nu
    courant[2] = float(wp.float64(n) * h / dt)
    courant[0] = 0.0
    courant[3] = 0.0
    substep[0] = 0
    substep[1] = n
    sub_dt[0] = h
    not_done[0] = wp.where(n > 0, 1, 0)


@wp.kernel
def advance_substep(substep: wp.array(dtype=wp.int32), not_done: wp.array(dtype=wp.int32)):
    substep[0] = substep[0] + 1
    not_done[0] = wp.where(substep[0] < substep[1], 1, 0)


EXPLICIT_DIFFUSION_LIMIT = 1.0 / 12.0
"""Largest dt D / h^2 diffused by forward Euler under ``air.diffusion_scheme = "auto"`` (``solves``)."""


class ScalarAdvection:
    """Launches of the sub-stepped vapour and heat advection of an ``AirSystem`` (arrays are the system's)."""

    PHASE = "air.advect_scalars"

    def __init__(self, air: Any) -> None:
        self.air = air
        cfg = air.cfg
        dev = air.device
        self.cfl = float(cfg.advection_cfl)
        self.n_min = int(cfg.advection_substeps)
        self.n_max = max(int(cfg.advection_max_substeps), self.n_min)
        self.use_while = cfg.advection_loop in ("auto", "capture_while")
        self.courant = wp.array([0.0, 0.0, 1.0, 0.0], dtype=wp.float32, device=dev)
        """[running max of nu, nu of the last step, fraction of its dt advected, nu of the faces before the
        forces (for the confinement scale, forces.py)]"""
        self.substep = wp.array([0, 1], dtype=wp.int32, device=dev)
        self.sub_dt = wp.zeros(1, dtype=wp.float64, device=dev)
        self.not_done = wp.zeros(1, dtype=wp.int32, device=dev)
        self.step_inflow = wp.zeros(1, dtype=wp.float64, device=dev)
        """This step's net inflow of vapour and fog, folded into ``air.boundary_inflow`` at its end."""
        nx, ny, nz = air.shape
        self.cell_threads = padded(nx * ny * nz)
        faces = 2 * (ny * nz + nx * nz + nx * ny)
        self.boundary_threads = padded(faces)
        self.scalars: list[Transported] = []
        """The scalars moved together, each with its scratch (``transport.Transported``): vapour and heat
        content, then what ``carry`` adds."""
        self.scalar_array: wp.array | None = None
        self.always = wp.array([0, 1], dtype=wp.int32, device=dev)
        """A sub-step state that never idles, for the donor scales of the diffusion."""
        self.add(air.cell_vapor, air.nozzle_vapor_density, air.ambient_vapor_density, 0.5, first=True)
        self.add(air.heat, air.nozzle_temperature, air.ambient_temperature, 0.0)
        kappa = (cfg.vapor_diffusivity_m2_s, cfg.thermal_diffusivity_m2_s)
        diffused = []
        for t, k in zip(self.scalars, kappa, strict=True):
            t.diffusivity = wp.float64(k)
            if k > 0.0:
                diffused.append(t)
        self.diffused = diffused
        """The scalars the diffusion moves (vapour and heat content, where their diffusivity is not 0)."""
        self.diffused_array = wp.array(diffused, dtype=Transported, device=dev) if diffused else None

    def add(self, q: wp.array, nozzle: wp.array, ambient: float, weight: float, first: bool = False) -> None:
        """Move q with the others; the first scalar uses the air's own scratch (``flux``, ``donor``,
        ``q_start``), the others their own."""
        air = self.air
        t = Transported()
        t.q = q
        if first:
            t.stage, (t.flux_u, t.flux_v, t.flux_w), t.donor = air.q_start, air.flux, air.donor
        else:
            t.stage, t.donor = wp.zeros_like(q), wp.zeros_like(q)
            t.flux_u, t.flux_v, t.flux_w = (wp.zeros_like(f) for f in air.flux)
        t.nozzle = nozzle
        t.ambient = wp.float64(ambient)
        t.weight = wp.float64(weight)
        t.diffusivity = wp.float64(0.0)
        self.scalars.append(t)
        self.scalar_array = wp.array(self.scalars, dtype=Transported, device=air.device)

    def carry(self, q: wp.array, nozzle: wp.array, ambient: float) -> None:
        """Move the cell water mass q with the air as the vapour is (same sub-steps, limiter, and booking of
        what crosses open and nozzle faces in ``boundary_inflow``): the fog of ``saturation_adjustment``."""
        self.add(q, nozzle, ambient, 0.5)

    def solves(self, dt: float, diffusivity: float) -> bool:
        """Whether a scalar of this diffusivity diffuses by backward Euler (a PCG solve) at dt, else by
        forward Euler (``air.diffusion_scheme``). Forward Euler at c = dt D / h^2 updates a cell to
        (1 - n c) q_i + c sum q_nb over its n <= 6 air neighbours: for c <= 1/12 every coefficient is at
        least 1/2, so the update is a convex combination (a maximum principle; the donor limiter never
        acts, a cell's outflow being at most half its content), and every mode of the 7-point Laplacian,
        whose amplification is 1 - c lambda with lambda <= 12, decays without changing sign. Both schemes
        are first order in dt with errors of opposite sign; at these c the time error is below the O(h^2)
        one (the Gaussian of docs/performance.md, "Run time against error"). A host decision from dt, so
        a captured step keeps one scheme per dt."""
        if self.air.cfg.diffusion_scheme == "implicit":
            return True
        return dt * diffusivity / self.air.cell_size**2 > EXPLICIT_DIFFUSION_LIMIT

    def diffuse(self, dt: float) -> None:
        """Line 10: each diffused scalar's q* (into its ``stage``): (I - dt kappa Lap) q* = q by PCG, or
        q* = q where forward Euler is stable and monotone (``solves``); then the fluxes kappa dt grad q*
        of all of them applied face by face, donor-limited (one launch each)."""
        if self.diffused_array is None:
            return
        air = self.air
        h2 = air.cell_size**2
        solving = [self.solves(dt, float(t.diffusivity)) for t in self.diffused]
        source = int(any(solving))  # the fluxes read q* from stage (1) or, none solving, the cells (0)
        for t, solve in zip(self.diffused, solving, strict=True):
            if source:
                wp.copy(t.stage, t.q)  # the solve's warm start, or a forward-Euler scalar's q* = q
            if solve:
                air.diffusion_solver.solve(
                    t.stage,
                    t.q,
                    air.cell_flag,
                    air.open_count,
                    c0=1.0,
                    c1=dt * float(t.diffusivity) / h2,
                    dirichlet=False,
                    tol=air.cfg.diffusion_tolerance,
                    max_iterations=air.cfg.diffusion_max_iterations,
                )
        L = air.launcher
        nx, ny, nz = air.shape
        S = len(self.diffused)
        sc = self.diffused_array
        ph = "air.diffuse"
        inputs = [air.cell_flag, sc, source, wp.float64(dt), h2]
        L.launch(ph, diffusive_fluxes, (S, nx + 1, ny + 1, nz + 1), inputs)
        L.launch(ph, donor_scales, (S, nx, ny, nz), [sc, 0, self.always])
        L.launch(ph, add_limited_fluxes, (S, nx, ny, nz), [sc])

    def _stage(self, stage: int) -> None:
        """One limited forward-Euler stage of SSP-RK2 for every scalar: fluxes, donor scales, booked inflow
        and the update (stage 0 into ``stage``, stage 1 averaged into q)."""
        air = self.air
        L = air.launcher
        nx, ny, nz = air.shape
        S = len(self.scalars)
        sc = self.scalar_array
        grid = [*air.faces, *air.face_type, air.cell_flag]
        inputs = [*grid, sc, stage, 1.0 / air.cell_volume, air.cell_size**2, self.sub_dt, self.substep]
        L.launch(self.PHASE, advective_fluxes, (S, nx + 1, ny + 1, nz + 1), inputs)
        L.launch(self.PHASE, donor_scales, (S, nx, ny, nz), [sc, stage, self.substep])
        L.launch(
            self.PHASE,
            boundary_net_inflow,
            (S, self.boundary_threads),
            [nx, ny, nz, sc, self.substep, self.step_inflow],
            block_dim=BLOCK,
        )
        L.launch(self.PHASE, apply_limited_fluxes, (S, nx, ny, nz), [sc, stage, self.substep])

    def measure_courant(self, phase: str, dt: float, slot: int) -> None:
        """courant[slot] = max of nu over the cells for the current faces (slots 0 and 3 are cleared by the
        plan of each step)."""
        air = self.air
        nx, ny, nz = air.shape
        air.launcher.launch(
            phase,
            courant_max,
            self.cell_threads,
            [*air.faces, dt / air.cell_size, nx, ny, nz, self.courant, slot],
            block_dim=BLOCK,
        )

    def advance(self, dt: float) -> None:
        """Move vapour (booked at open and nozzle faces) and heat content with the faces over dt."""
        air = self.air
        L = air.launcher
        self.measure_courant(self.PHASE, dt, 0)
        L.launch(
            self.PHASE,
            plan_substeps,
            1,
            [
                wp.float64(dt),
                self.cfl,
                self.n_min,
                self.n_max,
                self.courant,
                self.substep,
                self.sub_dt,
                self.not_done,
            ],
        )

        def substep() -> None:
            # SSP-RK2: two limited forward-Euler stages averaged with the start (second order in time: a
            # single Euler step spirals a rotating blob outward by ~(omega dt)^2 / 2 per step); the boundary
            # accumulator gets half of each stage's boundary flux, exactly what the average takes in.
            self._stage(0)
            self._stage(1)
            L.launch(self.PHASE, advance_substep, 1, [self.substep, self.not_done])

        if self.use_while:
            wp.capture_while(self.not_done, substep)
        else:
            for _ in range(self.n_max):
                substep()
        L.launch(self.PHASE, fold_step_inflow, 1, [self.step_inflow, air.boundary_inflow])

    def last(self) -> tuple[int, float, float]:
        """(sub-steps, max Courant sum nu of the whole dt, fraction of dt moved) of the last step: a host
        read, for diagnostics only."""
        c = self.courant.numpy()
        return int(self.substep.numpy()[1]), float(c[1]), float(c[2])

    def diffusion_iterations(self, dt: float) -> int:
        """PCG iterations of the last diffusion solve of a step at dt, 0 when no scalar solved at that dt (the
        solver's count is then an older step's): a host read, for diagnostics only."""
        if not any(self.solves(dt, float(t.diffusivity)) for t in self.diffused):
            return 0
        return self.air.diffusion_solver.last()[0]
