"""Static bins of the texels, for the queries of the liquid particles that read the texels around them:
the wetting contact (Algorithm 1 line 17, ``condensation.wet_contact``) and the path force (line 19).

Texels sit on rigids, and rigids do not move (§4.4), so the texels are binned once at set-up: a uniform grid
of cubic bins of edge h (the largest query radius) over the texels' bounding box, and per bin the ids of its
texels in ascending order (compressed sparse rows). A query of radius r <= h visits the bins that overlap
the box [x - r, x + r], at most 3 x 3 x 3 of them.

A block of ``texel_lanes`` threads per particle (a warp, ``launch.WARP_LANES``, on a GPU; one on the CPU,
Warp's CPU blocks are one lane wide): lane l takes the texels l, l + B, ... of each bin, and ``tile_sum``
adds the lanes. With a thread per particle each walked the ~800 texels a drop particle has in reach one
dependent load after another, and 1,213 such threads could not hide the latency: the path force took 1.3
ms (drop) and 3.5 ms (glass) a step on an H100, the wetting contact 0.45 and 0.84 ms. A hash grid rebuilt
each step would also be one more grid for ``hashgrid`` to restore between replays; these bins never
change.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.launch import WARP_LANES, one_lane

MAX_BINS = 1 << 24
"""Bins at most (64 MiB of starts): the edge grows past the query radius before the grid gets larger."""


@wp.struct
class TexelBins:
    origin: wp.vec3
    inv_h: float
    nx: int
    ny: int
    nz: int
    start: wp.array(dtype=wp.int32)
    """(bins + 1,) the first entry of each bin in ``texel``"""
    texel: wp.array(dtype=wp.int32)
    """texel ids, bin by bin, ascending within a bin"""


def build_texel_bins(texel_x: np.ndarray, radius: float, device: wp.context.Device) -> TexelBins:
    """Bins of edge >= ``radius`` [m] over the texel positions ``texel_x`` (n, 3)."""
    b = TexelBins()
    x = np.asarray(texel_x, dtype=np.float64).reshape(-1, 3)
    lo = x.min(axis=0) if len(x) else np.zeros(3)
    extent = (x.max(axis=0) - lo) if len(x) else np.zeros(3)
    h = max(float(radius), 1e-12)
    while np.prod(np.floor(extent / h).astype(np.int64) + 1) > MAX_BINS:
        h *= 2.0
    n = (np.floor(extent / h).astype(np.int64) + 1).astype(int)
    ijk = np.clip(np.floor((x - lo) / h).astype(np.int64), 0, n - 1)
    flat = (ijk[:, 0] * n[1] + ijk[:, 1]) * n[2] + ijk[:, 2]
    order = np.argsort(flat, kind="stable")
    counts = np.bincount(flat, minlength=int(np.prod(n)))
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    b.origin = wp.vec3(*lo.astype(np.float32))
    b.inv_h = 1.0 / h
    b.nx, b.ny, b.nz = (int(v) for v in n)
    b.start = wp.array(start, dtype=wp.int32, device=device)
    b.texel = wp.array(np.append(order, 0).astype(np.int32), dtype=wp.int32, device=device)
    return b


def texel_lanes(device: wp.context.Device) -> int:
    """Threads per particle of the texel queries: a warp on a GPU whatever the particle count (a drop
    particle has ~800 texels in reach, ~25 a lane; ``launch.item_lanes`` would give the glass's 260,000
    particles one thread each), one where a block has one lane (``launch.one_lane``)."""
    return 1 if one_lane(device) else WARP_LANES


@wp.func
def bin_lo(b: TexelBins, x: wp.vec3, r: float) -> wp.vec3i:
    """The lowest bin (per axis) that the box [x - r, x + r] overlaps, clamped into the grid."""
    q = (x - wp.vec3(r) - b.origin) * b.inv_h
    return wp.vec3i(
        wp.max(int(wp.floor(q[0])), 0), wp.max(int(wp.floor(q[1])), 0), wp.max(int(wp.floor(q[2])), 0)
    )


@wp.func
def bin_hi(b: TexelBins, x: wp.vec3, r: float) -> wp.vec3i:
    """The highest bin (per axis) that the box [x - r, x + r] overlaps, clamped into the grid (below
    ``bin_lo`` on an axis where the box misses the grid: no bin is visited)."""
    q = (x + wp.vec3(r) - b.origin) * b.inv_h
    return wp.vec3i(
        wp.min(int(wp.floor(q[0])), b.nx - 1),
        wp.min(int(wp.floor(q[1])), b.ny - 1),
        wp.min(int(wp.floor(q[2])), b.nz - 1),
    )


@wp.func
def box_bins(lo: wp.vec3i, hi: wp.vec3i) -> int:
    """How many bins the box from ``bin_lo`` to ``bin_hi`` holds (0 where it misses the grid)."""
    n = wp.max(hi[0] - lo[0] + 1, 0) * wp.max(hi[1] - lo[1] + 1, 0) * wp.max(hi[2] - lo[2] + 1, 0)
    return n


@wp.func
def box_bin(b: TexelBins, lo: wp.vec3i, hi: wp.vec3i, q: int) -> int:
    """The flat index of the q-th bin of the box (z fastest)."""
    sy = hi[1] - lo[1] + 1
    sz = hi[2] - lo[2] + 1
    bx = lo[0] + q // (sy * sz)
    by = lo[1] + (q // sz) % sy
    bz = lo[2] + q % sz
    return (bx * b.ny + by) * b.nz + bz
