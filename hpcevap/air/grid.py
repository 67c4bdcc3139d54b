"""The uniform MAC grid of the air: geometry, boundary faces and cell classification (Algorithm 1, line 7).

Face types (``face_type_u/v/w``, int32, shaped like the face arrays) are fixed at set-up:
``FACE_INTERIOR`` between two cells (open to flow when both are air), ``FACE_WALL`` a closed domain face,
``FACE_OPEN`` an outflow face (pressure 0, zero-gradient scalars) and ``FACE_NOZZLE + n`` a face of inflow
nozzle n (prescribed normal velocity, temperature and vapour density).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from hpcevap.config.air import FACE_NAMES, AirConfig
from hpcevap.errors import SceneError

AIR = wp.constant(0)
SOLID = wp.constant(1)
LIQUID = wp.constant(2)

FACE_INTERIOR = wp.constant(0)
FACE_WALL = wp.constant(1)
FACE_OPEN = wp.constant(2)
FACE_NOZZLE = wp.constant(3)


@dataclass(frozen=True)
class GridGeometry:
    origin: tuple[float, float, float]
    h: float
    shape: tuple[int, int, int]

    @classmethod
    def from_domain(cls, origin: tuple[float, float, float], size: tuple[float, float, float], h: float):
        """nx = round(size / h), at least 1; the cell edge stays h, so the grid may differ from the domain by
        under half a cell per axis (the domain faces are the grid's faces)."""
        shape = tuple(max(1, int(round(s / h))) for s in size)
        return cls(tuple(float(o) for o in origin), float(h), shape)  # type: ignore[arg-type]

    def centres(self, axis: int) -> np.ndarray:
        return self.origin[axis] + (np.arange(self.shape[axis]) + 0.5) * self.h

    def cell_centres(self) -> np.ndarray:
        """(nx, ny, nz, 3) cell-centre positions [m]."""
        x, y, z = np.meshgrid(self.centres(0), self.centres(1), self.centres(2), indexing="ij")
        return np.stack([x, y, z], axis=-1)

    def face_shape(self, axis: int) -> tuple[int, int, int]:
        s = list(self.shape)
        s[axis] += 1
        return tuple(s)  # type: ignore[return-value]


def face_types(geom: GridGeometry, air: AirConfig) -> list[np.ndarray]:
    """Face type arrays for the three axes from the [air.boundary] kinds and the inflow nozzles."""
    out = []
    for axis in range(3):
        t = np.zeros(geom.face_shape(axis), dtype=np.int32)
        for side in range(2):
            kind = getattr(air.boundary, FACE_NAMES[2 * axis + side])
            sl = [slice(None)] * 3
            sl[axis] = 0 if side == 0 else geom.shape[axis]
            t[tuple(sl)] = FACE_WALL if kind == "wall" else FACE_OPEN
        out.append(t)
    for n, noz in enumerate(air.inflow):
        f = FACE_NAMES.index(noz.face)
        axis, side = divmod(f, 2)
        tang = [a for a in range(3) if a != axis]
        sl: list = [slice(None)] * 3
        sl[axis] = 0 if side == 0 else geom.shape[axis]
        masks = []
        for a, c, hs in zip(tang, noz.center_m, noz.half_size_m, strict=True):
            xc = geom.centres(a)
            masks.append(np.abs(xc - c) <= hs)
        patch = np.outer(masks[0], masks[1])
        if not patch.any():
            raise SceneError(
                f"the nozzle covers no face centre of the grid (cell size {geom.h} m): "
                "make half_size_m larger than half a cell or move center_m onto the face",
                key=f"air.inflow[{n}]",
            )
        plane = out[axis][tuple(sl)]
        plane[patch] = FACE_NOZZLE + n
    return out


def open_face_count(geom: GridGeometry, types: list[np.ndarray]) -> np.ndarray:
    """Per cell, how many of its domain faces are open (the Dirichlet p = 0 faces of the pressure solve)."""
    c = np.zeros(geom.shape, dtype=np.int32)
    for axis in range(3):
        t = types[axis]
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis] = slice(0, geom.shape[axis])
        hi[axis] = slice(1, geom.shape[axis] + 1)
        c += (t[tuple(lo)] == FACE_OPEN).astype(np.int32) + (t[tuple(hi)] == FACE_OPEN).astype(np.int32)
    return c


@wp.func
def shifted(c: wp.vec3i, axis: int, d: int) -> wp.vec3i:
    """c moved by d cells along axis."""
    out = c
    out[axis] = out[axis] + d
    return out


