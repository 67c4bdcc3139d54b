"""MAC velocity: boundary conditions, semi-Lagrangian self-advection (Stam 1999) and pressure projection.

Projection (Eq. 1, 2): solve ``A p = -(rho / dt) div u*`` with A the Poisson matrix of ``pcg.py``, then
``u = u* - (dt / rho) grad p`` on every face that is open to flow. Walls, solids, liquids and nozzle faces
are Neumann faces (their velocity is prescribed); open faces are Dirichlet with a ghost pressure 0 outside.
Gravity itself is not added: for incompressible air its hydrostatic part is a pure gradient that the
projection removes exactly, so only the buoyancy deviation (Eq. 5, ``forces.py``) drives the flow.
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import FACE_INTERIOR, FACE_NOZZLE, FACE_OPEN, FACE_WALL, face_exists, is_air, shifted
from hpcevap.air.sampling import sample_staggered, sample_velocity


@wp.func
def face_bc(
    axis: int,
    f: wp.vec3i,
    face_vel: wp.array3d(dtype=float),
    face_type: wp.array3d(dtype=wp.int32),
    cell_flag: wp.array3d(dtype=wp.int32),
    nozzle_velocity: wp.array(dtype=float),
):
    """No flow through walls and into solid/liquid cells (static rigids, and liquid as a boundary, §4.2);
    nozzle faces get their prescribed normal velocity (signed along +axis)."""
    i, j, k = f[0], f[1], f[2]
    t = face_type[i, j, k]
    lo = shifted(f, axis, -1)
    if t == FACE_WALL:
        face_vel[i, j, k] = 0.0
    elif t >= FACE_NOZZLE:
        face_vel[i, j, k] = nozzle_velocity[t - FACE_NOZZLE]
    elif t == FACE_OPEN:
        inner = f
        if f[axis] > 0:
            inner = lo
        if not is_air(cell_flag, inner):
            face_vel[i, j, k] = 0.0
    elif t == FACE_INTERIOR:
        if not (is_air(cell_flag, lo) and is_air(cell_flag, f)):
            face_vel[i, j, k] = 0.0


@wp.kernel
def enforce_velocity_bc(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    type_u: wp.array3d(dtype=wp.int32),
    type_v: wp.array3d(dtype=wp.int32),
    type_w: wp.array3d(dtype=wp.int32),
    cell_flag: wp.array3d(dtype=wp.int32),
    nozzle_velocity: wp.array(dtype=float),
):
    """``face_bc`` on the faces of all three axes, over (nx + 1, ny + 1, nz + 1)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    if face_exists(0, f, cell_flag):
        face_bc(0, f, u, type_u, cell_flag, nozzle_velocity)
    if face_exists(1, f, cell_flag):
        face_bc(1, f, v, type_v, cell_flag, nozzle_velocity)
    if face_exists(2, f, cell_flag):
        face_bc(2, f, w, type_w, cell_flag, nozzle_velocity)


@wp.func
def advected_face(
    axis: int,
    f: wp.vec3i,
    u0: wp.array3d(dtype=float),
    v0: wp.array3d(dtype=float),
    w0: wp.array3d(dtype=float),
    src: wp.array3d(dtype=float),
    origin: wp.vec3,
    h: float,
    dt: float,
) -> float:
    """Semi-Lagrangian: the face's velocity component (of ``src``, the axis's old faces) is what the
    trilinear field held where the flow came from, found by an RK2 (midpoint) backtrace of dt (Stam 1999;
    unconditionally stable)."""
    offset = wp.vec3(0.5, 0.5, 0.5)
    offset[axis] = 0.0
    x = origin + h * (wp.vec3(float(f[0]), float(f[1]), float(f[2])) + offset)
    v1 = sample_velocity(u0, v0, w0, x, origin, h)
    xm = x - 0.5 * dt * v1
    v2 = sample_velocity(u0, v0, w0, xm, origin, h)
    xb = x - dt * v2
    return sample_staggered(src, xb, origin, h, offset)


