"""``@wp.func`` helpers that read cell quantities through a surfel's pairs, and the per-cell scratch kernels.

A surfel sees the air through its pairs (``hpcevap.exchange.neighbors``): interpolated quantities are the
alpha-weighted sums over its air cells (§6.1: "trilinear interpolation of cell quantities at position x_s").
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import unflat_cell
from hpcevap.air.sampling import AirGridView
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.thermo import wp_vapor_pressure


@wp.func
def interp_cell_vapor(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    s: int,
    cell_vapor: wp.array3d(dtype=wp.float64),
    ny: int,
    nz: int,
) -> wp.float64:
    """Interpolated vapour mass per cell [kg] at the surfel (divide by the cell volume for a density)."""
    m = wp.float64(0.0)
    for n in range(PAIRS):
        c = pair_cell[s * PAIRS + n]
        if c >= 0:
            ijk = unflat_cell(c, ny, nz)
            m += pair_weight[s * PAIRS + n] * cell_vapor[ijk[0], ijk[1], ijk[2]]
    return m


@wp.func
def interp_cell_temperature(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    s: int,
    cell_temperature: wp.array3d(dtype=wp.float32),
    ny: int,
    nz: int,
) -> wp.float64:
    """Interpolated air temperature [K] at the surfel; 0 when no air cell is around it."""
    t = wp.float64(0.0)
    for n in range(PAIRS):
        c = pair_cell[s * PAIRS + n]
        if c >= 0:
            ijk = unflat_cell(c, ny, nz)
            t += pair_weight[s * PAIRS + n] * wp.float64(cell_temperature[ijk[0], ijk[1], ijk[2]])
    return t


@wp.func
def interp_vapor_pressure(
    pair_cell: wp.array(dtype=wp.int32), pair_weight: wp.array(dtype=wp.float64), s: int, air: AirGridView
) -> wp.float64:
    """p_c at the surfel [Pa]: Eq. 10 in kelvin on the interpolated vapour and temperature (the printed
    T - 273.15 would give zero pressure at 0 degC)."""
    m_c = interp_cell_vapor(pair_cell, pair_weight, s, air.cell_vapor, air.ny, air.nz)
    t_c = interp_cell_temperature(pair_cell, pair_weight, s, air.cell_temperature, air.ny, air.nz)
    return wp_vapor_pressure(m_c, air.cell_volume, t_c)


@wp.func
def air_weight(pair_weight: wp.array(dtype=wp.float64), s: int) -> wp.float64:
    """1 when the surfel touches air (weights renormalised), 0 when it touches none."""
    w = wp.float64(0.0)
    for n in range(PAIRS):
        w += pair_weight[s * PAIRS + n]
    return w


@wp.kernel
def clear_cell_scratch(
    cell_conductance: wp.array3d(dtype=wp.float64),
    cell_heat: wp.array3d(dtype=wp.float64),
    cell_stiffness: wp.array3d(dtype=wp.float64),
    cell_eva_in: wp.array3d(dtype=wp.float64),
    cell_cond_out: wp.array3d(dtype=wp.float64),
):
    """Zero the per-step cell accumulators (one launch instead of five memsets)."""
    i, j, k = wp.tid()
    cell_conductance[i, j, k] = wp.float64(0.0)
    cell_heat[i, j, k] = wp.float64(0.0)
    cell_stiffness[i, j, k] = wp.float64(0.0)
    cell_eva_in[i, j, k] = wp.float64(0.0)
    cell_cond_out[i, j, k] = wp.float64(0.0)


@wp.kernel
def apply_cell_heat(
    cell_heat: wp.array3d(dtype=wp.float64),
    cell_temperature: wp.array3d(dtype=wp.float32),
    cell_heat_capacity: wp.float64,
):
    """T_c += Q_c / (rho_air V_c C_air): the cell side of Eq. 15 and of the latent heat, applied once; the
    sum is cleared so that a later phase of the same step can accumulate into it again."""
    i, j, k = wp.tid()
    q = cell_heat[i, j, k]
    if q != wp.float64(0.0):
        cell_temperature[i, j, k] = wp.float32(wp.float64(cell_temperature[i, j, k]) + q / cell_heat_capacity)
        cell_heat[i, j, k] = wp.float64(0.0)
