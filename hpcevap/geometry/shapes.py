"""Signed distances of the rigid shapes (NumPy, metres, negative inside the solid).

Used on the host at set-up: air solid cells, liquid initial placement, sampling checks. Distances are exact
for every shape (the glass through its 2-D profile in the meridian half-plane, meshes to the nearest
triangle); inside/outside of a mesh is the generalized winding number (Jacobson et al. 2013), which stays
correct for slightly open or self-intersecting meshes where ray parity flips.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from hpcevap.config.geometry import Box, Glass, Mesh, Plane, Sphere
from hpcevap.geometry.meshio import read_mesh

__all__ = [
    "DEFAULT_PLANE_THICKNESS_M",
    "in_domain_box",
    "load_rigid_mesh",
    "plane_frame",
    "plane_thickness",
    "signed_distance",
]

DEFAULT_PLANE_THICKNESS_M = 0.01
"""Slab thickness of a plane without ``thickness_m``. Only the inside test sees it (the particles sit on the
top face). 1 cm is a table top or a mirror pane, and at least one air cell at the cell sizes of the paper's
scenes (>= 5 mm), so a plane inside the domain still blocks air; set ``thickness_m`` for anything else."""

_CHUNK = 1 << 21  # point x triangle pairs per NumPy batch: ~100 MB of temporaries


def in_domain_box(origin_m: object, size_m: object, x: np.ndarray) -> np.ndarray:
    """Which points (n, 3) lie inside the domain box, its faces included (a floor exactly on a face stays
    in despite rounding)."""
    lo = np.asarray(origin_m, np.float64)
    hi = lo + np.asarray(size_m, np.float64)
    eps = 1e-9 * float(np.max(hi - lo))
    return np.all((x >= lo - eps) & (x <= hi + eps), axis=1)


def plane_thickness(rigid: Plane) -> float:
    return rigid.thickness_m if rigid.thickness_m is not None else DEFAULT_PLANE_THICKNESS_M


def plane_frame(rigid: Plane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit (normal, u, v) with ``half_size_m`` along u, v. For a normal along +z, u = +x and v = +y."""
    n = np.asarray(rigid.normal, np.float64)
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = a - np.dot(a, n) * n
    u /= np.linalg.norm(u)
    return n, u, np.cross(n, u)


def _box_sdf(local: np.ndarray, half: np.ndarray) -> np.ndarray:
    # Exact distance to an axis-aligned box at the origin (outside: to the nearest face/edge/corner).
    q = np.abs(local) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    return outside + inside


def _segments_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of 2-D points p (n, 2) to segments a-b (k, 2): min over segments."""
    ab = b - a
    ap = p[:, None, :] - a[None]
    t = np.clip(np.sum(ap * ab, -1) / np.sum(ab * ab, -1), 0.0, 1.0)
    return np.min(np.linalg.norm(ap - t[..., None] * ab, axis=-1), axis=1)


def _glass_sdf(rigid: Glass, points: np.ndarray) -> np.ndarray:
    # A body of revolution: the nearest surface point lies in the point's meridian half-plane, so the 3-D
    # distance is the 2-D distance (rho, z) to the profile's surface edges (not the edge on the axis).
    rel = points - np.asarray(rigid.bottom_center_m)
    rho = np.hypot(rel[:, 0], rel[:, 1])
    z = rel[:, 2]
    big_r, h, t = rigid.radius_m, rigid.height_m, rigid.wall_thickness_m
    r = big_r - t
    prof = np.array([[0.0, 0.0], [big_r, 0.0], [big_r, h], [r, h], [r, t], [0.0, t]])
    dist = _segments_distance(np.stack([rho, z], 1), prof[:-1], prof[1:])
    inside = (rho <= big_r) & (z >= 0.0) & (z <= h) & ~((rho < r) & (z > t))
    return np.where(inside, -dist, dist)


@lru_cache(maxsize=16)
def _load_cached(path: str, mtime_ns: int, scale: float, translate: tuple) -> tuple[np.ndarray, np.ndarray]:
    vertices, triangles = read_mesh(path)
    vertices = vertices * scale + np.asarray(translate, np.float64)
    tri = vertices[triangles]
    volume = np.sum(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) / 6.0
    if volume < 0.0:  # inside-out file: flip so that the right-hand normals point out of the solid
        triangles = triangles[:, ::-1]
    vertices.setflags(write=False)
    triangles.setflags(write=False)
    return vertices, np.ascontiguousarray(triangles)


def load_rigid_mesh(rigid: Mesh, scene_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """World-space (vertices, triangles) of a mesh rigid, oriented outward; cached per file version."""
    path = (Path(scene_dir) / rigid.path).resolve()
    mtime = os.stat(path).st_mtime_ns if path.is_file() else 0
    return _load_cached(str(path), mtime, float(rigid.scale), tuple(rigid.translate_m))


def _triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Exact distance of points p (n, 3) to triangles (k, 3 each): (n, k). Ericson, RTCD §5.1.5 regions."""
    ab, ac = (b - a)[None], (c - a)[None]
    ap = p[:, None] - a[None]
    bp = p[:, None] - b[None]
    cp = p[:, None] - c[None]
    d1, d2 = np.sum(ab * ap, -1), np.sum(ac * ap, -1)
    d3, d4 = np.sum(ab * bp, -1), np.sum(ac * bp, -1)
    d5, d6 = np.sum(ab * cp, -1), np.sum(ac * cp, -1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        # Default: the face interior; then override by the Voronoi regions of edges and vertices.
        closest = a[None] + v[..., None] * ab + w[..., None] * ac
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        t_bc = np.where((d4 - d3) + (d5 - d6) != 0, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0.0)
    regions = [
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b[None] + t_bc[..., None] * (c - b)[None],
        (vb <= 0) & (d2 >= 0) & (d6 <= 0), a[None] + t_ac[..., None] * ac,
        (d6 >= 0) & (d5 <= d6), np.broadcast_to(c[None], closest.shape),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0), a[None] + t_ab[..., None] * ab,
        (d3 >= 0) & (d4 <= d3), np.broadcast_to(b[None], closest.shape),
        (d1 <= 0) & (d2 <= 0), np.broadcast_to(a[None], closest.shape),
    ]  # fmt: skip
    for mask, pt in zip(regions[::2], regions[1::2], strict=True):  # later = higher priority, as in RTCD
        closest = np.where(mask[..., None], pt, closest)
    return np.linalg.norm(p[:, None] - closest, axis=-1)


