"""Neighbourhoods between surfels (liquid particles, rigid particles, texels) and air cells (paper §4.4).

Every surfel s exchanges with the 8 cell centres around it, weighted by the trilinear interpolation weights
alpha_sc of its position (Eqs. 14, 15; §6.1 "trilinear interpolation of cell quantities at x_s"). A pair is a
slot ``s * PAIRS + k``: ``pair_cell`` holds the flat cell index ``(i * ny + j) * nz + k`` or -1,
``pair_weight`` the float64 weight. Only air cells (``cell_flag == 0``) take part; the weights of the air
cells left are renormalised to sum to one, and a surfel with no air cell near it has all weights zero (it
touches no air: an interior particle, or a texel buried in a solid cell).

A liquid particle's own cell is always a liquid cell (Algorithm 1 line 7 marks every cell that holds one),
so whether its trilinear stencil reaches an air cell depends on where inside that cell it sits: a surface
particle in the inner half of the outermost liquid cell sees only liquid (or solid) cells. Without a
fallback such a particle neither evaporates (Eq. 12) nor exchanges heat (Eq. 14), and a free drop loses
between 68 and 100 % of its Eq. 12 rate depending only on where the grid lines fall. So, as texels do
(their second stencil one cell out), a particle whose 8 stencil cells hold no air cell falls back to the
nearest air cells: those of the 4 x 4 x 4 block around it (its stencil grown by one cell on every side)
weighted by the trilinear tent of twice the cell edge, w_c = prod_axes max(0, 1 - |g - c| / 2) in cell
units, the 8 largest kept and renormalised to sum to one. That tent is continuous in x_s and vanishes on the
block's boundary, so cells enter and leave the fallback stencil with zero weight; its weights are the
trilinear weights of a grid twice as coarse, i.e. still an interpolation of cell quantities at x_s (§6.1).
Every surface particle within about one cell of air therefore exchanges with it, wherever the grid lies.

Liquid particles move, so their pairs are rebuilt every step on the device (``particle_cell_pairs``). Rigid
particles and texels are static (§4.4: "calculated only once"): their geometric stencil is set up once on the
host (``static_stencil``) and only re-masked (``mask_static_pairs``) in steps whose cell flags differ from
those of the last masking (``flags_changed``), because liquid cells move; the masked pairs are a function of
the static stencils and the flags alone, so in a step with the same flags they are the same.
A texel sits exactly on the rigid's surface, so its stencil can fall entirely into solid cells; the host
therefore also stores a second stencil one cell edge out along the outward normal, used when the first has no
air cell. Cells whose centre lies behind the surfel (on the rigid's other side) are left out of both.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.air.grid import AIR, unflat_cell
from hpcevap.air.sampling import AirGridView

PAIRS = 8
"""Cells per surfel: the 2 x 2 x 2 trilinear stencil."""


@wp.func
def flat_cell(i: int, j: int, k: int, ny: int, nz: int) -> int:
    return (i * ny + j) * nz + k


@wp.func
def wide_tent(d: float) -> wp.float64:
    """Trilinear tent of half-width 2 (cell units): the hat function of a grid twice as coarse."""
    return wp.max(wp.float64(1.0) - wp.float64(wp.abs(d)) * wp.float64(0.5), wp.float64(0.0))


@wp.func
def nearest_air_cells(
    g: wp.vec3,
    i0: int,
    j0: int,
    k0: int,
    air: AirGridView,
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    base: int,
) -> wp.float64:
    """Fallback of a particle whose trilinear stencil has no air cell (module docstring): the air cells of the
    4 x 4 x 4 block (i0 - 1 .. i0 + 2 per axis) weighted by the wide tent, the PAIRS largest kept in the
    particle's slots (which hold -1 / 0 on entry). Returns the sum of the kept weights (0: no air near)."""
    for a in range(4):
        for b in range(4):
            for e in range(4):
                i = i0 - 1 + a
                j = j0 - 1 + b
                k = k0 - 1 + e
                if i >= 0 and j >= 0 and k >= 0 and i < air.nx and j < air.ny and k < air.nz:
                    if air.cell_flag[i, j, k] == AIR:
                        w = (
                            wide_tent(g[0] - float(i))
                            * wide_tent(g[1] - float(j))
                            * wide_tent(g[2] - float(k))
                        )
                        # Replace the lightest kept slot (an empty slot weighs 0); strict > keeps the scan
                        # order's first of equal weights, so the choice is deterministic.
                        low = int(0)  # noqa: UP018 (Warp: a variable changed inside a loop must not be a literal)
                        for n in range(1, PAIRS):
                            if pair_weight[base + n] < pair_weight[base + low]:
                                low = n
                        if w > pair_weight[base + low]:
                            pair_cell[base + low] = flat_cell(i, j, k, air.ny, air.nz)
                            pair_weight[base + low] = w
    total = wp.float64(0.0)
    for n in range(PAIRS):
        total += pair_weight[base + n]
    return total


