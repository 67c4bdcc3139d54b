"""Akinci, Akinci & Teschner 2013 surface tension (their Eqs. 1-5) with the unequal particle weights of phase
3: the kernel equals the equations written independently in NumPy, the pair forces cancel, and the force on a
block's surface layer points inward."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from hpcevap.launch import item_lanes
from hpcevap.liquid.surface_tension_akinci2013 import normals_kernel, surface_tension_kernel
from tests.liquid.conftest import FreeParticles, cubic_pairs_np

DEVICES = [d.alias for d in wp.get_devices()]
S, H, RHO0, BASE = 1e-3, 2e-3, 1000.0, 1e-6


def _block(side, jitter, seed):
    rng = np.random.default_rng(seed)
    g = np.arange(side) * S
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return x + rng.uniform(-jitter, jitter, x.shape) * S, rng


def _kernel_accel(p: FreeParticles, rho: wp.array, gamma: float) -> np.ndarray:
    """normals (Eq. 3), then the cohesion and curvature accelerations (Eqs. 1, 4, 5) of every particle."""
    dev = p.device
    normal = wp.zeros(p.n, dtype=wp.vec3, device=dev)
    lanes = item_lanes(wp.get_device(dev), p.n)  # as the liquid launches them: a warp per particle on a GPU
    dim = (p.n, lanes)
    inputs = [p.nl, rho, p.active, p.params, normal]
    wp.launch(normals_kernel, dim=dim, inputs=inputs, device=dev, block_dim=lanes)
    accel = wp.zeros(p.n, dtype=wp.vec3, device=dev)
    inputs = [p.nl, 0, p.x, p.mass, rho, normal, p.active, p.no_rigid, p.no_psi, p.params, gamma, 0.0, accel]
    wp.launch(surface_tension_kernel, dim=dim, inputs=inputs, device=dev, block_dim=lanes)
    return accel.numpy().astype(np.float64)


def _akinci_np(x, m, rho, gamma):
    """Akinci et al. 2013 written from the paper, all pairs, float64. Returns the accelerations, their
    cohesion and curvature parts, and sum_j |each pair term| per particle (the scale round-off acts on)."""
    xij, near, rs, grad = cubic_pairs_np(x, H)
    # Eq. 3: n_i = h sum_j m_j / rho_j grad W_ij
    n = H * np.einsum("j,ijk->ik", m / rho, grad)
    # Eq. 2: C(r) = 32/(pi h^9) {(h-r)^3 r^3 for h/2 < r <= h; 2 (h-r)^3 r^3 - h^6/64 for 0 < r <= h/2}
    c3 = (H - rs) ** 3 * rs**3
    c = np.where(near, 32.0 / (math.pi * H**9) * np.where(2.0 * rs > H, c3, 2.0 * c3 - H**6 / 64.0), 0.0)
    mi, mj = m[:, None], m[None, :]
    k_ij = 2.0 * RHO0 / (rho[:, None] + rho[None, :])  # Eq. 5
    # Eq. 1 cohesion, F_ij = -gamma m_i m_j C(r) x_ij / r
    f_coh = -gamma * (mi * mj * c / rs)[..., None] * xij
    # Eq. 4 curvature, F_ij = -gamma m_ij (n_i - n_j): Akinci's m_i becomes the harmonic mean
    # 2 m_i m_j / (m_i + m_j) for unequal weights (module docstring), which is m_i for equal masses
    f_curv = np.where(
        near[..., None], -gamma * (2.0 * mi * mj / (mi + mj))[..., None] * (n[:, None] - n[None]), 0.0
    )
    f_coh, f_curv = k_ij[..., None] * f_coh, k_ij[..., None] * f_curv
    a_coh, a_curv = f_coh.sum(1) / m[:, None], f_curv.sum(1) / m[:, None]
    scale = (np.linalg.norm(f_coh, axis=-1) + np.linalg.norm(f_curv, axis=-1)).sum(1) / m
    return a_coh + a_curv, a_coh, a_curv, scale


@pytest.mark.parametrize("device", DEVICES)
def test_kernel_is_akinci_eqs_1_to_5(device):
    # A jittered 5x5x5 block: +-0.2 s puts nearest neighbours at 0.6-1.4 s, on both branches of C (h/2 = s),
    # and every particle is within 2 s of a face, so normals and the curvature term are large. Weights 0.05-1
    # (phase 3), densities spread +-20 % so that K_ij and the 1/rho_j of the normals differ from pair to pair.
    x, rng = _block(5, 0.2, seed=7)
    m = BASE * rng.uniform(0.05, 1.0, len(x))
    p = FreeParticles(x, m, S, H, device, RHO0)
    rho_host = (RHO0 * rng.uniform(0.8, 1.2, len(x))).astype(np.float32)
    rho = wp.array(rho_host, dtype=float, device=device)
    gamma = 0.7
    got = _kernel_accel(p, rho, gamma)
    expect, _, a_curv, scale = _akinci_np(p.x_host, m, rho_host.astype(np.float64), gamma)
    err = np.linalg.norm(got - expect, axis=1) / scale
    # float32 sums of ~30 pair terms, each rounded to ~6e-8: a few 1e-7 of sum_j |term| (measured max 1.6e-7);
    # 1e-5 leaves headroom for other devices' fused multiply-adds. The curvature term is a median 7 % of the
    # scale here, so a flipped or a missing term is 4 orders above the bound (measured 0.30 and 0.15).
    assert err.max() < 1e-5, err.max()
    assert np.median(np.linalg.norm(a_curv, axis=1) / scale) > 0.02


@pytest.mark.parametrize("device", DEVICES)
def test_surface_tension_pulls_the_surface_inward_and_rounds_the_corners(device):
    # A 6x6x6 cube of equal particles at their own SPH densities. Surface tension lowers the surface energy:
    # the net force on the outer layer must point into the liquid (the Laplace pressure it puts on the bulk),
    # and a cube must round, so corners are pulled in harder than edges and edges harder than face centres.
    side = 6
    x, _ = _block(side, 0.05, seed=11)
    idx = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    faces = ((idx == 0) | (idx == side - 1)).sum(1)  # 1 face, 2 edge, 3 corner, 0 inside
    m = np.full(len(x), BASE)
    p = FreeParticles(x, m, S, H, device, RHO0)
    a = _kernel_accel(p, p.density, 1.0)
    out = p.x_host - p.x_host.mean(0)
    out /= np.linalg.norm(out, axis=1)[:, None]
    radial = np.sum(a * out, axis=1)  # outward component of each particle's acceleration
    shell = faces > 0
    assert np.sum(m[shell] * radial[shell]) < 0.0
    face, edge, corner = (radial[faces == k].mean() for k in (1, 2, 3))
    # measured -44, -66, -82 m s-2 (gamma = 1). Cohesion makes these: Akinci's curvature term as printed
    # (n_i = h sum_j m_j / rho_j grad W_ij points into the liquid) pushes the outer layer outward by about
    # +7 (faces) to +10 m s-2 (edges, corners), so it is not asserted alone; the NumPy comparison pins it.
    assert corner < edge < face < 0.0, (face, edge, corner)


@pytest.mark.parametrize("device", DEVICES)
def test_surface_tension_forces_cancel_for_unequal_weights(device):
    # A jittered 4x4x4 block (every particle near the surface, so normals are large) with weights 0.05-1,
    # densities spread +-20 %: sum_i m_i a_i must vanish, as for any internal force.
    x, rng = _block(4, 0.2, seed=3)
    mass = BASE * rng.uniform(0.05, 1.0, len(x))
    p = FreeParticles(x, mass, S, H, device, RHO0)
    # the jittered densities stay the ones used (not the SPH densities the lists were built with)
    rho = wp.array(RHO0 * rng.uniform(0.8, 1.2, len(x)).astype(np.float32), dtype=float, device=device)
    force = mass[:, None] * _kernel_accel(p, rho, 1.0)
    net = np.linalg.norm(force.sum(0))
    scale = np.abs(force).sum()
    # Pairs cancel in exact arithmetic; float32 accumulation left 1.2e-8 of the summed magnitudes (measured),
    # the old curvature term (m_i instead of 2 m_i m_j / (m_i + m_j)) 7.8e-3: 1e-5 separates them.
    assert scale > 0.0 and net < 1e-5 * scale
