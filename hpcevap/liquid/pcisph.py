"""PCISPH pressure solver (Solenthaler & Pajarola 2009), Algorithm 1 line 6.

Each iteration: predict positions with the current pressure acceleration, predict densities (liquid masses
m_j = w_j * base_mass, paper §4.1, plus Akinci 2012 boundary psi), raise pressures by delta * (rho* - rho0)
(clamped at 0: a free surface must not pull), recompute the pressure acceleration. The iteration count is
a ``wp.capture_while`` loop on a device flag (a conditional node inside the step's CUDA graph, a
host-tested loop on the CPU), so a step stays one graph and runs only the iterations it needs: the flag
drops once the mean *compression* max(rho* - rho0, 0) / rho0 is below the tolerance and at least
``min_iterations`` ran, or at ``max_iterations``. Averaging the signed error instead lets
under-dense surface particles cancel the compression inside, and the tolerance never binds (ARCHITECTURE.md).

Reductions are one atomic per particle into a single address: fine on the CPU and at the paper's particle
counts; a block reduction would be the next step on large GPU runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from hpcevap.liquid.boundary_akinci2012 import boundary_density, boundary_pressure_accel
from hpcevap.liquid.kernels import SphParams, cubic_dw_np, cubic_grad, cubic_w

if TYPE_CHECKING:
    from hpcevap.liquid.system import LiquidSystem

# solver_state layout (int32): [0] iterations run this step, [1] converged flag, and since the last record
# [2] the sum and [3] the max of the iterations per step, [4] the steps, and [5] the max since the last
# adaptive-dt evaluation
ITERATIONS, CONVERGED, TALLY_SUM, TALLY_MAX, TALLY_STEPS, DT_TALLY_MAX = 0, 1, 2, 3, 4, 5
SOLVER_STATE_SIZE = 6
# solver_error layout (float32): [0] sum of compression, [1] active count, [2] max compression,
# [3] mean compression of the last iteration, [4] max compression of the last iteration
SUM, COUNT, MAX, LAST_MEAN, LAST_MAX = 0, 1, 2, 3, 4


def pcisph_delta(spacing: float, h: float, rest_density: float, base_mass: float) -> float:
    """delta * dt^2 for a particle with a full neighbourhood on the initial lattice (S&P 2009, Eq. 8):
    delta = rho0^2 / (2 m^2 (|sum grad W|^2 + sum |grad W|^2)); divide by dt^2 in the kernel."""
    n = int(np.ceil(h / spacing)) + 1
    r = np.arange(-n, n + 1) * spacing
    x = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    d = np.linalg.norm(x, axis=1)
    keep = (d > 0) & (d < h)
    grad = x[keep] * (cubic_dw_np(d[keep], h) / d[keep])[:, None]
    s = float(np.dot(grad.sum(0), grad.sum(0)) + np.sum(grad * grad))
    return rest_density**2 / (2.0 * base_mass**2 * s)


@wp.kernel
def density_kernel(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    rigid_grid: wp.uint64,
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_psi: wp.array(dtype=float),
    params: SphParams,
    particle_density: wp.array(dtype=float),
):
    """rho_i = sum_j m_j W_ij + sum_b psi_b W_ib (paper Eq. 6 with the weighted masses of §4.1)."""
    i = wp.tid()
    if particle_active[i] == 0:
        particle_density[i] = params.rest_density
        return
    xi = particle_x[i]
    rho = wp.float32(0.0)
    q = wp.hash_grid_query(grid, xi, params.h)
    j = wp.int32(0)
    while wp.hash_grid_query_next(q, j):
        if particle_active[j] != 0:
            rho += float(particle_mass[j]) * cubic_w(wp.length(xi - particle_x[j]), params.h)
    if params.has_rigid != 0:
        rho += boundary_density(rigid_grid, rigid_x, rigid_psi, xi, params.h)
    particle_density[i] = rho


@wp.kernel
def pcisph_init_kernel(
    particle_active: wp.array(dtype=wp.int32),
    particle_pressure: wp.array(dtype=float),
    solver_state: wp.array(dtype=wp.int32),
    solver_error: wp.array(dtype=float),
    not_done: wp.array(dtype=wp.int32),
):
    """Warm start: keep last step's pressures (a column at rest needs p = rho0 g depth, which a few
    iterations from zero never build up - it would sink by several percent every step); free slots get 0."""
    i = wp.tid()
    if particle_active[i] == 0:
        particle_pressure[i] = 0.0
    if i == 0:
        solver_state[ITERATIONS] = 0
        solver_state[CONVERGED] = 0
        not_done[0] = 1
        for k in range(5):
            solver_error[k] = 0.0


@wp.kernel
def pcisph_predict_kernel(
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_accel: wp.array(dtype=wp.vec3),
    particle_pressure_accel: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    solver_state: wp.array(dtype=wp.int32),
    dt: float,
    particle_x_pred: wp.array(dtype=wp.vec3),
):
    """x* = x + dt (v + dt (a_nonpressure + a_pressure)): where the next move (symplectic Euler) puts it."""
    i = wp.tid()
    if solver_state[CONVERGED] != 0:
        return
    if particle_active[i] == 0:
        particle_x_pred[i] = particle_x[i]
        return
    v = particle_v[i] + dt * (particle_accel[i] + particle_pressure_accel[i])
    particle_x_pred[i] = particle_x[i] + dt * v


@wp.kernel
def pcisph_pressure_kernel(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    particle_x_pred: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    rigid_grid: wp.uint64,
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_psi: wp.array(dtype=float),
    params: SphParams,
    delta_dt2: float,
    solver_state: wp.array(dtype=wp.int32),
    particle_pressure: wp.array(dtype=float),
    solver_error: wp.array(dtype=float),
):
    i = wp.tid()
    if solver_state[CONVERGED] != 0 or particle_active[i] == 0:
        return
    xi = particle_x_pred[i]
    rho = wp.float32(0.0)
    # neighbours from the grid built on x (this step's positions); distances at the predicted positions
    q = wp.hash_grid_query(grid, particle_x[i], params.h)
    j = wp.int32(0)
    while wp.hash_grid_query_next(q, j):
        if particle_active[j] != 0:
            rho += float(particle_mass[j]) * cubic_w(wp.length(xi - particle_x_pred[j]), params.h)
    if params.has_rigid != 0:
        rho += boundary_density(rigid_grid, rigid_x, rigid_psi, xi, params.h)
    err = rho - params.rest_density
    particle_pressure[i] = wp.max(particle_pressure[i] + delta_dt2 * err, 0.0)
    compression = wp.max(err, 0.0) / params.rest_density
    wp.atomic_add(solver_error, SUM, compression)
    wp.atomic_add(solver_error, COUNT, 1.0)
    wp.atomic_max(solver_error, MAX, compression)


@wp.kernel
def pcisph_pressure_accel_kernel(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    particle_pressure: wp.array(dtype=float),
    rigid_grid: wp.uint64,
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_psi: wp.array(dtype=float),
    params: SphParams,
    solver_state: wp.array(dtype=wp.int32),
    particle_pressure_accel: wp.array(dtype=wp.vec3),
):
    """a_i = -sum_j m_j (p_i + p_j) / rho0^2 grad W_ij - sum_b psi_b p_i / rho0^2 grad W_ib (symmetric:
    momentum-conserving between liquid particles)."""
    i = wp.tid()
    if solver_state[CONVERGED] != 0:
        return
    if particle_active[i] == 0:
        particle_pressure_accel[i] = wp.vec3(0.0)
        return
    xi = particle_x[i]
    inv_rho2 = 1.0 / (params.rest_density * params.rest_density)
    dpi = particle_pressure[i] * inv_rho2
    a = wp.vec3(0.0)
    q = wp.hash_grid_query(grid, xi, params.h)
    j = wp.int32(0)
    while wp.hash_grid_query_next(q, j):
        if j != i and particle_active[j] != 0:
            xij = xi - particle_x[j]
            r = wp.length(xij)
            if r < params.h:
                a -= (
                    float(particle_mass[j])
                    * (dpi + particle_pressure[j] * inv_rho2)
                    * cubic_grad(xij, r, params.h)
                )
    if params.has_rigid != 0:
        a += boundary_pressure_accel(rigid_grid, rigid_x, rigid_psi, xi, dpi, params.h)
    particle_pressure_accel[i] = a


@wp.kernel
def pcisph_check_kernel(
    tolerance: float,
    min_iterations: int,
    max_iterations: int,
    solver_state: wp.array(dtype=wp.int32),
    solver_error: wp.array(dtype=float),
    not_done: wp.array(dtype=wp.int32),
):
    """One thread: count the iteration, set the converged flag, reset the accumulators."""
    if solver_state[CONVERGED] != 0:
        not_done[0] = 0
        return
    mean = solver_error[SUM] / wp.max(solver_error[COUNT], 1.0)
    solver_state[ITERATIONS] = solver_state[ITERATIONS] + 1
    solver_error[LAST_MEAN] = mean
    solver_error[LAST_MAX] = solver_error[MAX]
    if solver_state[ITERATIONS] >= min_iterations and mean < tolerance:
        solver_state[CONVERGED] = 1
    not_done[0] = 1
    if solver_state[CONVERGED] != 0 or solver_state[ITERATIONS] >= max_iterations:
        not_done[0] = 0
    solver_error[SUM] = 0.0
    solver_error[COUNT] = 0.0
    solver_error[MAX] = 0.0


@wp.kernel
def pcisph_tally_kernel(solver_state: wp.array(dtype=wp.int32)):
    """One thread: add this step's iterations to the per-record statistics."""
    n = solver_state[ITERATIONS]
    solver_state[TALLY_SUM] = solver_state[TALLY_SUM] + n
    solver_state[TALLY_MAX] = wp.max(solver_state[TALLY_MAX], n)
    solver_state[TALLY_STEPS] = solver_state[TALLY_STEPS] + 1
    solver_state[DT_TALLY_MAX] = wp.max(solver_state[DT_TALLY_MAX], n)


