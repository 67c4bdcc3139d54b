"""The implicit surface of paper §7: Zhu & Bridson (Eq. 19) and the wall correction (Eqs. 20-24)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from hpcevap.config.geometry import Plane
from hpcevap.geometry.shapes_device import DeviceShapes
from hpcevap.render.contact_angle_deserno import meniscus_x_np, meniscus_y_np
from hpcevap.render.implicit_surface_zhu_bridson2005 import (
    MODE_DYNAMIC,
    SurfaceParticles,
    WallCorrection,
    build_band,
    evaluate_points,
    particle_radius_factor,
)
from hpcevap.render.marching_cubes import extract_mesh

DEVICES = [d.alias for d in wp.get_devices()]
S = 1.0e-3  # particle spacing [m]
R = particle_radius_factor() * S


def wall_x0(device: str) -> DeviceShapes:
    """A vertical wall (the mirror of Fig. 3): the rigid fills x < 0, outward normal +x."""
    wall = Plane(shape="plane", point_m=(0, 0, 0), normal=(1, 0, 0), half_size_m=(0.05, 0.05),
                 thickness_m=0.01)  # fmt: skip
    return DeviceShapes([wall], Path("."), device)


def lattice_ball(radius_in_spacings: float) -> np.ndarray:
    g = np.arange(-8, 9) * S
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return x[np.linalg.norm(x, axis=1) <= radius_in_spacings * S]


def zhu_bridson_np(x: np.ndarray, points: np.ndarray, r: float, kr: float) -> np.ndarray:
    """Eq. 19 in NumPy, equal radii r and kernel radii kr."""
    d = np.linalg.norm(points[:, None] - x[None], axis=-1)
    k = np.where(d < kr, (1.0 - (d / kr) ** 2) ** 3, 0.0)
    w = k / k.sum(1, keepdims=True)
    xbar = w @ x
    return np.linalg.norm(points - xbar, axis=1) - r


@pytest.mark.parametrize("device", DEVICES)
def test_sphere_of_particles_closed_oriented_volume(device: str) -> None:
    x = lattice_ball(4.0)
    particles = SurfaceParticles(x, np.ones(len(x)), S)
    band = build_band(particles, S / 3, device=device)
    mesh = extract_mesh(band).host()
    tri = mesh.triangles
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]).astype(np.int64)
    key = edges[:, 0] * len(mesh.vertices) + edges[:, 1]
    reverse = edges[:, 1] * len(mesh.vertices) + edges[:, 0]
    # closed and consistently oriented: every directed edge once, and its reverse present (a 2-manifold)
    assert len(np.unique(key)) == len(key)
    assert np.isin(reverse, key).all()
    # a sphere: Euler characteristic V - E + F = 2
    assert len(mesh.vertices) - len(key) // 2 + len(tri) == 2
    # outward: positive divergence-theorem volume, normals point away from the centre
    v_particles = len(x) * S**3
    # Tolerance 10 %: the particles' volume is sum_i w_i s^3 (a lattice cell each); the Zhu-Bridson surface
    # sits r_i = 0.62 s beyond the average of the outermost particles, which for R = 2 s lies ~0.1 s inside
    # the outer layer, so it is within ~0.1 s of the lattice's cell boundary: 3 * 0.1 / 4.5 ~ 7 % of the
    # volume of a ball of 4 spacings (measured: +5 to +7 % for 3 to 5 spacings).
    assert mesh.volume() == pytest.approx(v_particles, rel=0.10)
    assert np.all(np.einsum("ij,ij->i", mesh.normals, mesh.vertices) > 0.0)


@pytest.mark.parametrize("device", DEVICES)
def test_kernel_is_eq19(device: str) -> None:
    """The Warp field equals Eq. 19 written independently in NumPy (float32 round-off)."""
    rng = np.random.default_rng(3)
    x = lattice_ball(2.5) + rng.normal(0.0, 0.1 * S, (1, 3))
    particles = SurfaceParticles(x, np.ones(len(x)), S)
    points = rng.uniform(-3.0 * S, 3.0 * S, (500, 3))
    kr = 2.0 * S
    reach = np.min(np.linalg.norm(points[:, None] - x[None], axis=-1), axis=1) < kr
    phi = evaluate_points(particles, points[reach], device=device)
    expected = zhu_bridson_np(x, points[reach], R, kr)
    np.testing.assert_allclose(phi, expected, atol=1e-8)  # float32 sums of ~30 terms at |x| ~ 3 mm: ~1e-9 m


@pytest.mark.parametrize("device", DEVICES)
def test_far_from_walls_equals_zhu_bridson(device: str) -> None:
    """With a wall 3 particle radii beyond the reach of every kernel, the corrected phi is Eq. 19 exactly."""
    x = lattice_ball(2.0) + np.array([10.0 * S, 0.0, 0.0])  # the wall is x = 0, the ball starts at 8 s
    points = np.random.default_rng(5).uniform([6 * S, -3 * S, -3 * S], [14 * S, 3 * S, 3 * S], (2000, 3))
    v = np.tile([0.0, 0.0, -0.3], (len(x), 1))
    particles = SurfaceParticles(x, np.ones(len(x)), S, velocity=v)
    corr = WallCorrection(MODE_DYNAMIC, static_angle_rad=[math.radians(40)], advancing_coefficient=[1.0],
                          receding_coefficient=[1.0])  # fmt: skip
    plain = evaluate_points(particles, points, device=device)
    corrected = evaluate_points(particles, points, shapes=wall_x0(device), correction=corr, device=device)
    np.testing.assert_array_equal(corrected, plain)
    # and the same on the band's nodes: the two meshes are identical
    a = extract_mesh(build_band(particles, S / 3, device=device)).host()
    band = build_band(particles, S / 3, shapes=wall_x0(device), correction=corr, device=device)
    b = extract_mesh(band).host()
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.triangles, b.triangles)


def test_deserno_meniscus_is_arc_length() -> None:
    """Eq. 20 is an arc-length parametrisation: |(dx/ds, dy/ds)| = 1, slope at the wall tan psi0."""
    l, psi0 = 1.0, math.radians(35.0)
    s = np.linspace(0.0, 4.0, 4001)
    x, y = meniscus_x_np(s, psi0, l), meniscus_y_np(s, psi0, l)
    speed = np.hypot(np.gradient(x, s), np.gradient(y, s))
    np.testing.assert_allclose(speed[1:-1], 1.0, atol=1e-5)  # central differences, ds = 1e-3
    assert -(y[1] - y[0]) / (x[1] - x[0]) == pytest.approx(math.tan(psi0), rel=2e-3)
    assert y[0] == pytest.approx(2.0 * l * math.sin(psi0 / 2.0))  # Deserno: h0 = 2 l sin(psi0 / 2)


@pytest.mark.parametrize("device", DEVICES)
def test_resting_liquid_touches_the_rigid(device: str) -> None:
    """Liquid resting as the Akinci boundary holds it, its first layer c = 1.05 s above a plate, reaches the
    plate with the correction gated at |xbar - xbar_p| < rbar + c, and floats r = 0.62 s below that layer
    without the offset (the paper's rbar alone, met only by particles within 0.62 s)."""
    c = 1.05 * S
    g = np.arange(-3, 4) * S
    x = np.stack(np.meshgrid(g, g, np.arange(3) * S + c, indexing="ij"), -1).reshape(-1, 3)
    plate = Plane(shape="plane", point_m=(0, 0, 0), normal=(0, 0, 1), half_size_m=(0.05, 0.05))
    shapes = DeviceShapes([plate], Path("."), device)
    particles = SurfaceParticles(x, np.ones(len(x)), S)
    lowest = []
    for offset in (0.0, c):
        corr = WallCorrection(MODE_DYNAMIC, contact_offset_m=offset)
        mesh = extract_mesh(
            build_band(particles, S / 4, shapes=shapes, correction=corr, device=device)
        ).host()
        lowest.append(mesh.vertices[:, 2].min())
    assert lowest[0] > 0.3 * S  # a gap under the block: the bottom at ~ c - r
    assert lowest[1] == pytest.approx(0.0, abs=1e-9)  # clipped at the plate: in contact
