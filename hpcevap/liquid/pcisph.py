"""PCISPH pressure solver (Solenthaler & Pajarola 2009), Algorithm 1 line 6.

Each iteration: densities rho* at the predicted positions x* (liquid masses m_j = w_j * base_mass, paper
§4.1, plus Akinci 2012 boundary psi) and the candidate pressures p + delta * (rho* - rho0) (clamped at 0: a
free surface must not pull); the convergence check; then the pressure acceleration of the candidates and, in
the same pass, x*. The check judges the prediction x* that the *current* pressures p made; on convergence the
step ends with max(p, candidate) for each particle: never less than the pressure whose prediction was
judged, plus the last increment where a particle is still compressed. S&P 2009 apply the candidates
themselves, unjudged; where the pressure hunts (a particle pushed apart by p_k, under-dense, gets p_(k+1) = 0)
that applies a zero: at 2 mm spacing the 14 particles of drop_notex's drop ended every 4-iteration step with
no pressure at all, collapsed to 1.5 rho0 within 10 steps and then burst off the plate at 5 m/s.

Two neighbour passes an iteration, both over this step's neighbour lists (neighbor_list.py), not the hash
grid: the pressure acceleration over the pairs within h at x, the densities at x* over those and the lists'
skin while the prediction's displacement |x* - x| fits the skin (the accelerations' pass keeps the largest,
max_j |x*_j - x_j|, on the device), and for a particle where it does not, over the hash grid and the
boundary cells (every pair within h at x* counts either way: neighbor_list.py). The iteration count is a
``wp.capture_while`` loop on a device flag (a conditional node inside the step's CUDA graph, a host-tested
loop on the CPU), so a step stays one graph and runs only the iterations it needs: the flag drops once the
mean *compression* max(rho* - rho0, 0) / rho0 is below the tolerance and at least ``min_iterations`` ran, or
at ``max_iterations``. Averaging the signed error instead lets under-dense surface particles cancel the
compression inside, and the tolerance never binds (ARCHITECTURE.md).

The passes' sums and maxima over the particles are block reductions (``reductions.py``): one atomic per
block of threads, not one per particle into one address.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from hpcevap.launch import padded
from hpcevap.liquid import reductions
from hpcevap.liquid.kernels import SphParams, cubic_dw_np, cubic_w
from hpcevap.liquid.neighbor_list import (
    SEARCHES,
    BoundaryCells,
    NeighbourLists,
    boundary_cell,
    boundary_neighbour,
    boundary_skin_neighbour,
    liquid_neighbour,
    skin_neighbour,
)

if TYPE_CHECKING:
    from hpcevap.liquid.system import LiquidSystem

# solver_state layout (int32): [0] iterations run this step, [1] converged flag, and since the last record
# [2] the sum and [3] the max of the iterations per step, [4] the steps, and [5] the max since the last
# adaptive-dt evaluation
ITERATIONS, CONVERGED, TALLY_SUM, TALLY_MAX, TALLY_STEPS, DT_TALLY_MAX = 0, 1, 2, 3, 4, 5
SOLVER_STATE_SIZE = 6
# solver_error layout (float32): [0] sum of compression, [1] active count, [2] max compression,
# [3] mean compression of the last iteration, [4] max compression of the last iteration, [5] the largest
# |x* - x| of the prediction the pressure pass reads [m] (the check zeroes it, the accelerations' pass that
# follows fills it)
SUM, COUNT, MAX, LAST_MEAN, LAST_MAX, DISPLACEMENT = 0, 1, 2, 3, 4, 5
SOLVER_ERROR_SIZE = 6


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
        for k in range(SOLVER_ERROR_SIZE):
            solver_error[k] = 0.0


@wp.kernel
def pcisph_pressure_kernel(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    particle_x_pred: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    boundary_x: wp.array(dtype=wp.vec3),
    boundary_psi: wp.array(dtype=float),
    cells: BoundaryCells,
    nl: NeighbourLists,
    params: SphParams,
    delta_dt2: float,
    solver_state: wp.array(dtype=wp.int32),
    particle_pressure: wp.array(dtype=float),
    solver_error: wp.array(dtype=float),
    searches: wp.array(dtype=wp.int32),
    particle_pressure_next: wp.array(dtype=float),
    particle_measure: wp.array(dtype=float),
):
    """rho*_i at the predicted positions and the candidate p_next_i = max(p_i + delta (rho*_i - rho0), 0). A
    pair within h at x* was within h + d_i + d_j at x (d = |x* - x|, d_j <= the prediction's largest):
    the lists hold every pair out to R, so they serve while that fits; else the liquid grid is searched
    around x_i out to h + d_i + max d. A boundary particle within h of x*_i was within h + d_i of x_i:
    the lists serve while d_i fits the skin, else x*_i's boundary cell is read (its row holds every one
    within R > h). The compression goes to ``particle_measure`` (-1: inactive), which ``reductions``
    sums. A block of ``liq.lanes`` threads per particle (``launch.item_lanes``): lane l takes the list
    entries l, l + B, ..., lane 0 alone a grid search, and ``tile_sum`` adds the lanes."""
    i, lane = wp.tid()
    if solver_state[CONVERGED] != 0:
        return
    if particle_active[i] == 0:
        if lane == 0:
            particle_measure[i] = -1.0
        return
    lanes = wp.block_dim()
    h = params.h
    xi = particle_x_pred[i]
    d_i = wp.length(xi - particle_x[i])
    rho = wp.float32(0.0)
    reach = d_i + solver_error[DISPLACEMENT]
    if reach <= nl.skin:
        for k in range(lane, nl.liquid_count[i], lanes):
            j = liquid_neighbour(nl, i, k)
            rho += float(particle_mass[j]) * cubic_w(wp.length(xi - particle_x_pred[j]), h)
        for k in range(lane, nl.skin_count[i], lanes):
            j = skin_neighbour(nl, i, k)
            rho += float(particle_mass[j]) * cubic_w(wp.length(xi - particle_x_pred[j]), h)
    elif lane == 0:
        q = wp.hash_grid_query(grid, particle_x[i], h + reach)
        j = wp.int32(0)
        while wp.hash_grid_query_next(q, j):
            if particle_active[j] != 0:
                rho += float(particle_mass[j]) * cubic_w(wp.length(xi - particle_x_pred[j]), h)
        wp.atomic_add(searches, SEARCHES, 1)
    if d_i <= nl.skin:
        for k in range(lane, nl.boundary_count[i], lanes):
            b = boundary_neighbour(nl, i, k)
            rho += boundary_psi[b] * cubic_w(wp.length(xi - boundary_x[b]), h)
        for k in range(lane, nl.boundary_skin_count[i], lanes):
            b = boundary_skin_neighbour(nl, i, k)
            rho += boundary_psi[b] * cubic_w(wp.length(xi - boundary_x[b]), h)
    elif params.has_rigid != 0:
        cell = boundary_cell(cells, xi)
        if cell >= 0:
            for k in range(cells.start[cell] + lane, cells.start[cell + 1], lanes):
                b = cells.index[k]
                rho += boundary_psi[b] * cubic_w(wp.length(xi - boundary_x[b]), h)
    rho = wp.tile_sum(wp.tile(rho))[0]
    if lane == 0:
        err = rho - params.rest_density
        particle_pressure_next[i] = wp.max(particle_pressure[i] + delta_dt2 * err, 0.0)
        particle_measure[i] = wp.max(err, 0.0) / params.rest_density


@wp.func
def step_pressure(
    candidate: wp.array(dtype=float), judged: wp.array(dtype=float), converged: bool, j: int
) -> float:
    """The pressure p_j the accelerations use: the candidate, or after a converged check the larger of the
    judged pressure and the candidate (the converged pass may not lower a pressure it judged)."""
    p = candidate[j]
    if converged:
        p = wp.max(judged[j], p)
    return p


@wp.kernel
def pcisph_pressure_accel_kernel(
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_accel: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    particle_pressure: wp.array(dtype=float),
    nl: NeighbourLists,
    params: SphParams,
    dt: float,
    particle_pressure_accel: wp.array(dtype=wp.vec3),
    particle_x_pred: wp.array(dtype=wp.vec3),
    particle_pressure_out: wp.array(dtype=float),
    solver_state: wp.array(dtype=wp.int32),
    solver_error: wp.array(dtype=float),
):
    """a_i = -sum_j m_j (p_i + p_j) / rho0^2 grad W_ij - sum_b psi_b p_i / rho0^2 grad W_ib (symmetric,
    momentum-conserving between liquid particles; Akinci 2012's own boundary term, p_i / rho0^2 once: the
    transpose of the boundary's part of the density the solver constrains, so the pressure does no net work
    on a motion that keeps the density; boundary_akinci2012.py), with the gradients at x of the neighbour
    lists: -p_i / rho0^2 (sum_j m_j grad W_ij + sum_b psi_b grad W_ib) - sum_j p_j / rho0^2 m_j grad W_ij.
    Then the prediction x*_i = x_i + dt (v_i + dt (a_nonpressure + a_pressure)), where the next move
    (symplectic Euler) puts it: one pass, as x*_i needs only particle i's new acceleration. The largest
    |x*_i - x_i| goes to solver_error[DISPLACEMENT] for the next pressure pass, one atomic per block of its
    tile maximum (``reductions`` says why; launched over the particles padded to whole blocks), and p_i to
    ``particle_pressure_out`` (the candidates become the pressures the next pass raises).

    After a converged check the step ends with p_i = max(judged p_i, candidate p_i), the judged being the
    pressures the converged pass was evaluated at, which ``particle_pressure_out`` holds until this pass
    overwrites it: each p_j is read as that maximum. A neighbour's slot may already hold its new value,
    max(judged p_j, candidate p_j), whose maximum with the candidate is the same number, so the reads do not
    race with the writes."""
    i = wp.tid()
    moved = 0.0
    if i < particle_x.shape[0]:
        xi = particle_x[i]
        if particle_active[i] == 0:
            particle_pressure_accel[i] = wp.vec3(0.0)
            particle_x_pred[i] = xi
            particle_pressure_out[i] = 0.0
        else:
            judged = solver_state[CONVERGED] != 0
            inv_rho2 = 1.0 / (params.rest_density * params.rest_density)
            p_i = step_pressure(particle_pressure, particle_pressure_out, judged, i)
            particle_pressure_out[i] = p_i
            a = -(p_i * inv_rho2) * (nl.grad_sum[i] + nl.boundary_grad_sum[i])
            for k in range(nl.liquid_count[i]):
                s = k * nl.capacity + i
                p_j = step_pressure(particle_pressure, particle_pressure_out, judged, nl.liquid_index[s])
                a -= (p_j * inv_rho2) * nl.liquid_grad[s]
            particle_pressure_accel[i] = a
            dx = dt * (particle_v[i] + dt * (particle_accel[i] + a))
            particle_x_pred[i] = xi + dx
            moved = wp.length(dx)
    block_max = wp.tile_max(wp.tile(moved))  # every thread of the block reaches it: no early return
    if i % wp.block_dim() == 0:
        wp.atomic_max(solver_error, DISPLACEMENT, block_max[0])


@wp.kernel
def pcisph_check_kernel(
    tolerance: float,
    min_iterations: int,
    max_iterations: int,
    solver_state: wp.array(dtype=wp.int32),
    solver_error: wp.array(dtype=float),
    not_done: wp.array(dtype=wp.int32),
):
    """One thread: count the iteration, set the converged flag, reset the accumulators; on the last
    iteration add the step's iterations to the per-record statistics."""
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
        n = solver_state[ITERATIONS]
        solver_state[TALLY_SUM] = solver_state[TALLY_SUM] + n
        solver_state[TALLY_MAX] = wp.max(solver_state[TALLY_MAX], n)
        solver_state[TALLY_STEPS] = solver_state[TALLY_STEPS] + 1
        solver_state[DT_TALLY_MAX] = wp.max(solver_state[DT_TALLY_MAX], n)
    solver_error[SUM] = 0.0
    solver_error[COUNT] = 0.0
    solver_error[MAX] = 0.0
    solver_error[DISPLACEMENT] = 0.0


