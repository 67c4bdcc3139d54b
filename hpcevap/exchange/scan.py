"""A deterministic device prefix sum of an int32 array, in block tiles (a scan-then-propagate scan).

Free-slot allocation for condensed particles (§6.3) must run inside the step without host reads and give the
same slots on every run and device: an atomic counter would hand slots out in thread-scheduling order. The
inclusive scan of a 0/1 flag array ranks the flagged entries. Integer sums in any order are exact, so the
ranks are the same wherever they are computed.

Each block scans its tile of ``TILE`` entries (``wp.tile_scan_inclusive``) and writes the tile's total;
the totals are scanned the same way (recursively, one level per factor of ``TILE``); each entry then adds
the scanned total of the tiles before its own. A capacity up to ``TILE`` takes 1 launch, up to ``TILE``^2
(1,048,576) 3, each launch one pass over the array: the ceil(log2 n) passes of a Hillis-Steele scan were
15 launches a step at SCA Logo's 32,768 particle slots. The launch counts are fixed at set-up, so the step
stays graph-capturable.
"""

from __future__ import annotations

import warp as wp

from hpcevap.launch import BLOCK, KernelLauncher

TILE = 1024
"""Entries a block scans (4 a thread of a BLOCK-thread block)."""


@wp.kernel
def scan_tiles(
    values: wp.array(dtype=wp.int32), scanned: wp.array(dtype=wp.int32), totals: wp.array(dtype=wp.int32)
):
    """Each block's tile of ``values`` scanned into ``scanned``, its sum into totals[block] (the tail of the
    last tile loads as zeros and is not stored)."""
    b, _lane = wp.tid()  # a block of BLOCK threads a tile
    t = wp.tile_load(values, shape=TILE, offset=b * TILE)
    wp.tile_store(scanned, wp.tile_scan_inclusive(t), offset=b * TILE)
    wp.tile_store(totals, wp.tile_sum(t), offset=b)


@wp.kernel
def add_tile_offsets(scanned_totals: wp.array(dtype=wp.int32), scanned: wp.array(dtype=wp.int32)):
    """Every entry past the first tile adds the sum of the tiles before its own."""
    i = wp.tid()
    b = i // TILE
    if b > 0:
        scanned[i] = scanned[i] + scanned_totals[b - 1]


class InclusiveScan:
    """``run(flags)`` leaves the inclusive prefix sum of ``flags`` in ``result`` (flags is left as it is)."""

    def __init__(self, n: int, device: wp.context.Device | str, flags: wp.array | None = None) -> None:
        """``flags``: the array to scan (n entries), else a new one (``flags``, written by the caller)."""
        self.n = max(n, 1)
        self.tiles = (self.n + TILE - 1) // TILE
        self.flags = flags if flags is not None else wp.zeros(self.n, dtype=wp.int32, device=device)
        self.result = wp.zeros(self.n, dtype=wp.int32, device=device)
        self.totals = wp.zeros(self.tiles, dtype=wp.int32, device=device)
        self.of_totals = InclusiveScan(self.tiles, device, self.totals) if self.tiles > 1 else None
        """The scan of the tiles' totals, None with one tile."""

    def launches(self) -> int:
        """Launches of one ``run``."""
        return 1 if self.of_totals is None else 2 + self.of_totals.launches()

    def run(self, launcher: KernelLauncher, phase: str) -> wp.array:
        launcher.launch(
            phase, scan_tiles, (self.tiles, BLOCK), [self.flags, self.result, self.totals], block_dim=BLOCK
        )
        if self.of_totals is not None:
            offsets = self.of_totals.run(launcher, phase)
            launcher.launch(phase, add_tile_offsets, self.n, [offsets, self.result])
        return self.result
