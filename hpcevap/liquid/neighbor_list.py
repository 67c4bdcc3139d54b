"""Per-step neighbour lists of the liquid (Algorithm 1 line 3), shared by every neighbour pass of a step.

A hash-grid query visits 27 cells h wide and tests every particle in them (6.4x the support's volume); on
Warp's CPU back end, which runs a kernel on one thread, that search was most of each pass, and PCISPH ran it
twice per iteration. The lists are built once per step, right after the hash grid, from the positions x of
this step, out to the list radius R = (1 + SKIN_FRACTION) h (a Verlet skin): for each active particle i the
liquid neighbours j (active, i itself included) with |x_i - x_j| < h and the boundary particles b with
|x_i - x_b| < h, and apart from them those in the skin (h <= r < R). The liquid ones come from the hash
grid (cells R wide), the boundary ones from the static ``BoundaryCells``. The density (paper Eq. 6) is
computed in the same pass, and with it the kernel gradients at x that PCISPH's pressure acceleration (every
iteration), both DFSPH passes and the surface area reuse: m_j grad W_ij per list slot and, per particle,
their sum and the boundary's sum of psi_b grad W_ib (Akinci 2012's boundary pressure needs only that sum).
Every pass at x (heat, non-pressure forces, pressure acceleration, DFSPH, surface area) reads the pairs
inside h.

PCISPH evaluates its densities at the predicted positions x*, which move away from x within the step: by
dt v, and in an iteration that overshoots by much more (a droplet of 8 particles on a mirror, pulled together
by cohesion, gets a predicted jump of ~1.2 h into the mirror under it). A pair within h at x* was within
h + |x*_i - x_i| + |x*_j - x_j| at x, and a boundary particle within h of x*_i was within h + |x*_i - x_i|
of x_i: the pressure pass reads the lists while that bound stays inside R (``pcisph.py``: the largest
displacement of the last prediction is kept on the device), and otherwise searches the hash grid, or reads
x*_i's boundary cell, for that particle. Every pair inside h at x* counts, as with the grid queries before
the lists. With lists of the pairs inside h at x alone, the droplet falling onto the mirror lost the
mirror's density in those iterations and burst (docs/performance.md).

Storage is fixed at set-up (no allocation inside a step, one CUDA graph): ``max_liquid`` and
``max_boundary`` slots per particle, laid out slot-major (index[k * capacity + i]) so that consecutive GPU
threads read consecutive addresses; the pairs inside h fill a list's slots from the first, the skin's
from the last. The maxima are ``NEIGHBOUR_HEADROOM`` times the mean count inside R (``mean_neighbours``):
a liquid compressed by more than that does not occur at PCISPH's ~1 % compression. A neighbour that does
not fit is left out of the lists (it still counts in the density of this pass) and counted in
``overflow[0]``, written as the diagnostic ``neighbour_overflows``; the pressure pass's grid searches are
counted in ``overflow[1]`` (``neighbour_searches``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import warp as wp

from hpcevap.liquid.kernels import SphParams, cubic_grad, cubic_w

NEIGHBOUR_HEADROOM = 1.6
"""List slots per particle over the mean count inside the list radius (compression, disorder)."""

SKIN_FRACTION = 0.1
"""Verlet skin of the lists as a fraction of h: R = (1 + SKIN_FRACTION) h. Each pass over the lists costs
about R^3, a grid search a particle-iteration far more: at 0.1 the dam break (0.25 ms steps, its front at
1.2 m/s) needed no search in 300 steps, at 0.05 it searched 1.4 % of its densities (at 0.2 none, but every
pass cost more; docs/performance.md). A particle at the CFL bound (0.2 h a step) is searched."""

OVERFLOWS, SEARCHES = 0, 1
"""Slots of the lists' counter array: neighbours left out of full lists, pressure-pass grid searches."""


def list_radius(h: float) -> float:
    """R = (1 + SKIN_FRACTION) h, out to which the lists hold neighbours [m]."""
    return (1.0 + SKIN_FRACTION) * h


CELLS_PER_RADIUS = 2
"""Boundary cells per list radius (finer: fewer candidates a cell, more entries)."""
BOUNDARY_TABLE_LOAD = 4
"""Rows of the boundary cells' table per cell that holds a boundary particle (a power of two at least this
many times those: another such cell shares a row with one in this many)."""


