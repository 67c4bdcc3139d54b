"""Surface tension and adhesion after Akinci, Akinci & Teschner 2013 ("Versatile surface tension and adhesion
for SPH fluids"), as in SPlisHSPlasH's SurfaceTensionAkinci2013.

- normals n_i = h sum_j (m_j / rho_j) grad W_ij (their Eq. 3), non-zero only near the surface;
- cohesion  F_ij = -gamma m_i m_j C(r) x_ij / r            (Eq. 1, kernel C of Eq. 2),
- curvature F_ij = -gamma m_ij (n_i - n_j), m_ij = 2 m_i m_j / (m_i + m_j)   (Eq. 4),
- both scaled by the symmetric correction K_ij = 2 rho0 / (rho_i + rho_j) (Eq. 5), which strengthens the
  force where particles lack neighbours (the surface) and keeps F_ij = -F_ji;
Akinci et al. write Eq. 4 with m_i for particles of one mass. With the weights of phase 3 (paper §4.1, §6.4)
masses differ, and -gamma m_i (n_i - n_j) gives F_ij + F_ji = -gamma K_ij (m_i - m_j)(n_i - n_j) != 0, a net
force on an isolated drop. The harmonic-mean mass m_ij is symmetric and equals m_i for equal masses, so the
pair force is antisymmetric and the one-mass case is Akinci's Eq. 4 unchanged.
- adhesion F_ib = -beta m_i psi_b A(r) x_ib / r to rigid particles (Eq. 6, kernel A of Eq. 7).
Accelerations are F / m_i; m_j = w_j * base_mass (paper §4.1).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.launch import KernelLauncher
from hpcevap.liquid.kernels import SphParams, adhesion_a, cohesion_c, cohesion_c_np
from hpcevap.liquid.neighbor_list import NeighbourLists, boundary_neighbour, liquid_neighbour


@wp.kernel
def normals_kernel(
    nl: NeighbourLists,
    particle_density: wp.array(dtype=float),
    particle_active: wp.array(dtype=wp.int32),
    params: SphParams,
    particle_normal: wp.array(dtype=wp.vec3),
):
    i, lane = wp.tid()  # a block of ``item_lanes`` threads per particle: lanes stride the list
    n = wp.vec3(0.0)
    if particle_active[i] != 0:
        # this step's lists carry m_j grad W_ij at x (grad W_ii = 0: i itself adds nothing)
        for k in range(lane, nl.liquid_count[i], wp.block_dim()):
            s = k * nl.capacity + i
            n += nl.liquid_grad[s] / particle_density[nl.liquid_index[s]]
    n = wp.tile_sum(wp.tile(n, preserve_type=True))[0]
    if lane == 0:
        particle_normal[i] = params.h * n


@wp.kernel
def surface_tension_kernel(
    nl: NeighbourLists,
    rigid_count: int,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_density: wp.array(dtype=float),
    particle_normal: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    rigid_x: wp.array(dtype=wp.vec3),
    rigid_psi: wp.array(dtype=float),
    params: SphParams,
    gamma: float,
    beta: float,
    particle_accel: wp.array(dtype=wp.vec3),
):
    i, lane = wp.tid()  # a block of ``item_lanes`` threads per particle: lanes stride the lists
    if particle_active[i] == 0:
        return
    lanes = wp.block_dim()
    h = params.h
    xi = particle_x[i]
    ni = particle_normal[i]
    rho_i = particle_density[i]
    m_i = float(particle_mass[i])
    a = wp.vec3(0.0)
    if gamma > 0.0:
        for k in range(lane, nl.liquid_count[i], lanes):
            j = liquid_neighbour(nl, i, k)
            if j != i:
                xij = xi - particle_x[j]
                r = wp.length(xij)
                if r < h and r > 1.0e-9 * h:
                    k_ij = 2.0 * params.rest_density / (rho_i + particle_density[j])
                    coh = -gamma * float(particle_mass[j]) * cohesion_c(r, h) * (xij / r)
                    m_j = float(particle_mass[j])
                    # m_ij / m_i = 2 m_j / (m_i + m_j): F_ij = -F_ji for unequal weights (module docstring).
                    curv = -gamma * (2.0 * m_j / (m_i + m_j)) * (ni - particle_normal[j])
                    a += k_ij * (coh + curv)
    if beta > 0.0 and params.has_rigid != 0:
        for k in range(lane, nl.boundary_count[i], lanes):  # rigid surface samples: the first rigid_count
            b = boundary_neighbour(nl, i, k)
            if b >= rigid_count:
                continue
            xib = xi - rigid_x[b]
            r = wp.length(xib)
            if r < h and r > 1.0e-9 * h:
                a -= beta * rigid_psi[b] * adhesion_a(r, h) * (xib / r)
    a = wp.tile_sum(wp.tile(a, preserve_type=True))[0]
    if lane == 0:
        particle_accel[i] = particle_accel[i] + a


def cohesion_accel_bound(gamma: float, spacing: float, h: float, mass: float) -> float:
    """An upper bound of the cohesion acceleration [m s-2]: gamma K_max m sum_j |C(r_j)| over a full
    lattice neighbourhood, K_max = 2 (the surface's symmetric correction, Eq. 5). The dt force bound uses
    it from the first step on."""
    if gamma <= 0.0:
        return 0.0
    n = int(np.ceil(h / spacing)) + 1
    r = np.arange(-n, n + 1) * spacing
    x = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    return float(gamma * 2.0 * mass * np.abs(cohesion_c_np(np.linalg.norm(x, axis=1), h)).sum())


class SurfaceTensionAkinci2013:
    """Adds Akinci 2013 surface tension and adhesion accelerations to ``particle_accel``."""

    def __init__(self, gamma: float, beta: float, capacity: int, device: wp.context.Device) -> None:
        self.gamma = float(gamma)
        self.beta = float(beta)
        self.particle_normal = wp.zeros(capacity, dtype=wp.vec3, device=device)

    @property
    def enabled(self) -> bool:
        return self.gamma > 0.0 or self.beta > 0.0

    def apply(self, launcher: KernelLauncher, liq, particle_accel: wp.array) -> None:  # noqa: ANN001
        if not self.enabled:
            return
        n = liq.capacity
        if self.gamma > 0.0:
            launcher.launch(
                "liquid.forces",
                normals_kernel,
                (n, liq.lanes),
                [
                    liq.neighbours,
                    liq.particle_density,
                    liq.particle_active,
                    liq.params,
                    self.particle_normal,
                ],
                block_dim=liq.lanes,
            )
        launcher.launch(
            "liquid.forces",
            surface_tension_kernel,
            (n, liq.lanes),
            [
                liq.neighbours,
                liq.rigid_count,
                liq.particle_x,
                liq.particle_mass,
                liq.particle_density,
                self.particle_normal,
                liq.particle_active,
                liq.rigid_x,
                liq.rigid_psi,
                liq.params,
                self.gamma,
                self.beta,
                particle_accel,
            ],
            block_dim=liq.lanes,
        )
