"""SolverCoupled: one step of Algorithm 1 over the systems the scene has, and nothing else.

Phase 1 liquid, phase 2 air, phase 3 exchange (and the surface's own bookkeeping). On CUDA the whole step is
captured once per dt as a graph and replayed (launch overhead ~1.2 us instead of ~15 us per kernel). dt is a
launch argument, so each dt has its own graph; the adaptive dt is quantised (``simulation.quantised_dt``) so
that a run needs only a few, each captured once and kept.
"""

from __future__ import annotations

import warp as wp

from hpcevap.model import Model

MAX_GRAPHS = 16
"""Captured step graphs kept (one per dt value)."""


class SolverCoupled:
    def __init__(self, model: Model, *, use_graph: bool | None = None) -> None:
        self.model = model
        device = model.launcher.device
        self.use_graph = device.is_cuda if use_graph is None else (use_graph and device.is_cuda)
        self._graphs: dict[float, object] = {}

    def _step_systems(self, dt: float) -> None:
        for system in self.model.systems:
            system.step(dt)

    def step(self, dt: float) -> None:
        if not self.use_graph:
            self._step_systems(dt)
            return
        graph = self._graphs.get(dt)
        if graph is None:
            if len(self._graphs) >= MAX_GRAPHS:  # an unquantised dt sequence: keep memory bounded
                self._graphs.pop(next(iter(self._graphs)))
            with wp.ScopedCapture(device=self.model.launcher.device) as capture:
                self._step_systems(dt)
            graph = self._graphs[dt] = capture.graph
        wp.capture_launch(graph)
