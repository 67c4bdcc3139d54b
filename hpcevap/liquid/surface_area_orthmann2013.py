"""Particle surface area A_i (paper §4.1, after Orthmann et al. 2013, "Consistent surface model for SPH-based
fluid transport"), the liquid-air interface a particle stands for, used for evaporation (Eq. 12).

Orthmann et al. give each particle an estimate of its surface area from its neighbourhood, normalised so
that it integrates to the geometric surface. We use the colour-field form of that idea: A_i = V_i |grad c_i|
/ alpha with grad c_i = sum_j V_j grad W_ij + sum_b V_b grad W_ib. |grad c| is an interface-area density
(co-area formula), zero inside the bulk (full, symmetric neighbourhood). V_j = m_j / rho0, the volume a
particle stands for, so the low SPH density at the surface does not inflate it. Rigid particles count as
filled (Akinci 2012 volumes V_b), so liquid touching a rigid has no area there: only the liquid-air
interface exchanges with the air. Particles only sample the inner half of the smoothed interface, so alpha
is calibrated on the initial lattice against a flat free surface: alpha = s * sum over one column of
|grad c_k|, which makes sum A_i exactly the area of a flat lattice surface.

A particle with no neighbour at all (a lone droplet, e.g. the last particle of an evaporated drop or one
just emitted by a texel) has grad c = 0 by symmetry, which would make it unable ever to evaporate; it is a
free sphere of its own volume, so it gets A_i = 4 pi r_i^2 with V_i = 4/3 pi r_i^3.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.liquid.kernels import SphParams, cubic_dw_np, cubic_grad
from hpcevap.liquid.neighbor_list import NeighbourLists, boundary_neighbour


def flat_surface_alpha(spacing: float, h: float, volume: float) -> float:
    """alpha = sum_k V |grad c_k| / s^2 over the particles k of one lattice column below a flat (001) free
    surface, so that sum_i A_i over a flat surface is its area."""
    n = int(np.ceil(h / spacing)) + 1
    r = np.arange(-n, n + 1) * spacing
    offsets = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)  # x_j - x_i
    total = 0.0
    for depth in range(n + 1):  # particle `depth` layers below the top layer; neighbours must not be above it
        o = offsets[offsets[:, 2] <= (depth + 1.0e-6) * spacing]
        d = np.linalg.norm(o, axis=1)
        keep = (d > 0) & (d < h)
        grad = -o[keep] * (cubic_dw_np(d[keep], h) / d[keep])[:, None]  # grad_i W(x_i - x_j)
        total += volume * np.linalg.norm(volume * grad.sum(0))
    return total / spacing**2


@wp.kernel
def surface_area_kernel(
    nl: NeighbourLists,
    rigid_count: int,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_volume: wp.array(dtype=float),
    params: SphParams,
    inv_alpha: float,
    particle_area: wp.array(dtype=float),
):
    i = wp.tid()
    if particle_active[i] == 0:
        particle_area[i] = 0.0
        return
    h = params.h
    xi = particle_x[i]
    # liquid part from this step's lists: sum_j (m_j / rho0) grad W_ij; i is its own neighbour (r = 0)
    g = nl.grad_sum[i] / params.rest_density
    neighbours = nl.liquid_count[i] - 1
    for k in range(nl.boundary_count[i]):
        b = boundary_neighbour(nl, i, k)
        if b < rigid_count:
            xib = xi - rigid_x[b]
            r = wp.length(xib)
            if r < h:
                g += rigid_volume[b] * cubic_grad(xib, r, h)
                neighbours += 1
    vi = float(particle_mass[i]) / params.rest_density
    if neighbours == 0:
        ri = wp.pow(3.0 * vi / (4.0 * wp.pi), 1.0 / 3.0)
        particle_area[i] = 4.0 * wp.pi * ri * ri
    else:
        particle_area[i] = vi * wp.length(g) * inv_alpha
