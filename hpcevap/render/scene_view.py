"""What a picture of a scene shows: the rigids as triangles, their materials, the camera and the lights.

Rigids are tessellated from the scene's shapes (a plane is its slab, a glass its profile revolved), each
triangle oriented so that its right-hand normal points where the shape's signed distance grows. Cameras
and lights: a default per shipped scene (framing what the paper's figure shows), else one framed on the
rigids' and liquid's bounding box; ``--camera`` overrides it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hpcevap.config.geometry import Box, Glass, Mesh, Plane, Sphere
from hpcevap.errors import UserInputError
from hpcevap.geometry.shapes import load_rigid_mesh, plane_frame, plane_thickness, signed_distance
from hpcevap.render.raycast import KIND_DIELECTRIC, KIND_DIFFUSE, KIND_MIRROR, Camera, Lights, Material

__all__ = [
    "corner_normals",
    "default_camera",
    "default_lights",
    "materials",
    "parse_camera",
    "rigid_triangles",
]

SEGMENTS = 128
"""Facets around a sphere or a glass: at 128 the facet normals are within 1.4 degrees of the surface's."""

SCENE_CAMERAS: dict[str, Camera] = {
    # the drop on the hot plate from the side, slightly above (Fig. 6)
    "drop": Camera(eye=(0.0, -0.042, 0.02), target=(0.0, 0.0, 0.0025), fov_deg=18.0),
    "drop_notex": Camera(eye=(0.0, -0.042, 0.02), target=(0.0, 0.0, 0.0025), fov_deg=18.0),
    "drop_plate": Camera(eye=(0.0, -0.042, 0.02), target=(0.0, 0.0, 0.0025), fov_deg=18.0),
    # the steamed mirror from the front and above, the whole 10 cm pane in view (Figs. 5, 7)
    "sca_logo_tex": Camera(eye=(0.08, -0.045, 0.17), target=(0.08, 0.075, 0.01), fov_deg=42.0),
    "sca_logo": Camera(eye=(0.08, -0.045, 0.17), target=(0.08, 0.075, 0.01), fov_deg=42.0),
    # the glass from the side, a little above its rim, the steam coming from the left (Fig. 8)
    "glass": Camera(eye=(0.112, -0.105, 0.115), target=(0.112, 0.112, 0.045), fov_deg=30.0),
}
SCENE_LIGHTS: dict[str, Lights] = {}


def _orient(vertices: np.ndarray, triangles: np.ndarray, rigid, scene_dir: Path) -> np.ndarray:
    t = vertices[triangles]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    area2 = np.linalg.norm(n, axis=1)
    keep = area2 > 1e-14 * max(float(np.max(area2)), 1e-30)
    triangles, n, c = triangles[keep], n[keep] / area2[keep, None], t[keep].mean(1)
    eps = 1e-5 * float(np.max(np.ptp(vertices, axis=0)))
    grow = signed_distance(rigid, c + eps * n, scene_dir) - signed_distance(rigid, c - eps * n, scene_dir)
    return np.where((grow < 0)[:, None], triangles[:, ::-1], triangles)


def _box(center: np.ndarray, axes: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], np.float64)
    v = center + (signs * half) @ axes
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads]
    return v, np.asarray(f, np.int64)


