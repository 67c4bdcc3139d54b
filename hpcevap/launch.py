"""Kernel launches of one simulation, counted by phase.

Every kernel of a system goes through its simulation's ``KernelLauncher``: that is how a test proves that a
scene without liquid launches no liquid kernel, and how ``bench`` times phases (``on_launch`` is called
with each launch's phase before it is enqueued). There is one launcher per simulation object (no global
state), so several simulations can share a process.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import warp as wp


class KernelLauncher:
    """Launches kernels on one device and counts them per phase (``"air.advect"``, ``"liquid.pcisph"``)."""

    def __init__(self, device: wp.context.Device | str) -> None:
        self.device = wp.get_device(device)
        self.counts: Counter[str] = Counter()
        self.on_launch: Callable[[str], None] | None = None

    def launch(
        self,
        phase: str,
        kernel: Any,
        dim: int | Sequence[int],
        inputs: Sequence[Any],
        outputs: Sequence[Any] = (),
        *,
        block_dim: int = 256,
    ) -> None:
        self.counts[phase] += 1
        if self.on_launch is not None:
            self.on_launch(phase)
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device, block_dim=block_dim)

    def count(self, prefix: str) -> int:
        """Launches so far whose phase is ``prefix`` or starts with ``prefix + '.'``."""
        return sum(n for p, n in self.counts.items() if p == prefix or p.startswith(prefix + "."))
