"""Preconditioned conjugate gradients for the 7-point operators of the air grid, entirely on device; the
preconditioner is Jacobi (fused into the CG kernels) or a multigrid V-cycle (``multigrid.py``).

The operator on air cells is ``A x_i = c0 x_i + c1 (sum_{air nb} (x_i - x_nb) + D_i x_i)``, where D_i counts
the cell's open (Dirichlet p = 0) domain faces when ``dirichlet`` is set. With c0 = 0, c1 = 1 / h^2 it is
the pressure Poisson matrix (-Laplacian, Neumann at walls, solids and liquids); with c0 = 1,
c1 = dt kappa / h^2 it is backward-Euler diffusion (I - dt kappa Laplacian) with zero-flux faces. Both are
symmetric positive (semi-)definite, so CG applies (Shewchuk 1994; Bridson 2015, ch. 5).

Every reduction is a block sum (``wp.tile_sum``, one atomic per block of 256 cells): ARCHITECTURE.md measured
one atomic per cell into one address as ~40x slower. Scalars live in device arrays, so the loop is either
``wp.capture_while`` (a conditional graph node on CUDA, a host-tested loop on CPU) or a fixed count of
iterations whose kernels return at once after convergence: no host read inside ``step`` either way.
"""

from __future__ import annotations

from typing import Any

import warp as wp

from hpcevap.air.grid import AIR, is_air, padded_cell, shifted
from hpcevap.launch import BLOCK, KernelLauncher, padded

# slots of PCG.scalars (float64)
RZ = 0
RZ_NEW = 1
PAP = 2
RR = 3
BB = 4
RESIDUAL = 5
TOL2 = 6
BETA = 7
# slots of PCG.state (int32)
DONE = 0
ITERATIONS = 1
# what the CG kernels that write r also write into z (``pcg_start``, ``pcg_update``)
Z_JACOBI = 1
"""z = D^-1 r, and r.z: the Jacobi preconditioner, fused."""
Z_RED_FROM_ZERO = 2
"""z = the multigrid V-cycle's first pass, the red half sweep from z = 0 on level 0 (``red_from_zero``): a
function of the cell's own r, so the kernel that writes r does it and the V-cycle starts at its next pass."""


@wp.struct
class SevenPointOperator:
    """The operator A of the module docstring on one grid level: that level's cell flags and open-face
    counts, and the coefficients c0, c1, dirichlet of the current solve. Arrays in a struct are references,
    so an instance built once at set-up stays valid across solves and inside a captured CUDA graph; the
    coefficients are set per solve (``set_operator``), as the loose kernel arguments they replace were."""

    cell_flag: wp.array3d(dtype=wp.int32)
    open_count: wp.array3d(dtype=wp.int32)
    c0: wp.float64
    c1: wp.float64
    dirichlet: wp.int32


def set_operator(
    op: SevenPointOperator,
    cell_flag: wp.array,
    open_count: wp.array,
    c0: float,
    c1: float,
    dirichlet: bool,
) -> SevenPointOperator:
    """Point ``op`` at a level's arrays and set this solve's coefficients (host only, no allocation)."""
    op.cell_flag = cell_flag
    op.open_count = open_count
    op.c0 = wp.float64(c0)
    op.c1 = wp.float64(c1)
    op.dirichlet = int(dirichlet)
    return op


@wp.func
def direction(
    z: wp.array3d(dtype=wp.float64), p: wp.array4d(dtype=wp.float64), old: int, beta: wp.float64, c: wp.vec3i
) -> wp.float64:
    """z + beta p[old] at cell c: a CG direction from the last one; z itself where beta = 0 (p not read)."""
    v = z[c[0], c[1], c[2]]
    if beta != wp.float64(0.0):
        v = v + beta * p[old, c[0], c[1], c[2]]
    return v


@wp.func
def op_apply(
    z: wp.array3d(dtype=wp.float64),
    p: wp.array4d(dtype=wp.float64),
    old: int,
    beta: wp.float64,
    op: SevenPointOperator,
    c: wp.vec3i,
) -> wp.float64:
    """(A y)_c for y = z + beta p[old] (``direction``; y = z with beta = 0), y formed at c and its air
    neighbours where it is read."""
    yi = direction(z, p, old, beta, c)
    s = wp.float64(0.0)
    for axis in range(3):
        for side in range(2):
            nb = shifted(c, axis, 2 * side - 1)
            if is_air(op.cell_flag, nb):
                s += yi - direction(z, p, old, beta, nb)
    if op.dirichlet != 0:
        s += wp.float64(op.open_count[c[0], c[1], c[2]]) * yi
    return op.c0 * yi + op.c1 * s


