"""Geometric multigrid V-cycle as the preconditioner of the PCG (MGPCG; McAdams, Sifakis & Teran 2010).

Hierarchy. Level 0 is the air grid; level l + 1 halves every axis (ceil), as long as every axis of level l
has at least 4 cells. A coarse cell is air when any of its (up to 8) children is air, recomputed at each
solve because liquid cells move; a coarse cell's domain side is open (Dirichlet p = 0) when a child air
cell's side there is open (static, from the face types). The coarse operators are rediscretised: the same
7-point form as level 0 with c1 / 4^l (cell edge 2^l h), each face weighted by the mean weight of the 2 x 2
finer faces it is made of (level 0: 1 between two air cells, else 0). A thin wall (the glass, the plate)
so stays a wall at every level instead of vanishing into coarse cells that are air on both sides; the
operators stay symmetric and semi-definite (weighted graph Laplacians). Measured on the CPU, glass at
32^3: 12 -> 10 PCG iterations; humid_box (no solids) unchanged.

Open faces. Level 0 sets p = 0 at the ghost cell's centre, h / 2 outside an open face (weight 1, as a
neighbour at distance h). A coarse cell of edge H = 2^l h has its centre H / 2 inside the face, so the same
p = 0 point lies (H + h) / 2 from it: the face weighs H / ((H + h) / 2) = 2 / (1 + 2^-l) of a face between
two cells of that level. Rediscretised with weight 1, the coarse problem's p = 0 would move H / 2 outside
the face, level by level, and the coarse correction of the smooth modes that the open faces set would be
off: sca_logo_tex (open x faces and a nozzle, 64^3, CPU) from p = 0 needed 21 PCG iterations with weight 1
and 16 with this one (the closed drop box: 10).

Transfers (cell-centred). Prolongation P is trilinear: per axis a fine cell takes 3/4 of its parent and 1/4
of the parent's neighbour on its side (all of it from the parent where that neighbour lies outside the
grid); restriction is R = P^T / 8 computed with the very same weights, so it is the exact transpose up to
scale. Trilinear P with its transpose has transfer orders 2 + 2 > 2, enough for a Poisson V-cycle to
converge at a rate independent of h (Trottenberg, Oosterlee & Schueller 2001, §2.7, §5.3.4).

Smoother. Red-black Gauss-Seidel: ``sweeps`` red-then-black passes before the coarse correction and as
many black-then-red passes after it (the adjoint order); at the coarsest level, from z = 0, red, then k
times black and red: the palindrome R (B R)^k is symmetric Gauss-Seidel in red-black order (a black half
sweep twice in a row is the same as once, so forward R B and backward B R join to R B R). With R = c P^T,
symmetric coarse operators and an adjoint pair of smoothers the V-cycle is a symmetric positive definite
linear operator, which is what CG needs of a preconditioner (Tatebe 1993). Every kernel returns at once
when the PCG has converged (``state[0]``), so a fixed-count loop stays valid.

Launches (the step is a CUDA graph of small kernels, so their count sets its time at 64^3; a fused kernel
that redoes its neighbours' work, though, costs more than the launch it saves). Each level's diagonal, 0
off its unknowns, is computed once per solve, and z is kept 0 off the unknowns, so a sweep reads no cell
flags. ``residual`` writes r - A z on the red cells only (the black half sweep just before solved the
black rows, so their residual is zero) and the restriction gathers it: a restriction computing it would
evaluate each fine residual for each of the 8 coarse cells whose taps reach it. The restriction also does
the coarse level's first half sweep from z = 0, which reads only the cell's own r. ``prolong`` adds the
coarse correction P e on the red cells only (the black half sweep that follows reads only those and
overwrites its own without reading them): a sweep adding it on the fly would evaluate P e at each of its 6
neighbours. The last half sweep on level 0 also sums the PCG's r.z (``smooth_dot``). With one sweep a
V-cycle costs 7 launches on level 0, 6 on each further level but the coarsest, 2 k there (33 at 64^3); the
PCG iteration 4 besides the V-cycle.

Fused coarse levels. The levels below level 0 of at most ``FUSED_CELLS`` cells (8^3 and coarser at 64^3)
run in one launch of one block (``fused_cycle``): the same passes in the same order, the block's threads
striding each level's cells and synchronising between passes. Those levels are a few hundred cells, so
each of their launches costs its latency, not its bytes; at 64^3 with two sweeps the V-cycle goes from 53
launches to 31. The V-cycle is the same to the bit (a half sweep's cells depend only on the other color).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.air.grid import AIR, FACE_OPEN, SOLID, clear_flag, flags_changed, is_air, padded_cell, shifted
from hpcevap.air.pcg import SevenPointOperator, red_from_zero, set_operator
from hpcevap.launch import BLOCK, KernelLauncher, one_lane, padded


@wp.func
def weight_1d(i: int, c: int, nc: int) -> wp.float64:
    """P weight of coarse index c for fine index i along one axis (nc coarse cells)."""
    ic = i // 2
    other = ic + 1
    if i % 2 == 0:
        other = ic - 1
    if other < 0 or other >= nc:
        other = ic
    w = wp.float64(0.0)
    if ic == c:
        w += wp.float64(0.75)
    if other == c:
        w += wp.float64(0.25)
    return w


@wp.func
def taps(c: int, nf: int, nc: int) -> wp.vec4d:
    """P weights of coarse index c for the fine indices 2c - 1 .. 2c + 2 along one axis (0 off the grid)."""
    w = wp.vec4d()
    for a in range(4):
        i = 2 * c - 1 + a
        if i >= 0 and i < nf:
            w[a] = weight_1d(i, c, nc)
    return w


@wp.func
def prolonged(coarse: wp.array3d(dtype=wp.float64), i: int, j: int, k: int) -> wp.float64:
    """(P e)_i: per axis the parent i // 2 and its neighbour on the fine cell's side; a neighbour outside the
    grid is skipped, and weight_1d then gives the parent the whole weight (the rule restriction uses)."""
    s = wp.float64(0.0)
    nx = coarse.shape[0]
    ny = coarse.shape[1]
    nz = coarse.shape[2]
    sx = wp.where(i % 2 == 0, -1, 1)
    sy = wp.where(j % 2 == 0, -1, 1)
    sz = wp.where(k % 2 == 0, -1, 1)
    wy = wp.vec2d(weight_1d(j, j // 2, ny), weight_1d(j, j // 2 + sy, ny))
    wz = wp.vec2d(weight_1d(k, k // 2, nz), weight_1d(k, k // 2 + sz, nz))
    for a in range(2):
        I = i // 2 + a * sx
        if I < 0 or I >= nx:
            continue
        wx = weight_1d(i, I, nx)
        for b in range(2):
            J = j // 2 + b * sy
            if J < 0 or J >= ny:
                continue
            wxy = wx * wy[b]
            for c in range(2):
                K = k // 2 + c * sz
                if K < 0 or K >= nz:
                    continue
                s += wxy * wz[c] * coarse[I, J, K]
    return s


@wp.kernel
def coarsen_flags(fine_flag: wp.array3d(dtype=wp.int32), coarse_flag: wp.array3d(dtype=wp.int32)):
    """Coarse cell is air when any child is air (else solid: not an unknown at that level)."""
    I, J, K = wp.tid()
    out = SOLID
    for a in range(2):
        for b in range(2):
            for c in range(2):
                if is_air(fine_flag, wp.vec3i(2 * I + a, 2 * J + b, 2 * K + c)):
                    out = AIR
    coarse_flag[I, J, K] = out


@wp.kernel
def level_diagonal(
    op: SevenPointOperator,
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    open_weight: wp.float64,
    diag: wp.array3d(dtype=wp.float64),
):
    """The diagonal of the level's operator, c0 + c1 (sum of its face weights + open faces), 0 for a cell that
    is not an unknown: not air, or an air cell whose row is zero (no conducting face, no open face, c0 = 0).
    The V-cycle leaves such a cell out (z = 0, residual 0); smoothing it with a stand-in diagonal while the
    residual used the zero row made M unsymmetric (measured |<M a, b> - <a, M b>| ~ 1e-4 relative on random
    solids)."""
    i, j, k = wp.tid()
    d = wp.float64(0.0)
    if op.cell_flag[i, j, k] == AIR:
        n = wp.float64(
            wx[i, j, k] + wx[i + 1, j, k] + wy[i, j, k] + wy[i, j + 1, k] + wz[i, j, k] + wz[i, j, k + 1]
        )
        if op.dirichlet != 0:
            n += open_weight * wp.float64(op.open_count[i, j, k])
        d = op.c0 + op.c1 * n
    diag[i, j, k] = d


@wp.func
def neighbour_sum(
    z: wp.array3d(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    weighted: int,
    i: int,
    j: int,
    k: int,
) -> wp.float64:
    """sum_nb w_f z_nb over the six faces of cell (i, j, k). On level 0 (``weighted`` = 0) every w_f between
    two air cells is 1, and z is 0 on every cell that is not an unknown (each half sweep writes it so), so
    the plain sum over the neighbours inside the grid is the same number without reading the weights."""
    s = wp.float64(0.0)
    if weighted == 0:
        if i > 0:
            s += z[i - 1, j, k]
        if i + 1 < z.shape[0]:
            s += z[i + 1, j, k]
        if j > 0:
            s += z[i, j - 1, k]
        if j + 1 < z.shape[1]:
            s += z[i, j + 1, k]
        if k > 0:
            s += z[i, j, k - 1]
        if k + 1 < z.shape[2]:
            s += z[i, j, k + 1]
        return s
    if i > 0:
        s += wp.float64(wx[i, j, k]) * z[i - 1, j, k]
    if i + 1 < z.shape[0]:
        s += wp.float64(wx[i + 1, j, k]) * z[i + 1, j, k]
    if j > 0:
        s += wp.float64(wy[i, j, k]) * z[i, j - 1, k]
    if j + 1 < z.shape[1]:
        s += wp.float64(wy[i, j + 1, k]) * z[i, j + 1, k]
    if k > 0:
        s += wp.float64(wz[i, j, k]) * z[i, j, k - 1]
    if k + 1 < z.shape[2]:
        s += wp.float64(wz[i, j, k + 1]) * z[i, j, k + 1]
    return s


@wp.kernel
def face_weights(
    cell_flag: wp.array3d(dtype=wp.int32),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
):
    """Level 0: weight 1 on a face between two air cells, else 0. Launched over (nx + 1, ny + 1, nz + 1)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    nx = cell_flag.shape[0]
    ny = cell_flag.shape[1]
    nz = cell_flag.shape[2]
    if j < ny and k < nz:
        wx[i, j, k] = wp.where(is_air(cell_flag, shifted(f, 0, -1)) and is_air(cell_flag, f), 1.0, 0.0)
    if i < nx and k < nz:
        wy[i, j, k] = wp.where(is_air(cell_flag, shifted(f, 1, -1)) and is_air(cell_flag, f), 1.0, 0.0)
    if i < nx and j < ny:
        wz[i, j, k] = wp.where(is_air(cell_flag, shifted(f, 2, -1)) and is_air(cell_flag, f), 1.0, 0.0)