def _winding_number(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Generalized winding number: sum of signed solid angles (Van Oosterom & Strackee 1983) / 4 pi."""
    ra, rb, rc = a[None] - p[:, None], b[None] - p[:, None], c[None] - p[:, None]
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (ra, rb, rc))
    num = np.sum(ra * np.cross(rb, rc), -1)
    den = la * lb * lc + np.sum(ra * rb, -1) * lc + np.sum(ra * rc, -1) * lb + np.sum(rb * rc, -1) * la
    return np.sum(2.0 * np.arctan2(num, den), axis=1) / (4.0 * np.pi)


def _chunked(fn, p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """fn(points, triangles) reduced per point, in batches that bound the (points x triangles) temporaries."""
    step = max(1, _CHUNK // max(1, len(a)))
    return (
        np.concatenate([fn(p[i : i + step], a, b, c) for i in range(0, len(p), step)]) if len(p) else p[:, 0]
    )


def _min_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.min(_triangle_distance(p, a, b, c), axis=1)


_BLOCK_POINTS = 32  # points per spatial block: the per-block cost is a few passes over all triangles


def _mesh_sdf(vertices: np.ndarray, triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    # Points are grouped in spatial blocks. Per block, the exact distance of its centre bounds which
    # triangles can be nearest to any of its points (dist(p, T) >= dist(c, T) - |p - c|), and the winding
    # number at the centre gives the side of every point whose segment to the centre cannot cross the
    # surface (|p - c| < the distance of c or of p); only the rest pay the winding number over all triangles.
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    out = np.empty(len(points))
    if len(points) == 0:
        return out
    lo, hi = points.min(0), points.max(0)
    per_axis = max(1, round((len(points) / _BLOCK_POINTS) ** (1 / 3)))
    edge = max(float(np.max(hi - lo)) / per_axis, 1e-12)
    keys = np.floor((points - lo) / edge).astype(np.int64)
    _, block = np.unique(keys, axis=0, return_inverse=True)
    order = np.argsort(block.ravel(), kind="stable")
    bounds = np.flatnonzero(np.diff(block.ravel()[order])) + 1
    for idx in np.split(order, bounds):
        pts = points[idx]
        cen = 0.5 * (pts.min(0) + pts.max(0))
        r = np.linalg.norm(pts - cen, axis=1)
        d_cen_all = _triangle_distance(cen[None], a, b, c)[0]
        d_cen = float(d_cen_all.min())
        near = d_cen_all <= d_cen + 2.0 * float(r.max())
        d = _chunked(_min_distance, pts, a[near], b[near], c[near])
        inside = np.full(len(pts), abs(_winding_number(cen[None], a, b, c)[0]) > 0.5)
        unsure = r >= np.maximum(d_cen, d)
        if unsure.any():
            inside[unsure] = np.abs(_chunked(_winding_number, pts[unsure], a, b, c)) > 0.5
        out[idx] = np.where(inside, -d, d)
    return out


def signed_distance(
    rigid_cfg: Plane | Box | Sphere | Glass | Mesh, points: np.ndarray, scene_dir: Path
) -> np.ndarray:
    """Signed distance [m] of ``points`` (n, 3) to the rigid's surface: negative inside the solid."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if isinstance(rigid_cfg, Sphere):
        return np.linalg.norm(pts - np.asarray(rigid_cfg.center_m), axis=1) - rigid_cfg.radius_m
    if isinstance(rigid_cfg, Box):
        return _box_sdf(pts - np.asarray(rigid_cfg.center_m), np.asarray(rigid_cfg.half_extents_m))
    if isinstance(rigid_cfg, Plane):
        # A finite slab: top face on the plane, the solid below it (against the normal).
        n, u, v = plane_frame(rigid_cfg)
        thick = plane_thickness(rigid_cfg)
        rel = pts - (np.asarray(rigid_cfg.point_m) - 0.5 * thick * n)
        local = np.stack([rel @ u, rel @ v, rel @ n], axis=1)
        half = np.array([rigid_cfg.half_size_m[0], rigid_cfg.half_size_m[1], 0.5 * thick])
        return _box_sdf(local, half)
    if isinstance(rigid_cfg, Glass):
        return _glass_sdf(rigid_cfg, pts)
    if isinstance(rigid_cfg, Mesh):
        vertices, triangles = load_rigid_mesh(rigid_cfg, scene_dir)
        return _mesh_sdf(vertices, triangles, pts)
    raise TypeError(f"unknown rigid shape {type(rigid_cfg).__name__}")
