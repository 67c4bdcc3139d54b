"""External forces on the air (Algorithm 1 line 8): buoyancy (Eq. 5) and vorticity confinement.

Buoyancy. The paper prints Eq. 5 as ``f = -alpha rho g_hat + beta (T - T_amb) g_hat`` with g_hat the
direction of gravity, copied from Fedkiw et al. 2001, whose formula is written with the UP vector; taken
literally, warm air would sink. We use ``f = (-alpha rho_v' + beta (T - T_amb)) up`` with up = -g_hat and
rho_v' the vapour density above its ambient value. Defaults follow from the ideal gas:
beta = g / T_amb (Boussinesq: (rho - rho_amb) / rho = -(T - T_amb) / T_amb), and
alpha = -(R_v / R_d - 1) g / rho_air because moist air is lighter than dry air at equal p and T:
rho_moist = rho_dry - 0.6078 rho_v (virtual temperature, M_air / M_w - 1 = R_v / R_d - 1 = 0.6078), so
humid air rises.

Vorticity confinement (Fedkiw et al. 2001, Eq. 9-11): omega = curl u at cell centres, N = grad|omega| /
|grad|omega||, f = eps h (N x omega): puts back rotation that the semi-Lagrangian scheme smears out. The
force grows with the velocity itself (|f| ~ eps |u| at the grid scale), so an explicit step multiplies the
rotational velocity by about 1 + eps dt: harmless at CFL <= 1 (the interpolation damps more), a runaway
at large dt (a 12^3 humid_box at dt = 20 s reached 1e8 m s-1). What it compensates is the smearing of one
backtrace, which stops growing once the backtrace spans a cell, so it acts over at most the time the
fastest air takes to cross a cell: dt min(1, cfl / nu), with nu the step's Courant sum (advection.py) of the
faces the forces start from (measured just before them: the scalar advection's own nu comes later in the step,
after the projection, system.py).
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import face_exists, is_air, shifted


@wp.kernel
def cell_center_velocity(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    out: wp.array3d(dtype=wp.vec3),
):
    i, j, k = wp.tid()
    out[i, j, k] = 0.5 * wp.vec3(
        u[i, j, k] + u[i + 1, j, k], v[i, j, k] + v[i, j + 1, k], w[i, j, k] + w[i, j, k + 1]
    )


@wp.func
def central(a: wp.array3d(dtype=wp.vec3), c: wp.vec3i, axis: int, inv_h: float) -> wp.vec3:
    """d a / d x_axis by central differences, one-sided at the grid edge."""
    n = a.shape[axis]
    lo = shifted(c, axis, -1)
    hi = shifted(c, axis, 1)
    scale = 0.5 * inv_h
    if lo[axis] < 0:
        lo = c
        scale = inv_h
    if hi[axis] >= n:
        hi = c
        scale = inv_h
    if n == 1:
        return wp.vec3(0.0)
    return (a[hi[0], hi[1], hi[2]] - a[lo[0], lo[1], lo[2]]) * scale


@wp.kernel
def vorticity(cell_vel: wp.array3d(dtype=wp.vec3), inv_h: float, omega: wp.array3d(dtype=wp.vec3)):
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    dx = central(cell_vel, c, 0, inv_h)
    dy = central(cell_vel, c, 1, inv_h)
    dz = central(cell_vel, c, 2, inv_h)
    omega[i, j, k] = wp.vec3(dy[2] - dz[1], dz[0] - dx[2], dx[1] - dy[0])


@wp.func
def magnitude_gradient(omega: wp.array3d(dtype=wp.vec3), c: wp.vec3i, inv_h: float) -> wp.vec3:
    g = wp.vec3(0.0)
    for axis in range(3):
        n = omega.shape[axis]
        lo = shifted(c, axis, -1)
        hi = shifted(c, axis, 1)
        scale = 0.5 * inv_h
        if lo[axis] < 0:
            lo = c
            scale = inv_h
        if hi[axis] >= n:
            hi = c
            scale = inv_h
        if n > 1:
            g[axis] = (wp.length(omega[hi[0], hi[1], hi[2]]) - wp.length(omega[lo[0], lo[1], lo[2]])) * scale
    return g


@wp.kernel
def cell_forces(
    omega: wp.array3d(dtype=wp.vec3),
    cell_flag: wp.array3d(dtype=wp.int32),
    cell_temperature: wp.array3d(dtype=float),
    cell_vapor: wp.array3d(dtype=wp.float64),
    inv_volume: wp.float64,
    ambient_temperature: float,
    ambient_vapor_density: wp.float64,
    alpha: float,
    beta: float,
    up: wp.vec3,
    epsilon: float,
    h: float,
    use_confinement: int,
    courant: wp.array(dtype=float),
    cfl: float,
    force: wp.array3d(dtype=wp.vec3),
):
    """Acceleration [m s-2] at cell centres: Eq. 5 (with up, see module doc) plus confinement, the latter
    scaled by min(1, cfl / nu) with nu = courant[3] (module doc)."""
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    f = wp.vec3(0.0)
    if is_air(cell_flag, c):
        rho_v = float(cell_vapor[i, j, k] * inv_volume - ambient_vapor_density)
        f = (-alpha * rho_v + beta * (cell_temperature[i, j, k] - ambient_temperature)) * up
        if use_confinement != 0:
            g = magnitude_gradient(omega, c, 1.0 / h)
            gl = wp.length(g)
            if gl > 1.0e-20:
                nu = courant[3]
                scale = 1.0
                if nu > cfl:
                    scale = cfl / nu
                f = f + (scale * epsilon * h) * wp.cross(g / gl, omega[i, j, k])
    force[i, j, k] = f


@wp.func
def forced_face(
    axis: int,
    f: wp.vec3i,
    face_vel: wp.array3d(dtype=float),
    cell_flag: wp.array3d(dtype=wp.int32),
    force: wp.array3d(dtype=wp.vec3),
    dt: float,
):
    """u += dt (f_lo + f_hi) / 2 on faces between two air cells (boundary faces are set by the BCs)."""
    i, j, k = f[0], f[1], f[2]
    lo = shifted(f, axis, -1)
    if is_air(cell_flag, lo) and is_air(cell_flag, f):
        a = 0.5 * (force[lo[0], lo[1], lo[2]][axis] + force[i, j, k][axis])
        face_vel[i, j, k] = face_vel[i, j, k] + dt * a


@wp.kernel
def apply_face_force(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    cell_flag: wp.array3d(dtype=wp.int32),
    force: wp.array3d(dtype=wp.vec3),
    dt: float,
):
    """``forced_face`` on the faces of all three axes, over (nx + 1, ny + 1, nz + 1)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    if face_exists(0, f, cell_flag):
        forced_face(0, f, u, cell_flag, force, dt)
    if face_exists(1, f, cell_flag):
        forced_face(1, f, v, cell_flag, force, dt)
    if face_exists(2, f, cell_flag):
        forced_face(2, f, w, cell_flag, force, dt)
