"""The particle path force (Algorithm 1 line 19; the paper does not define it, docs/physics.md "Path force"
gives the formula implemented) against a NumPy evaluation of that formula: a particle above a texel plane
that is wet on one side and dry on the other is pulled along the plane toward the wet side."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from hpcevap.exchange.path_force import path_force
from hpcevap.exchange.texel_bins import build_texel_bins, texel_lanes
from hpcevap.surface.system import NEVER_WET_S

DEVICES = [d.alias for d in wp.get_devices()]

R = 4.0e-3  # m, SPH support radius h
SPACING = 0.5e-3  # m between texel centres: ~200 texels inside R
TAU = 0.5  # s, wet_exclusion_s (the shipped default)
STRENGTH = 0.5  # m s-2, path_force_m_s2 (the shipped default)
DT = 1.0e-3  # s


def texel_plane():
    """Texel centres on z = 0, offset by half a spacing so that none lies on x = 0, normal +z."""
    c = (np.arange(-12, 12) + 0.5) * SPACING
    gx, gy = np.meshgrid(c, c, indexing="ij")
    x = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    return x, np.tile([0.0, 0.0, 1.0], (len(x), 1))


def documented_dv(x_t, n_t, omega, x_i):
    """docs/physics.md: W_t = 1 - |x_t - x_i| / h over |x_t - x_i| < h, d = sum W omega (x_t - x_i) / sum W,
    n = the W-weighted texel normal (normalised), dv = strength dt (d - (d.n) n) / h."""
    r = x_t - x_i
    dist = np.linalg.norm(r, axis=1)
    inside = dist < R
    w = 1.0 - dist[inside] / R
    d = (w * omega[inside]) @ r[inside] / w.sum()
    n = w @ n_t[inside]
    n /= np.linalg.norm(n)
    return STRENGTH * DT / R * (d - (d @ n) * n), int(inside.sum())


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("wet", ["filled", "recently_wetted"])
def test_path_force_pulls_along_the_plane_toward_the_wet_side(device, wet):
    x_t, n_t = texel_plane()
    m_max = np.full(len(x_t), 1.0e-9)
    wet_side = x_t[:, 0] > 0.0
    # The dry side (x < 0) holds no water and was never wetted: omega = max(0, exp(-1e30 / tau)) = 0.
    mass = np.zeros(len(x_t))
    wet_time = np.full(len(x_t), NEVER_WET_S)
    if wet == "filled":  # omega = m_t / m_max_t = 1
        mass[wet_side] = m_max[wet_side]
    else:  # a path a particle just ran down (§6.3, the wetting history), dry now: omega = exp(-1/2)
        wet_time[wet_side] = 0.5 * TAU
    omega = np.maximum(mass / m_max, np.exp(-wet_time / TAU))
    # Particle 0 sits 0.4 h above the plane, off the wet/dry line in both x and y; particle 1 is inactive;
    # particle 2 lies more than h from every texel. Only particle 0 may change velocity.
    x_p = np.array([[0.3e-3, 0.1e-3, 0.4 * R], [0.3e-3, 0.1e-3, 0.4 * R], [0.0, 0.0, 1.5 * R]])
    v0 = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [0.1, -0.2, 0.3]])
    f32 = np.float32

    texels = wp.array(x_t.astype(f32), dtype=wp.vec3, device=device)
    bins = build_texel_bins(x_t.astype(f32), R, wp.get_device(device))  # as ExchangeSystem builds them
    lanes = texel_lanes(wp.get_device(device))
    v = wp.array(v0.astype(f32), dtype=wp.vec3, device=device)
    wp.launch(
        path_force,
        dim=(len(x_p), lanes),
        block_dim=lanes,
        inputs=[
            bins,
            texels,
            wp.array(n_t.astype(f32), dtype=wp.vec3, device=device),
            wp.array(mass, dtype=wp.float64, device=device),
            wp.array(m_max, dtype=wp.float64, device=device),
            wp.array(wet_time.astype(f32), dtype=wp.float32, device=device),
            wp.array(x_p.astype(f32), dtype=wp.vec3, device=device),
            wp.array([1, 0, 1], dtype=wp.int32, device=device),
            R,
            TAU,
            STRENGTH,
            DT,
            v,
        ],
        device=device,
    )
    v1 = v.numpy().astype(np.float64)
    dv = v1[0] - v0[0]
    expected, count = documented_dv(
        x_t.astype(f32).astype(np.float64), n_t, omega, x_p[0].astype(f32).astype(np.float64)
    )
    assert count > 150  # the stencil really spans the wet/dry line: ~200 texels inside h
    # The kernel sums ~200 float32 terms: a worst-case relative error of ~200 x 6e-8 = 1.2e-5 of the largest
    # component; 3e-5 |dv| bounds it (the y component, by symmetry ~0.3 % of x, is held to the same
    # absolute error).
    np.testing.assert_allclose(dv, expected, rtol=0.0, atol=3.0e-5 * np.linalg.norm(expected))
    assert dv[0] > 0.0  # toward the wet side
    assert dv[2] == 0.0  # tangential: n = +z exactly, so d - (d.n) n has no z component at all
    # |d| <= h omega_max, so |dv| <= strength dt; here the pull is a sizeable fraction of it.
    assert 0.05 * STRENGTH * DT < np.linalg.norm(dv) <= STRENGTH * DT * (1.0 + 1.0e-6)
    assert math.isclose(np.linalg.norm(dv), np.linalg.norm(expected), rel_tol=3.0e-5)
    np.testing.assert_array_equal(v1[1:], v0[1:].astype(f32))  # inactive, and out of reach