def grid_dims(size_m: Sequence[float], h: float, most: int) -> tuple[int, int, int]:
    """Hash grid cells (h wide) per axis: enough to cover the domain and a support beyond each side (the
    boundary's inner layers), at most ``most``. Positions hash modulo the dimensions, so a grid smaller
    than the domain is still correct; a smaller one is faster to build (every build clears all cells) and
    to query (the cell lookups stay in cache)."""
    dims = [min(most, math.ceil(v / h) + 3) for v in size_m]
    return dims[0], dims[1], dims[2]


def mean_neighbours(spacing: float, radius: float) -> float:
    """Particles of volume spacing^3 within ``radius`` of one, on average (4/3 pi (radius / spacing)^3).

    A lattice's count jumps where a shell of it crosses the radius (at R = 2.2 s: 33, but 57 compressed
    by 2 %), so the slots follow the mean of a liquid at rest density instead."""
    return 4.0 / 3.0 * math.pi * (radius / spacing) ** 3


@wp.struct
class NeighbourLists:
    """Fixed-capacity neighbour lists of one step (module docstring)."""

    liquid_count: wp.array(dtype=wp.int32)
    """liquid neighbours of particle i within h stored (i itself included), slots 0 .. count - 1"""
    skin_count: wp.array(dtype=wp.int32)
    """liquid neighbours of i in the skin (h <= r < R) stored, in the last skin_count slots"""
    liquid_index: wp.array(dtype=wp.int32)
    """liquid neighbour k of i at [k * capacity + i]"""
    liquid_grad: wp.array(dtype=wp.vec3)
    """m_j grad_i W(x_i - x_j) of that neighbour (within h) at this step's positions [kg m-4]"""
    grad_sum: wp.array(dtype=wp.vec3)
    """sum over the stored liquid neighbours of m_j grad_i W_ij [kg m-4]"""
    boundary_grad_sum: wp.array(dtype=wp.vec3)
    """sum over the boundary particles within h of psi_b grad_i W_ib [kg m-4]"""
    boundary_count: wp.array(dtype=wp.int32)
    """boundary particles within h of particle i stored, slots 0 .. count - 1"""
    boundary_skin_count: wp.array(dtype=wp.int32)
    """boundary particles of i in the skin (h <= r < R) stored, in the last boundary_skin_count slots"""
    boundary_index: wp.array(dtype=wp.int32)
    """boundary particle k of i at [k * capacity + i] (an index into the layered boundary; the first
    ``rigid_count`` of those are the rigid surface samples)"""
    capacity: int
    max_liquid: int
    max_boundary: int
    radius: float
    """R, the list radius [m]"""
    skin: float
    """R - h [m]"""


@wp.struct
class BoundaryCells:
    """The rigids do not move: static cells R / 2 wide over the boundary's bounding box grown by R, and for
    each the boundary particles within R of any of its points, in a table of compressed rows (the row of
    cell c is ``index[start[c] .. start[c + 1] - 1]``). Cells hash into the table (Teschner et al. 2003's
    spatial hash, ``BOUNDARY_TABLE_LOAD`` rows per cell that holds any), so its size follows the boundary's
    surface, not its box: cells that share a row read each other's particles too, rejected on distance. A
    liquid particle reads its cell's row instead of a 27-cell hash-grid query, whose candidates on the dam
    break's layered walls are ~13 for each boundary particle within R (3.8 here); outside the box a
    particle reads none."""

    start: wp.array(dtype=wp.int32)
    index: wp.array(dtype=wp.int32)
    lo: wp.vec3
    inv_cell: float
    bx: int
    by: int
    bz: int
    """cells of the box per axis"""
    mask: int
    """rows - 1 (a power of two minus one)"""


@wp.func
def cell_hash(ix: int, iy: int, iz: int, mask: int) -> int:
    """Teschner et al. 2003: (ix p1 xor iy p2 xor iz p3) mod rows, in wrapping 32-bit arithmetic."""
    hsh = (
        (wp.uint32(ix) * wp.uint32(73856093))
        ^ (wp.uint32(iy) * wp.uint32(19349663))
        ^ (wp.uint32(iz) * wp.uint32(83492791))
    )
    return int(hsh & wp.uint32(mask))


def cell_hash_np(c: np.ndarray, mask: int) -> np.ndarray:
    """NumPy twin of ``cell_hash`` for integer cell coordinates c (..., 3)."""
    u = c.astype(np.uint32)
    hsh = (
        (u[..., 0] * np.uint32(73856093))
        ^ (u[..., 1] * np.uint32(19349663))
        ^ (u[..., 2] * np.uint32(83492791))
    )
    return (hsh & np.uint32(mask)).astype(np.int64)


