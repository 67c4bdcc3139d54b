"""Skip Algorithm 2 (line 16), and the texels' share of the saturation damping, in steps where no texel can
change.

A texel changes only if it holds water (it can evaporate) or if some air can condense on it, i.e. the vapour
pressure p_c its cells give it (Eq. 10 in kelvin on the vapour and temperature interpolated at the texel)
reaches its saturation pressure. Both are checked on the device each step: a bound on every texel's p_c,
then whether any texel is wet or no warmer than that bound's dew point. The bound is Eq. 10 of the largest
vapour mass and the largest temperature over the air cells: p_c is the product of two convex combinations
of cell values, so it can exceed every cell's own vapour pressure (a humid cold cell beside a dry hot one)
but never R_w max(m) max(T) / V. The gate drives a ``wp.capture_if`` (a conditional node inside the step's
CUDA graph), so a dry plate hotter than the dew point of all the air, as the drop scenes' 150 degC plate,
costs two light passes (and one thread) instead of Algorithm 2's three kernels over every texel. Closed, it
is exact: every texel's transfer and its damping stiffness (``evaporation.surfel_stiffness``) are zero.
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import padded_cell
from hpcevap.air.sampling import AirGridView
from hpcevap.thermo import wp_saturation_vapor_pressure, wp_vapor_pressure


@wp.kernel
def gate_reset(gate: wp.array(dtype=wp.int32), cell_max: wp.array(dtype=wp.float64)):
    gate[0] = 0
    cell_max[0] = wp.float64(0.0)
    cell_max[1] = wp.float64(0.0)
    cell_max[2] = wp.float64(1.0e300)


@wp.kernel
def gate_max_cell_state(air: AirGridView, cell_max: wp.array(dtype=wp.float64)):
    """cell_max = (the largest vapour mass, the largest temperature) of the air cells. Launched over the
    cells padded to whole blocks (``launch.padded``): a block's maxima, then one atomic each (a float64
    atomic_max is a compare-and-swap loop on a GPU, and one per cell on one address serialised)."""
    t = wp.tid()
    c = padded_cell(t, air.nx, air.ny, air.nz)
    m = wp.float64(0.0)
    temp = wp.float64(0.0)
    if c[0] >= 0:
        if air.cell_flag[c[0], c[1], c[2]] == 0:
            m = air.cell_vapor[c[0], c[1], c[2]]
            temp = wp.float64(air.cell_temperature[c[0], c[1], c[2]])
    block_m = wp.tile_max(wp.tile(m))
    block_t = wp.tile_max(wp.tile(temp))
    if t % wp.block_dim() == 0:
        wp.atomic_max(cell_max, 0, block_m[0])
        wp.atomic_max(cell_max, 1, block_t[0])


@wp.kernel
def gate_texels(
    texel_mass: wp.array(dtype=wp.float64),
    texel_temperature: wp.array(dtype=wp.float32),
    cell_max: wp.array(dtype=wp.float64),
    gate: wp.array(dtype=wp.int32),
):
    """gate = 1 when some texel is wet, and cell_max[2] = the coldest texel's temperature. Launched over
    whole blocks: a block's any and minimum, then one store and one atomic per block."""
    t = wp.tid()
    wet = 0
    temp = wp.float64(1.0e300)
    if t < texel_mass.shape[0]:
        if texel_mass[t] > wp.float64(0.0):
            wet = 1
        temp = wp.float64(texel_temperature[t])
    block_wet = wp.tile_max(wp.tile(wet))
    block_min = wp.tile_min(wp.tile(temp))
    if t % wp.block_dim() == 0:
        if block_wet[0] != 0:
            gate[0] = 1
        wp.atomic_min(cell_max, 2, block_min[0])


@wp.kernel
def gate_cold_texel(
    formula_id: int,
    cell_volume: wp.float64,
    cell_max: wp.array(dtype=wp.float64),
    gate: wp.array(dtype=wp.int32),
):
    """gate = 1 when the coldest texel's saturation pressure is no more than the bound on p_c: p_sat is
    non-decreasing in T (the formula, clamped at the ambient pressure), so some dry texel can condense
    exactly when the coldest one can, and one p_sat is evaluated instead of one per texel."""
    p_bound = wp_vapor_pressure(cell_max[0], cell_volume, cell_max[1])
    if wp_saturation_vapor_pressure(cell_max[2], formula_id) <= p_bound:
        gate[0] = 1


@wp.kernel
def count_step(steps: wp.array(dtype=wp.int32)):
    steps[0] = steps[0] + 1
