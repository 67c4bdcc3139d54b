"""Divergence-free SPH (Bender & Koschier 2015; 2017 TVCG, their Algorithms 2 and 3; Koschier et al. 2019
SPH tutorial), Algorithm 1 line 6 as an alternative to PCISPH (``liquid.pressure_solver = "dfsph"``).

hpcevap's step moves first (with the last step's accelerations), then computes densities, heat, forces and
pressure, which is DFSPH's loop (their Algorithm 1) entered after its position update:

1. divergence-free pass (``before_forces``, after the densities, before the non-pressure forces, as in
   DFSPH): pressures p^v so that D rho_i / Dt = 0 for the velocity v the last move produced, with
   D rho_i / Dt = sum_j m_j (v_i - v_j) . grad W_ij + sum_b psi_b v_i . grad W_ib (static boundary);
   the corrected velocity replaces v (the forces see it: the boundary friction, computed from the
   uncorrected approach velocity, cancelled it a second time and a particle hitting a plate bounced back);
2. v* = v + dt a_nonpressure;
3. constant-density pass (``solve``): pressures p so that the predicted density
   rho*_i = rho_i + dt D rho_i / Dt (v*) is rho0, handed to the next move as the pressure acceleration
   a_p = (v** - v) / dt - a_nonpressure (the move then gives v** and x + dt v** exactly, DFSPH's update).

Pressure acceleration, liquid masses m_j = w_j m_base (paper §4.1) and Akinci 2012 boundary psi_b:
    a_i = -sum_j m_j (p_i + p_j) / rho0^2 grad W_ij - sum_b psi_b p_i / rho0^2 grad W_ib.
The boundary term has coefficient 1 (Akinci's own p_i / rho0^2 term, as in SPlisHSPlasH and PCISPH here),
not the mirrored p_b = p_i (coefficient 2): with 1 the pressure force is the transpose of the operator the
solver constrains (the same D rho / Dt, whose boundary term has psi_b once), so pressure does no net work
on a divergence-free motion. With 2 it does, at every wall, and the resting tank at water's viscosity gained
kinetic energy steadily (docs/physics.md); the price is a higher pressure in the first layer at a wall.
Stiffness factor: raising p_i alone by dp_i changes D rho_i / Dt by -dt dp_i D_i / rho0^2, with
    D_i = |G_i + B_i|^2 + m_i sum_j m_j |grad W_ij|^2, G_i = sum_j m_j grad W_ij, B_i = sum_b psi_b grad W_ib
(their alpha_i, boundary included). Each iteration is a Jacobi sweep on the compression only, as in their
algorithms: dp_i = rho0^2 max(r_i, 0) / D_i with r_i = (rho*_i - rho0) / dt^2 (density pass) or
D rho_i / Dt / dt (divergence pass), p_i += dp_i, v*_i += dt a_i(dp). Pressure only grows within a step,
so the sweep cannot oscillate (the signed sweep diverges at relaxation 1: the largest eigenvalue of
diag^-1 A on the h = 2 s lattice is 2.8), and the free surface never pulls.

Warm starts (SPlisHSPlasH's): each pass starts from half its pressure of the last step, the divergence pass
from p^v dt / dt (p^v removes a velocity divergence within one step, so p^v dt carries over when dt
changes). A full warm start with the compression-only sweep can only raise the pressure from step to step
(the tank blew up within 0.1 s). Particles whose neighbourhood holds less than
``FULL_NEIGHBOURHOOD`` of a lattice neighbourhood (boundary particles counted by volume) are at the free
surface and take no divergence pressure (SPlisHSPlasH: fewer than 20 neighbours): their velocity divergence
is the surface moving.

Every neighbour sum reads the step's neighbour lists (``neighbor_list.py``): m_j grad W_ij per pair and the
sums G_i and B_i, stored at x by the density pass. DFSPH does not move the particles within a pass (only
v* changes), so those gradients are exact for both passes and no pass searches the grid or re-evaluates a
kernel gradient (glass at 4 mm on one CPU thread: 58 -> 9 ms of liquid per step against the grid queries).

Convergence (means over the active particles, after the minimum iterations, on the device): density pass
mean max(rho* - rho0, 0) / rho0 < ``pressure_tolerance`` (PCISPH's measure, at least
``pressure_min_iterations``); divergence pass mean max(D rho / Dt, 0) dt / rho0 < ``divergence_tolerance``
(their 0.1 %, at least one iteration); both at most ``pressure_max_iterations``. Both loops are
``wp.capture_while`` on a device flag, as in pcisph.solve. The density pass counts into solver_state like
PCISPH (pressure_iterations*, the dt bound of ``_pressure_dt_bound``), the divergence pass into
``div_state`` (same layout).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from hpcevap.launch import padded
from hpcevap.liquid import pcisph, reductions
from hpcevap.liquid.kernels import SphParams
from hpcevap.liquid.neighbor_list import NeighbourLists

if TYPE_CHECKING:
    from hpcevap.liquid.system import LiquidSystem

FULL_NEIGHBOURHOOD = 20.0 / 26.0
"""Below this fraction of a lattice neighbourhood a particle is at the free surface and takes no divergence
pressure (SPlisHSPlasH: 20 neighbours in 3D, of 26 on a lattice at h = 2 s)."""

WARM_START = 0.5
"""Each pass starts from this fraction of its last pressure (SPlisHSPlasH)."""

DIVERGENCE, DENSITY = 0, 1


def lattice_neighbours(spacing: float, h: float) -> int:
    """Neighbours of a particle within the support on the initial cubic lattice (26 at h = 2 s)."""
    n = int(np.ceil(h / spacing)) + 1
    r = np.arange(-n, n + 1) * spacing
    x = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    d = np.linalg.norm(x, axis=1)
    return int(np.count_nonzero((d > 0) & (d < h)))


@wp.func
def density_rate(nl: NeighbourLists, particle_v: wp.array(dtype=wp.vec3), i: int) -> float:
    """D rho_i / Dt = sum_j m_j (v_i - v_j) . grad W_ij + v_i . sum_b psi_b grad W_ib (the boundary is
    static), from the gradients of the step's neighbour lists (the positions do not move in a pass)."""
    vi = particle_v[i]
    rate = wp.dot(vi, nl.boundary_grad_sum[i])
    for k in range(nl.liquid_count[i]):
        s = k * nl.capacity + i
        rate += wp.dot(vi - particle_v[nl.liquid_index[s]], nl.liquid_grad[s])
    return rate


