"""Static textures of the rigid surfaces (paper §4.3): texel position x_t, normal, area A_t, chart uv.

Every textured rigid is cut into charts (a plane is one, a box six faces, a sphere six cube-sphere faces, a
glass five walls, a mesh one atlas of per-triangle grids). A chart is a grid of texels that becomes one
image; each texel stores where it is in the world and how much surface it stands for, so that the areas of
a chart sum to the chart's analytic area (the texel water budget relies on A_t, Alg. 2). Host-side NumPy,
built once: rigids are static (§4.4).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

WorldMap = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""(n, 2) chart-metric coordinates [m] -> world positions (n, 3) and outward unit normals (n, 3)."""
InsideTest = Callable[[np.ndarray], np.ndarray]
"""(n, 2) chart-metric coordinates -> bool (n,): inside the patch."""


@dataclass
class Patch:
    """A piece of a chart in 2-D metric coordinates, where Poisson-disk seeds are drawn (Bridson 2007).

    Metric means lengths in the patch are (close to) lengths on the surface, so the annulus [r, 2r] of
    Bridson's candidates is an annulus on the surface; the minimum distance is checked in the world anyway.
    """

    chart: int
    lo: np.ndarray
    hi: np.ndarray
    to_world: WorldMap
    inside: InsideTest
    area: float
    """Surface area of the patch [m2], to size the number of initial darts."""
    rim_distance: Callable[[np.ndarray], np.ndarray] | None = None
    """(n, 2) chart-metric coordinates -> distance to the rim of a face that ends at a convex edge (a flat
    rectangle's border); None where the patch has no such rim (a closed cylinder's seam, a mesh)."""


@dataclass
class ChartTexels:
    """The texels of one chart, before they are concatenated into the atlas."""

    name: str
    x: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    uv: np.ndarray
    """Where the mask image is sampled, in [0, 1]^2 (v up: image row 0 is v = 1)."""
    pixel: np.ndarray
    """(row, col) of the texel in the chart image."""
    image_shape: tuple[int, int]
    analytic_area: float
    patches: list[tuple] = field(default_factory=list)
    """(lo, hi, to_world, inside, area[, rim_distance]): the fields of ``Patch`` after its chart."""


@dataclass
class Chart:
    name: str
    body: int
    image_shape: tuple[int, int]
    analytic_area: float
    start: int
    """First texel of the chart: a chart's texels are contiguous."""
    stop: int


@dataclass
class Atlas:
    """All texels of a scene (concatenated charts) and the charts' Poisson-disk patches."""

    x: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    uv: np.ndarray
    pixel: np.ndarray
    chart: np.ndarray
    body: np.ndarray
    charts: list[Chart]
    patches: list[Patch]

    @property
    def count(self) -> int:
        return len(self.area)


def grid_centres(n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Texel centres (u, v) in [0, 1]^2 of an n_u x n_v grid, flattened row-major in v, and (row, col).

    Row 0 of the image is the top (v = 1), so an image written from it looks like the surface seen from
    outside with v up.
    """
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v), indexing="xy")
    u = (i.ravel() + 0.5) / n_u
    v = (j.ravel() + 0.5) / n_v
    pixel = np.stack([n_v - 1 - j.ravel(), i.ravel()], 1).astype(np.int32)
    return u, v, pixel


def cells_along(length: float, texel: float) -> int:
    """Texels along an edge: the nearest integer, at least 1; the texel edge is stretched to fit exactly."""
    return max(1, int(round(length / texel)))


def build_atlas(rigids: list, scene_dir: Path, default_texel_m: float) -> Atlas:
    """Texels of every rigid with a ``texture`` table; ``rigids`` is ``scene.config.rigid``."""
    from hpcevap.surface.shapes_flat import box_charts, plane_charts
    from hpcevap.surface.shapes_mesh import mesh_charts
    from hpcevap.surface.shapes_round import glass_charts, sphere_charts

    builders = {
        "plane": lambda r, h: plane_charts(r, h),
        "box": lambda r, h: box_charts(r, h),
        "sphere": lambda r, h: sphere_charts(r, h),
        "glass": lambda r, h: glass_charts(r, h),
        "mesh": lambda r, h: mesh_charts(r, h, scene_dir),
    }
    parts: list[tuple[int, ChartTexels]] = []
    for body, rigid in enumerate(rigids):
        if rigid.texture is None:
            continue
        texel = rigid.texture.texel_size_m or default_texel_m
        parts.extend((body, c) for c in builders[rigid.shape](rigid, texel))
    charts: list[Chart] = []
    patches: list[Patch] = []
    start = 0
    for cid, (body, c) in enumerate(parts):
        charts.append(Chart(c.name, body, c.image_shape, c.analytic_area, start, start + len(c.area)))
        start += len(c.area)
        patches.extend(Patch(cid, *p) for p in c.patches)

    def cat(attr: str, dtype: type, width: int | None) -> np.ndarray:
        arrays = [getattr(c, attr) for _, c in parts]
        if not arrays:
            return np.zeros((0, width) if width else (0,), dtype)
        return np.concatenate(arrays).astype(dtype)

    return Atlas(
        x=cat("x", np.float64, 3),
        normal=cat("normal", np.float64, 3),
        area=cat("area", np.float64, None),
        uv=cat("uv", np.float64, 2),
        pixel=cat("pixel", np.int32, 2),
        chart=np.concatenate(
            [np.full(len(c.area), k, np.int32) for k, (_, c) in enumerate(parts)] or [[]]
        ).astype(np.int32),
        body=np.concatenate([np.full(len(c.area), b, np.int32) for b, c in parts] or [[]]).astype(np.int32),
        charts=charts,
        patches=patches,
    )