@wp.func
def boundary_cell(m: BoundaryCells, x: wp.vec3) -> int:
    """The table row of x's cell, -1 outside the cells' box (no boundary particle within R there)."""
    c = (x - m.lo) * m.inv_cell
    if c[0] < 0.0 or c[1] < 0.0 or c[2] < 0.0:
        return -1
    ix, iy, iz = int(c[0]), int(c[1]), int(c[2])
    if ix >= m.bx or iy >= m.by or iz >= m.bz:
        return -1
    return cell_hash(ix, iy, iz, m.mask)


def boundary_cell_width(h: float) -> float:
    """Width of a boundary cell [m]: R / CELLS_PER_RADIUS."""
    return list_radius(h) / CELLS_PER_RADIUS


def table_rows(occupied: float) -> int:
    """Rows of the table for ``occupied`` cells that hold a boundary particle: a power of two."""
    return 1 << max(0, math.ceil(math.log2(max(BOUNDARY_TABLE_LOAD * occupied, 1.0))))


def boundary_cell_entries(cell: float, radius: float) -> float:
    """Cells within ``radius`` of a point, on average: the volume of a cell grown by the radius (Steiner:
    a^3 + 6 a^2 R + 3 pi a R^2 + 4/3 pi R^3) over a^3; entries per boundary particle (hpcevap/estimate.py)."""
    a, r = cell, radius
    return (a**3 + 6.0 * a * a * r + 3.0 * math.pi * a * r * r + 4.0 / 3.0 * math.pi * r**3) / a**3


def boundary_cells_bytes(
    rigid_particles: int, boundary_particles: int, rigid_spacing: float, h: float
) -> int:
    """Device bytes of the boundary cells (hpcevap/estimate.py): ``boundary_cell_entries`` int32 entries per
    boundary particle and a row start per table row. The cells that hold any lie within R of the rigids'
    surfaces (rigid_particles s_r^2 of area) or of the inner layers behind them (depth (layers - 1) s_r)."""
    cell, radius = boundary_cell_width(h), list_radius(h)
    entries = boundary_cell_entries(cell, radius) * boundary_particles
    depth = (boundary_particles / max(rigid_particles, 1) - 1.0) * rigid_spacing
    occupied = rigid_particles * rigid_spacing**2 * (2.0 * radius + depth + cell) / cell**3
    return int(4 * (table_rows(occupied) + 1) + 4 * math.ceil(entries))


def _sorted_unique(a: np.ndarray) -> np.ndarray:
    """np.unique of a 1-D integer array by sorting (NumPy 2's hash-based np.unique took 4 s for 9 M)."""
    a = np.sort(a)
    return a[np.concatenate([[True], a[1:] != a[:-1]])] if len(a) else a


