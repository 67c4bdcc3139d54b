"""Algorithm 1 line 2: move particles with the forces of the last step; park free slots.

Free (inactive) slots are parked on a lattice 3 h apart far outside the domain, with zero mass and velocity:
hash grids hash positions modulo their size, so spreading the parked slots over distinct cells keeps them
from piling into the cells that active particles query.
"""

from __future__ import annotations

import warp as wp

from hpcevap.liquid.kernels import SphParams


@wp.func
def park_position(i: int, origin: wp.vec3, step: float) -> wp.vec3:
    return origin + step * wp.vec3(float(i % 32), float((i // 32) % 32), float(i // 1024))


@wp.kernel
def move_kernel(
    particle_active: wp.array(dtype=wp.int32),
    particle_accel: wp.array(dtype=wp.vec3),
    particle_pressure_accel: wp.array(dtype=wp.vec3),
    dt: float,
    park_origin: wp.vec3,
    park_step: float,
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
):
    i = wp.tid()
    if particle_active[i] == 0:
        particle_x[i] = park_position(i, park_origin, park_step)
        particle_v[i] = wp.vec3(0.0)
        particle_mass[i] = wp.float64(0.0)
        return
    # symplectic Euler: v(n+1) = v(n) + dt a(n), x(n+1) = x(n) + dt v(n+1), the positions PCISPH predicted
    v = particle_v[i] + dt * (particle_accel[i] + particle_pressure_accel[i])
    particle_v[i] = v
    particle_x[i] = particle_x[i] + dt * v


MOTION_EXTREMA_SIZE = 3
"""``motion_extrema_kernel``'s output: max |v|^2 [m2 s-2], max |a|^2 [m2 s-4], 1 if any particle is active."""


@wp.kernel
def motion_extrema_kernel(
    particle_active: wp.array(dtype=wp.int32),
    particle_v: wp.array(dtype=wp.vec3),
    particle_accel: wp.array(dtype=wp.vec3),
    particle_pressure_accel: wp.array(dtype=wp.vec3),
    extrema: wp.array(dtype=float),
):
    """The adaptive dt's inputs reduced on the device (a host read of 12 bytes, not of three particle
    arrays); ``extrema`` is zeroed before. a is the whole acceleration the next move applies. Launched over
    whole blocks (``launch.padded``): a block's maxima first, then one atomic each (reductions.py)."""
    i = wp.tid()
    v2 = 0.0
    a2 = 0.0
    active = 0.0
    if i < particle_active.shape[0]:
        if particle_active[i] != 0:
            v2 = wp.length_sq(particle_v[i])
            a2 = wp.length_sq(particle_accel[i] + particle_pressure_accel[i])
            active = 1.0
    block_v2 = wp.tile_max(wp.tile(v2))
    block_a2 = wp.tile_max(wp.tile(a2))
    block_active = wp.tile_max(wp.tile(active))
    if i % wp.block_dim() == 0:
        wp.atomic_max(extrema, 0, block_v2[0])
        wp.atomic_max(extrema, 1, block_a2[0])
        wp.atomic_max(extrema, 2, block_active[0])


@wp.kernel
def rigid_volume_kernel(
    rigid_psi: wp.array(dtype=float), params: SphParams, rigid_volume: wp.array(dtype=float)
):
    b = wp.tid()
    rigid_volume[b] = rigid_psi[b] / params.rest_density
