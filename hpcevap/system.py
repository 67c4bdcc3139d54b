"""The interface every simulated system (air, liquid, surface) and the exchange between them implements.

A system owns its device arrays, allocated once in ``__init__``. ``step`` only launches kernels: no
allocation, no host reads, so that a whole step can be captured as a CUDA graph. Host reads happen in
``diagnostics``, which the simulation calls only when a schedule says so.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
import warp as wp
import xarray as xr

from hpcevap.hashgrid import StepGrid
from hpcevap.launch import KernelLauncher


class System(ABC):
    """Base class. Subclasses set ``name`` and ``phases`` and implement the methods below."""

    name: ClassVar[str] = "system"
    phases: ClassVar[tuple[str, ...]] = ()
    """The phases ``step`` runs, in order, as they appear in the run log (``"air.advect"``, ...)."""
    budget_variable: ClassVar[str | None] = None
    """For systems beyond air/liquid/surface: which budget variable ``water_mass`` adds to."""
    variables: ClassVar[dict[str, dict[str, str]]] = {}
    """CF metadata (units, long_name, optional standard_name) of extra keys ``diagnostics`` returns."""
    graph_capturable: ClassVar[bool] = True
    """``step`` is kernel launches only, so ``SolverCoupled`` captures it into a graph (CUDA graph or Warp's
    CPU replay) and replays it; a step that runs Python between launches (reads arrays, branches on their
    values) must set this False, and the whole step then runs launch by launch."""

    last_dt: float = float("inf")
    """The dt [s] of the last step run. ``step`` sets it when it runs; a replayed graph does not run
    ``step``'s Python, so ``SolverCoupled`` sets it after each replay."""

    def __init__(self, launcher: KernelLauncher) -> None:
        self.launcher = launcher
        self.device = launcher.device

    # -- stepping ------------------------------------------------------------------------------------------
    @abstractmethod
    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds: kernel launches only."""

    def advance_by(self, dt: float) -> float:
        """The time [s] this system advances in the coupled step of ``dt`` about to run, called once before
        it (host state may move on): ``dt``, or 0.0 where the system sits the step out (``hold`` then runs
        instead of ``step``); the air's multi-rate cycle (``air/update_cycle.py``) is the one that does."""
        return dt

    def hold(self) -> None:
        """Kernel launches of a step the system sits out: what other systems read of it kept current."""
        return None  # noqa: B027 - a hook: most systems never sit a step out

    def step_hash_grids(self) -> list[StepGrid]:
        """The hash grids ``step`` rebuilds (``hpcevap.hashgrid`` says why a replay must know them)."""
        return []

    def max_stable_dt(self) -> float | None:
        """A stability bound on dt [s] (host read allowed; called between steps, on a schedule), or None."""
        return None

    # -- budget and diagnostics (host reads) ---------------------------------------------------------------
    def water_mass(self) -> float:
        """Water held by this system [kg], summed in float64."""
        return 0.0

    def diagnostics(self) -> dict[str, float]:
        """Scalars for diagnostics.nc, keyed by CF variable name (see hpcevap.output.variables)."""
        return {}

    def reset_tallies(self) -> None:
        """Zero the counts that ``diagnostics`` reports "since the last record" (after a scheduled record)."""
        return None  # noqa: B027 - a hook: most systems count nothing per record

    def fields(self) -> xr.Dataset | None:
        """Gridded snapshots for fields.nc on the air grid's (x, y, z) coordinates, or None."""
        return None

    # -- checkpoint ----------------------------------------------------------------------------------------
    def checkpoint_arrays(self) -> dict[str, wp.array]:
        """Every array that the next step reads (state, warm starts, accumulators), by a stable name."""
        return {}

    def restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Load what ``checkpoint_arrays`` wrote; shapes and dtypes must match."""
        mine = self.checkpoint_arrays()
        for key, dst in mine.items():
            if key not in arrays:
                raise KeyError(f"checkpoint lacks {self.name}/{key}")
            src = arrays[key]
            if tuple(src.shape) != tuple(dst.numpy().shape):
                raise ValueError(f"checkpoint {self.name}/{key} has shape {src.shape}, expected {dst.shape}")
            wp.copy(dst, wp.array(src, dtype=dst.dtype, device=dst.device))
