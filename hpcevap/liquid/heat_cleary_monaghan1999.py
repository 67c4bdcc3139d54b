"""Heat conduction after Cleary & Monaghan 1999 (paper Eq. 9), Algorithm 1 line 4.

Cleary & Monaghan's form is  rho_i C_i dT_i/dt = sum_j V_j 4 k_i k_j / (k_i + k_j) (T_i - T_j)
x_ij . grad_i W_ij / (|x_ij|^2 + eta^2), with x_ij = x_i - x_j and eta^2 = 0.01 h^2. The paper prints the
last factor as ||x_ij|| grad W_ij; the scalar x_ij . grad W_ij / |x_ij|^2 is the original. Because
x_ij . grad_i W_ij = r dW/dr < 0, heat flows from hot to cold. The harmonic mean 4 k_i k_j / (k_i + k_j)
(= 2k for equal materials, the factor 2 of Brookshaw's Laplacian) gives the right flux across liquid-rigid
interfaces. Multiplying by V_i gives the power P_ij = V_i V_j k_ij (T_i - T_j) F_ij into i, which one
``@wp.func`` computes with operands in a fixed symmetric form, so that P_ij = -P_ji bit for bit and the
total heat sum m_i C_i T_i is conserved to round-off (rigids held at a fixed temperature are reservoirs).

Rigid particles carry V_b = 1 / sum_k W_bk (Akinci 2012) and m_b = rho_rigid V_b; they conduct among
themselves (rigid-rigid) and with the liquid.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import warp as wp

from hpcevap.liquid.kernels import SphParams, cubic_dw
from hpcevap.liquid.neighbor_list import NeighbourLists, boundary_neighbour, liquid_neighbour

if TYPE_CHECKING:
    from hpcevap.liquid.system import LiquidSystem


@wp.func
def pair_heat_power(
    ti: float, tj: float, ki: float, kj: float, vi: float, vj: float, r: float, h: float
) -> float:
    """Power [W] flowing into i from j; every factor but (ti - tj) is symmetric in i, j."""
    k_ij = 4.0 * (ki * kj) / (ki + kj)
    # x_ij . grad_i W_ij = r dW/dr
    f = r * cubic_dw(r, h) / (r * r + 0.01 * h * h)
    return (k_ij * (vi * vj) * f) * (ti - tj)


@wp.kernel
def liquid_heat_kernel(
    nl: NeighbourLists,
    rigid_count: int,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_density: wp.array(dtype=float),
    particle_temperature: wp.array(dtype=float),
    particle_active: wp.array(dtype=wp.int32),
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_volume: wp.array(dtype=float),
    rigid_temperature: wp.array(dtype=float),
    rigid_conductivity: wp.array(dtype=float),
    params: SphParams,
    liquid_conductivity: float,
    particle_heat_power: wp.array(dtype=float),
):
    """Power into liquid particle i from its liquid and rigid neighbours (this step's lists; the rigid
    surface samples are the boundary neighbours b < rigid_count). A block of ``item_lanes`` threads per
    particle: lanes stride the lists, ``tile_sum`` adds them."""
    i, lane = wp.tid()
    if particle_active[i] == 0:
        if lane == 0:
            particle_heat_power[i] = 0.0
        return
    lanes = wp.block_dim()
    h = params.h
    xi = particle_x[i]
    ti = particle_temperature[i]
    vi = float(particle_mass[i]) / particle_density[i]
    p = wp.float32(0.0)
    for k in range(lane, nl.liquid_count[i], lanes):
        j = liquid_neighbour(nl, i, k)
        if j != i:
            r = wp.length(xi - particle_x[j])
            vj = float(particle_mass[j]) / particle_density[j]
            p += pair_heat_power(
                ti, particle_temperature[j], liquid_conductivity, liquid_conductivity, vi, vj, r, h
            )
    for k in range(lane, nl.boundary_count[i], lanes):
        b = boundary_neighbour(nl, i, k)
        if b < rigid_count:
            r = wp.length(xi - rigid_x[b])
            if r < h:
                p += pair_heat_power(
                    ti,
                    rigid_temperature[b],
                    liquid_conductivity,
                    rigid_conductivity[b],
                    vi,
                    rigid_volume[b],
                    r,
                    h,
                )
    p = wp.tile_sum(wp.tile(p))[0]
    if lane == 0:
        particle_heat_power[i] = p


@wp.kernel
def rigid_heat_kernel(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_density: wp.array(dtype=float),
    particle_temperature: wp.array(dtype=float),
    particle_active: wp.array(dtype=wp.int32),
    rigid_grid: wp.uint64,
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_volume: wp.array(dtype=float),
    rigid_temperature: wp.array(dtype=float),
    rigid_conductivity: wp.array(dtype=float),
    params: SphParams,
    liquid_conductivity: float,
    rigid_heat_power: wp.array(dtype=float),
):
    b = wp.tid()
    h = params.h
    xb = rigid_x[b]
    tb = rigid_temperature[b]
    kb = rigid_conductivity[b]
    vb = rigid_volume[b]
    p = wp.float32(0.0)
    q = wp.hash_grid_query(rigid_grid, xb, h)
    k = wp.int32(0)
    while wp.hash_grid_query_next(q, k):
        if k != b:
            r = wp.length(xb - rigid_x[k])
            if r < h:
                p += pair_heat_power(
                    tb, rigid_temperature[k], kb, rigid_conductivity[k], vb, rigid_volume[k], r, h
                )
    q = wp.hash_grid_query(grid, xb, h)
    i = wp.int32(0)
    while wp.hash_grid_query_next(q, i):
        if particle_active[i] != 0:
            r = wp.length(xb - particle_x[i])
            if r < h:
                vi = float(particle_mass[i]) / particle_density[i]
                p += pair_heat_power(tb, particle_temperature[i], kb, liquid_conductivity, vb, vi, r, h)
    rigid_heat_power[b] = p


@wp.kernel
def liquid_heat_apply_kernel(
    particle_heat_power: wp.array(dtype=float),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    heat_capacity: float,
    dt: float,
    particle_temperature: wp.array(dtype=float),
):
    i = wp.tid()
    if particle_active[i] != 0:
        m = float(particle_mass[i])
        if m > 0.0:
            particle_temperature[i] = particle_temperature[i] + dt * particle_heat_power[i] / (
                m * heat_capacity
            )


@wp.kernel
def rigid_heat_apply_kernel(
    rigid_heat_power: wp.array(dtype=float),
    rigid_volume: wp.array(dtype=float),
    rigid_density: wp.array(dtype=float),
    rigid_heat_capacity: wp.array(dtype=float),
    rigid_fixed: wp.array(dtype=wp.int32),
    dt: float,
    rigid_temperature: wp.array(dtype=float),
):
    b = wp.tid()
    if rigid_fixed[b] == 0:
        c = rigid_density[b] * rigid_volume[b] * rigid_heat_capacity[b]
        rigid_temperature[b] = rigid_temperature[b] + dt * rigid_heat_power[b] / c


def conduct(liq: LiquidSystem, dt: float) -> None:
    """Launch Eq. 9 for a step: powers from the old temperatures of both sides, then the updates."""
    L, n, p = liq.launcher, liq.capacity, liq.params
    common = [
        liq.grid.id,
        liq.particle_x,
        liq.particle_mass,
        liq.particle_density,
        liq.particle_temperature,
        liq.particle_active,
        liq.rigid_grid.id,
        liq.rigid_x,
        liq.rigid_volume,
        liq.rigid_temperature,
        liq.rigid_conductivity,
        p,
        liq.liquid_conductivity,
    ]
    L.launch(
        "liquid.heat",
        liquid_heat_kernel,
        (n, liq.lanes),
        [
            liq.neighbours,
            liq.rigid_count,
            liq.particle_x,
            liq.particle_mass,
            liq.particle_density,
            liq.particle_temperature,
            liq.particle_active,
            liq.rigid_x,
            liq.rigid_volume,
            liq.rigid_temperature,
            liq.rigid_conductivity,
            p,
            liq.liquid_conductivity,
            liq.particle_heat_power,
        ],
        block_dim=liq.lanes,
    )
    evolving_rigids = liq.rigid_count > 0 and not liq.rigid_fixed_host.all()
    if evolving_rigids:  # power from the old temperatures of both sides before either is updated
        L.launch("liquid.heat", rigid_heat_kernel, liq.rigid_count, [*common, liq.rigid_heat_power])
    L.launch(
        "liquid.heat",
        liquid_heat_apply_kernel,
        n,
        [
            liq.particle_heat_power,
            liq.particle_mass,
            liq.particle_active,
            liq.liquid_heat_capacity,
            dt,
            liq.particle_temperature,
        ],
    )
    if evolving_rigids:
        L.launch(
            "liquid.heat",
            rigid_heat_apply_kernel,
            liq.rigid_count,
            [
                liq.rigid_heat_power,
                liq.rigid_volume,
                liq.rigid_density,
                liq.rigid_heat_capacity,
                liq.rigid_fixed,
                dt,
                liq.rigid_temperature,
            ],
        )