@wp.kernel
def mark_air_near(cell_flag: wp.array3d(dtype=wp.int32), air_near: wp.array3d(dtype=wp.int32)):
    """air_near = 1 where the 3 x 3 x 3 cells around a cell hold an air cell: the 4 x 4 x 4 block of
    ``nearest_air_cells`` is the union of those of its 8 stencil cells, so a particle none of whose stencil
    cells is marked (deep in the liquid) has no air cell in it and skips the 64 reads."""
    i, j, k = wp.tid()
    near = 0
    for a in range(3):
        for b in range(3):
            for c in range(3):
                ii = i - 1 + a
                jj = j - 1 + b
                kk = k - 1 + c
                if ii >= 0 and jj >= 0 and kk >= 0:
                    if ii < cell_flag.shape[0] and jj < cell_flag.shape[1] and kk < cell_flag.shape[2]:
                        if cell_flag[ii, jj, kk] == AIR:
                            near = 1
    air_near[i, j, k] = near


@wp.kernel
def particle_cell_pairs(
    particle_x: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    air: AirGridView,
    air_near: wp.array3d(dtype=wp.int32),
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
):
    """Algorithm 1 line 12, particles <-> grid: trilinear weights over the 8 surrounding air-cell centres, or
    the nearest air cells when none of the 8 is air (``nearest_air_cells``) and one is near air
    (``mark_air_near``; otherwise that search would find none)."""
    p = wp.tid()
    base = p * PAIRS
    total = wp.float64(0.0)
    near = int(0)  # noqa: UP018 (Warp: a variable changed inside a loop must not be a literal)
    g = (particle_x[p] - air.origin) / air.h - wp.vec3(0.5, 0.5, 0.5)
    i0 = int(wp.floor(g[0]))
    j0 = int(wp.floor(g[1]))
    k0 = int(wp.floor(g[2]))
    fx = wp.float64(g[0] - float(i0))
    fy = wp.float64(g[1] - float(j0))
    fz = wp.float64(g[2] - float(k0))
    one = wp.float64(1.0)
    for n in range(PAIRS):
        di = n & 1
        dj = (n >> 1) & 1
        dk = (n >> 2) & 1
        i = i0 + di
        j = j0 + dj
        k = k0 + dk
        cell = -1
        w = wp.float64(0.0)
        if (
            particle_active[p] != 0
            and i >= 0
            and j >= 0
            and k >= 0
            and i < air.nx
            and j < air.ny
            and k < air.nz
        ):
            near = near | air_near[i, j, k]
            if air.cell_flag[i, j, k] == AIR:
                wx = wp.where(di == 1, fx, one - fx)
                wy = wp.where(dj == 1, fy, one - fy)
                wz = wp.where(dk == 1, fz, one - fz)
                w = wx * wy * wz
                if w > wp.float64(0.0):
                    cell = flat_cell(i, j, k, air.ny, air.nz)
        pair_cell[base + n] = cell
        pair_weight[base + n] = w
        total += w
    if total <= wp.float64(0.0) and near != 0:
        total = nearest_air_cells(g, i0, j0, k0, air, pair_cell, pair_weight, base)
    for n in range(PAIRS):
        if total > wp.float64(0.0):
            pair_weight[base + n] = pair_weight[base + n] / total
        else:
            pair_cell[base + n] = -1
            pair_weight[base + n] = wp.float64(0.0)