def solve(liq: LiquidSystem, dt: float) -> None:
    """Launch the PCISPH loop for a step: warm start, then max_iterations guarded iterations."""
    L, n, p, cfg = liq.launcher, liq.capacity, liq.params, liq.cfg
    g, rg = liq.grid.id, liq.boundary_grid.id
    L.launch(
        "liquid.pressure",
        pcisph_init_kernel,
        n,
        [liq.particle_active, liq.particle_pressure, liq.solver_state, liq.solver_error, liq.solver_not_done],
    )
    accel_args = [
        g,
        liq.particle_x,
        liq.particle_mass,
        liq.particle_active,
        liq.particle_pressure,
        rg,
        liq.boundary_x,
        liq.boundary_psi,
        p,
        liq.solver_state,
        liq.particle_pressure_accel,
    ]
    L.launch("liquid.pressure", pcisph_pressure_accel_kernel, n, accel_args)  # from the warm start
    delta = liq.delta_dt2 / (dt * dt)

    def iteration() -> None:
        L.launch(
            "liquid.pressure",
            pcisph_predict_kernel,
            n,
            [
                liq.particle_x,
                liq.particle_v,
                liq.particle_accel,
                liq.particle_pressure_accel,
                liq.particle_active,
                liq.solver_state,
                dt,
                liq.particle_x_pred,
            ],
        )
        L.launch(
            "liquid.pressure",
            pcisph_pressure_kernel,
            n,
            [
                g,
                liq.particle_x,
                liq.particle_x_pred,
                liq.particle_mass,
                liq.particle_active,
                rg,
                liq.boundary_x,
                liq.boundary_psi,
                p,
                delta,
                liq.solver_state,
                liq.particle_pressure,
                liq.solver_error,
            ],
        )
        L.launch("liquid.pressure", pcisph_pressure_accel_kernel, n, accel_args)
        L.launch(
            "liquid.pressure",
            pcisph_check_kernel,
            1,
            [
                cfg.pressure_tolerance,
                cfg.pressure_min_iterations,
                cfg.pressure_max_iterations,
                liq.solver_state,
                liq.solver_error,
                liq.solver_not_done,
            ],
        )

    wp.capture_while(liq.solver_not_done, iteration)
    L.launch("liquid.pressure", pcisph_tally_kernel, 1, [liq.solver_state])