def solve(liq: LiquidSystem, dt: float) -> None:
    """Launch the PCISPH loop for a step: warm start, then up to max_iterations guarded iterations."""
    L, n, p, cfg = liq.launcher, liq.capacity, liq.params, liq.cfg
    L.launch(
        "liquid.pressure",
        pcisph_init_kernel,
        n,
        [liq.particle_active, liq.particle_pressure, liq.solver_state, liq.solver_error, liq.solver_not_done],
    )

    def accel_args(pressure: wp.array) -> list:
        return [
            liq.particle_x,
            liq.particle_v,
            liq.particle_accel,
            liq.particle_active,
            pressure,
            liq.neighbours,
            p,
            dt,
            liq.particle_pressure_accel,
            liq.particle_x_pred,
            liq.particle_pressure,
            liq.solver_state,
            liq.solver_error,
        ]

    def accel(args: list) -> None:
        """The pressure accelerations, x* and the largest displacement |x* - x|."""
        L.launch("liquid.pressure", pcisph_pressure_accel_kernel, padded(n), args)

    # from the warm start; its displacement is read by the first pressure pass
    accel(accel_args(liq.particle_pressure))
    iteration_accel_args = accel_args(liq.particle_pressure_next)
    pressure_args = [
        liq.grid.id,
        liq.particle_x,
        liq.particle_x_pred,
        liq.particle_mass,
        liq.particle_active,
        liq.boundary_x,
        liq.boundary_psi,
        liq.boundary_cells,
        liq.neighbours,
        p,
        liq.delta_dt2 / (dt * dt),
        liq.solver_state,
        liq.particle_pressure,
        liq.solver_error,
        liq.neighbour_overflows,
        liq.particle_pressure_next,
        liq.particle_solver_measure,
    ]
    measure_args = [liq.particle_solver_measure, liq.solver_state, CONVERGED, liq.solver_error]
    measure_args += [SUM, COUNT, MAX]
    check_args = [
        cfg.pressure_tolerance,
        cfg.pressure_min_iterations,
        cfg.pressure_max_iterations,
        liq.solver_state,
        liq.solver_error,
        liq.solver_not_done,
    ]

    def iteration() -> None:
        # the check between the passes; after a converged one the accelerations' pass keeps at least the
        # pressures it judged (``step_pressure``)
        lanes = liq.lanes
        L.launch("liquid.pressure", pcisph_pressure_kernel, (n, lanes), pressure_args, block_dim=lanes)
        L.launch("liquid.pressure", reductions.reduce_measure, padded(n), measure_args)
        L.launch("liquid.pressure", pcisph_check_kernel, 1, check_args)
        accel(iteration_accel_args)

    wp.capture_while(liq.solver_not_done, iteration)
