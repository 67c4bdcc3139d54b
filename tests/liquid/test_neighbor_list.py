"""The per-step neighbour lists (hpcevap/liquid/neighbor_list.py) against a brute-force search."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.launch import KernelLauncher
from hpcevap.liquid.kernels import SphParams, cubic_dw_np, cubic_w_np
from hpcevap.liquid.neighbor_list import (
    build_density_kernel,
    lattice_neighbours,
    make_lists,
    make_mask,
)
from hpcevap.model import init_warp

init_warp()
DEVICES = [d.alias for d in wp.get_devices()]


def _setup(device: str, n: int = 300, n_b: int = 200, max_liquid: int | None = None):
    """Jittered liquid in a box above a plate of boundary particles; lists and density built on device."""
    rng = np.random.default_rng(7)
    s, h, rho0 = 1e-3, 2e-3, 1000.0
    x = rng.uniform([0.0, 0.0, 0.5e-3], [8e-3, 8e-3, 6e-3], (n, 3))
    xb = np.column_stack([rng.uniform(0, 8e-3, n_b), rng.uniform(0, 8e-3, n_b), np.zeros(n_b)])
    mass = rng.uniform(0.5, 1.0, n) * 1e-6
    psi = rng.uniform(0.5, 1.0, n_b) * 1e-6
    active = np.ones(n, np.int32)
    active[::10] = 0  # inactive slots are neither listed nor neighbours
    launcher = KernelLauncher(device)
    f32 = lambda a: wp.array(a.astype(np.float32), dtype=wp.vec3, device=device)  # noqa: E731
    px, bx = f32(x), f32(xb)
    grid, bgrid = wp.HashGrid(8, 8, 8, device=device), wp.HashGrid(8, 8, 8, device=device)
    grid.build(px, h)
    bgrid.build(bx, h)
    params = SphParams()
    params.h, params.rest_density, params.base_mass, params.has_rigid = h, rho0, 1e-6, 1
    nl = make_lists(n, s, s, h, device)
    if max_liquid is not None:
        nl.max_liquid = max_liquid
    mask = make_mask(bx, np.array([-0.01, -0.01, -0.01]), [0.03, 0.03, 0.03], h, launcher)
    overflow = wp.zeros(1, dtype=wp.int32, device=device)
    density = wp.zeros(n, dtype=float, device=device)
    args = [grid.id, px, wp.array(mass, dtype=wp.float64, device=device), wp.array(active, device=device)]
    args += [
        bgrid.id,
        bx,
        wp.array(psi.astype(np.float32), device=device),
        params,
        mask,
        nl,
        overflow,
        density,
    ]
    launcher.launch("liquid.neighbours", build_density_kernel, n, args)
    return x.astype(np.float32).astype(np.float64), xb, mass, psi, active, h, nl, overflow, density


@pytest.mark.parametrize("device", DEVICES)
def test_lists_and_density_match_brute_force(device: str) -> None:
    x, xb, mass, psi, active, h, nl, overflow, density = _setup(device)
    n, cap = len(x), nl.capacity
    count, index = nl.liquid_count.numpy(), nl.liquid_index.numpy()
    bcount, bindex = nl.boundary_count.numpy(), nl.boundary_index.numpy()
    grad, gsum = nl.liquid_grad.numpy(), nl.grad_sum.numpy()
    assert overflow.numpy()[0] == 0
    xb32 = xb.astype(np.float32).astype(np.float64)
    rho = density.numpy()
    for i in range(n):
        if not active[i]:
            assert count[i] == 0 and bcount[i] == 0
            continue
        d = np.linalg.norm(x[i] - x, axis=1)
        want = set(np.flatnonzero((d < h) & (active != 0)))
        got = {int(index[k * cap + i]) for k in range(count[i])}
        # r within float32 rounding of h may fall either side: compare away from the support's edge
        edge = set(np.flatnonzero(np.abs(d - h) < 1e-6 * h))
        assert got - edge == want - edge
        db = np.linalg.norm(x[i] - xb32, axis=1)
        bwant = set(np.flatnonzero(db < h)) - set(np.flatnonzero(np.abs(db - h) < 1e-6 * h))
        bgot = {int(bindex[k * cap + i]) for k in range(bcount[i])}
        assert bwant <= bgot
        # Eq. 6 in float64 against the float32 kernel sum: 1e-5 relative covers the float32 accumulation
        ref = np.sum(mass * cubic_w_np(d, h) * (active != 0)) + np.sum(psi * cubic_w_np(db, h))
        assert rho[i] == pytest.approx(ref, rel=1e-5)
        # stored m_j grad W_ij and their sum
        js = np.array(sorted(got))
        xij = x[i] - x[js]
        r = np.linalg.norm(xij, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            g = np.where(r[:, None] > 0, xij * (cubic_dw_np(r, h) / r)[:, None], 0.0) * mass[js, None]
        stored = {int(index[k * cap + i]): grad[k * cap + i] for k in range(count[i])}
        scale = np.abs(g).sum() + 1e-30
        assert np.abs(np.array([stored[j] for j in js]) - g).sum() < 1e-5 * scale
        assert np.abs(gsum[i] - g.sum(0)).sum() < 1e-5 * scale


@pytest.mark.parametrize("device", DEVICES)
def test_full_lists_count_what_they_leave_out(device: str) -> None:
    x, _, _, _, active, h, nl, overflow, _ = _setup(device, max_liquid=5)
    count = nl.liquid_count.numpy()
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    found = ((d < h) & (active[None] != 0)).sum(1) * (active != 0)
    # every particle keeps min(found, 5); the rest is counted (edge pairs within rounding excepted)
    assert np.all(count == np.minimum(found, 5))
    assert overflow.numpy()[0] == int(np.sum(np.maximum(found - 5, 0)))


def test_slots_cover_a_compressed_lattice() -> None:
    # the lattice count at h = 2 s is 27 (r^2 < 4 s^2: 1 + 6 + 12 + 8); the lists hold 1.6x, 44: a lattice
    # compressed isotropically by 10 % (spacing 0.9 s, far beyond PCISPH's 1 % tolerance; 33 points) fits,
    # as did the dam break's most crowded particle (36 at step 300, docs/performance.md)
    s, h = 1e-3, 2e-3
    assert lattice_neighbours(s, h) == 27
    assert lattice_neighbours(0.9 * s, h) <= int(np.ceil(1.6 * lattice_neighbours(s, h)))