def make_boundary_cells(boundary_x: np.ndarray | None, h: float, device: wp.context.Device) -> BoundaryCells:
    """The boundary cells of the particles ``boundary_x`` [m] (float32 positions, as on the device); none:
    an empty table. Built on the host at set-up."""
    m = BoundaryCells()
    radius = list_radius(h)
    cell = boundary_cell_width(h)
    if boundary_x is None or len(boundary_x) == 0:
        m.start = wp.zeros(2, dtype=wp.int32, device=device)
        m.index = wp.zeros(1, dtype=wp.int32, device=device)
        m.lo, m.inv_cell = wp.vec3(0.0), 1.0 / cell
        m.bx = m.by = m.bz = 1
        m.mask = 0
        return m
    xb = np.asarray(boundary_x, np.float32).astype(np.float64)
    lo = xb.min(0) - radius
    box = np.maximum(np.ceil((xb.max(0) + radius - lo) / cell).astype(np.int64), 1)
    # a float32 distance may round below the float64 one: a margin keeps each row a superset
    reach = radius * (1.0 + 1e-5) + 1e-9
    span = int(math.ceil(2.0 * reach / cell)) + 2
    cells, parts = [], []
    for k0 in range(0, len(xb), 8192):
        p = xb[k0 : k0 + 8192]
        # per axis: the span cells from the one at x - reach on, their gap to p (0 inside), in the box or not
        c = np.floor((p - reach - lo) / cell).astype(np.int64)[:, :, None] + np.arange(span)  # (n, 3, span)
        c_lo = lo[None, :, None] + c * cell
        gap = np.maximum(np.maximum(c_lo - p[:, :, None], p[:, :, None] - (c_lo + cell)), 0.0)
        gap2 = np.where((c >= 0) & (c < box[None, :, None]), gap * gap, np.inf)
        d2 = gap2[:, 0, :, None, None] + gap2[:, 1, None, :, None] + gap2[:, 2, None, None, :]
        n_idx, i, j, k = np.nonzero(d2 < reach * reach)
        cells.append(np.stack([c[n_idx, 0, i], c[n_idx, 1, j], c[n_idx, 2, k]], 1))
        parts.append(n_idx + k0)
    c, b = np.concatenate(cells), np.concatenate(parts)
    occupied = len(_sorted_unique((c[:, 2] * box[1] + c[:, 1]) * box[0] + c[:, 0]))
    rows = table_rows(occupied)
    # sorted by row, then particle; a particle near two cells that share a row is listed there once
    key = _sorted_unique(cell_hash_np(c, rows - 1) * len(xb) + b)
    row, b = np.divmod(key, len(xb))
    start = np.zeros(rows + 1, np.int64)
    np.cumsum(np.bincount(row, minlength=rows), out=start[1:])
    m.start = wp.array(start.astype(np.int32), dtype=wp.int32, device=device)
    m.index = wp.array(b.astype(np.int32), dtype=wp.int32, device=device)
    m.lo = wp.vec3(*lo)
    m.inv_cell = 1.0 / cell
    m.bx, m.by, m.bz = (int(v) for v in box)
    m.mask = rows - 1
    return m


def list_sizes(spacing: float, rigid_spacing: float | None, h: float) -> tuple[int, int]:
    """(max_liquid, max_boundary): list slots per particle (inside R); no boundary slots without rigids."""
    radius = list_radius(h)
    max_liquid = math.ceil(NEIGHBOUR_HEADROOM * mean_neighbours(spacing, radius))
    max_boundary = 0
    if rigid_spacing:
        max_boundary = math.ceil(NEIGHBOUR_HEADROOM * mean_neighbours(rigid_spacing, radius))
    return max_liquid, max_boundary


def list_bytes_per_slot(spacing: float, rigid_spacing: float | None, h: float) -> int:
    """Device bytes of the lists per particle slot (hpcevap/estimate.py): counts, sums, index and grad."""
    max_liquid, max_boundary = list_sizes(spacing, rigid_spacing, h)
    return 4 * 4 + 2 * 12 + max_liquid * (4 + 12) + max_boundary * 4


def make_lists(
    capacity: int, spacing: float, rigid_spacing: float | None, h: float, device: wp.context.Device
) -> NeighbourLists:
    """Lists for ``capacity`` particles of ``spacing`` with support h; no boundary slots without rigids."""
    max_liquid, max_boundary = list_sizes(spacing, rigid_spacing, h)
    nl = NeighbourLists()
    nl.liquid_count = wp.zeros(capacity, dtype=wp.int32, device=device)
    nl.skin_count = wp.zeros(capacity, dtype=wp.int32, device=device)
    nl.liquid_index = wp.zeros(capacity * max_liquid, dtype=wp.int32, device=device)
    nl.liquid_grad = wp.zeros(capacity * max_liquid, dtype=wp.vec3, device=device)
    nl.grad_sum = wp.zeros(capacity, dtype=wp.vec3, device=device)
    nl.boundary_grad_sum = wp.zeros(capacity, dtype=wp.vec3, device=device)
    nl.boundary_count = wp.zeros(capacity, dtype=wp.int32, device=device)
    nl.boundary_skin_count = wp.zeros(capacity, dtype=wp.int32, device=device)
    nl.boundary_index = wp.zeros(max(capacity * max_boundary, 1), dtype=wp.int32, device=device)
    nl.capacity = capacity
    nl.max_liquid = max_liquid
    nl.max_boundary = max_boundary
    nl.radius = list_radius(h)
    nl.skin = nl.radius - h
    return nl


@wp.func
def liquid_neighbour(nl: NeighbourLists, i: int, k: int) -> int:
    return nl.liquid_index[k * nl.capacity + i]


@wp.func
def skin_neighbour(nl: NeighbourLists, i: int, k: int) -> int:
    """Skin neighbour k (0 .. skin_count - 1) of i, stored from the last slot down."""
    return nl.liquid_index[(nl.max_liquid - 1 - k) * nl.capacity + i]