@wp.func
def red_from_zero(r_i: wp.float64, d: wp.float64, i: int, j: int, k: int) -> wp.float64:
    """One cell of a Gauss-Seidel red half sweep from z = 0 with diagonal d (multigrid.py): r / d on the red
    ((i + j + k) even) unknowns (d > 0), 0 on every other cell."""
    v = wp.float64(0.0)
    if (i + j + k) % 2 == 0 and d > wp.float64(0.0):
        v = r_i / d
    return v


@wp.func
def op_diag(op: SevenPointOperator, c: wp.vec3i) -> wp.float64:
    n = 0
    for axis in range(3):
        for side in range(2):
            if is_air(op.cell_flag, shifted(c, axis, 2 * side - 1)):
                n += 1
    if op.dirichlet != 0:
        n += op.open_count[c[0], c[1], c[2]]
    d = op.c0 + op.c1 * wp.float64(n)
    if d <= wp.float64(0.0):
        d = wp.float64(1.0)  # an isolated Neumann cell: A row is zero, its residual is zero too
    return d


@wp.kernel
def pcg_reset(scalars: wp.array(dtype=wp.float64), state: wp.array(dtype=wp.int32), tol: wp.float64):
    for s in range(5):
        scalars[s] = wp.float64(0.0)
    scalars[TOL2] = tol * tol
    scalars[BETA] = wp.float64(0.0)  # the first pcg_matvec's direction is z itself
    state[DONE] = 0
    state[ITERATIONS] = 0


@wp.kernel
def pcg_start(
    x: wp.array3d(dtype=wp.float64),
    b: wp.array3d(dtype=wp.float64),
    op: SevenPointOperator,
    z_mode: int,
    mg_diag: wp.array3d(dtype=wp.float64),
    r: wp.array3d(dtype=wp.float64),
    z: wp.array3d(dtype=wp.float64),
    p: wp.array4d(dtype=wp.float64),
    scalars: wp.array(dtype=wp.float64),
):
    """r = b - A x; rr, bb summed per block; with ``Z_JACOBI`` also z = D^-1 r and rz, with
    ``Z_RED_FROM_ZERO`` z = the V-cycle's first red half sweep (diagonal ``mg_diag``; the rest of the
    V-cycle follows and adds rz). Non-air cells are not unknowns. p (the PCG's pair of directions) is only
    passed to ``op_apply``, which does not read it with beta = 0: the first direction is z."""
    c = padded_cell(wp.tid(), x.shape[0], x.shape[1], x.shape[2])
    rz = wp.float64(0.0)
    rr = wp.float64(0.0)
    bb = wp.float64(0.0)
    if c[0] >= 0:
        ri = wp.float64(0.0)
        if op.cell_flag[c[0], c[1], c[2]] == AIR:
            ri = b[c[0], c[1], c[2]] - op_apply(x, p, 0, wp.float64(0.0), op, c)  # A x
            r[c[0], c[1], c[2]] = ri
            if z_mode == Z_JACOBI:
                zi = ri / op_diag(op, c)
                z[c[0], c[1], c[2]] = zi
                rz = ri * zi
            rr = ri * ri
            bb = b[c[0], c[1], c[2]] * b[c[0], c[1], c[2]]
        else:
            r[c[0], c[1], c[2]] = wp.float64(0.0)
            z[c[0], c[1], c[2]] = wp.float64(0.0)
        if z_mode == Z_RED_FROM_ZERO:
            z[c[0], c[1], c[2]] = red_from_zero(ri, mg_diag[c[0], c[1], c[2]], c[0], c[1], c[2])
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rz)), offset=(RZ,))
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rr)), offset=(RR,))
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(bb)), offset=(BB,))


