"""Skip Algorithm 2 (line 16) in steps where no texel can change.

A texel changes only if it holds water (it can evaporate) or if some air can condense on it, i.e. the vapour
pressure of an air cell reaches the texel's saturation pressure. Both are checked on the device each step:
the largest vapour pressure over the air cells (Eq. 10 in kelvin), then whether any texel is wet or no
warmer than that pressure's dew point. The gate drives a ``wp.capture_if`` (a conditional node inside the
step's CUDA graph), so a dry plate hotter than the dew point of all the air, as the drop scenes' 150 degC
plate, costs two light passes instead of Algorithm 2's three kernels over every texel. The test is
conservative: max over all cells, not only the cells a texel is paired with.
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.pcg import padded_cell
from hpcevap.air.sampling import AirGridView
from hpcevap.thermo import wp_saturation_vapor_pressure, wp_vapor_pressure


@wp.kernel
def gate_reset(gate: wp.array(dtype=wp.int32), pc_max: wp.array(dtype=wp.float64)):
    gate[0] = 0
    pc_max[0] = wp.float64(0.0)


@wp.kernel
def gate_max_vapor_pressure(air: AirGridView, pc_max: wp.array(dtype=wp.float64)):
    """pc_max = the largest vapour pressure of the air cells. Launched over the cells padded to whole blocks
    (``launch.padded``): a block's maximum, then one atomic (a float64 atomic_max is a compare-and-swap loop
    on a GPU, and one per cell on one address serialised)."""
    t = wp.tid()
    c = padded_cell(t, air.nx, air.ny, air.nz)
    p = wp.float64(0.0)
    if c[0] >= 0:
        if air.cell_flag[c[0], c[1], c[2]] == 0:
            temp = wp.float64(air.cell_temperature[c[0], c[1], c[2]])
            p = wp_vapor_pressure(air.cell_vapor[c[0], c[1], c[2]], air.cell_volume, temp)
    block_max = wp.tile_max(wp.tile(p))
    if t % wp.block_dim() == 0:
        wp.atomic_max(pc_max, 0, block_max[0])


@wp.kernel
def gate_texels(
    texel_mass: wp.array(dtype=wp.float64),
    texel_temperature: wp.array(dtype=wp.float32),
    formula_id: int,
    pc_max: wp.array(dtype=wp.float64),
    gate: wp.array(dtype=wp.int32),
):
    """gate = 1 when some texel can change. Launched over whole blocks: one store per block whose texels
    include one, not one per texel on one address."""
    t = wp.tid()
    can_change = 0
    if t < texel_mass.shape[0]:
        if texel_mass[t] > wp.float64(0.0):
            can_change = 1
        elif wp_saturation_vapor_pressure(wp.float64(texel_temperature[t]), formula_id) <= pc_max[0]:
            can_change = 1
    block_any = wp.tile_max(wp.tile(can_change))
    if t % wp.block_dim() == 0 and block_any[0] != 0:
        gate[0] = 1


@wp.kernel
def count_step(steps: wp.array(dtype=wp.int32)):
    steps[0] = steps[0] + 1