@wp.kernel
def dfsph_factor_kernel(
    nl: NeighbourLists,
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    rigid_psi: wp.array(dtype=float),
    params: SphParams,
    full_count: float,
    cell_volume: float,
    factor: wp.array(dtype=float),
    full: wp.array(dtype=wp.int32),
    v_pred: wp.array(dtype=wp.vec3),
):
    """factor_i = rho0^2 / D_i (module docstring), the free-surface flag, and v* = v. The lists hold
    g_j = m_j grad W_ij, so m_j |grad W_ij|^2 = |g_j|^2 / m_j."""
    i = wp.tid()
    v_pred[i] = particle_v[i]
    factor[i] = 0.0
    full[i] = 0
    if particle_active[i] == 0:
        return
    grad_sq = wp.float32(0.0)
    count = wp.float32(0.0)
    for k in range(nl.liquid_count[i]):
        s = k * nl.capacity + i
        j = nl.liquid_index[s]
        if j != i:
            mj = float(particle_mass[j])
            g = nl.liquid_grad[s]
            grad_sq += wp.dot(g, g) / mj
            count += mj / params.base_mass
    for k in range(nl.boundary_count[i]):
        count += rigid_psi[nl.boundary_index[k * nl.capacity + i]] / (params.rest_density * cell_volume)
    grad_sum = nl.grad_sum[i] + nl.boundary_grad_sum[i]
    d = wp.dot(grad_sum, grad_sum) + float(particle_mass[i]) * grad_sq
    if d > 0.0:
        factor[i] = params.rest_density * params.rest_density / d
    if count >= full_count:
        full[i] = 1


@wp.kernel
def dfsph_divergence_free_kernel(
    particle_active: wp.array(dtype=wp.int32),
    v_pred: wp.array(dtype=wp.vec3),
    pressure_div: wp.array(dtype=float),
    dt: float,
    particle_v: wp.array(dtype=wp.vec3),
    impulse_div: wp.array(dtype=float),
):
    """v = the divergence-free velocity; keep p^v dt (the next step's warm start)."""
    i = wp.tid()
    if particle_active[i] == 0:
        impulse_div[i] = 0.0
        return
    particle_v[i] = v_pred[i]
    impulse_div[i] = pressure_div[i] * dt


@wp.kernel
def dfsph_advect_kernel(
    particle_active: wp.array(dtype=wp.int32),
    particle_v: wp.array(dtype=wp.vec3),
    particle_accel: wp.array(dtype=wp.vec3),
    dt: float,
    v_pred: wp.array(dtype=wp.vec3),
):
    """v* = v + dt a_nonpressure (the constant-density pass starts here)."""
    i = wp.tid()
    v_pred[i] = particle_v[i]
    if particle_active[i] != 0:
        v_pred[i] = particle_v[i] + dt * particle_accel[i]


