"""Pressure solvers of the liquid by name (``liquid.pressure_solver``; the config's choices are these keys).

Each takes the LiquidSystem at construction and provides ``before_forces(dt)`` (after the densities, before
the non-pressure forces: DFSPH's divergence-free pass, which corrects ``particle_v``), ``solve(dt)``
(Algorithm 1 line 6: leave the pressure acceleration of the next move in ``particle_pressure_accel`` and the
pressure in ``particle_pressure``, counting iterations into ``solver_state``) and ``checkpoint_arrays()``
(its own state beyond the system's), ``divergence_iterations()`` (host read, for the diagnostics).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from hpcevap.liquid import pcisph
from hpcevap.liquid.dfsph import Dfsph

if TYPE_CHECKING:
    import warp as wp

    from hpcevap.liquid.system import LiquidSystem


class PressureSolver(Protocol):
    def before_forces(self, dt: float) -> None: ...

    def solve(self, dt: float) -> None: ...

    def checkpoint_arrays(self) -> dict[str, wp.array]: ...

    def divergence_iterations(self) -> float: ...


class Pcisph:
    """Solenthaler & Pajarola 2009 (pcisph.py); all its state is the system's."""

    def __init__(self, liq: LiquidSystem) -> None:
        self.liq = liq

    def before_forces(self, dt: float) -> None:
        pass

    def solve(self, dt: float) -> None:
        pcisph.solve(self.liq, dt)

    def checkpoint_arrays(self) -> dict[str, wp.array]:
        return {}

    def divergence_iterations(self) -> float:
        return 0.0


PRESSURE_SOLVERS: dict[str, type] = {"pcisph": Pcisph, "dfsph": Dfsph}
