"""Rigid boundary particles after Akinci et al. 2012 ("Versatile rigid-fluid coupling for incompressible
SPH").

A boundary particle b stands for the volume V_b = 1 / sum_k W_bk of its rigid-rigid neighbourhood (their
Eq. 4), so that densely sampled regions do not over-count; its contribution to the density of a liquid
particle is psi_b W_ib with psi_b = rho0 V_b (their Eq. 5). Pressure pushes with
-psi_b p_i / rho0^2 grad W_ib, their Eq. 10 (PCISPH and DFSPH alike): the transpose of the boundary's
share of the density constraint, so that the pressure does no net work on a motion that keeps the density.
The mirrored form, -psi_b (p_i + p_b) / rho0^2 grad W_ib with p_b = p_i (Koschier et al. 2019), pushes
twice as hard and does such work: under PCISPH the dam break's kinetic energy reached 1.35x the potential
energy it had released after 0.15 s, and an 8 cm column at water's viscosity climbed 4 cm out of its tank.
With Akinci's term the columns next to a wall carry ~1.55x rho0 g depth (the first layer must hold what the
single term gives it), while the interior is within 2 % of rho0 g depth (tests/liquid/test_hydrostatic.py).
Friction is their Eq. 11 artificial viscosity, acting only while the particle approaches the boundary
(min(v_ib . x_ib, 0)), with the coefficient written as a kinematic viscosity (2 (d + 2) nu, Monaghan 2005).
Rigids are static: psi is computed once.

One layer of boundary particles does not hold a liquid (measured: a 14-particle drop on a one-layer plate
sank through it within 50 steps). A particle of a sparse drop is under-dense (its neighbourhood is mostly
empty), so PCISPH gives it no pressure until the boundary alone brings its density to rho0; a single layer
reaches that only when the particle sits *on* the layer, where the pressure force is zero by symmetry and
gravity carries it through. The boundary is therefore sampled ``ceil(h / s_b)`` layers deep (the surface
samples plus copies moved inward along their normals at s_b, s_b being the rigid spacing), so that the
boundary fills the support of any particle outside the solid and the pressure always points out of it.
psi_b stays Akinci's rho0 / sum_k W_bk, now over the layered set: densely sampled places still do not
over-count. Measured on a flat plate: a lattice half-space above it has 1.026 rho0 in its first layer (the
outer layer lacks neighbours above it), a lone particle rests 0.89 s_b above the surface samples.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import warp as wp

from hpcevap.liquid.kernels import SphParams, cubic_grad, cubic_w
from hpcevap.liquid.neighbor_list import NeighbourLists, boundary_neighbour


def layer_count(h: float, rigid_spacing: float) -> int:
    """Boundary layers (the surface one included) so that the boundary fills a support of radius h."""
    return max(1, math.ceil(h / rigid_spacing - 1.0e-9))


def layered_boundary(
    x: np.ndarray,
    normal: np.ndarray,
    body: np.ndarray,
    rigids: list,
    scene_dir: Path,
    spacing: float,
    h: float,
) -> np.ndarray:
    """Surface samples (n, 3) plus inner layers at depth k * spacing (k = 1 .. layers - 1) along -normal.

    An inner sample is kept only where it is inside its own rigid at about its depth (|sdf + depth| < s/3):
    inside a wall thinner than the layers, or past an edge where another face is nearer, it would stand
    for solid that is not there.
    """
    from hpcevap.geometry.shapes import signed_distance

    parts = [np.asarray(x, np.float64)]
    for k in range(1, layer_count(h, spacing)):
        depth = k * spacing
        for b, rigid in enumerate(rigids):
            sel = body == b
            p = x[sel] - depth * normal[sel]
            sd = signed_distance(rigid, p, scene_dir)
            parts.append(p[np.abs(sd + depth) < spacing / 3.0])
    return np.concatenate(parts)


@wp.kernel
def boundary_psi_kernel(
    rigid_grid: wp.uint64,
    rigid_x: wp.array(dtype=wp.vec3),
    params: SphParams,
    rigid_psi: wp.array(dtype=float),
):
    b = wp.tid()
    xb = rigid_x[b]
    total = wp.float32(0.0)
    q = wp.hash_grid_query(rigid_grid, xb, params.h)
    k = wp.int32(0)
    while wp.hash_grid_query_next(q, k):
        total += cubic_w(wp.length(xb - rigid_x[k]), params.h)
    rigid_psi[b] = params.rest_density / total  # total >= W(0) > 0: b is its own neighbour


@wp.func
def boundary_friction_accel(
    nl: NeighbourLists,
    i: int,
    lane: int,
    lanes: int,
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_psi: wp.array(dtype=float),
    xi: wp.vec3,
    vi: wp.vec3,
    rho_i: float,
    nu: float,
    h: float,
) -> wp.vec3:
    """Akinci 2012 Eq. 11 over the boundary neighbours of liquid particle i in this step's lists (those of
    ``lane`` of ``lanes``: k = lane, lane + lanes, ...)."""
    a = wp.vec3(0.0)
    for k in range(lane, nl.boundary_count[i], lanes):
        b = boundary_neighbour(nl, i, k)
        xib = xi - rigid_x[b]
        r = wp.length(xib)
        vx = wp.min(wp.dot(vi, xib), 0.0)  # static boundary: v_ib = v_i
        a += 10.0 * nu * (rigid_psi[b] / rho_i) * vx / (r * r + 0.01 * h * h) * cubic_grad(xib, r, h)
    return a
