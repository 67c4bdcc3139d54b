"""Multi-rate coupling: the air advanced once every N coupled steps, over their summed time.

A coupled step's dt is set by its stiffest system. In the drop scenes that is the liquid's force bound
(~0.3 ms at 0.5 mm spacing), while the air's own constraints (the scalar Courant number on 2 mm cells, the
buoyancy and diffusion time scales, each of milliseconds or more) would allow the paper's 4 ms. With
``air.update_dt_s`` set, the air sits out the steps in between: the exchange still adds every step's vapour
and heat to the cells (it writes them directly, so the water budget closes at every step), and the air then
moves what accumulated with one step of N dt. The liquid and the exchange read an air velocity and cell
fields up to N - 1 steps old, a lag of at most ``update_dt_s``, the size of the air's own time step.

The cycle's state (steps pending, their dt) is the host's; it goes into the checkpoint, so that a run
resumed mid-cycle steps as an uninterrupted one does. N dt is one multiplication of the same two numbers in
every cycle, so a run at a constant dt uses two step graphs (air and no air), not one per cycle.
"""

from __future__ import annotations

import math

import numpy as np


class AirUpdateCycle:
    """Which coupled steps advance the air, and by how much."""

    def __init__(self, update_dt: float | None) -> None:
        self.update_dt = update_dt
        """The longest time the air advances at once [s] (``air.update_dt_s``); None: every step."""
        self.pending = 0
        """Coupled steps since the air last advanced."""
        self.pending_dt = 0.0
        """The dt of those steps [s]."""
        self.bound = math.inf
        """The air's own bound on the time it advances at once [s] (its ``max_stable_dt``, kept fresh)."""

    def steps_per_update(self, dt: float) -> int:
        """N: the most steps of dt whose sum is within ``update_dt`` and the air's own bound (at least 1)."""
        if self.update_dt is None:
            return 1
        limit = min(self.update_dt, self.bound)
        return max(1, math.floor(limit / dt * (1.0 + 1e-9)))

    def advance_by(self, dt: float) -> float:
        """The time the air advances in the coupled step of ``dt`` about to run (0.0: it sits the step out),
        and the cycle moved on by that step. A dt unlike the pending steps' ends the cycle with this step,
        so that the sum stays one product and a sum (exact and reproducible): that once, the air advances
        the pending time plus ``dt``, up to update_dt + dt (stable still: the scalars sub-step by their
        Courant number on the device, the velocity's advection is semi-Lagrangian)."""
        if self.update_dt is None:
            return dt
        if self.pending and dt != self.pending_dt:
            advanced = self.pending * self.pending_dt + dt
        elif self.pending + 1 >= self.steps_per_update(dt):
            advanced = (self.pending + 1) * dt
        else:
            self.pending += 1
            self.pending_dt = dt
            return 0.0
        self.pending, self.pending_dt = 0, 0.0
        return advanced

    def lag(self) -> float:
        """The coupled time the air has not yet advanced by [s]."""
        return self.pending * self.pending_dt

    # -- checkpoint ----------------------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        return np.array([float(self.pending), self.pending_dt], dtype=np.float64)

    def restore(self, state: np.ndarray) -> None:
        self.pending, self.pending_dt = int(state[0]), float(state[1])