@wp.kernel
def pcg_check(
    scalars: wp.array(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
    not_done: wp.array(dtype=wp.int32),
    max_iterations: int,
    count_iteration: int,
):
    """Converged when ||r|| <= tol ||b|| (or b = 0, or the iteration budget is spent). Then beta for
    pcg_direction, and the sums of the next iteration are cleared."""
    if state[DONE] != 0:
        return
    if count_iteration != 0:
        state[ITERATIONS] = state[ITERATIONS] + 1
        rz_new = scalars[RZ_NEW]
        beta = wp.float64(0.0)
        if scalars[RZ] != wp.float64(0.0):
            beta = rz_new / scalars[RZ]
        scalars[RZ] = rz_new
        scalars[BETA] = beta
    bb = scalars[BB]
    rr = scalars[RR]
    if bb > wp.float64(0.0):
        scalars[RESIDUAL] = wp.sqrt(rr / bb)
    else:
        scalars[RESIDUAL] = wp.float64(0.0)
    if rr <= scalars[TOL2] * bb or state[ITERATIONS] >= max_iterations:
        state[DONE] = 1
    not_done[0] = 1 - state[DONE]
    scalars[PAP] = wp.float64(0.0)
    scalars[RZ_NEW] = wp.float64(0.0)
    scalars[RR] = wp.float64(0.0)


@wp.kernel
def pcg_matvec(
    z: wp.array3d(dtype=wp.float64),
    p: wp.array4d(dtype=wp.float64),
    op: SevenPointOperator,
    q: wp.array3d(dtype=wp.float64),
    scalars: wp.array(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
):
    """The direction p = z + beta p (beta from pcg_check, 0 in the first iteration) into the other of p's two
    buffers, q = A p and pAp (the sum was cleared by the pcg_check before). A cell's p is computed again by
    each of its neighbours from z and the last p, the same expression, so q is A of the stored p to the bit;
    writing it where nobody reads saves the separate direction pass over the grid."""
    if state[DONE] != 0:
        return
    old = state[ITERATIONS] % 2
    beta = scalars[BETA]
    c = padded_cell(wp.tid(), z.shape[0], z.shape[1], z.shape[2])
    pq = wp.float64(0.0)
    if c[0] >= 0:
        pi = direction(z, p, old, beta, c)
        qi = wp.float64(0.0)
        if op.cell_flag[c[0], c[1], c[2]] == AIR:
            qi = op_apply(z, p, old, beta, op, c)
        p[1 - old, c[0], c[1], c[2]] = pi
        q[c[0], c[1], c[2]] = qi
        pq = pi * qi
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(pq)), offset=(PAP,))


@wp.kernel
def pcg_update(
    op: SevenPointOperator,
    p: wp.array4d(dtype=wp.float64),
    q: wp.array3d(dtype=wp.float64),
    x: wp.array3d(dtype=wp.float64),
    r: wp.array3d(dtype=wp.float64),
    z_mode: int,
    mg_diag: wp.array3d(dtype=wp.float64),
    z: wp.array3d(dtype=wp.float64),
    scalars: wp.array(dtype=wp.float64),
    state: wp.array(dtype=wp.int32),
):
    """alpha = rz / pAp; x += alpha p (the buffer pcg_matvec wrote); r -= alpha q; sums rr; with ``Z_JACOBI``
    also z = D^-1 r and rz_new, with ``Z_RED_FROM_ZERO`` z = the V-cycle's first red half sweep (as
    ``pcg_start``)."""
    if state[DONE] != 0:
        return
    new = 1 - state[ITERATIONS] % 2
    c = padded_cell(wp.tid(), x.shape[0], x.shape[1], x.shape[2])
    rz = wp.float64(0.0)
    rr = wp.float64(0.0)
    pap = scalars[PAP]
    alpha = wp.float64(0.0)
    if pap > wp.float64(0.0):
        alpha = scalars[RZ] / pap
    if c[0] >= 0:
        if op.cell_flag[c[0], c[1], c[2]] == AIR:
            x[c[0], c[1], c[2]] = x[c[0], c[1], c[2]] + alpha * p[new, c[0], c[1], c[2]]
            ri = r[c[0], c[1], c[2]] - alpha * q[c[0], c[1], c[2]]
            r[c[0], c[1], c[2]] = ri
            if z_mode == Z_JACOBI:
                zi = ri / op_diag(op, c)
                z[c[0], c[1], c[2]] = zi
                rz = ri * zi
            rr = ri * ri
        if z_mode == Z_RED_FROM_ZERO:
            ri = r[c[0], c[1], c[2]]
            z[c[0], c[1], c[2]] = red_from_zero(ri, mg_diag[c[0], c[1], c[2]], c[0], c[1], c[2])
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rz)), offset=(RZ_NEW,))
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rr)), offset=(RR,))