@wp.kernel
def dfsph_warm_kernel(
    particle_active: wp.array(dtype=wp.int32),
    full: wp.array(dtype=wp.int32),
    stored: wp.array(dtype=float),
    scale: float,
    mode: int,
    pressure: wp.array(dtype=float),
    dp: wp.array(dtype=float),
):
    """Start a pass from ``scale`` times last step's value; the velocity kernel then applies it whole."""
    i = wp.tid()
    p = wp.float32(0.0)
    if particle_active[i] != 0 and (mode == DENSITY or full[i] != 0):
        p = wp.max(scale * stored[i], 0.0)
    pressure[i] = p
    dp[i] = p


@wp.kernel
def dfsph_error_kernel(
    nl: NeighbourLists,
    v_pred: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    particle_density: wp.array(dtype=float),
    params: SphParams,
    factor: wp.array(dtype=float),
    full: wp.array(dtype=wp.int32),
    mode: int,
    dt: float,
    state: wp.array(dtype=wp.int32),
    pressure: wp.array(dtype=float),
    dp: wp.array(dtype=float),
    error: wp.array(dtype=float),
):
    """One Jacobi sweep on the compression at the current v*: dp_i, p_i += dp_i, and the error measure of
    particle i (-1: inactive) summed into error[SUM, COUNT, MAX] by block (``reductions.add_block_measure``;
    launched over the particles padded to whole blocks)."""
    i = wp.tid()
    if state[pcisph.CONVERGED] != 0:
        return  # the same for every thread of the launch
    measure = wp.float32(-1.0)
    if i < particle_active.shape[0]:
        dp[i] = 0.0
        if particle_active[i] != 0:
            rate = density_rate(nl, v_pred, i)
            residual = wp.float32(0.0)
            measure = wp.float32(0.0)
            if mode == DENSITY:
                compression = wp.max(particle_density[i] + dt * rate - params.rest_density, 0.0)
                residual = compression / (dt * dt)
                measure = compression / params.rest_density
            elif full[i] != 0:
                residual = wp.max(rate, 0.0) / dt
                measure = residual * dt * dt / params.rest_density
            step = factor[i] * residual
            pressure[i] = pressure[i] + step
            dp[i] = step
    reductions.add_block_measure(measure, i, error, pcisph.SUM, pcisph.COUNT, pcisph.MAX)


@wp.kernel
def dfsph_velocity_kernel(
    nl: NeighbourLists,
    particle_active: wp.array(dtype=wp.int32),
    params: SphParams,
    dp: wp.array(dtype=float),
    dt: float,
    state: wp.array(dtype=wp.int32),
    v_pred: wp.array(dtype=wp.vec3),
):
    """v*_i += dt a_i(dp), the pressure acceleration of the increments (module docstring):
    a_i = -dp_i / rho0^2 (G_i + B_i) - sum_j dp_j / rho0^2 m_j grad W_ij."""
    i = wp.tid()
    if state[pcisph.CONVERGED] != 0 or particle_active[i] == 0:
        return
    inv_rho2 = 1.0 / (params.rest_density * params.rest_density)
    a = -(dp[i] * inv_rho2) * (nl.grad_sum[i] + nl.boundary_grad_sum[i])
    for k in range(nl.liquid_count[i]):
        s = k * nl.capacity + i
        a -= (dp[nl.liquid_index[s]] * inv_rho2) * nl.liquid_grad[s]
    v_pred[i] = v_pred[i] + dt * a


@wp.kernel
def dfsph_finish_kernel(
    particle_active: wp.array(dtype=wp.int32),
    particle_v: wp.array(dtype=wp.vec3),
    particle_accel: wp.array(dtype=wp.vec3),
    v_pred: wp.array(dtype=wp.vec3),
    dt: float,
    particle_pressure_accel: wp.array(dtype=wp.vec3),
):
    """a_p = (v** - v) / dt - a_nonpressure, so that the next move gives v**."""
    i = wp.tid()
    if particle_active[i] == 0:
        particle_pressure_accel[i] = wp.vec3(0.0)
        return
    particle_pressure_accel[i] = (v_pred[i] - particle_v[i]) / dt - particle_accel[i]


