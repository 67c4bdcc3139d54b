"""Monaghan 2005 SPH viscosity (his Eq. 6.5, 2 (d + 2) = 10 in 3-D) with Monaghan 1992's artificial term: the
kernel equals the formula written independently in NumPy, and a shear wave decays at the rate nu k^2."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from hpcevap.launch import item_lanes
from hpcevap.liquid.initial import lattice_sum
from hpcevap.liquid.viscosity_monaghan2005 import nonpressure_accel_kernel
from tests.liquid.conftest import FreeParticles, cubic_pairs_np

DEVICES = [d.alias for d in wp.get_devices()]
S, RHO0, BASE = 1e-3, 1000.0, 1e-6


def _kernel_accel(p: FreeParticles, v, rho: wp.array, gravity, nu: float, nu_art: float) -> np.ndarray:
    dev = p.device
    vel = wp.array(np.asarray(v, np.float32), dtype=wp.vec3, device=dev)
    accel = wp.zeros(p.n, dtype=wp.vec3, device=dev)
    inputs = [p.nl, p.x, vel, p.mass, rho, p.active, p.no_rigid, p.no_psi, p.params, wp.vec3(*gravity)]
    lanes = item_lanes(wp.get_device(dev), p.n)  # as LiquidSystem launches it: a warp per particle on a GPU
    inputs += [nu, nu_art, 0.0, accel]
    wp.launch(nonpressure_accel_kernel, dim=(p.n, lanes), inputs=inputs, device=dev, block_dim=lanes)
    return accel.numpy().astype(np.float64)


def _monaghan_np(x, v, m, rho, h, gravity, nu, nu_art):
    """a_i = g + sum_j 10 nu_ij (m_j / rho_j) (v_ij . x_ij) / (r^2 + 0.01 h^2) grad W_ij, nu_ij = nu, plus
    nu_art for approaching pairs (v_ij . x_ij < 0); all pairs, float64. Returns a and sum_j |term| per
    particle."""
    xij, near, rs, grad = cubic_pairs_np(x, h)
    vij = v[:, None, :] - v[None, :, :]
    vx = np.sum(vij * xij, axis=-1)
    nu_ij = nu + np.where(vx < 0.0, nu_art, 0.0)
    coef = np.where(near, 10.0 * nu_ij * (m / rho)[None, :] * vx / (rs**2 + 0.01 * h**2), 0.0)
    term = coef[..., None] * grad
    return np.asarray(gravity) + term.sum(1), np.linalg.norm(term, axis=-1).sum(1)


@pytest.mark.parametrize("device", DEVICES)
def test_kernel_is_monaghan_2005_eq_6_5(device):
    # A jittered 5x5x5 block with random velocities (half the pairs approach, so the artificial term is gated
    # both ways), weights 0.05-1 and densities spread +-20 %, so that m_j / rho_j differs from pair to pair.
    h = 2.0 * S
    rng = np.random.default_rng(13)
    g = np.arange(5) * S
    x = (
        np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        + rng.uniform(-0.2, 0.2, (125, 3)) * S
    )
    m = BASE * rng.uniform(0.05, 1.0, len(x))
    v = rng.normal(0.0, 0.1, x.shape)
    p = FreeParticles(x, m, S, h, device, RHO0)
    rho_host = (RHO0 * rng.uniform(0.8, 1.2, len(x))).astype(np.float32)
    rho = wp.array(rho_host, dtype=float, device=device)
    gravity, nu, nu_art = (0.0, 0.0, -9.81), 1e-3, 4e-3
    got = _kernel_accel(p, v, rho, gravity, nu, nu_art)
    expect, scale = _monaghan_np(
        p.x_host,
        v.astype(np.float32).astype(np.float64),
        m,
        rho_host.astype(np.float64),
        h,
        gravity,
        nu,
        nu_art,
    )
    err = np.linalg.norm(got - expect, axis=1) / (scale + 9.81)
    # float32 sums of ~30 pair terms, each rounded to ~6e-8: a few 1e-7 of sum_j |term| + |g| (measured
    # max 5e-7); 1e-5 leaves headroom for other devices' fused multiply-adds. A prefactor of 5 instead of 10
    # is off by half the viscous part, 4 orders above the bound (measured 0.42).
    assert err.max() < 1e-5, err.max()
    assert np.median(scale) > 10.0 * 9.81  # the viscous terms dominate gravity: they are what is compared


@pytest.mark.parametrize("device", DEVICES)
def test_shear_wave_decays_at_nu_k2(device):
    # u_x = U sin(k z) solves du/dt = nu d2u/dz2 with pressure and advection zero: it decays as
    # exp(-nu k^2 t), so Monaghan's term must give a_x = -nu k^2 u_x wherever a particle's neighbourhood is
    # full. Rate = -sum a_x u_x / sum u_x^2 over the particles at least h from every face of a free lattice
    # block (no periodic boundaries exist; the faces' missing neighbours only touch the layers within h).
    #
    # At the shipped h = 2 s the cubic lattice's neighbour shells are too few for the fourth moment of the
    # kernel that the factor 10 assumes isotropic: this wave (k along a lattice axis) decays at 0.69 nu k^2
    # (this test at h = 2 s), one with k and u along face diagonals at 1.43 nu k^2 (lattice sum of the
    # formula). The method converges with h / s (0.93 at 3 s), so the test runs at h = 4 s. There the
    # formula's regulariser 0.01 h^2 lowers the rate by 3.7 % even in the continuum limit, and the kernel's
    # smoothing of a wave of lambda = 8 h and the lattice sum by another 1.5 %: 0.948 nu k^2 expected. 10 %
    # bounds that (measured 0.948); a prefactor of 5 gives 0.47.
    h = 4.0 * S
    lam = 8.0 * h
    k = 2.0 * math.pi / lam
    full = 3  # lattice steps out to the last neighbour inside h = 4 s
    nx, nz = 2 * full + 3, 2 * full + 16
    x = np.stack(
        np.meshgrid(np.arange(nx) * S, np.arange(nx) * S, np.arange(nz) * S, indexing="ij"), -1
    ).reshape(-1, 3)
    # LiquidSystem's base mass (a full lattice at rest density) and rho0 everywhere: the faces' SPH density
    # deficit would make m_j / rho_j, and so the sums, lopsided for particles up to 2 h inside
    p = FreeParticles(x, np.full(len(x), RHO0 / lattice_sum(S, h)), S, h, device, RHO0)
    rho = wp.full(p.n, RHO0, dtype=float, device=device)
    z = p.x_host[:, 2]
    v = np.zeros_like(x)
    v[:, 0] = 1e-3 * np.sin(k * (z + 0.1 * lam))  # the phase puts no node at the interior's edge
    nu = 1e-3
    a = _kernel_accel(p, v, rho, (0.0, 0.0, 0.0), nu, 0.0)
    idx = np.rint(p.x_host / S).astype(int)
    inner = np.all((idx >= full) & (idx <= np.array([nx, nx, nz]) - 1 - full), axis=1)
    rate = -np.sum(a[inner, 0] * v[inner, 0]) / np.sum(v[inner, 0] ** 2)
    assert rate / (nu * k * k) == pytest.approx(1.0, abs=0.1), rate / (nu * k * k)
    # a shear wave is divergence-free: no acceleration across it (float32 round-off of the pair sums)
    assert np.abs(a[inner, 1:]).max() < 1e-5 * np.abs(a[inner, 0]).max()
