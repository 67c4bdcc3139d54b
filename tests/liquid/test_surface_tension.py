"""Akinci 2013 surface tension with the unequal particle weights of phase 3: the pair forces cancel."""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.liquid.kernels import SphParams
from hpcevap.liquid.neighbor_list import build_density_kernel, make_boundary_cells, make_lists
from hpcevap.liquid.surface_tension_akinci2013 import normals_kernel, surface_tension_kernel


def test_surface_tension_forces_cancel_for_unequal_weights():
    # A jittered 4x4x4 block (every particle near the surface, so normals are large) with weights 0.05-1,
    # densities spread +-20 %: sum_i m_i a_i must vanish, as for any internal force.
    rng = np.random.default_rng(3)
    s, h, rho0, base = 1e-3, 2e-3, 1000.0, 1e-6
    g = np.arange(4) * s
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + rng.uniform(-0.2, 0.2, (64, 3)) * s
    n = len(x)
    mass = base * rng.uniform(0.05, 1.0, n)
    dev = "cpu"
    xs = wp.array(x.astype(np.float32), dtype=wp.vec3, device=dev)
    pm = wp.array(mass, dtype=wp.float64, device=dev)
    rho = wp.array(rho0 * rng.uniform(0.8, 1.2, n).astype(np.float32), dtype=float, device=dev)
    act = wp.ones(n, dtype=wp.int32, device=dev)
    grid = wp.HashGrid(16, 16, 16, device=dev)
    grid.build(xs, h)
    params = SphParams()
    params.h, params.rest_density, params.base_mass, params.has_rigid = h, rho0, base, 0
    no_rigid = wp.zeros(1, dtype=wp.vec3, device=dev)
    no_psi = wp.zeros(1, dtype=float, device=dev)
    nl = make_lists(n, s, None, h, dev)
    cells = make_boundary_cells(None, h, dev)
    overflow = wp.zeros(2, dtype=wp.int32, device=dev)
    sph_density = wp.zeros(n, dtype=float, device=dev)  # the jittered densities above stay the ones used
    wp.launch(
        build_density_kernel,
        dim=n,
        inputs=[grid.id, xs, pm, act, no_rigid, no_psi, params, cells, nl, overflow, sph_density],
        device=dev,
    )
    assert overflow.numpy()[0] == 0
    normal = wp.zeros(n, dtype=wp.vec3, device=dev)
    wp.launch(normals_kernel, dim=n, inputs=[nl, rho, act, params, normal], device=dev)
    accel = wp.zeros(n, dtype=wp.vec3, device=dev)
    wp.launch(
        surface_tension_kernel,
        dim=n,
        inputs=[
            nl,
            0,
            xs,
            pm,
            rho,
            normal,
            act,
            no_rigid,
            no_psi,
            params,
            1.0,
            0.0,
            accel,
        ],
        device=dev,
    )
    force = mass[:, None] * accel.numpy().astype(np.float64)
    net = np.linalg.norm(force.sum(0))
    scale = np.abs(force).sum()
    # Pairs cancel in exact arithmetic; float32 accumulation left 1.2e-8 of the summed magnitudes (measured),
    # the old curvature term (m_i instead of 2 m_i m_j / (m_i + m_j)) 7.8e-3: 1e-5 separates them.
    assert scale > 0.0 and net < 1e-5 * scale