@wp.func
def boundary_neighbour(nl: NeighbourLists, i: int, k: int) -> int:
    return nl.boundary_index[k * nl.capacity + i]


@wp.func
def boundary_skin_neighbour(nl: NeighbourLists, i: int, k: int) -> int:
    """Boundary skin neighbour k (0 .. boundary_skin_count - 1) of i, stored from the last slot down."""
    return nl.boundary_index[(nl.max_boundary - 1 - k) * nl.capacity + i]


@wp.kernel
def build_density_kernel(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    boundary_x: wp.array(dtype=wp.vec3),
    boundary_psi: wp.array(dtype=float),
    params: SphParams,
    cells: BoundaryCells,
    nl: NeighbourLists,
    overflow: wp.array(dtype=wp.int32),
    particle_density: wp.array(dtype=float),
):
    """Lists of this step and rho_i = sum_j m_j W_ij + sum_b psi_b W_ib (paper Eq. 6, Akinci 2012). Threads
    take the particles in the grid's cell order (``hash_grid_point_id``): a warp's queries then read the same
    few cells instead of 32 scattered ones. Each particle's lists and sums are the same, whichever thread
    computes them."""
    i = wp.hash_grid_point_id(grid, wp.tid())
    if particle_active[i] == 0:
        nl.liquid_count[i] = 0
        nl.skin_count[i] = 0
        nl.boundary_count[i] = 0
        nl.boundary_skin_count[i] = 0
        nl.grad_sum[i] = wp.vec3(0.0)
        nl.boundary_grad_sum[i] = wp.vec3(0.0)
        particle_density[i] = params.rest_density
        return
    h = params.h
    xi = particle_x[i]
    rho = wp.float32(0.0)
    gsum = wp.vec3(0.0)
    c = wp.int32(0)
    cs = wp.int32(0)
    lost = wp.int32(0)
    radius2 = nl.radius * nl.radius
    q = wp.hash_grid_query(grid, xi, nl.radius)
    j = wp.int32(0)
    while wp.hash_grid_query_next(q, j):
        xij = xi - particle_x[j]
        r2 = wp.dot(xij, xij)
        # most candidates of the 27 cells lie beyond R: rejected on r^2, before the square root
        if r2 < radius2:
            if particle_active[j] != 0:
                r = wp.sqrt(r2)
                if r < h:
                    m_j = float(particle_mass[j])
                    rho += m_j * cubic_w(r, h)
                    if c + cs < nl.max_liquid:
                        grad = m_j * cubic_grad(xij, r, h)
                        nl.liquid_index[c * nl.capacity + i] = j
                        nl.liquid_grad[c * nl.capacity + i] = grad
                        gsum += grad
                        c += 1
                    else:
                        lost += 1
                elif c + cs < nl.max_liquid:
                    nl.liquid_index[(nl.max_liquid - 1 - cs) * nl.capacity + i] = j
                    cs += 1
                else:
                    lost += 1
    nl.liquid_count[i] = c
    nl.skin_count[i] = cs
    nl.grad_sum[i] = gsum
    bsum = wp.vec3(0.0)
    cb = wp.int32(0)
    cbs = wp.int32(0)
    cell = wp.where(params.has_rigid != 0, boundary_cell(cells, xi), -1)
    if cell >= 0:
        for k in range(cells.start[cell], cells.start[cell + 1]):
            b = cells.index[k]
            xib = xi - boundary_x[b]
            r2 = wp.dot(xib, xib)
            if r2 < radius2:
                r = wp.sqrt(r2)
                if r < h:
                    rho += boundary_psi[b] * cubic_w(r, h)
                    bsum += boundary_psi[b] * cubic_grad(xib, r, h)
                    if cb + cbs < nl.max_boundary:
                        nl.boundary_index[cb * nl.capacity + i] = b
                        cb += 1
                    else:
                        lost += 1
                elif cb + cbs < nl.max_boundary:
                    nl.boundary_index[(nl.max_boundary - 1 - cbs) * nl.capacity + i] = b
                    cbs += 1
                else:
                    lost += 1
    nl.boundary_count[i] = cb
    nl.boundary_skin_count[i] = cbs
    nl.boundary_grad_sum[i] = bsum
    if lost > 0:
        wp.atomic_add(overflow, OVERFLOWS, lost)
    particle_density[i] = rho