@wp.func
def coarse_face(w: wp.array3d(dtype=wp.float32), axis: int, I: int, J: int, K: int) -> float:
    """Mean weight of the 2 x 2 fine faces that make up coarse face (I, J, K) along axis (faces off the
    fine grid count as 0): the coarse face conducts as much of its area as its fine faces do."""
    s = 0.0
    a1 = (axis + 1) % 3
    a2 = (axis + 2) % 3
    for b in range(2):
        for c in range(2):
            f = wp.vec3i(I, J, K)
            f[axis] = 2 * f[axis]
            f[a1] = 2 * f[a1] + b
            f[a2] = 2 * f[a2] + c
            if f[axis] < w.shape[axis] and f[a1] < w.shape[a1] and f[a2] < w.shape[a2]:
                s += w[f[0], f[1], f[2]]
    return 0.25 * s


@wp.kernel
def coarsen_weights(
    fx: wp.array3d(dtype=wp.float32),
    fy: wp.array3d(dtype=wp.float32),
    fz: wp.array3d(dtype=wp.float32),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
):
    """Coarse face weights from the fine ones; launched over the coarse (nx + 1, ny + 1, nz + 1)."""
    I, J, K = wp.tid()
    nx = wy.shape[0]
    ny = wx.shape[1]
    nz = wx.shape[2]
    if J < ny and K < nz:
        wx[I, J, K] = coarse_face(fx, 0, I, J, K)
    if I < nx and K < nz:
        wy[I, J, K] = coarse_face(fy, 1, I, J, K)
    if I < nx and J < ny:
        wz[I, J, K] = coarse_face(fz, 2, I, J, K)


