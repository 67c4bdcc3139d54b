"""Synthetic arrays for the exchange kernels: a few cells, a few particles or texels, no other system."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from hpcevap.air.sampling import AirGridView, air_grid_view
from hpcevap.exchange.neighbors import PAIRS, mark_air_near, particle_cell_pairs

DEVICE = "cpu"


@dataclass
class Grid:
    shape: tuple[int, int, int]
    h: float
    origin: wp.vec3
    cell_vapor: wp.array
    cell_temperature: wp.array
    cell_flag: wp.array
    face_u: wp.array
    face_v: wp.array
    face_w: wp.array

    @property
    def volume(self) -> float:
        return self.h**3

    # The AirSystem names (docs/interfaces.md), so that air_grid_view reads a Grid as it reads the air.
    grid_origin = property(lambda self: self.origin)
    cell_size = property(lambda self: self.h)
    cell_volume = property(lambda self: self.volume)

    def view(self) -> AirGridView:
        return air_grid_view(self)


def make_grid(
    shape=(3, 3, 3),
    h=0.01,
    vapor=1.0e-8,
    temperature=293.15,
    flags=None,
    rng=None,
    wind=0.0,
    device=DEVICE,
) -> Grid:
    nx, ny, nz = shape
    if rng is not None:
        vap = vapor * rng.uniform(0.0, 2.0, shape)
        tem = temperature + rng.uniform(-10.0, 10.0, shape)
    else:
        vap = np.full(shape, vapor)
        tem = np.full(shape, temperature)
    flag = np.zeros(shape, dtype=np.int32) if flags is None else flags.astype(np.int32)
    u = np.full((nx + 1, ny, nz), wind, dtype=np.float32)
    return Grid(
        shape,
        h,
        wp.vec3(0.0, 0.0, 0.0),
        wp.array(vap, dtype=wp.float64, device=device),
        wp.array(tem.astype(np.float32), dtype=wp.float32, device=device),
        wp.array(flag, dtype=wp.int32, device=device),
        wp.array(u, dtype=wp.float32, device=device),
        wp.zeros((nx, ny + 1, nz), dtype=wp.float32, device=device),
        wp.zeros((nx, ny, nz + 1), dtype=wp.float32, device=device),
    )


def pairs_for(grid: Grid, x: np.ndarray, active: np.ndarray | None = None, device=DEVICE):
    """Device pairs of points x (n, 3) with the grid, via the exchange's own neighbour kernel."""
    n = len(x)
    act = np.ones(n, dtype=np.int32) if active is None else active.astype(np.int32)
    pc = wp.zeros(n * PAIRS, dtype=wp.int32, device=device)
    pw = wp.zeros(n * PAIRS, dtype=wp.float64, device=device)
    view = grid.view()
    near = wp.zeros(view.cell_flag.shape, dtype=wp.int32, device=device)
    wp.launch(mark_air_near, dim=near.shape, inputs=[view.cell_flag, near], device=device)
    wp.launch(
        particle_cell_pairs,
        dim=n,
        inputs=[
            wp.array(x.astype(np.float32), dtype=wp.vec3, device=device),
            wp.array(act, dtype=wp.int32, device=device),
            view,
            near,
            pc,
            pw,
        ],
        device=device,
    )
    return pc, pw


def f64(a, device=DEVICE) -> wp.array:
    return wp.array(np.asarray(a, dtype=np.float64), dtype=wp.float64, device=device)


def f32(a, device=DEVICE) -> wp.array:
    return wp.array(np.asarray(a, dtype=np.float32), dtype=wp.float32, device=device)


def i32(a, device=DEVICE) -> wp.array:
    return wp.array(np.asarray(a, dtype=np.int32), dtype=wp.int32, device=device)


def vec3(a, device=DEVICE) -> wp.array:
    return wp.array(np.asarray(a, dtype=np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
