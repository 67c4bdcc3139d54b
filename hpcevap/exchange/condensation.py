"""Particle condensation: texels -> liquid particles at the Poisson seeds (paper §6.3; Algorithm 1 line 17),
and the wetting history's contact reset.

A seed s owns the disjoint texel set ``seed_texels[seed_texel_start[s]:seed_texel_start[s + 1]]`` (built by
the surface system). It emits when (i) its texels hold at least ``emit_weight * base_mass`` and (ii) none of
them touched liquid within ``exclusion`` seconds (texel_wet_time, §6.3: no back-and-forth between particles
and texture, and no emission under particles). The new particle takes min(sum m_t, base_mass) from the seed's
texels, each giving the same fraction of its water, and its mass is the float64 sum of exactly those takes.
Only mass that is there is taken, so "no special balance has to be calculated" (§6.3).

Slots: free slots (``particle_active == 0``) are ranked by a prefix sum, ready seeds likewise; the r-th
ready seed takes the r-th free slot while there are any (``hpcevap.exchange.scan``): deterministic, no host
read, no atomics on shared state. Seeds are disjoint, so the per-seed texel updates do not race.

A seed's texels are walked by a block of ``SEED_LANES`` threads on a GPU, one on the CPU (the serial order
there, and Warp's CPU blocks are one lane wide).
"""

from __future__ import annotations

import warp as wp

from hpcevap.exchange.texel_bins import TexelBins, bin_hi, bin_lo, box_bin, box_bins

SEED_LANES = 256
"""Threads per seed on a GPU."""


@wp.kernel
def mark_free_slots(particle_active: wp.array(dtype=wp.int32), flags: wp.array(dtype=wp.int32)):
    i = wp.tid()
    flags[i] = wp.where(particle_active[i] == 0, 1, 0)


@wp.kernel
def compact_free_slots(
    particle_active: wp.array(dtype=wp.int32),
    rank: wp.array(dtype=wp.int32),
    free_list: wp.array(dtype=wp.int32),
    free_count: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    if particle_active[i] == 0:
        free_list[rank[i] - 1] = i
    if i == rank.shape[0] - 1:
        free_count[0] = rank[i]


@wp.kernel
def mark_ready_seeds(
    seed_texel_start: wp.array(dtype=wp.int32),
    seed_texels: wp.array(dtype=wp.int32),
    texel_mass: wp.array(dtype=wp.float64),
    texel_wet_time: wp.array(dtype=wp.float32),
    threshold_mass: wp.float64,
    exclusion_s: float,
    flags: wp.array(dtype=wp.int32),
):
    """flags[s] = 1 when seed s is ready (module docstring). A block per seed (``SEED_LANES``): a seed owns
    ~40,000 texels of the SCA mirror, which one thread walked in 21.7 of the 27.0 ms of an sca_logo step
    on an H100."""
    s, lane = wp.tid()
    total = wp.float64(0.0)
    wet = int(0)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    for k in range(seed_texel_start[s] + lane, seed_texel_start[s + 1], wp.block_dim()):
        t = seed_texels[k]
        total += texel_mass[t]
        if texel_wet_time[t] < exclusion_s:
            wet = 1
    total = wp.tile_sum(wp.tile(total))[0]
    wet = wp.tile_max(wp.tile(wet))[0]
    if lane == 0:
        flags[s] = wp.where(wet == 0 and total >= threshold_mass and total > wp.float64(0.0), 1, 0)


@wp.kernel
def emit_particles(
    seed_x: wp.array(dtype=wp.vec3),
    seed_texel_start: wp.array(dtype=wp.int32),
    seed_texels: wp.array(dtype=wp.int32),
    ready_rank: wp.array(dtype=wp.int32),
    free_list: wp.array(dtype=wp.int32),
    free_count: wp.array(dtype=wp.int32),
    base_mass: wp.float64,
    texel_temperature: wp.array(dtype=wp.float32),
    texel_mass: wp.array(dtype=wp.float64),
    texel_wet_time: wp.array(dtype=wp.float32),
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_active: wp.array(dtype=wp.int32),
    emitted: wp.array(dtype=wp.int32),
):
    """A block per seed, as ``mark_ready_seeds``; a seed that is not ready (or finds no free slot) returns
    as a whole block."""
    s, lane = wp.tid()
    before = wp.where(s > 0, ready_rank[wp.max(s - 1, 0)], 0)
    if ready_rank[s] == before:
        return  # not ready
    r = before  # 0-based rank among the ready seeds
    if r >= free_count[0]:
        return  # no free slot left this step; the water stays in the texture
    start = seed_texel_start[s]
    stop = seed_texel_start[s + 1]
    total = wp.float64(0.0)
    for k in range(start + lane, stop, wp.block_dim()):
        total += texel_mass[seed_texels[k]]
    total = wp.tile_sum(wp.tile(total))[0]
    fraction = wp.min(base_mass / total, wp.float64(1.0))
    taken = wp.float64(0.0)
    heat = wp.float64(0.0)
    for k in range(start + lane, stop, wp.block_dim()):
        t = seed_texels[k]
        take = texel_mass[t]
        if fraction < wp.float64(1.0):
            take = take * fraction
        texel_mass[t] = texel_mass[t] - take
        taken += take
        heat += take * wp.float64(texel_temperature[t])
        texel_wet_time[t] = 0.0  # the new particle covers these texels
    sums = wp.tile_sum(wp.tile(wp.vec2d(taken, heat), preserve_type=True))[0]
    if lane == 0:
        slot = free_list[r]
        particle_x[slot] = seed_x[s]
        particle_v[slot] = wp.vec3(0.0)
        particle_mass[slot] = sums[0]
        particle_temperature[slot] = wp.float32(sums[1] / sums[0])  # the water's mass-weighted temperature
        particle_active[slot] = 1
        wp.atomic_add(emitted, 0, 1)


@wp.kernel
def wet_contact(
    bins: TexelBins,
    texel_x: wp.array(dtype=wp.vec3),
    particle_x: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    radius: float,
    texel_wet_time: wp.array(dtype=wp.float32),
):
    """Texels within ``radius`` of a liquid particle were just wetted: wet_time = 0 (§6.3, Wang et al. 2005).
    Every writer writes the same 0, so concurrent writes are benign. A block per particle
    (``texel_bins``)."""
    i, lane = wp.tid()
    if particle_active[i] == 0:
        return
    x = particle_x[i]
    lo = bin_lo(bins, x, radius)
    hi = bin_hi(bins, x, radius)
    for q in range(box_bins(lo, hi)):
        c = box_bin(bins, lo, hi, q)
        for k in range(bins.start[c] + lane, bins.start[c + 1], wp.block_dim()):
            t = bins.texel[k]
            if wp.length(texel_x[t] - x) <= radius:
                texel_wet_time[t] = 0.0