@wp.func
def smooth_pair(
    color: int,
    first: int,
    r: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    weighted: int,
    c1: wp.float64,
    z: wp.array3d(dtype=wp.float64),
    i: int,
    j: int,
    m: int,
):
    """``smooth`` of the pair of cells (i, j, 2 m), (i, j, 2 m + 1)."""
    nz = z.shape[2]
    k = 2 * m + (i + j + color) % 2  # (i + j + k) % 2 == color
    other = 4 * m + 1 - k  # the cell of the other color in the pair
    if first != 0:
        if other < nz:
            z[i, j, other] = wp.float64(0.0)
        if k < nz:
            v = wp.float64(0.0)
            d = diag[i, j, k]
            if d > wp.float64(0.0):
                v = r[i, j, k] / d
            z[i, j, k] = v
        return
    if k < nz:
        d = diag[i, j, k]
        if d > wp.float64(0.0):
            z[i, j, k] = (r[i, j, k] + c1 * neighbour_sum(z, wx, wy, wz, weighted, i, j, k)) / d


@wp.kernel
def smooth(
    color: int,
    first: int,
    r: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    weighted: int,
    c1: wp.float64,
    z: wp.array3d(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
):
    """One Gauss-Seidel half sweep over the cells with (i + j + k) % 2 == color: z_i = (r_i + c1 sum_nb z_nb)
    / d_i (the row of A solved for z_i). ``first``: start from z = 0, so the cells of this color get r / d
    and all others 0 (the initial zeroing folded into the first half sweep). Launched over (nx, ny,
    ceil(nz / 2)): thread (i, j, m) owns the cells k = 2 m and 2 m + 1, one of each color, and updates the
    one of ``color``; a thread per cell left half the threads idle."""
    if state[0] != 0:
        return
    i, j, m = wp.tid()
    smooth_pair(color, first, r, diag, wx, wy, wz, weighted, c1, z, i, j, m)


@wp.func
def prolong_pair(
    color: int,
    coarse: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    z: wp.array3d(dtype=wp.float64),
    i: int,
    j: int,
    m: int,
):
    """``prolong`` of the pair of cells (i, j, 2 m), (i, j, 2 m + 1)."""
    k = 2 * m + (i + j + color) % 2
    if k < z.shape[2]:
        if diag[i, j, k] > wp.float64(0.0):
            z[i, j, k] = z[i, j, k] + prolonged(coarse, i, j, k)


@wp.kernel
def prolong(
    color: int,
    coarse: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    z: wp.array3d(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
):
    """The coarse correction z += P e on the unknowns of ``color``: the half sweep of the other color that
    follows reads only these cells and overwrites its own without reading them, so the correction of the
    other cells would never be read."""
    if state[0] != 0:
        return
    i, j, m = wp.tid()  # a thread per pair of cells along z, as ``smooth``
    prolong_pair(color, coarse, diag, z, i, j, m)


@wp.kernel
def smooth_dot(
    color: int,
    r: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    weighted: int,
    c1: wp.float64,
    z: wp.array3d(dtype=wp.float64),
    slot: int,
    scalars: wp.array(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
):
    """The last half sweep of the V-cycle on level 0 with the PCG's r.z (block sums into scalars[slot]): the
    other color's z is final already, this color's is computed here
    (color -1: none, z is final). Launched over the cells padded to whole blocks of BLOCK threads."""
    if state[0] != 0:
        return
    nx = z.shape[0]
    ny = z.shape[1]
    nz = z.shape[2]
    c = padded_cell(wp.tid(), nx, ny, nz)
    rz = wp.float64(0.0)
    if c[0] >= 0:
        i = c[0]
        j = c[1]
        k = c[2]
        zi = z[i, j, k]
        d = diag[i, j, k]
        if (i + j + k) % 2 == color and d > wp.float64(0.0):
            zi = (r[i, j, k] + c1 * neighbour_sum(z, wx, wy, wz, weighted, i, j, k)) / d
            z[i, j, k] = zi
        rz = r[i, j, k] * zi
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rz)), offset=(slot,))


