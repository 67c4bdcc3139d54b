"""Per-cell sums over the texel <-> cell pairs as a cell-major gather, without float64 atomics: Algorithm 2
lines 15-16 and 18-23, and the saturation damping's stiffness.

Every (texel t, cell c) pair adds a float64 number into cell c. Added pair by pair with ``wp.atomic_add``, a
flat mirror's 1M texels meet in a few thousand cells, so ~2,000 atomics hit each cell address per kernel and
serialise on a GPU (the Eva column took 22.4 of the 30.5 ms of an sca_logo step on an H200, b3bf702). Texel
stencils are static (§4.4, ``hpcevap.exchange.neighbors``: rigids do not move, only the masking follows the
liquid cells), so the pairs that can name a cell are known at set-up. ``CellGather`` keeps them as
compressed sparse rows: the cells some pair can name, and per cell its candidate pairs p = t * PAIRS + n in
ascending p. The texel kernels write per-pair (or per-texel) values only, and one gather kernel per consumer
adds to each listed cell the values of the candidates whose current ``pair_cell`` is that cell.

Candidates: with static cell flags (no liquid, ``AirSystem.flags_static``) the masked pairs themselves,
fixed from set-up on. Otherwise both of a texel's stencils (``mask_static_pairs`` picks one each step)
without the static solid cells: a liquid cell is air in ``static_flag``, a solid one never is air.

``ExchangeSystem`` builds the gather on a GPU only: on the CPU a float64 ``atomic_add`` is a plain add on
one thread, nothing contends, and the pair-by-pair adds cost less than the gather's extra passes.

Order: a cell's candidates are added in ascending p starting from the cell's value. On the CPU (one lane
per cell, Warp's CPU tile width) that is the order in which the single-threaded CPU applies the per-pair
atomics, so the gather gives the same bits as the atomic path there. On a GPU a block per cell: lane l
adds candidates l, l + B, ... (lane 0 from the cell's value), then ``tile_sum`` combines the lanes in a
fixed tree, another order than the atomics' (the same sum to rounding) but the same bits every run: unlike
the atomics the GPU gather is deterministic.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import warp as wp

from hpcevap.air.grid import AIR, unflat_cell
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.launch import KernelLauncher, one_lane

CANDIDATES_PER_LANE = 8
"""GPU lanes per cell: the power of two in [32, 256] that gives each lane about this many candidates of the
mean cell. A thread per cell would put only a few thousand threads (the listed cells) on thousands of
dependent, scattered loads each (a GPU wants ~1e5 threads in flight); a block per cell shortens each walk
by the lane count, and neighbouring lanes read neighbouring candidates (texels of one row) together."""


def stencil_candidates(stencil_cell: np.ndarray, static_flag: np.ndarray) -> np.ndarray:
    """(surfels, PAIRS, 2) flat cells that pair p = s * PAIRS + n can name (-1: none) where the cell flags
    change: the cells of both stencils (``static_stencil``) that are not static solids, a cell that both
    stencils name once."""
    c = stencil_cell.reshape(-1, 2, PAIRS).transpose(0, 2, 1).astype(np.int32)
    air = static_flag.reshape(-1)[np.maximum(c, 0)] == AIR
    c = np.where((c >= 0) & air, c, -1)
    c[:, :, 1] = np.where(c[:, :, 1] == c[:, :, 0], -1, c[:, :, 1])
    return c


class CellGather:
    """Compressed sparse rows from cells to the pairs that can name them (module docstring), on the device,
    and the launch size of the gather kernels."""

    def __init__(self, candidates: np.ndarray, device: wp.context.Device) -> None:
        """``candidates``: (surfels, PAIRS, k) flat cells that pair p = s * PAIRS + n can name, -1 none:
        ``pair_cell`` itself (k = 1) where it is fixed, else ``stencil_candidates``."""
        k = candidates.shape[2]
        cell = candidates.reshape(-1)
        pair = np.repeat(np.arange(candidates.shape[0] * PAIRS, dtype=np.int32), k)
        keep = cell >= 0
        cell, pair = cell[keep], pair[keep]
        order = np.argsort(cell, kind="stable")  # stable: pair stays ascending within a cell
        cells, first = np.unique(cell[order], return_index=True)
        self.count = len(cells)
        """Cells some pair can name; 0: no texel touches air and the gathers launch nothing."""
        start = np.append(first, len(order)).astype(np.int32)
        self.cell = wp.array(np.append(cells, -1).astype(np.int32), dtype=wp.int32, device=device)
        self.start = wp.array(start, dtype=wp.int32, device=device)
        self.pair = wp.array(np.append(pair[order], 0), dtype=wp.int32, device=device)
        self.lanes = 1
        """Threads per cell: 1 where a block has one lane (``launch.one_lane``)."""
        if not one_lane(device):
            mean = len(order) / max(self.count, 1)
            while self.lanes < 32 or (self.lanes < 256 and self.lanes * CANDIDATES_PER_LANE < mean):
                self.lanes *= 2

    def launch(self, launcher: KernelLauncher, phase: str, kernel: Any, inputs: list[Any]) -> None:
        """One block of ``lanes`` threads per listed cell."""
        if self.count:
            launcher.launch(
                phase,
                kernel,
                (self.count, self.lanes),
                [self.cell, self.start, self.pair, *inputs],
                block_dim=self.lanes,
            )


@wp.kernel
def gather_stiffness(
    gather_cell: wp.array(dtype=wp.int32),
    gather_start: wp.array(dtype=wp.int32),
    gather_pair: wp.array(dtype=wp.int32),
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    surfel_k: wp.array(dtype=wp.float64),
    ny: int,
    nz: int,
    cell_stiffness: wp.array3d(dtype=wp.float64),
):
    """cell_stiffness += sum_s alpha_sc k_s over the pairs that name the cell (k_s:
    ``vapor_stiffness_per_surfel``)."""
    a, lane = wp.tid()
    c = gather_cell[a]
    ijk = unflat_cell(c, ny, nz)
    acc = wp.float64(0.0)
    if lane == 0:
        acc = cell_stiffness[ijk[0], ijk[1], ijk[2]]
    for e in range(gather_start[a] + lane, gather_start[a + 1], wp.block_dim()):
        p = gather_pair[e]
        if pair_cell[p] == c:
            acc += pair_weight[p] * surfel_k[p // PAIRS]
    total = wp.tile_sum(wp.tile(acc))
    if lane == 0:
        cell_stiffness[ijk[0], ijk[1], ijk[2]] = total[0]


@wp.kernel
def gather_balance(
    gather_cell: wp.array(dtype=wp.int32),
    gather_start: wp.array(dtype=wp.int32),
    gather_pair: wp.array(dtype=wp.int32),
    pair_cell: wp.array(dtype=wp.int32),
    pair_eva: wp.array(dtype=wp.float64),
    pair_cond: wp.array(dtype=wp.float64),
    ny: int,
    nz: int,
    cell_eva_in: wp.array3d(dtype=wp.float64),
    cell_cond_out: wp.array3d(dtype=wp.float64),
):
    """Algorithm 2 line 16's sums: E_c += sum_t m_eva_c<-t, C_c += sum_t m_cond_t<-c (balanced by the texel's
    factors, ``texel_estimate_balance``)."""
    a, lane = wp.tid()
    c = gather_cell[a]
    ijk = unflat_cell(c, ny, nz)
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    if lane == 0:
        acc = wp.vec2d(cell_eva_in[ijk[0], ijk[1], ijk[2]], cell_cond_out[ijk[0], ijk[1], ijk[2]])
    for e in range(gather_start[a] + lane, gather_start[a + 1], wp.block_dim()):
        p = gather_pair[e]
        if pair_cell[p] == c:
            acc += wp.vec2d(pair_eva[p], pair_cond[p])
    total = wp.tile_sum(wp.tile(acc, preserve_type=True))[0]
    if lane == 0:
        cell_eva_in[ijk[0], ijk[1], ijk[2]] = total[0]
        cell_cond_out[ijk[0], ijk[1], ijk[2]] = total[1]


@wp.kernel
def gather_update(
    gather_cell: wp.array(dtype=wp.int32),
    gather_start: wp.array(dtype=wp.int32),
    gather_pair: wp.array(dtype=wp.int32),
    pair_cell: wp.array(dtype=wp.int32),
    pair_net: wp.array(dtype=wp.float64),
    pair_eva: wp.array(dtype=wp.float64),
    pair_cond: wp.array(dtype=wp.float64),
    cell_w_cond: wp.array3d(dtype=wp.float64),
    ny: int,
    nz: int,
    cell_vapor: wp.array3d(dtype=wp.float64),
    cell_evaporated: wp.array3d(dtype=wp.float64),
    cell_condensed: wp.array3d(dtype=wp.float64),
):
    """Algorithm 2 lines 18-23, the cells' side of ``texel_update``: m_c -= sum_t d, the float64 numbers the
    texels add (``pair_net``), and the cumulative tallies of m_eva and m_cond w_cond_c."""
    a, lane = wp.tid()
    c = gather_cell[a]
    ijk = unflat_cell(c, ny, nz)
    w = cell_w_cond[ijk[0], ijk[1], ijk[2]]
    acc = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    if lane == 0:
        acc = wp.vec3d(
            cell_vapor[ijk[0], ijk[1], ijk[2]],
            cell_evaporated[ijk[0], ijk[1], ijk[2]],
            cell_condensed[ijk[0], ijk[1], ijk[2]],
        )
    for e in range(gather_start[a] + lane, gather_start[a + 1], wp.block_dim()):
        p = gather_pair[e]
        if pair_cell[p] == c:
            acc += wp.vec3d(-pair_net[p], pair_eva[p], pair_cond[p] * w)
    total = wp.tile_sum(wp.tile(acc, preserve_type=True))[0]
    if lane == 0:
        cell_vapor[ijk[0], ijk[1], ijk[2]] = total[0]
        cell_evaporated[ijk[0], ijk[1], ijk[2]] = total[1]
        cell_condensed[ijk[0], ijk[1], ijk[2]] = total[2]