@wp.kernel
def advect_velocity(
    u0: wp.array3d(dtype=float),
    v0: wp.array3d(dtype=float),
    w0: wp.array3d(dtype=float),
    cell_flag: wp.array3d(dtype=wp.int32),
    origin: wp.vec3,
    h: float,
    dt: float,
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
):
    """``advected_face`` of the old faces into the faces of all three axes, over (nx + 1, ny + 1, nz + 1)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    if face_exists(0, f, cell_flag):
        u[i, j, k] = advected_face(0, f, u0, v0, w0, u0, origin, h, dt)
    if face_exists(1, f, cell_flag):
        v[i, j, k] = advected_face(1, f, u0, v0, w0, v0, origin, h, dt)
    if face_exists(2, f, cell_flag):
        w[i, j, k] = advected_face(2, f, u0, v0, w0, w0, origin, h, dt)


@wp.func
def cell_divergence(
    u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float), i: int, j: int, k: int
) -> float:
    """Net outflow of the cell per unit volume times h (multiply by 1 / h for div u)."""
    return (u[i + 1, j, k] - u[i, j, k]) + (v[i, j + 1, k] - v[i, j, k]) + (w[i, j, k + 1] - w[i, j, k])


@wp.kernel
def pressure_rhs(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    cell_flag: wp.array3d(dtype=wp.int32),
    scale: wp.float64,
    extrapolate: int,
    solves: wp.array(dtype=wp.int32),
    p: wp.array3d(dtype=wp.float64),
    p_previous: wp.array3d(dtype=wp.float64),
    b: wp.array3d(dtype=wp.float64),
):
    """b = -(rho / (dt h)) (net face outflow) = -(rho / dt) div u* on air cells; with ``extrapolate``, the
    solve starts from 2 p_n - p_(n-1), the last two solutions linearly extrapolated (once two exist:
    ``solves``, counted by ``project_faces``), instead of p_n: the pressure changes smoothly from step to
    step, so the first residual is O(dt^2) instead of O(dt) and the same tolerance takes fewer iterations."""
    i, j, k = wp.tid()
    if extrapolate != 0:
        last = p_previous[i, j, k]
        p_previous[i, j, k] = p[i, j, k]
        if solves[0] >= 2:
            p[i, j, k] = wp.float64(2.0) * p[i, j, k] - last
    if is_air(cell_flag, wp.vec3i(i, j, k)):
        # float64 differences of the float32 faces are exact, so sum(b) telescopes to round-off over a
        # closed region: the singular Neumann system stays consistent down to tolerances of ~1e-12.
        d = wp.float64(u[i + 1, j, k]) - wp.float64(u[i, j, k])
        d += wp.float64(v[i, j + 1, k]) - wp.float64(v[i, j, k])
        d += wp.float64(w[i, j, k + 1]) - wp.float64(w[i, j, k])
        b[i, j, k] = -scale * d
    else:
        b[i, j, k] = wp.float64(0.0)


@wp.func
def projected_face(
    axis: int,
    f: wp.vec3i,
    face_vel: wp.array3d(dtype=float),
    face_type: wp.array3d(dtype=wp.int32),
    cell_flag: wp.array3d(dtype=wp.int32),
    pressure: wp.array3d(dtype=wp.float64),
    scale: wp.float64,
):
    """u -= (dt / (rho h)) (p_hi - p_lo) on faces open to flow; ghost p = 0 beyond an open face."""
    i, j, k = f[0], f[1], f[2]
    lo = shifted(f, axis, -1)
    t = face_type[i, j, k]
    lo_air = is_air(cell_flag, lo)
    hi_air = is_air(cell_flag, f)
    dp = wp.float64(0.0)
    if t == FACE_INTERIOR:
        if lo_air and hi_air:
            dp = pressure[i, j, k] - pressure[lo[0], lo[1], lo[2]]
    elif t == FACE_OPEN:
        if hi_air:
            dp = pressure[i, j, k]
        elif lo_air:
            dp = -pressure[lo[0], lo[1], lo[2]]
    face_vel[i, j, k] = face_vel[i, j, k] - float(scale * dp)


@wp.kernel
def project_faces(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    type_u: wp.array3d(dtype=wp.int32),
    type_v: wp.array3d(dtype=wp.int32),
    type_w: wp.array3d(dtype=wp.int32),
    cell_flag: wp.array3d(dtype=wp.int32),
    pressure: wp.array3d(dtype=wp.float64),
    scale: wp.float64,
    solves: wp.array(dtype=wp.int32),
):
    """``projected_face`` on the faces of all three axes, over (nx + 1, ny + 1, nz + 1); the pressure
    solutions so far are counted up to 2 (``pressure_rhs`` reads them in a later launch)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    if i == 0 and j == 0 and k == 0 and solves[0] < 2:
        solves[0] = solves[0] + 1
    if face_exists(0, f, cell_flag):
        projected_face(0, f, u, type_u, cell_flag, pressure, scale)
    if face_exists(1, f, cell_flag):
        projected_face(1, f, v, type_v, cell_flag, pressure, scale)
    if face_exists(2, f, cell_flag):
        projected_face(2, f, w, type_w, cell_flag, pressure, scale)


@wp.kernel
def divergence_times_dt(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    cell_flag: wp.array3d(dtype=wp.int32),
    dt_over_h: float,
    out: wp.array3d(dtype=float),
):
    """|div u| dt on air cells: the fraction of the cell's volume the step would create or destroy."""
    i, j, k = wp.tid()
    d = 0.0
    if is_air(cell_flag, wp.vec3i(i, j, k)):
        d = wp.abs(cell_divergence(u, v, w, i, j, k)) * dt_over_h
    out[i, j, k] = d
