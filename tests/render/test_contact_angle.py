"""The contact angle of the meshed surface at a wall equals the angle that Eqs. 22-24 prescribe."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from hpcevap.render.contact_angle_deserno import advancing_angle_np, receding_angle_np
from hpcevap.render.implicit_surface_zhu_bridson2005 import (
    MODE_DYNAMIC,
    SurfaceParticles,
    WallCorrection,
    build_band,
)
from hpcevap.render.marching_cubes import TriangleMesh, extract_mesh
from tests.render.test_implicit_surface import R, S, wall_x0

DEVICES = [d.alias for d in wp.get_devices()]
ALPHA_BASE = math.radians(60.0)
A = 1.0  # A_adv = A_rec [rad (m/s)^(-1/3)]
CELL = R / 24


def mesh_angle(mesh: TriangleMesh, azimuth_deg: float, window_deg: float = 5.0) -> float:
    """Contact angle [deg] where the mesh meets the wall x = 0 at an azimuth about the particle's axis.

    cos(alpha) = n_liquid . n_wall at the contact line, for any shape of the line. Face normals of the
    triangles 1 to 5 cells above the wall (the cells at the wall hold the crease of the clip) are fitted
    linearly in the height and extrapolated to the wall. Azimuth 0 = -z (the direction of motion), 90 = +y.
    """
    v, t = mesh.vertices, mesh.triangles
    c = v[t].mean(1)
    fn = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area = np.linalg.norm(fn, axis=1)
    ok = area > 1e-6 * CELL**2
    fn = fn[ok] / area[ok, None]
    c = c[ok]
    theta = np.degrees(np.arctan2(c[:, 1], -c[:, 2]))
    dtheta = (theta - azimuth_deg + 180.0) % 360.0 - 180.0
    sel = (np.abs(dtheta) < window_deg) & (c[:, 0] > CELL) & (c[:, 0] < 5 * CELL)
    assert sel.sum() >= 10
    alpha = np.degrees(np.arccos(np.clip(fn[sel, 0], -1.0, 1.0)))
    fit = np.polynomial.polynomial.polyfit(c[sel, 0], alpha, 1)
    return float(fit[0])


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("speed", [0.0, 0.05, 0.4])
def test_contact_angles_at_the_wall(device: str, speed: float) -> None:
    """Resting, moderate (5 cm/s) and fast (40 cm/s) downward velocity along a vertical wall.

    Front (p = 1): alpha_adv(v); behind (p = -1): alpha_rec(v); aside at 105 degrees (p = -0.26, p^4 = 0.005,
    so alpha is alpha_base within 0.2 degrees): alpha_base. At rest every azimuth has alpha_base.
    Tolerance 2 degrees: at CELL = r/24 marching cubes' linear edge interpolation leaves the face normals
    ~1 degree off where the meniscus curves fastest (the narrow receding tail; at r/32 the error halves).
    """
    x = np.array([[0.5 * R, 0.0, 0.0]])  # centre half a radius from the wall: within |xbar - xbar_p| < rbar
    particles = SurfaceParticles(x, np.ones(1), S, velocity=np.array([[0.0, 0.0, -speed]]),
                                 kernel_radius_factor=1.5)  # fmt: skip
    corr = WallCorrection(MODE_DYNAMIC, restrict=True, static_angle_rad=[ALPHA_BASE],
                          advancing_coefficient=[A], receding_coefficient=[A])  # fmt: skip
    band = build_band(particles, CELL, shapes=wall_x0(device), correction=corr, device=device)
    mesh = extract_mesh(band).host()
    base = math.degrees(ALPHA_BASE)
    adv = math.degrees(advancing_angle_np(speed, A)) if speed > 0 else base
    rec = math.degrees(receding_angle_np(speed, A)) if speed > 0 else base
    assert mesh_angle(mesh, 0.0) == pytest.approx(adv, abs=2.0)
    assert mesh_angle(mesh, 105.0) == pytest.approx(base, abs=2.0)
    assert mesh_angle(mesh, 180.0) == pytest.approx(rec, abs=2.0)