@wp.kernel
def mask_static_pairs(
    stencil_cell: wp.array(dtype=wp.int32),
    stencil_weight: wp.array(dtype=wp.float64),
    air: AirGridView,
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
):
    """Algorithm 1 line 12 for static surfels: keep the air cells of the stencil at x_s (or, if it has none,
    of the one a cell out along the normal) and renormalise. Stencils hold 2 * PAIRS entries per surfel."""
    s = wp.tid()
    for pass_ in range(2):
        src = (s * 2 + pass_) * PAIRS
        total = wp.float64(0.0)
        for n in range(PAIRS):
            c = stencil_cell[src + n]
            w = wp.float64(0.0)
            if c >= 0:
                ijk = unflat_cell(c, air.ny, air.nz)
                if air.cell_flag[ijk[0], ijk[1], ijk[2]] == AIR:
                    w = stencil_weight[src + n]
            pair_cell[s * PAIRS + n] = wp.where(w > wp.float64(0.0), c, -1)
            pair_weight[s * PAIRS + n] = w
            total += w
        if total > wp.float64(0.0):
            for n in range(PAIRS):
                pair_weight[s * PAIRS + n] = pair_weight[s * PAIRS + n] / total
            return
    # Neither stencil touches air: pair_cell is all -1 and the weights are zero from the second pass.


def _trilinear_stencil(x: np.ndarray, origin: np.ndarray, h: float, shape: tuple[int, int, int]):
    g = (x - origin) / h - 0.5
    i0 = np.floor(g).astype(np.int64)
    f = g - i0
    n = x.shape[0]
    cells = np.full((n, PAIRS), -1, dtype=np.int32)
    weights = np.zeros((n, PAIRS), dtype=np.float64)
    for k in range(PAIRS):
        d = np.array([k & 1, (k >> 1) & 1, (k >> 2) & 1])
        idx = i0 + d
        w = np.prod(np.where(d == 1, f, 1.0 - f), axis=1)
        inside = np.all((idx >= 0) & (idx < np.asarray(shape)), axis=1) & (w > 0.0)
        flat = (idx[:, 0] * shape[1] + idx[:, 1]) * shape[2] + idx[:, 2]
        cells[:, k] = np.where(inside, flat, -1)
        weights[:, k] = np.where(inside, w, 0.0)
    return cells, weights


def static_stencil(
    x: np.ndarray, normal: np.ndarray, origin, h: float, shape: tuple[int, int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Host set-up of the two stencils of static surfels (§4.4, once): at x and at x + h n.

    Returns (cells int32, weights float64), each of length ``len(x) * 2 * PAIRS``, laid out
    ``[s][stencil][corner]`` for ``mask_static_pairs``.
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    normal = np.asarray(normal, dtype=np.float64).reshape(-1, 3)
    origin = np.asarray(origin, dtype=np.float64).reshape(3)
    c0, w0 = _trilinear_stencil(x, origin, h, shape)
    c1, w1 = _trilinear_stencil(x + h * normal, origin, h, shape)
    # A surfel exchanges only with air in front of its surface: a cell whose centre lies behind it is on the
    # rigid's other side (through a wall thinner than a cell: the glass's inner wall under the liquid paired
    # with the stream outside and gathered half the water per area of the outer wall).
    for c, w in ((c0, w0), (c1, w1)):
        ijk = np.stack(np.unravel_index(np.maximum(c, 0), shape), axis=-1)
        centre = origin + (ijk + 0.5) * h
        behind = np.einsum("skd,sd->sk", centre - x[:, None, :], normal) < -1.0e-9 * h
        c[behind] = -1
        w[behind] = 0.0
    cells = np.stack([c0, c1], axis=1).reshape(-1)
    weights = np.stack([w0, w1], axis=1).reshape(-1)
    return cells.astype(np.int32), weights
