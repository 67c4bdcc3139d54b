"""Block reductions of the pressure solvers' per-particle measures into their error slots.

A pressure iteration sums and maximises a measure over every particle (PCISPH's compression, DFSPH's density
error) and PCISPH maximises the prediction's displacement. One float atomic per particle on one address
serialises on a GPU: the glass's 259,644 particles each added three per DFSPH iteration. Instead a block of
``BLOCK`` threads reduces its values in shared memory (``wp.tile_sum``, ``wp.tile_max``) and adds one atomic
per block: inside the pass that computes the values where that pass runs a thread per particle over whole
blocks (DFSPH's error pass through ``add_block_measure``, PCISPH's accelerations pass for the
displacement), else in ``reduce_measure`` over the values the pass stored (PCISPH's pressure pass, a block
per particle; -1 for an inactive particle: not counted). On the CPU a block is one thread: every particle
adds its own value in particle order, as the per-particle atomics did, so the sums are the same to the bit.
"""

from __future__ import annotations

import warp as wp


@wp.func
def add_block_measure(
    m: float, t: int, out: wp.array(dtype=float), sum_slot: int, count_slot: int, max_slot: int
):
    """The block's part of ``reduce_measure`` for thread t's measure m (-1: not counted): every thread of
    the block must call it (a tile reduction), lane 0 adds the block's sums."""
    counted = 0.0
    if m >= 0.0:
        counted = 1.0
    block_sum = wp.tile_sum(wp.tile(wp.max(m, 0.0)))
    block_count = wp.tile_sum(wp.tile(counted))
    block_max = wp.tile_max(wp.tile(m))
    if t % wp.block_dim() == 0:
        wp.atomic_add(out, sum_slot, block_sum[0])
        wp.atomic_add(out, count_slot, block_count[0])
        wp.atomic_max(out, max_slot, block_max[0])


@wp.kernel
def reduce_measure(
    measure: wp.array(dtype=float),
    state: wp.array(dtype=wp.int32),
    skip_slot: int,
    out: wp.array(dtype=float),
    sum_slot: int,
    count_slot: int,
    max_slot: int,
):
    """out[sum] += sum of the measures >= 0, out[count] += their number, out[max] = max(out[max], measures).
    Nothing when state[skip_slot] != 0 (the solver converged: the pass before wrote no measure)."""
    t = wp.tid()
    if state[skip_slot] != 0:
        return  # the same for every thread of the launch
    m = -1.0
    if t < measure.shape[0]:
        m = measure[t]
    add_block_measure(m, t, out, sum_slot, count_slot, max_slot)