class PCG:
    """Work arrays and launches of one PCG solve on a grid of ``shape``; ``solve`` only launches kernels."""

    def __init__(
        self,
        launcher: KernelLauncher,
        phase: str,
        shape: tuple[int, int, int],
        loop: str,
        preconditioner: Any = None,
    ) -> None:
        """``preconditioner``: None for Jacobi (fused into the CG kernels), or an object whose
        ``prepare(cell_flag, open_count, c0, c1, dirichlet)`` runs once per solve and whose
        ``apply(r, z, state, scalars, slot, first_done)`` launches z = M^-1 r for a symmetric positive
        definite M and adds r.z into scalars[slot], idling once ``state[0]`` is set
        (``multigrid.Multigrid``)."""
        self.launcher = launcher
        self.preconditioner = preconditioner
        self.phase = phase
        dev = launcher.device
        self.shape = shape
        self.n = shape[0] * shape[1] * shape[2]
        self.padded = padded(self.n)
        self.r = wp.zeros(shape, dtype=wp.float64, device=dev)
        self.z = wp.zeros(shape, dtype=wp.float64, device=dev)
        self.p_pair = wp.zeros((2, *shape), dtype=wp.float64, device=dev)
        """The directions of two iterations in a row: pcg_matvec reads the last from one buffer and writes
        this one's into the other (``ITERATIONS`` % 2 picks), so no thread overwrites a p another reads."""

        self.q = wp.zeros(shape, dtype=wp.float64, device=dev)
        self.scalars = wp.zeros(8, dtype=wp.float64, device=dev)
        self.state = wp.zeros(2, dtype=wp.int32, device=dev)
        self.not_done = wp.zeros(1, dtype=wp.int32, device=dev)
        self.use_while = loop in ("auto", "capture_while")
        self.op = SevenPointOperator()  # the arrays and coefficients of the current solve

    def solve(
        self,
        x: wp.array,
        b: wp.array,
        cell_flag: wp.array,
        open_count: wp.array,
        *,
        c0: float,
        c1: float,
        dirichlet: bool,
        tol: float,
        max_iterations: int,
    ) -> None:
        """Solve A x = b on the air cells, starting from x (warm start); x of non-air cells is left alone."""
        L = self.launcher
        op = set_operator(self.op, cell_flag, open_count, c0, c1, dirichlet)
        mg = self.preconditioner
        z_mode = Z_JACOBI if mg is None else Z_RED_FROM_ZERO
        mg_diag = self.z if mg is None else mg.diag[0]  # read only with Z_RED_FROM_ZERO

        def precondition(slot: int) -> None:
            """z = M^-1 r and r.z into scalars[slot], after the kernel that wrote r did the V-cycle's first
            half sweep."""
            if mg is not None:
                mg.apply(self.r, self.z, self.state, self.scalars, slot, first_done=True)

        L.launch(self.phase, pcg_reset, 1, [self.scalars, self.state, wp.float64(tol)])
        if mg is not None:
            mg.prepare(cell_flag, open_count, c0, c1, dirichlet)
        L.launch(
            self.phase,
            pcg_start,
            self.padded,
            [x, b, op, z_mode, mg_diag, self.r, self.z, self.p_pair, self.scalars],
            block_dim=BLOCK,
        )
        L.launch(self.phase, pcg_check, 1, [self.scalars, self.state, self.not_done, max_iterations, 0])
        precondition(RZ)

        def iteration() -> None:
            L.launch(
                self.phase,
                pcg_matvec,
                self.padded,
                [self.z, self.p_pair, op, self.q, self.scalars, self.state],
                block_dim=BLOCK,
            )
            L.launch(
                self.phase,
                pcg_update,
                self.padded,
                [op, self.p_pair, self.q, x, self.r, z_mode, mg_diag, self.z, self.scalars, self.state],
                block_dim=BLOCK,
            )
            precondition(RZ_NEW)
            L.launch(self.phase, pcg_check, 1, [self.scalars, self.state, self.not_done, max_iterations, 1])

        if self.use_while:
            wp.capture_while(self.not_done, iteration)
        else:
            for _ in range(max_iterations):
                iteration()

    def iterations_array(self) -> wp.array:
        return self.state

    def last(self) -> tuple[int, float]:
        """(iterations, relative residual) of the last solve: a host read, for diagnostics only."""
        return int(self.state.numpy()[ITERATIONS]), float(self.scalars.numpy()[RESIDUAL])