@wp.func
def level_residual(
    r: wp.array3d(dtype=wp.float64),
    z: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    weighted: int,
    c1: wp.float64,
    i: int,
    j: int,
    k: int,
) -> wp.float64:
    """(r - A z)_i on an unknown, 0 elsewhere: A z = d z_i - c1 sum_nb w_f z_nb."""
    d = diag[i, j, k]
    if d <= wp.float64(0.0):
        return wp.float64(0.0)
    return r[i, j, k] - d * z[i, j, k] + c1 * neighbour_sum(z, wx, wy, wz, weighted, i, j, k)


@wp.func
def residual_pair(
    color: int,
    r: wp.array3d(dtype=wp.float64),
    z: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    weighted: int,
    c1: wp.float64,
    res: wp.array3d(dtype=wp.float64),
    i: int,
    j: int,
    m: int,
):
    """``residual`` of the pair of cells (i, j, 2 m), (i, j, 2 m + 1)."""
    k = 2 * m + (i + j + color) % 2
    if k < z.shape[2]:
        res[i, j, k] = level_residual(r, z, diag, wx, wy, wz, weighted, c1, i, j, k)


@wp.kernel
def residual(
    color: int,
    r: wp.array3d(dtype=wp.float64),
    z: wp.array3d(dtype=wp.float64),
    diag: wp.array3d(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float32),
    wy: wp.array3d(dtype=wp.float32),
    wz: wp.array3d(dtype=wp.float32),
    weighted: int,
    c1: wp.float64,
    res: wp.array3d(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
):
    """res = r - A z on the cells of ``color`` (0 off the unknowns); the other cells are left alone, as the
    restriction reads only these: after a half sweep of the other color the residual of its cells is zero
    (their rows were just solved)."""
    if state[0] != 0:
        return
    i, j, m = wp.tid()  # a thread per pair of cells along z, as ``smooth``
    residual_pair(color, r, z, diag, wx, wy, wz, weighted, c1, res, i, j, m)


@wp.func
def restrict_cell(
    color: int,
    res: wp.array3d(dtype=wp.float64),
    coarse_diag: wp.array3d(dtype=wp.float64),
    coarse_r: wp.array3d(dtype=wp.float64),
    coarse_z: wp.array3d(dtype=wp.float64),
    I: int,
    J: int,
    K: int,
):
    """``restrict_residual`` of coarse cell (I, J, K)."""
    s = wp.float64(0.0)
    d = coarse_diag[I, J, K]
    if d > wp.float64(0.0):
        nx = res.shape[0]
        ny = res.shape[1]
        nz = res.shape[2]
        tx = taps(I, nx, coarse_r.shape[0])
        ty = taps(J, ny, coarse_r.shape[1])
        tz = taps(K, nz, coarse_r.shape[2])
        for a in range(4):
            i = 2 * I - 1 + a
            if i < 0 or i >= nx:
                continue
            for b in range(4):
                j = 2 * J - 1 + b
                if j < 0 or j >= ny:
                    continue
                txy = tx[a] * ty[b]
                for c in range(4):
                    k = 2 * K - 1 + c
                    if k >= 0 and k < nz and (i + j + k) % 2 == color:
                        s += txy * tz[c] * res[i, j, k]
    rc = wp.float64(0.125) * s
    coarse_r[I, J, K] = rc
    coarse_z[I, J, K] = red_from_zero(rc, d, I, J, K)


@wp.kernel
def restrict_residual(
    color: int,
    res: wp.array3d(dtype=wp.float64),
    coarse_diag: wp.array3d(dtype=wp.float64),
    coarse_r: wp.array3d(dtype=wp.float64),
    coarse_z: wp.array3d(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
):
    """coarse_r_I = (1/8) sum_i P[i, I] res_i (R = P^T / 8 with prolongation's weights) over the fine cells
    of ``color`` (the residual of the others is zero), 0 off the coarse unknowns; then the coarse level's
    first (red) half sweep from z = 0 (``smooth`` with ``first``), which reads only the cell's own r."""
    if state[0] != 0:
        return
    I, J, K = wp.tid()
    restrict_cell(color, res, coarse_diag, coarse_r, coarse_z, I, J, K)


FUSED_CELLS = 512
"""The levels (below level 0) of at most this many cells run in one ``fused_cycle`` launch of one block
(the default of ``air.multigrid_fused_cells``): at 8^3 and below a level's kernels are a few threads' work
each, and their launches, not their bytes, set their time on a GPU (a V-cycle at 64^3 with two sweeps: 23
of its 53 launches are at 8^3, 4^3 and 2^3)."""
FUSED_MAX_THREADS = 256
"""The most threads of the ``fused_cycle`` block: a pair of cells each on its first level up to 8^3, more
pairs each above. Compiled for sm_90 the kernel takes 166 registers a thread (Warp 1.19 without the
grid-stride loop, the cubin's EIATTR_REGCOUNT; 248 with it), and an SM's 65,536 registers hold 384 such
threads: a block of 512 would not launch (tests/foundation/test_cuda_compile.py)."""


@wp.struct
class FusedLevels:
    """The arrays of the levels one ``fused_cycle`` launch runs, as pointers (the kernel makes them arrays of
    each level's shape): r, z, diag, the restricted residual (0 at the coarsest) and the face weights."""

    r: wp.array(dtype=wp.uint64)
    z: wp.array(dtype=wp.uint64)
    diag: wp.array(dtype=wp.uint64)
    res: wp.array(dtype=wp.uint64)
    wx: wp.array(dtype=wp.uint64)
    wy: wp.array(dtype=wp.uint64)
    wz: wp.array(dtype=wp.uint64)
    shape: wp.array(dtype=wp.vec3i)
    count: int


@wp.func
def block_sync():
    """Every thread of the block waits here and then sees the others' writes: a block reduction synchronises
    the block (CUDA's __syncthreads, ``WP_TILE_SYNC`` in Warp's native/tile_reduce.h; on CPU blocks of
    several lanes, a fiber switch)."""
    wp.tile_sum(wp.tile(0))


@wp.func
def level_cells(p: wp.uint64, n: wp.vec3i) -> wp.array3d(dtype=wp.float64):
    """A fused level's cell array (shape n) at p."""
    return wp.array(ptr=p, shape=(n[0], n[1], n[2]), dtype=wp.float64)


@wp.func
def level_faces(p: wp.uint64, n: wp.vec3i, axis: int) -> wp.array3d(dtype=wp.float32):
    """A fused level's face weights along axis (shape n + 1 along it) at p."""
    e = wp.vec3i(0)
    e[axis] = 1
    return wp.array(ptr=p, shape=(n[0] + e[0], n[1] + e[1], n[2] + e[2]), dtype=wp.float32)


@wp.func
def fused_smooth(L: FusedLevels, lv: int, color: int, c1: wp.float64, lane: int, lanes: int):
    """``smooth`` (not ``first``) on fused level lv, the block's threads striding its pairs of cells."""
    n = L.shape[lv]
    z = level_cells(L.z[lv], n)
    wx, wy, wz = level_faces(L.wx[lv], n, 0), level_faces(L.wy[lv], n, 1), level_faces(L.wz[lv], n, 2)
    pz = (n[2] + 1) // 2
    for t in range(lane, n[0] * n[1] * pz, lanes):
        i, j, m = t // (n[1] * pz), (t // pz) % n[1], t % pz
        smooth_pair(
            color, 0, level_cells(L.r[lv], n), level_cells(L.diag[lv], n), wx, wy, wz, 1, c1, z, i, j, m
        )
    block_sync()


@wp.func
def fused_restrict(L: FusedLevels, lv: int, c1: wp.float64, lane: int, lanes: int):
    """``residual`` on fused level lv, then ``restrict_residual`` into lv + 1."""
    n = L.shape[lv]
    res = level_cells(L.res[lv], n)
    wx, wy, wz = level_faces(L.wx[lv], n, 0), level_faces(L.wy[lv], n, 1), level_faces(L.wz[lv], n, 2)
    pz = (n[2] + 1) // 2
    for t in range(lane, n[0] * n[1] * pz, lanes):
        i, j, m = t // (n[1] * pz), (t // pz) % n[1], t % pz
        r, z, diag = level_cells(L.r[lv], n), level_cells(L.z[lv], n), level_cells(L.diag[lv], n)
        residual_pair(0, r, z, diag, wx, wy, wz, 1, c1, res, i, j, m)
    block_sync()
    c = L.shape[lv + 1]
    for t in range(lane, c[0] * c[1] * c[2], lanes):
        cr, cz, cd = level_cells(L.r[lv + 1], c), level_cells(L.z[lv + 1], c), level_cells(L.diag[lv + 1], c)
        restrict_cell(0, res, cd, cr, cz, t // (c[1] * c[2]), (t // c[2]) % c[1], t % c[2])
    block_sync()


@wp.func
def fused_prolong(L: FusedLevels, lv: int, lane: int, lanes: int):
    """``prolong`` from fused level lv + 1 into lv."""
    n = L.shape[lv]
    coarse = level_cells(L.z[lv + 1], L.shape[lv + 1])
    pz = (n[2] + 1) // 2
    for t in range(lane, n[0] * n[1] * pz, lanes):
        i, j, m = t // (n[1] * pz), (t // pz) % n[1], t % pz
        prolong_pair(0, coarse, level_cells(L.diag[lv], n), level_cells(L.z[lv], n), i, j, m)
    block_sync()


@wp.kernel
def fused_cycle(
    L: FusedLevels,
    sweeps: int,
    coarse_sweeps: int,
    c1: wp.float64,
    lanes: int,
    state: wp.array(dtype=wp.int32),
):
    """The V-cycle below the last unfused level in one block of ``lanes`` threads (1 where a block has one
    lane): the same passes as ``Multigrid.apply`` launches one by one, in the same order, a block
    synchronisation between them. Fused level 0 enters with its r and its first red half sweep from the
    restriction; c1 is its operator's (each coarser level's is c1 / 4, exact in binary). Each pass computes
    what its kernel does, so the result is the same to the bit."""
    if state[0] != 0:
        return  # the same for every thread of the block
    lane = wp.tid()
    last = L.count - 1
    c = c1
    for lv in range(last):  # down: as apply, the first red half sweep was the restriction's
        for s in range(sweeps):
            if s > 0:
                fused_smooth(L, lv, 0, c, lane, lanes)
            fused_smooth(L, lv, 1, c, lane, lanes)
        fused_restrict(L, lv, c, lane, lanes)
        c = c * wp.float64(0.25)
    for _k in range(coarse_sweeps):
        fused_smooth(L, last, 1, c, lane, lanes)
        fused_smooth(L, last, 0, c, lane, lanes)
    for up in range(last):  # up: correct and post-smooth black then red
        lv = last - 1 - up
        c = c * wp.float64(4.0)
        fused_prolong(L, lv, lane, lanes)
        for _s in range(sweeps):
            fused_smooth(L, lv, 1, c, lane, lanes)
            fused_smooth(L, lv, 0, c, lane, lanes)


def open_face_weight(level: int) -> float:
    """The weight of an open (Dirichlet) face on ``level``, in units of a face between two of its cells
    (module docstring, "Open faces")."""
    return 2.0 / (1.0 + 2.0**-level)


def coarse_shape(shape: tuple[int, int, int]) -> tuple[int, int, int]:
    return tuple((n + 1) // 2 for n in shape)  # type: ignore[return-value]


def open_sides(face_type: list[np.ndarray], static_flag: np.ndarray) -> list[np.ndarray]:
    """Per axis and side (lo, hi), per cell: the air cell's domain face there is open (FACE_OPEN = 2)."""
    out = []
    for axis in range(3):
        n = static_flag.shape[axis]
        t = face_type[axis]
        lo = np.take(t, np.arange(n), axis=axis) == FACE_OPEN
        hi = np.take(t, np.arange(1, n + 1), axis=axis) == FACE_OPEN
        out += [lo & (static_flag == AIR), hi & (static_flag == AIR)]
    return out


def coarsen_any(mask: np.ndarray) -> np.ndarray:
    """Coarse cell true when any of its children is (odd sizes padded with false)."""
    pad = [(0, n % 2) for n in mask.shape]
    m = np.pad(mask, pad)
    nx, ny, nz = (s // 2 for s in m.shape)
    return m.reshape(nx, 2, ny, 2, nz, 2).any(axis=(1, 3, 5))


class Multigrid:
    """Level arrays and the launches of one V-cycle z = M^-1 r on the unknowns of level 0."""

    def __init__(
        self,
        launcher: KernelLauncher,
        phase: str,
        face_type: list[np.ndarray],
        static_flag: np.ndarray,
        *,
        sweeps: int = 1,
        max_levels: int = 16,
        flags_static: bool = False,
        fused_cells: int = FUSED_CELLS,
    ) -> None:
        """``fused_cells``: the levels below level 0 of at most this many cells run in one block
        (``fused_cycle``); 0: every level launches its own kernels."""
        self.launcher = launcher
        self.flags_static = flags_static
        """The cell flags that ``prepare`` reads cannot change (``AirSystem.flags_static``): the levels, once
        prepared, hold for every later solve of the same operator on the same arrays."""
        self.prepared: tuple | None = None
        """(cell_flag.ptr, open_count.ptr, c0, c1, dirichlet) of the last preparation (host values)."""
        self.phase = phase
        self.sweeps = sweeps
        dev = launcher.device
        shapes = [tuple(static_flag.shape)]
        while min(shapes[-1]) >= 4 and len(shapes) < max_levels:
            shapes.append(coarse_shape(shapes[-1]))
        self.shapes = shapes
        self.pairs = [(nx, ny, (nz + 1) // 2) for nx, ny, nz in shapes]
        """Launch size of the kernels of one color (``smooth``, ``residual``, ``prolong``): a thread per pair
        of cells along z."""
        sides = open_sides(face_type, static_flag)
        self.flag = [None]  # level 0 uses the system's cell_flag and open_count
        self.open = [None]
        self.r = [None]
        self.z = [None]
        self.diag = [wp.zeros(shapes[0], dtype=wp.float64, device=dev)]
        self.weights = [self._face_arrays(shapes[0], dev)]
        for shape in shapes[1:]:
            sides = [coarsen_any(s) for s in sides]
            self.flag.append(wp.zeros(shape, dtype=wp.int32, device=dev))
            self.open.append(wp.array(np.sum(sides, axis=0).astype(np.int32), dtype=wp.int32, device=dev))
            self.r.append(wp.zeros(shape, dtype=wp.float64, device=dev))
            self.z.append(wp.zeros(shape, dtype=wp.float64, device=dev))
            self.diag.append(wp.zeros(shape, dtype=wp.float64, device=dev))
            self.weights.append(self._face_arrays(shape, dev))
        self.res = [wp.zeros(s, dtype=wp.float64, device=dev) for s in shapes[:-1]]  # r - A z, restricted
        self.ops = [SevenPointOperator() for _ in shapes]  # built once, coefficients set per solve
        self.c1 = [0.0 for _ in shapes]
        # The coarsest level is smoothed, not solved (an exact solve would fail on the singular all-Neumann
        # operator of a closed box): k symmetric red-black sweeps, k one fewer than its cells along its
        # longest axis, at least one: 2 launches at 2^3. PCG iterations from p = 0 (CPU) as with the
        # one-thread lexicographic symmetric Gauss-Seidel it replaced (32 dependent updates at 2^3, 32 us
        # on an H100): drop_notex 10, sca_logo_tex 16, glass 14 at 64^3, humid_box 8 at 12^3 and 24^3,
        # humid_channel 10 / 10 / 10 at 32 / 64 / 128 cells long (8 x 2 x 2 coarsest; was 9 / 10 / 10).
        self.coarse_sweeps = max(1, max(shapes[-1]) - 1)
        self.cells0 = int(np.prod(shapes[0]))
        self.prepared_flag = wp.full(shapes[0], -1, dtype=wp.int32, device=dev)
        """The level-0 flags of the last preparation (-1: none yet), for ``prepare``'s comparison."""
        self.flags_stale = wp.zeros(1, dtype=wp.int32, device=dev)
        small = [lv for lv in range(1, len(shapes)) if np.prod(shapes[lv]) <= fused_cells]
        self.fused_from = small[0] if small else None
        """The first level that ``fused_cycle`` runs (with all coarser ones), None: every level launches."""
        self.fused_threads = 1
        """Threads of the ``fused_cycle`` block: 1 where a block has one lane (``launch.one_lane``), else
        the power of two (at least a warp, at most FUSED_MAX_THREADS) that gives each pair of cells of the
        first fused level a thread."""
        if self.fused_from is not None:
            self.fused = self._fused_levels(range(self.fused_from, len(shapes)), dev)
            if not one_lane(wp.get_device(dev)):
                pairs = int(np.prod(self.pairs[self.fused_from]))
                self.fused_threads = 32
                while self.fused_threads < min(pairs, FUSED_MAX_THREADS):
                    self.fused_threads *= 2

    def _fused_levels(self, levels: range, dev: object) -> FusedLevels:
        """Pointers to the fused levels' arrays (allocated above, never moved)."""

        def ptrs(arrays: list) -> wp.array:
            return wp.array([a.ptr if a is not None else 0 for a in arrays], dtype=wp.uint64, device=dev)

        f = FusedLevels()
        f.r = ptrs([self.r[lv] for lv in levels])
        f.z = ptrs([self.z[lv] for lv in levels])
        f.diag = ptrs([self.diag[lv] for lv in levels])
        f.res = ptrs([self.res[lv] if lv < len(self.res) else None for lv in levels])
        f.wx, f.wy, f.wz = (ptrs([self.weights[lv][a] for lv in levels]) for a in range(3))
        f.shape = wp.array([self.shapes[lv] for lv in levels], dtype=wp.vec3i, device=dev)
        f.count = len(levels)
        return f

    @staticmethod
    def _face_arrays(shape: tuple[int, ...], dev: object) -> list[wp.array]:
        nx, ny, nz = shape
        return [
            wp.zeros(s, dtype=wp.float32, device=dev)
            for s in ((nx + 1, ny, nz), (nx, ny + 1, nz), (nx, ny, nz + 1))
        ]

    @property
    def levels(self) -> int:
        return len(self.shapes)

    def prepare(
        self, cell_flag: wp.array, open_count: wp.array, c0: float, c1: float, dirichlet: bool
    ) -> None:
        """Once per solve, before the CG loop: coarse air cells from the current (liquid-dependent) flags, and
        each level's diagonal (0 off its unknowns) for the operator c0, c1 / 4^l. The level arrays are a
        function of the flags and the operator alone, and nothing else writes them: with static flags a
        repeat of the last preparation launches nothing (a host-side decision on host values, so a captured
        step stays launches only); with flags that change (liquid cells), its launches run in a
        ``wp.capture_if`` on the device's comparison of the flags with those of the last preparation
        (``grid.flags_changed``), i.e. only in the steps where a liquid cell appeared or went."""
        key = (cell_flag.ptr, open_count.ptr, c0, c1, dirichlet)
        if self.flags_static and key == self.prepared:
            return
        if not self.flags_static and self.prepared is not None and key != self.prepared:
            self.prepared_flag.fill_(-1)  # another operator or other arrays: prepare whatever the flags
        self.prepared = key
        self.flag[0], self.open[0] = cell_flag, open_count
        ops = []
        for lv in range(self.levels):
            self.c1[lv] = c1 / 4.0**lv
            ops.append(set_operator(self.ops[lv], self.flag[lv], self.open[lv], c0, self.c1[lv], dirichlet))
        if self.flags_static:
            self._prepare_levels(ops)
            return
        L = self.launcher
        L.launch(self.phase, clear_flag, 1, [self.flags_stale])
        inputs = [cell_flag, self.prepared_flag, self.flags_stale]
        L.launch(self.phase, flags_changed, padded(self.cells0), inputs, block_dim=BLOCK)
        wp.capture_if(self.flags_stale, on_true=lambda: self._prepare_levels(ops))

    def _prepare_levels(self, ops: list) -> None:
        """The launches of ``prepare``: each level's flags, face weights and diagonal."""
        L = self.launcher
        for lv in range(self.levels):
            corners = tuple(n + 1 for n in self.shapes[lv])
            if lv > 0:
                L.launch(self.phase, coarsen_flags, self.shapes[lv], [self.flag[lv - 1], self.flag[lv]])
                L.launch(self.phase, coarsen_weights, corners, [*self.weights[lv - 1], *self.weights[lv]])
            else:
                L.launch(self.phase, face_weights, corners, [self.flag[0], *self.weights[0]])
            inputs = [ops[lv], *self.weights[lv], open_face_weight(lv), self.diag[lv]]
            L.launch(self.phase, level_diagonal, self.shapes[lv], inputs)

    def apply(
        self,
        r: wp.array,
        z: wp.array,
        state: wp.array,
        scalars: wp.array,
        slot: int,
        first_done: bool = False,
    ) -> None:
        """z = V-cycle(r) after ``prepare``, then scalars[slot] += r.z, as the PCG needs them; every kernel
        idles once state[0] (the PCG's DONE) is set. ``first_done``: z holds the cycle's first pass already,
        the red half sweep of level 0 from z = 0 (``pcg.red_from_zero``, done by the PCG kernel that wrote
        r)."""
        L = self.launcher
        ph = self.phase
        self.r[0], self.z[0] = r, z
        last = self.levels - 1
        zr, d = self.z, self.diag

        def operator(lv: int) -> list:
            """A level's operator as kernel arguments: diagonal, face weights, weighted flag, c1."""
            return [d[lv], *self.weights[lv], int(lv > 0), self.c1[lv]]

        def sweep(lv: int, color: int, first: int) -> None:
            L.launch(ph, smooth, self.pairs[lv], [color, first, self.r[lv], *operator(lv), zr[lv], state])

        top = last if self.fused_from is None else self.fused_from  # the levels below run in one launch
        for lv in range(top):  # down: pre-smooth red then black, restrict the residual (red cells only)
            for s in range(self.sweeps):
                if s > 0 or (lv == 0 and not first_done):  # else the restriction's or the caller's
                    sweep(lv, 0, int(s == 0))
                sweep(lv, 1, 0)
            inputs = [0, self.r[lv], zr[lv], *operator(lv), self.res[lv], state]
            L.launch(ph, residual, self.pairs[lv], inputs)
            inputs = [0, self.res[lv], d[lv + 1], self.r[lv + 1], zr[lv + 1], state]
            L.launch(ph, restrict_residual, self.shapes[lv + 1], inputs)
        if last == 0 and not first_done:  # a single level: its smoothing is the whole V-cycle, from z = 0
            sweep(0, 0, 1)
        if self.fused_from is not None:
            n = self.fused_threads
            inputs = [self.fused, self.sweeps, self.coarse_sweeps, self.c1[top], n, state]
            L.launch(ph, fused_cycle, n, inputs, block_dim=n)
        else:
            for _ in range(self.coarse_sweeps):  # red (the restriction's), then (black, red) k times
                sweep(last, 1, 0)
                sweep(last, 0, 0)
        for lv in range(top - 1, -1, -1):  # up: correct and post-smooth black then red (the adjoint order)
            L.launch(ph, prolong, self.pairs[lv], [0, zr[lv + 1], d[lv], zr[lv], state])
            for s in range(self.sweeps):
                sweep(lv, 1, 0)
                if lv > 0 or s < self.sweeps - 1:
                    sweep(lv, 0, 0)
        threads = padded(self.cells0)
        color = 0 if last > 0 else -1  # a single level: z is final
        L.launch(
            ph,
            smooth_dot,
            threads,
            [color, r, *operator(0), z, slot, scalars, state],
            block_dim=BLOCK,
        )
