"""The ranks of a sweep: MPI through mpi4py when launched by mpiexec or srun with more than one task, a
single in-process rank otherwise. Device binding by node-local rank; a shared work counter.

Scheduling needs no manager: rank 0 exposes one int64 in an MPI window and every rank (rank 0 included)
takes the next instance of the cost-sorted list with ``MPI_Fetch_and_op(1, SUM)``, so the largest instances
start first and a rank that finishes early takes the next one.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

_SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS", "SLURM_STEP_NUM_TASKS")

TAG_UPDATE = 11


def launched_with_ranks() -> bool:
    """More than one task according to the launcher's environment (no MPI init to find out)."""
    for name in _SIZE_VARIABLES:
        value = os.environ.get(name)
        if value is not None and value.isdigit() and int(value) > 1:
            return True
    return False


class Ranks:
    """One process's view of the sweep's ranks. Serial: rank 0 of 1, everything local."""

    def __init__(self) -> None:
        self.comm: Any = None
        self.rank, self.size = 0, 1
        self.node_rank, self.node_size = 0, 1
        self.host = socket.gethostname()
        self._win: Any = None
        self._listener: threading.Thread | None = None
        self._on_update: Callable[[dict], None] | None = None
        self._done_ranks = 0
        self._lock = threading.Lock()
        if launched_with_ranks():
            from mpi4py import MPI

            self.MPI = MPI
            self.comm = MPI.COMM_WORLD
            self.rank, self.size = self.comm.Get_rank(), self.comm.Get_size()
            node = self.comm.Split_type(MPI.COMM_TYPE_SHARED, key=self.rank)
            self.node_comm = node
            self.node_rank, self.node_size = node.Get_rank(), node.Get_size()

    @property
    def is_root(self) -> bool:
        return self.rank == 0

    # -- collectives (no-ops when serial) ------------------------------------------------------------------
    def bcast(self, value: Any) -> Any:
        return value if self.comm is None else self.comm.bcast(value, root=0)

    def allgather(self, value: Any) -> list[Any]:
        return [value] if self.comm is None else self.comm.allgather(value)

    def node_barrier(self) -> None:
        if self.comm is not None:
            self.node_comm.Barrier()

    # -- the work counter -----------------------------------------------------------------------------------
    def start_counter(self) -> None:
        if self.comm is None:
            self._next = 0
            return
        MPI = self.MPI
        self._win = MPI.Win.Allocate(8 if self.is_root else 0, 8, comm=self.comm)
        if self.is_root:
            self._win.Lock(0)
            np.frombuffer(self._win.tomemory(), dtype=np.int64)[:] = 0
            self._win.Unlock(0)
        self.comm.Barrier()

    def next_index(self) -> int:
        """The next unclaimed position in the work list (atomic over all ranks)."""
        if self.comm is None:
            self._next += 1
            return self._next - 1
        one, got = np.ones(1, np.int64), np.zeros(1, np.int64)
        self._win.Lock(0, self.MPI.LOCK_SHARED)
        self._win.Fetch_and_op(one, got, 0, 0, self.MPI.SUM)
        self._win.Unlock(0)
        return int(got[0])

    # -- state updates to rank 0, which owns the manifest ------------------------------------------------
    def listen(self, on_update: Callable[[dict], None]) -> None:
        """Rank 0: apply updates (its own directly, the others' from a polling thread)."""
        self._on_update = on_update
        if self.comm is None or not self.is_root:
            return
        self._listener = threading.Thread(target=self._listen_loop, name="sweep-manifest", daemon=True)
        self._listener.start()

    def _listen_loop(self) -> None:
        # Iprobe + sleep, not a blocking recv: MPICH's blocking receive spins a core, and the polls also
        # progress the passive-target Fetch_and_op of the other ranks on rank 0's window.
        status = self.MPI.Status()
        while self._done_ranks < self.size - 1:
            if self.comm.Iprobe(source=self.MPI.ANY_SOURCE, tag=TAG_UPDATE, status=status):
                msg = self.comm.recv(source=status.Get_source(), tag=TAG_UPDATE)
                if msg.get("done"):
                    self._done_ranks += 1
                else:
                    self._apply(msg)
            else:
                time.sleep(0.05)

    def _apply(self, update: dict) -> None:
        with self._lock:
            assert self._on_update is not None
            self._on_update(update)

    def report(self, update: dict) -> None:
        if self.is_root:
            self._apply(update)
        else:
            self.comm.send(update, dest=0, tag=TAG_UPDATE)

    def finish(self) -> None:
        """Every rank's updates are applied on rank 0 when this returns there (messages from one rank with
        one tag arrive in order, so 'done' comes after that rank's last update)."""
        if self.comm is None:
            return
        if not self.is_root:
            self.comm.send({"done": True}, dest=0, tag=TAG_UPDATE)
        elif self._listener is not None:
            self._listener.join()
        self.comm.Barrier()
        if self._win is not None:
            self._win.Free()
            self._win = None


def bind_device(requested: str, node_rank: int, ranks_per_gpu: int) -> str:
    """The device of this rank: ``best``/``cuda`` -> card ``node_rank // ranks_per_gpu`` of the node's cards
    (modulo the visible count, so that ``srun --gpus-per-task=1``, where each task sees one card, gives
    cuda:0 to every task), the CPU where the node has none; an explicit ``cpu`` or ``cuda:N`` is taken as is.
    """
    from hpcevap.model import resolve_device

    if requested not in ("best", "cuda"):
        return resolve_device(requested)
    device = resolve_device("best" if requested == "best" else "cuda")
    if device == "cpu":
        return device
    import warp as wp

    return f"cuda:{(node_rank // ranks_per_gpu) % wp.get_cuda_device_count()}"


def device_identity(device: str) -> str:
    """What two ranks compare to know they share a card (PCI bus id where Warp has it)."""
    if device == "cpu":
        return f"{socket.gethostname()}:cpu"
    import warp as wp

    d = wp.get_device(device)
    return f"{socket.gethostname()}:{getattr(d, 'pci_bus_id', None) or d.name}:{device}"
