"""Charts of flat rigids: a plane patch (one chart) and a box (six face charts).

A flat chart is a uniform uv grid over a rectangle, so every texel has the same area and the sum is the
rectangle's area exactly. The mask image is laid over each chart's uv (on a box: the same image on every
face, v up on the side faces).
"""

from __future__ import annotations

import numpy as np

from hpcevap.config.geometry import Box, Plane
from hpcevap.surface.atlas import ChartTexels, cells_along, grid_centres

# Box faces as (normal, u, v) with u x v = normal; side faces have v = +z so their images stand upright.
BOX_FACES: tuple[tuple[str, tuple, tuple, tuple], ...] = (
    ("+x", (1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ("-x", (-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ("+y", (0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    ("-y", (0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ("+z", (0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ("-z", (0, 0, -1), (1, 0, 0), (0, -1, 0)),
)


def rect_chart(
    name: str,
    centre: np.ndarray,
    normal: np.ndarray,
    e_u: np.ndarray,
    e_v: np.ndarray,
    half_u: float,
    half_v: float,
    texel: float,
) -> ChartTexels:
    """A rectangle ``centre + s e_u + t e_v``, |s| <= half_u, |t| <= half_v, facing ``normal``."""
    n_u, n_v = cells_along(2.0 * half_u, texel), cells_along(2.0 * half_v, texel)
    u, v, pixel = grid_centres(n_u, n_v)
    s, t = (2.0 * u - 1.0) * half_u, (2.0 * v - 1.0) * half_v
    x = centre + s[:, None] * e_u + t[:, None] * e_v
    count = len(u)
    area = np.full(count, (2.0 * half_u / n_u) * (2.0 * half_v / n_v))

    def to_world(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = centre + p[:, :1] * e_u + p[:, 1:2] * e_v
        return pts, np.broadcast_to(normal, pts.shape).copy()

    def inside(p: np.ndarray) -> np.ndarray:
        return (np.abs(p[:, 0]) <= half_u) & (np.abs(p[:, 1]) <= half_v)

    def rim_distance(p: np.ndarray) -> np.ndarray:
        return np.minimum(half_u - np.abs(p[:, 0]), half_v - np.abs(p[:, 1]))

    lo, hi = np.array([-half_u, -half_v]), np.array([half_u, half_v])
    return ChartTexels(
        name=name,
        x=x,
        normal=np.broadcast_to(normal, x.shape).copy(),
        area=area,
        uv=np.stack([u, v], 1),
        pixel=pixel,
        image_shape=(n_v, n_u),
        analytic_area=4.0 * half_u * half_v,
        patches=[(lo, hi, to_world, inside, 4.0 * half_u * half_v, rim_distance)],
    )


def plane_charts(rigid: Plane, texel: float) -> list[ChartTexels]:
    """The top face of the plane patch: texels sit at ``point_m``, where the rigid particles are."""
    from hpcevap.geometry.shapes import plane_frame  # the frame the rigid sampler uses: same u, v axes

    n, e_u, e_v = plane_frame(rigid)
    c = np.asarray(rigid.point_m, np.float64)
    return [rect_chart(f"{rigid.name}", c, n, e_u, e_v, rigid.half_size_m[0], rigid.half_size_m[1], texel)]


def box_charts(rigid: Box, texel: float) -> list[ChartTexels]:
    c = np.asarray(rigid.center_m, np.float64)
    half = np.asarray(rigid.half_extents_m, np.float64)
    out = []
    for tag, n, e_u, e_v in BOX_FACES:
        n, e_u, e_v = (np.asarray(a, np.float64) for a in (n, e_u, e_v))
        axis_n, axis_u, axis_v = (int(np.argmax(np.abs(a))) for a in (n, e_u, e_v))
        centre = c + half[axis_n] * n
        out.append(rect_chart(f"{rigid.name}{tag}", centre, n, e_u, e_v, half[axis_u], half[axis_v], texel))
    return out
