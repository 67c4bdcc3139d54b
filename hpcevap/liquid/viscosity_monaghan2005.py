"""External and viscous accelerations (Algorithm 1 line 5): gravity, liquid viscosity, boundary friction.

Viscosity is Monaghan's SPH viscosity (Monaghan 2005, Eq. 6.5 with 2 (d + 2) = 10 in 3-D),
a_i = 10 nu sum_j (m_j / rho_j) (v_ij . x_ij) / (r^2 + 0.01 h^2) grad W_ij, chosen over XSPH because its
coefficient is the physical kinematic viscosity nu [m2 s-1] (XSPH's is a dimensionless smoothing factor), and
because it is pairwise antisymmetric, so it conserves linear and angular momentum. Monaghan's (1992)
artificial viscosity is the same term with nu_art = alpha h c_s / 10, applied only to approaching pairs
(v_ij . x_ij < 0), so it damps compression noise and leaves shear and rigid motion alone (liquid.artificial_
viscosity, system.py). Friction with rigids is Akinci et al. 2012 Eq. 11 (see boundary_akinci2012.py).
"""

from __future__ import annotations

import warp as wp

from hpcevap.liquid.boundary_akinci2012 import boundary_friction_accel
from hpcevap.liquid.kernels import SphParams, cubic_grad
from hpcevap.liquid.neighbor_list import NeighbourLists, liquid_neighbour


@wp.kernel
def nonpressure_accel_kernel(
    nl: NeighbourLists,
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_density: wp.array(dtype=float),
    particle_active: wp.array(dtype=wp.int32),
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_psi: wp.array(dtype=float),
    params: SphParams,
    gravity: wp.vec3,
    nu: float,
    nu_artificial: float,
    nu_boundary: float,
    particle_accel: wp.array(dtype=wp.vec3),
):
    i, lane = wp.tid()  # a block of ``item_lanes`` threads per particle: lanes stride the lists
    if particle_active[i] == 0:
        if lane == 0:
            particle_accel[i] = wp.vec3(0.0)
        return
    lanes = wp.block_dim()
    xi = particle_x[i]
    vi = particle_v[i]
    h = params.h
    a = wp.where(lane == 0, gravity, wp.vec3(0.0))  # one lane: the sum in the order of a single thread
    if nu > 0.0 or nu_artificial > 0.0:
        for k in range(lane, nl.liquid_count[i], lanes):  # this step's neighbour lists
            j = liquid_neighbour(nl, i, k)
            if j != i:
                xij = xi - particle_x[j]
                r = wp.length(xij)
                vol = float(particle_mass[j]) / particle_density[j]
                vx = wp.dot(vi - particle_v[j], xij)
                # artificial viscosity only between approaching pairs (Monaghan 1992)
                nu_ij = nu + wp.where(vx < 0.0, nu_artificial, 0.0)
                a += 10.0 * nu_ij * vol * vx / (r * r + 0.01 * h * h) * cubic_grad(xij, r, h)
    if params.has_rigid != 0 and nu_boundary > 0.0:
        rho_i = particle_density[i]
        a += boundary_friction_accel(nl, i, lane, lanes, rigid_x, rigid_psi, xi, vi, rho_i, nu_boundary, h)
    a = wp.tile_sum(wp.tile(a, preserve_type=True))[0]
    if lane == 0:
        particle_accel[i] = a
