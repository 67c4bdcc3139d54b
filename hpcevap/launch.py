"""Kernel launches of one simulation, counted by phase.

Every kernel of a system goes through its simulation's ``KernelLauncher``: that is how a test proves that a
scene without liquid launches no liquid kernel, and how ``bench`` times phases (``on_launch`` is called
with each launch's phase before it is enqueued). There is one launcher per simulation object (no global
state), so several simulations can share a process.

On the CPU, where a step is launched kernel by kernel (no graph), packing a launch's arguments cost ~30 us
of the ~38 us of a ``wp.launch``, as much as a small liquid kernel itself: the launcher keeps recorded
launches (``wp.Launch``) keyed by the kernel, the launch size and the arguments' values (an array by its
identity, a struct by its packed bytes, a scalar or vector by value) and replays them; an argument it
cannot key falls back to ``wp.launch``.
"""

from __future__ import annotations

import ctypes
from collections import Counter, OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import warp as wp

BLOCK = 256
"""Threads per block of every launch (``KernelLauncher.launch``'s default): the block reductions
(``wp.tile_sum``/``wp.tile_max`` and one atomic per block) are launched over whole blocks of it."""


def padded(n: int) -> int:
    """n rounded up to whole blocks of BLOCK threads (a block reduction's launch size; every thread of a block
    must reach its tile operations)."""
    return (n + BLOCK - 1) // BLOCK * BLOCK


WARP_LANES = 32
"""Threads of a GPU warp: the most lanes ``item_lanes`` gives one item."""

FILL_THREADS = 1 << 18
"""Threads that keep a large GPU busy (an H100: 132 SMs x 2,048 resident threads ~ 2.7e5)."""


def one_lane(device: wp.context.Device) -> bool:
    """True where a block runs on one lane: Warp's CPU device, unless ``wp.config.enable_cpu_blocks`` makes
    its blocks as wide as asked (cooperative fibers). Every choice of lanes per item asks this, so the GPU's
    block code (lanes striding a list, tile sums over them) also runs on the CPU when the flag is set
    (tests/foundation/test_cpu_blocks.py)."""
    return device.is_cpu and not wp.config.enable_cpu_blocks


def item_lanes(device: wp.context.Device, items: int) -> int:
    """Threads per item (a particle) for a kernel that splits an item's neighbour loop over a block and adds
    the lanes with ``tile_sum``: 1 where a block has one lane (``one_lane``; the serial order is kept);
    elsewhere the power of two, at most a warp, that brings ``items`` up to ``FILL_THREADS`` threads.
    A thread per item of a few thousand particles walks its ~100 neighbours one dependent load after another
    with the card nearly empty (the drop's 1,213 particles: 0.25 ms a PCISPH density pass on an H100);
    260,000 particles fill it with one thread each."""
    if one_lane(device):
        return 1
    lanes = 1
    while lanes < WARP_LANES and items * lanes * 2 <= FILL_THREADS:
        lanes *= 2
    return lanes


RECORDED_LAUNCHES = 512
"""Recorded CPU launches kept (least recently used dropped first; an adaptive dt makes new ones)."""


_SCALARS = (bool, int, float)


def _arg_key(a: Any) -> Any:
    """A hashable key equal for arguments that pack to the same launch parameter, None if unknown."""
    t = type(a)
    if t is wp.array:
        return id(a)  # the cache holds the array, so its id is not reused
    if t in _SCALARS or isinstance(a, _SCALARS):  # NumPy's float64 is a float
        return (t, a)
    ctype = getattr(a, "_ctype", None)
    if isinstance(ctype, ctypes.Structure):  # a wp.struct instance: its packed fields
        return (t, bytes(ctype))
    if wp.types.type_is_vector(t) or wp.types.type_is_matrix(t):
        return (t, tuple(a))
    return None


class KernelLauncher:
    """Launches kernels on one device and counts them per phase (``"air.advect"``, ``"liquid.pcisph"``)."""

    def __init__(self, device: wp.context.Device | str) -> None:
        self.device = wp.get_device(device)
        self.counts: Counter[str] = Counter()
        self.on_launch: Callable[[str], None] | None = None
        self._recorded: OrderedDict[tuple, tuple[Any, Sequence[Any]]] | None = (
            OrderedDict() if self.device.is_cpu else None
        )

    def launch(
        self,
        phase: str,
        kernel: Any,
        dim: int | Sequence[int],
        inputs: Sequence[Any],
        outputs: Sequence[Any] = (),
        *,
        block_dim: int = BLOCK,
    ) -> None:
        self.counts[phase] += 1
        if self.on_launch is not None:
            self.on_launch(phase)
        if self._recorded is not None:
            keys = tuple(_arg_key(a) for a in (*inputs, *outputs))
            if None not in keys:
                size = dim if isinstance(dim, int) else tuple(dim)
                key = (kernel, size, block_dim, len(inputs), keys)
                hit = self._recorded.get(key)
                if hit is None:
                    cmd = wp.launch(
                        kernel,
                        dim=dim,
                        inputs=inputs,
                        outputs=outputs,
                        device=self.device,
                        block_dim=block_dim,
                        record_cmd=True,
                    )
                    hit = self._recorded[key] = (cmd, (*inputs, *outputs))  # keeps the arrays alive
                    if len(self._recorded) > RECORDED_LAUNCHES:
                        self._recorded.popitem(last=False)
                else:
                    self._recorded.move_to_end(key)
                hit[0].launch()
                return
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device, block_dim=block_dim)

    def count(self, prefix: str) -> int:
        """Launches so far whose phase is ``prefix`` or starts with ``prefix + '.'``."""
        return sum(n for p, n in self.counts.items() if p == prefix or p.startswith(prefix + "."))