def _revolve(profile: np.ndarray, base: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    ang = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    rho, z = profile[:, 0], profile[:, 1]
    v = (
        np.stack(
            [
                rho[None] * np.cos(ang)[:, None],
                rho[None] * np.sin(ang)[:, None],
                np.broadcast_to(z, (segments, len(z))),
            ],
            -1,
        ).reshape(-1, 3)
        + base
    )
    f = []
    m = len(profile)
    for a in range(segments):
        b = (a + 1) % segments
        for k in range(m - 1):
            p00, p01, p10, p11 = a * m + k, a * m + k + 1, b * m + k, b * m + k + 1
            f += [(p00, p10, p11), (p00, p11, p01)]
    return v, np.asarray(f, np.int64)


def rigid_triangles(rigids: list, scene_dir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (n, 3), triangles (m, 3), body per triangle (m,)) of every rigid, outward-oriented."""
    verts, tris, body = [], [], []
    offset = 0
    for i, rigid in enumerate(rigids):
        if isinstance(rigid, Plane):
            n, u, w = plane_frame(rigid)
            thick = plane_thickness(rigid)
            half = np.array([rigid.half_size_m[0], rigid.half_size_m[1], 0.5 * thick])
            v, f = _box(np.asarray(rigid.point_m) - 0.5 * thick * n, np.stack([u, w, n]), half)
        elif isinstance(rigid, Box):
            v, f = _box(np.asarray(rigid.center_m, np.float64), np.eye(3), np.asarray(rigid.half_extents_m))
        elif isinstance(rigid, Sphere):
            lat = np.linspace(0.0, math.pi, SEGMENTS // 2 + 1)
            prof = np.stack([rigid.radius_m * np.sin(lat), -rigid.radius_m * np.cos(lat)], 1)
            v, f = _revolve(prof, np.asarray(rigid.center_m, np.float64), SEGMENTS)
        elif isinstance(rigid, Glass):
            big_r, h, t = rigid.radius_m, rigid.height_m, rigid.wall_thickness_m
            prof = np.array([[0.0, 0.0], [big_r, 0.0], [big_r, h], [big_r - t, h], [big_r - t, t], [0.0, t]])
            v, f = _revolve(prof, np.asarray(rigid.bottom_center_m, np.float64), SEGMENTS)
        elif isinstance(rigid, Mesh):
            v, f = load_rigid_mesh(rigid, scene_dir)
            v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
        else:  # pragma: no cover - the schema admits no other shape
            raise TypeError(type(rigid).__name__)
        if not isinstance(rigid, Mesh):
            f = _orient(v, f, rigid, scene_dir)
        verts.append(v)
        tris.append(f + offset)
        body.append(np.full(len(f), i, np.int32))
        offset += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int32)
    return np.concatenate(verts), np.concatenate(tris), np.concatenate(body)


CREASE_DEG = 30.0
"""Facets meeting at less than this share a smoothed normal; sharper edges (a box, a rim) stay sharp."""


def corner_normals(vertices: np.ndarray, triangles: np.ndarray, crease_deg: float = CREASE_DEG) -> np.ndarray:
    """(m, 3, 3) shading normals: per corner, the area-weighted mean of the normals of the faces around the
    vertex that lie within ``crease_deg`` of this face (so revolved shapes refract smoothly)."""
    t = vertices[triangles]
    fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])  # |fn| = 2 area: area weighting
    unit = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-30)
    out = np.repeat(unit[:, None], 3, axis=1)
    flat = out.reshape(-1, 3)
    corners = triangles.reshape(-1)
    face_of = np.repeat(np.arange(len(triangles)), 3)
    order = np.argsort(corners, kind="stable")
    bounds = np.flatnonzero(np.diff(corners[order])) + 1
    cos_crease = np.cos(np.radians(crease_deg))
    for group in np.split(order, bounds):
        faces = face_of[group]
        if len(faces) < 2:
            continue
        close = unit[faces] @ unit[faces].T >= cos_crease  # which neighbours each corner averages
        summed = close.astype(np.float64) @ fn[faces]
        flat[group] = summed / np.maximum(np.linalg.norm(summed, axis=1, keepdims=True), 1e-30)
    return out


def materials(rigids: list) -> list[Material]:
    """Glass rigids are glass, rigids named *mirror* silver, the rest grey Lambertian (metals darker)."""
    out = []
    for rigid in rigids:
        scale = rigid.texture.max_water_mass_kg_m2 if rigid.texture is not None else 0.0
        if isinstance(rigid, Glass):
            out.append(Material(KIND_DIELECTRIC, (1.0, 1.0, 1.0), 1.5, scale))
        elif "mirror" in rigid.name.lower():
            out.append(Material(KIND_MIRROR, (0.95, 0.95, 0.95), 1.5, scale))
        elif rigid.material.density_kg_m3 > 5000.0:  # metals
            out.append(Material(KIND_DIFFUSE, (0.42, 0.43, 0.45), 1.5, scale))
        else:
            out.append(Material(KIND_DIFFUSE, (0.7, 0.7, 0.7), 1.5, scale))
    return out


def default_camera(scene_name: str, lo: np.ndarray, hi: np.ndarray) -> Camera:
    """The shipped scene's camera, else one looking at the box [lo, hi] from the front (-y) and above."""
    if scene_name in SCENE_CAMERAS:
        return SCENE_CAMERAS[scene_name]
    centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
    size = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    direction = np.array([0.35, -1.0, 0.6])
    direction /= np.linalg.norm(direction)
    eye = centre + 1.6 * max(size, 1e-3) * direction
    return Camera(tuple(eye), tuple(centre), fov_deg=40.0)


def default_lights(scene_name: str) -> Lights:
    return SCENE_LIGHTS.get(scene_name, Lights())


def parse_camera(text: str, *, source: str = "--camera") -> Camera:
    """``ex,ey,ez,tx,ty,tz[,fov_deg]`` in metres and degrees."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (6, 7) or not all(math.isfinite(v) for v in values):
        raise UserInputError("must be ex,ey,ez,tx,ty,tz[,fov_deg] (metres, degrees)", key=source)
    fov = values[6] if len(values) == 7 else 40.0
    if not 1.0 <= fov <= 170.0:
        raise UserInputError("field of view must be within 1 to 170 degrees", key=source)
    if np.allclose(values[:3], values[3:6]):
        raise UserInputError("eye and target must differ", key=source)
    return Camera(tuple(values[:3]), tuple(values[3:6]), fov_deg=fov)