@wp.func
def face_exists(axis: int, f: wp.vec3i, cell_flag: wp.array3d(dtype=wp.int32)) -> bool:
    """Face index f (of a launch over (nx + 1, ny + 1, nz + 1)) is a face of the axis: below n + 1 along it,
    below n across it."""
    ok = True
    for a in range(3):
        if a != axis and f[a] >= cell_flag.shape[a]:
            ok = False
    return ok


@wp.func
def is_air(cell_flag: wp.array3d(dtype=wp.int32), c: wp.vec3i) -> bool:
    """True when c lies inside the grid and is an air cell."""
    if c[0] < 0 or c[1] < 0 or c[2] < 0:
        return False
    if c[0] >= cell_flag.shape[0] or c[1] >= cell_flag.shape[1] or c[2] >= cell_flag.shape[2]:
        return False
    return cell_flag[c[0], c[1], c[2]] == AIR


@wp.kernel
def mark_particles_solid(
    rigid_x: wp.array(dtype=wp.vec3), origin: wp.vec3, h: float, static_flag: wp.array3d(dtype=wp.int32)
):
    """Any cell holding a rigid particle is solid (particles outside the grid are ignored)."""
    p = wp.tid()
    g = (rigid_x[p] - origin) / h
    i = int(wp.floor(g[0]))
    j = int(wp.floor(g[1]))
    k = int(wp.floor(g[2]))
    if i >= 0 and j >= 0 and k >= 0:
        if i < static_flag.shape[0] and j < static_flag.shape[1] and k < static_flag.shape[2]:
            static_flag[i, j, k] = SOLID


@wp.kernel
def reset_flags(static_flag: wp.array3d(dtype=wp.int32), cell_flag: wp.array3d(dtype=wp.int32)):
    i, j, k = wp.tid()
    cell_flag[i, j, k] = static_flag[i, j, k]


@wp.kernel
def mark_liquid(
    particle_x: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    origin: wp.vec3,
    h: float,
    cell_flag: wp.array3d(dtype=wp.int32),
):
    """A non-solid cell holding an active liquid particle is liquid (all writers store the same value)."""
    p = wp.tid()
    if particle_active[p] == 0:
        return
    g = (particle_x[p] - origin) / h
    i = int(wp.floor(g[0]))
    j = int(wp.floor(g[1]))
    k = int(wp.floor(g[2]))
    if i >= 0 and j >= 0 and k >= 0:
        if i < cell_flag.shape[0] and j < cell_flag.shape[1] and k < cell_flag.shape[2]:
            if cell_flag[i, j, k] != SOLID:
                cell_flag[i, j, k] = LIQUID


@wp.func
def unflat_cell(c: int, ny: int, nz: int) -> wp.vec3i:
    """Cell (i, j, k) of the flat index (i * ny + j) * nz + k."""
    return wp.vec3i(c // (ny * nz), (c // nz) % ny, c % nz)


@wp.func
def padded_cell(t: int, nx: int, ny: int, nz: int) -> wp.vec3i:
    """Cell of thread t of a launch padded to whole blocks of BLOCK threads, or (-1, -1, -1) for a padding
    thread (it still joins the block sums, with zeros)."""
    if t < nx * ny * nz:
        return unflat_cell(t, ny, nz)
    return wp.vec3i(-1, -1, -1)


@wp.kernel
def clear_flag(flag: wp.array(dtype=wp.int32)):
    """flag[0] = 0 (before ``flags_changed``)."""
    flag[0] = 0


@wp.kernel
def flags_changed(
    cell_flag: wp.array3d(dtype=wp.int32),
    masked_flag: wp.array3d(dtype=wp.int32),
    changed: wp.array(dtype=wp.int32),
):
    """changed = 1 when some cell's flag differs from ``masked_flag`` (the flags its user last acted on, -1
    before the first: the exchange's masking, the multigrid's levels), which takes the current flags.
    Launched over the cells padded to whole blocks: one store per block with a change."""
    t = wp.tid()
    c = padded_cell(t, cell_flag.shape[0], cell_flag.shape[1], cell_flag.shape[2])
    d = 0
    if c[0] >= 0:
        f = cell_flag[c[0], c[1], c[2]]
        if f != masked_flag[c[0], c[1], c[2]]:
            d = 1
            masked_flag[c[0], c[1], c[2]] = f
    block = wp.tile_max(wp.tile(d))
    if t % wp.block_dim() == 0 and block[0] != 0:
        changed[0] = 1