class Dfsph:
    """DFSPH for one LiquidSystem: its scratch arrays and the divergence pass's state and warm start (the
    density pass keeps the system's ``particle_pressure``, ``solver_state`` and ``solver_error``)."""

    def __init__(self, liq: LiquidSystem) -> None:
        cap, dev = liq.capacity, liq.device
        self.liq = liq
        self.factor = wp.zeros(cap, dtype=float, device=dev)
        """rho0^2 / D_i"""
        self.full = wp.zeros(cap, dtype=wp.int32, device=dev)
        """1 where the neighbourhood is full (the divergence pass acts), 0 at the free surface"""
        self.v_pred = wp.zeros(cap, dtype=wp.vec3, device=dev)
        """v* [m s-1]"""
        self.pressure_div = wp.zeros(cap, dtype=float, device=dev)
        """divergence-pass pressure p^v of this step [Pa]"""
        self.dp = wp.zeros(cap, dtype=float, device=dev)
        """this sweep's pressure increments [Pa]"""
        self.impulse_div = wp.zeros(cap, dtype=float, device=dev)
        """p^v dt of the last step [Pa s], state (the divergence pass's warm start)"""
        self.div_state = wp.zeros(pcisph.SOLVER_STATE_SIZE, dtype=wp.int32, device=dev)
        """the divergence pass's iterations, solver_state's layout"""
        self.div_error = wp.zeros(pcisph.SOLVER_ERROR_SIZE, dtype=float, device=dev)
        self.full_count = FULL_NEIGHBOURHOOD * lattice_neighbours(liq.spacing, liq.support_radius)
        self.cell_volume = liq.spacing**3

    def checkpoint_arrays(self) -> dict[str, wp.array]:
        return {"dfsph_impulse_div": self.impulse_div, "dfsph_div_state": self.div_state}

    def divergence_iterations(self) -> float:
        """Iterations of the last step's divergence-free pass (host read)."""
        return float(self.div_state.numpy()[pcisph.ITERATIONS])

    def before_forces(self, dt: float) -> None:
        """Stiffness factors at this step's positions, then the divergence-free pass on particle_v."""
        liq = self.liq
        L, n, cfg = liq.launcher, liq.capacity, liq.cfg
        L.launch(
            "liquid.pressure",
            dfsph_factor_kernel,
            n,
            [
                liq.neighbours,
                liq.particle_v,
                liq.particle_mass,
                liq.particle_active,
                liq.boundary_psi,
                liq.params,
                self.full_count,
                self.cell_volume,
                self.factor,
                self.full,
                self.v_pred,
            ],
        )
        self._pass(DIVERGENCE, dt, WARM_START / dt, cfg.divergence_tolerance, 1)
        L.launch(
            "liquid.pressure",
            dfsph_divergence_free_kernel,
            n,
            [liq.particle_active, self.v_pred, self.pressure_div, dt, liq.particle_v, self.impulse_div],
        )

    def solve(self, dt: float) -> None:
        """The constant-density pass from v* = v + dt a_nonpressure; a_p for the next move."""
        liq = self.liq
        L, n, cfg = liq.launcher, liq.capacity, liq.cfg
        L.launch(
            "liquid.pressure",
            dfsph_advect_kernel,
            n,
            [liq.particle_active, liq.particle_v, liq.particle_accel, dt, self.v_pred],
        )
        self._pass(DENSITY, dt, WARM_START, cfg.pressure_tolerance, cfg.pressure_min_iterations)
        L.launch(
            "liquid.pressure",
            dfsph_finish_kernel,
            n,
            [
                liq.particle_active,
                liq.particle_v,
                liq.particle_accel,
                self.v_pred,
                dt,
                liq.particle_pressure_accel,
            ],
        )

    def _pass(self, mode: int, dt: float, scale: float, tolerance: float, min_iterations: int) -> None:
        liq = self.liq
        L, n, cfg = liq.launcher, liq.capacity, liq.cfg
        if mode == DENSITY:  # warm start from the system's pressure, in place
            state, error, pressure, stored = (
                liq.solver_state,
                liq.solver_error,
                *2 * [liq.particle_pressure],
            )
        else:
            state, error, pressure, stored = (
                self.div_state,
                self.div_error,
                self.pressure_div,
                self.impulse_div,
            )
        L.launch(
            "liquid.pressure",
            pcisph.pcisph_init_kernel,
            n,
            [liq.particle_active, pressure, state, error, liq.solver_not_done],
        )
        L.launch(
            "liquid.pressure",
            dfsph_warm_kernel,
            n,
            [liq.particle_active, self.full, stored, scale, mode, pressure, self.dp],
        )
        velocity_args = [liq.neighbours, liq.particle_active, liq.params, self.dp, dt, state, self.v_pred]
        L.launch("liquid.pressure", dfsph_velocity_kernel, n, velocity_args)  # the warm start
        error_args = [
            liq.neighbours,
            self.v_pred,
            liq.particle_active,
            liq.particle_density,
            liq.params,
            self.factor,
            self.full,
            mode,
            dt,
            state,
            pressure,
            self.dp,
            error,
        ]
        check_args = [
            tolerance,
            min_iterations,
            cfg.pressure_max_iterations,
            state,
            error,
            liq.solver_not_done,
        ]

        def iteration() -> None:
            L.launch("liquid.pressure", dfsph_error_kernel, padded(n), error_args)
            L.launch("liquid.pressure", dfsph_velocity_kernel, n, velocity_args)
            L.launch("liquid.pressure", pcisph.pcisph_check_kernel, 1, check_args)

        wp.capture_while(liq.solver_not_done, iteration)
