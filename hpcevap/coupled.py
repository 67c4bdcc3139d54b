"""SolverCoupled: one step of Algorithm 1 over the systems the scene has, and nothing else.

Phase 1 liquid, phase 2 air, phase 3 exchange (and the surface's own bookkeeping). The whole step is captured
once per dt as a graph and replayed: on CUDA a CUDA graph (launch overhead ~1.2 us instead of ~15 us per
kernel), on the CPU Warp's recorded-operation replay in C++ (device loops included; the dam break's step
10 % faster, bit-identical). dt is a launch argument, so each dt has its own graph; the adaptive dt is
quantised (``simulation.quantised_dt``) so that a run needs only a few, each captured once and kept. A
system whose step is not launches only (``System.graph_capturable`` False) turns the capture off.
"""

from __future__ import annotations

import warp as wp

from hpcevap import hashgrid
from hpcevap.model import Model

MAX_GRAPHS = 16
"""Captured step graphs kept (one per dt value and what each system advances by in it)."""


class SolverCoupled:
    def __init__(self, model: Model, *, use_graph: bool | None = None) -> None:
        self.model = model
        self._use_graph = use_graph
        self._graphs: dict[tuple[float, ...], object] = {}
        self._step_grids: list[hashgrid.StepGrid] = []

    @property
    def use_graph(self) -> bool:
        """Capture and replay the step: as asked, else whenever every system's step is launches only (read at
        each step, so a system may turn it off after the solver was made)."""
        if self._use_graph is not None:
            return self._use_graph
        return all(getattr(system, "graph_capturable", True) for system in self.model.systems)

    @use_graph.setter
    def use_graph(self, value: bool) -> None:
        self._use_graph = value

    def plan(self, dt: float) -> tuple[float, ...]:
        """What each system advances by in the coupled step of ``dt`` about to run (``System.advance_by``;
        the air may sit a step out, ``air/update_cycle.py``), the systems' host state moved on by the step."""
        return tuple(system.advance_by(dt) for system in self.model.systems)

    def run_planned(self, advances: tuple[float, ...]) -> None:
        """The launches of one planned step, without a graph."""
        for system, dt in zip(self.model.systems, advances, strict=True):
            if dt > 0.0:
                system.step(dt)
            else:
                system.hold()

    def step(self, dt: float) -> None:
        # A graph per plan, so that a replay runs what step()'s Python would have chosen.
        advances = self.plan(dt)
        if not self.use_graph:
            self.run_planned(advances)
            return
        graph = self._graphs.get(advances)
        if graph is None:
            if len(self._graphs) >= MAX_GRAPHS:  # an unquantised dt sequence: keep memory bounded
                self._graphs.pop(next(iter(self._graphs)))
            self._step_grids = [g for s in self.model.systems for g in s.step_hash_grids()]
            cuda = [g.grid for g in self._step_grids if g.grid.device.is_cuda]
            if len({g.dtype for g in cuda}) < len(cuda):  # hashgrid's docstring: one static per type
                raise RuntimeError("a captured step may rebuild at most one CUDA hash grid of each type")
            for g in self._step_grids:
                hashgrid.register(g)
                hashgrid.restore(g)  # so that the build inside the capture need not wait for the device
            with wp.ScopedCapture(device=self.model.launcher.device) as capture:
                self.run_planned(advances)
            graph = self._graphs[advances] = capture.graph
        else:
            for g in self._step_grids:
                hashgrid.restore(g)
            for system, advanced in zip(self.model.systems, advances, strict=True):
                if advanced > 0.0:  # what step()'s Python would have set
                    system.last_dt = advanced
        wp.capture_launch(graph)
