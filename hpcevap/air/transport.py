"""Conservative transport of cell scalars (vapour mass, heat content T V): advection and diffusion fluxes.

Every flux is computed once per MAC face (``flux_u/v/w``, the amount crossing the face in +axis direction
during the step), limited once, and then each cell adds what enters through its low faces and subtracts
what leaves through its high faces, so the two cells of a face see the same number with opposite signs and
the total changes only by the boundary faces' fluxes (Algorithm 1 line 9, 10; LeVeque 2002, ch. 4).

Advection is MUSCL (van Leer 1979) in space, with a monotonized-central limited slope that makes no new
extrema, and SSP-RK2 (Heun; Shu & Osher 1988) in time. Positivity is then made exact by a Zalesak
(1979)-style donor limiter: a cell's outgoing fluxes are scaled down together when they would take more
than the cell holds (the scale is applied to the face flux itself, so conservation is untouched, and mass
is never added). These kernels move one sub-step; ``advection.py`` chooses how many a step needs (the
scheme is explicit: stable, bounded and limiter-free only while a sub-step moves under a cell's worth).

Launches: one stage of the advection is four for all the scalars it moves together (vapour, heat content,
fog): the fluxes of all three axes, the donor scales, the booked boundary inflow, and the limited update
that applies each face's scaled flux on the fly and, in the second stage, the SSP-RK2 average. A scalar is
a ``Transported`` (its cells and scratch), and the kernels take an array of them with the scalar as the
first launch dimension, so a further scalar costs no launch. The diffusion applies its fluxes the same way,
after each scalar's implicit solve: ``diffusive_fluxes``, ``donor_scales``,
``add_limited_fluxes``, one launch each for all the scalars it diffuses.
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import AIR, FACE_INTERIOR, FACE_NOZZLE, FACE_OPEN, face_exists, is_air, shifted


@wp.func
def idle(substep: wp.array(dtype=wp.int32)) -> bool:
    """True once the sub-steps of this step are done (substep = [done, planned], see advection.py): the
    kernels of a fixed-count sub-step loop then return at once."""
    return substep[0] >= substep[1]


@wp.func
def monotonized_central(a: wp.float64, b: wp.float64) -> wp.float64:
    """van Leer's (1977) MC slope minmod((a + b) / 2, 2a, 2b): zero at extrema, never steeper than twice
    either one-sided difference, so the reconstruction stays within the neighbours (TVD for CFL <= 1)."""
    if a * b <= wp.float64(0.0):
        return wp.float64(0.0)
    s = wp.min(
        wp.min(wp.abs(a + b) * wp.float64(0.5), wp.float64(2.0) * wp.abs(a)), wp.float64(2.0) * wp.abs(b)
    )
    if a < wp.float64(0.0):
        return -s
    return s


@wp.func
def muscl_face_value(
    q: wp.array3d(dtype=wp.float64),
    cell_flag: wp.array3d(dtype=wp.int32),
    donor: wp.vec3i,
    other: wp.vec3i,
    behind: wp.vec3i,
) -> wp.float64:
    """Value at the face between ``donor`` (upwind) and ``other`` from the donor's limited linear profile,
    c_d + s / 2; first order when the cell behind the donor is not air (no data to limit against)."""
    cd = q[donor[0], donor[1], donor[2]]
    if not is_air(cell_flag, behind):
        return cd
    cb = q[behind[0], behind[1], behind[2]]
    co = q[other[0], other[1], other[2]]
    return cd + wp.float64(0.5) * monotonized_central(cd - cb, co - cd)


@wp.func
def advective_face_flux(
    axis: int,
    f: wp.vec3i,
    u: wp.float64,
    t: int,
    cell_flag: wp.array3d(dtype=wp.int32),
    q: wp.array3d(dtype=wp.float64),
    nozzle_density: wp.array(dtype=wp.float64),
    ambient_density: wp.float64,
    inv_volume: wp.float64,
    area_dt: wp.float64,
) -> wp.float64:
    """u A dt c_face through face f along axis (face type t). Interior faces need two air cells; an open
    face carries the inner cell's value out (zero gradient) and ambient air in; a nozzle face carries its
    prescribed density in."""
    m = f[axis]
    n = cell_flag.shape[axis]
    lo = shifted(f, axis, -1)
    hi = f
    out = wp.float64(0.0)
    c = wp.float64(0.0)
    if m > 0 and m < n:
        if t == FACE_INTERIOR and is_air(cell_flag, lo) and is_air(cell_flag, hi):
            if u > wp.float64(0.0):
                c = muscl_face_value(q, cell_flag, lo, hi, shifted(lo, axis, -1))
            else:
                c = muscl_face_value(q, cell_flag, hi, lo, shifted(hi, axis, 1))
            out = u * area_dt * c * inv_volume
    else:
        inner = hi
        inward = wp.float64(1.0)
        if m == n:
            inner = lo
            inward = wp.float64(-1.0)
        if is_air(cell_flag, inner) and (t == FACE_OPEN or t >= FACE_NOZZLE):
            c = q[inner[0], inner[1], inner[2]] * inv_volume
            if u * inward > wp.float64(0.0):
                if t == FACE_OPEN:
                    c = ambient_density
                else:
                    c = nozzle_density[t - FACE_NOZZLE]
            out = u * area_dt * c
    return out


@wp.struct
class Transported:
    """A cell scalar the advection moves, with its scratch: the cell amounts q, the first SSP-RK2 stage, the
    face fluxes of the current stage, the donor scales, the density carried in through each nozzle and open
    face, the share of the limited boundary inflow booked as water (0.5 a stage for vapour and fog, whose
    two stages are averaged; 0 for heat), and the diffusivity kappa [m2 s-1] of its Fick's-law diffusion
    (the diffusion's implicit solution q* lives in ``stage``, free once the advection is done)."""

    q: wp.array3d(dtype=wp.float64)
    stage: wp.array3d(dtype=wp.float64)
    flux_u: wp.array3d(dtype=wp.float64)
    flux_v: wp.array3d(dtype=wp.float64)
    flux_w: wp.array3d(dtype=wp.float64)
    donor: wp.array3d(dtype=wp.float64)
    nozzle: wp.array(dtype=wp.float64)
    ambient: wp.float64
    weight: wp.float64
    diffusivity: wp.float64


@wp.func
def stage_source(t: Transported, stage: int) -> wp.array3d(dtype=wp.float64):
    """What stage 0 and 1 of SSP-RK2 move: the cells, then the first stage."""
    if stage == 0:
        return t.q
    return t.stage


@wp.kernel
def advective_fluxes(
    face_u: wp.array3d(dtype=float),
    face_v: wp.array3d(dtype=float),
    face_w: wp.array3d(dtype=float),
    type_u: wp.array3d(dtype=wp.int32),
    type_v: wp.array3d(dtype=wp.int32),
    type_w: wp.array3d(dtype=wp.int32),
    cell_flag: wp.array3d(dtype=wp.int32),
    scalars: wp.array(dtype=Transported),
    stage: int,
    inv_volume: wp.float64,
    area: wp.float64,
    sub_dt: wp.array(dtype=wp.float64),
    substep: wp.array(dtype=wp.int32),
):
    """flux = u A dt c_face of each scalar's stage source on the faces of all three axes (dt = sub_dt[0],
    planned on device), launched over (scalars, nx + 1, ny + 1, nz + 1): thread (s, i, j, k) does scalar s's
    x, y and z faces with that index that exist."""
    if idle(substep):
        return
    area_dt = area * sub_dt[0]
    s, i, j, k = wp.tid()
    t = scalars[s]
    q = stage_source(t, stage)
    ambient = t.ambient
    f = wp.vec3i(i, j, k)
    if face_exists(0, f, cell_flag):
        u = wp.float64(face_u[i, j, k])
        ft = type_u[i, j, k]
        a = advective_face_flux(0, f, u, ft, cell_flag, q, t.nozzle, ambient, inv_volume, area_dt)
        t.flux_u[i, j, k] = a
    if face_exists(1, f, cell_flag):
        v = wp.float64(face_v[i, j, k])
        ft = type_v[i, j, k]
        b = advective_face_flux(1, f, v, ft, cell_flag, q, t.nozzle, ambient, inv_volume, area_dt)
        t.flux_v[i, j, k] = b
    if face_exists(2, f, cell_flag):
        w = wp.float64(face_w[i, j, k])
        ft = type_w[i, j, k]
        c = advective_face_flux(2, f, w, ft, cell_flag, q, t.nozzle, ambient, inv_volume, area_dt)
        t.flux_w[i, j, k] = c


@wp.func
def fick_flux(
    axis: int,
    f: wp.vec3i,
    q: wp.array3d(dtype=wp.float64),
    cell_flag: wp.array3d(dtype=wp.int32),
    c: wp.float64,
) -> wp.float64:
    """c (q_lo - q_hi) through face f along axis between two air cells; 0 through every domain face and into
    solid and liquid cells."""
    lo = shifted(f, axis, -1)
    out = wp.float64(0.0)
    if is_air(cell_flag, lo) and is_air(cell_flag, f):
        out = c * (q[lo[0], lo[1], lo[2]] - q[f[0], f[1], f[2]])
    return out


@wp.kernel
def diffusive_fluxes(
    cell_flag: wp.array3d(dtype=wp.int32),
    scalars: wp.array(dtype=Transported),
    stage: int,
    dt: wp.float64,
    h2: wp.float64,
):
    """Fick's law on each scalar's q* (``stage_source``: the cells themselves for forward Euler, 0, or the
    backward-Euler solution in ``stage``, 1): flux = (dt kappa / h^2) (q*_lo - q*_hi) between two air cells;
    zero through every domain face and into solid and liquid cells (their exchange is phase 3). Over
    (scalars, nx + 1, ny + 1, nz + 1), the faces of all three axes."""
    s, i, j, k = wp.tid()
    t = scalars[s]
    q = stage_source(t, stage)
    c = dt * t.diffusivity / h2
    f = wp.vec3i(i, j, k)
    if face_exists(0, f, cell_flag):
        t.flux_u[i, j, k] = fick_flux(0, f, q, cell_flag, c)
    if face_exists(1, f, cell_flag):
        t.flux_v[i, j, k] = fick_flux(1, f, q, cell_flag, c)
    if face_exists(2, f, cell_flag):
        t.flux_w[i, j, k] = fick_flux(2, f, q, cell_flag, c)


@wp.func
def outgoing(flux: wp.array3d(dtype=wp.float64), c: wp.vec3i, axis: int) -> wp.float64:
    """What leaves cell c through its two faces along axis (positive parts only)."""
    hi = shifted(c, axis, 1)
    return wp.max(flux[hi[0], hi[1], hi[2]], wp.float64(0.0)) + wp.max(
        -flux[c[0], c[1], c[2]], wp.float64(0.0)
    )


@wp.func
def donor_factor(
    q: wp.array3d(dtype=wp.float64),
    flux_u: wp.array3d(dtype=wp.float64),
    flux_v: wp.array3d(dtype=wp.float64),
    flux_w: wp.array3d(dtype=wp.float64),
    c: wp.vec3i,
) -> wp.float64:
    """s = min(1, q / outflow) with a 1e-12 margin so that round-off cannot take a cell below zero."""
    out = outgoing(flux_u, c, 0) + outgoing(flux_v, c, 1) + outgoing(flux_w, c, 2)
    s = wp.float64(1.0)
    avail = wp.max(q[c[0], c[1], c[2]], wp.float64(0.0)) * wp.float64(1.0 - 1.0e-12)
    if out > avail:
        s = avail / out
    return s


@wp.kernel
def donor_scales(scalars: wp.array(dtype=Transported), stage: int, substep: wp.array(dtype=wp.int32)):
    """``donor_factor`` of each scalar's stage source and fluxes, over (scalars, nx, ny, nz)."""
    if idle(substep):
        return
    s, i, j, k = wp.tid()
    t = scalars[s]
    q = stage_source(t, stage)
    t.donor[i, j, k] = donor_factor(q, t.flux_u, t.flux_v, t.flux_w, wp.vec3i(i, j, k))


@wp.func
def limited(
    flux: wp.array3d(dtype=wp.float64), scale: wp.array3d(dtype=wp.float64), axis: int, f: wp.vec3i
) -> wp.float64:
    """The face flux scaled by its donor cell's factor (faces on the domain edge: the inner cell's, when it
    is the donor; inflow from outside is never limited). Both cells of a face evaluate this same expression,
    so they see the same number with opposite signs."""
    m = f[axis]
    n = scale.shape[axis]
    F = flux[f[0], f[1], f[2]]
    if F > wp.float64(0.0) and m > 0:
        lo = shifted(f, axis, -1)
        F = F * scale[lo[0], lo[1], lo[2]]
    elif F < wp.float64(0.0) and m < n:
        F = F * scale[f[0], f[1], f[2]]
    return F


@wp.func
def net_limited(
    flux_u: wp.array3d(dtype=wp.float64),
    flux_v: wp.array3d(dtype=wp.float64),
    flux_w: wp.array3d(dtype=wp.float64),
    scale: wp.array3d(dtype=wp.float64),
    c: wp.vec3i,
) -> wp.float64:
    """d = limited flux in through the low faces of cell c - out through its high faces."""
    d = limited(flux_u, scale, 0, c) - limited(flux_u, scale, 0, shifted(c, 0, 1))
    d += limited(flux_v, scale, 1, c) - limited(flux_v, scale, 1, shifted(c, 1, 1))
    d += limited(flux_w, scale, 2, c) - limited(flux_w, scale, 2, shifted(c, 2, 1))
    return d


@wp.kernel
def add_limited_fluxes(scalars: wp.array(dtype=Transported)):
    """q += ``net_limited`` of each scalar's fluxes and donor scales (the diffusion), over (scalars, nx, ny,
    nz)."""
    s, i, j, k = wp.tid()
    t = scalars[s]
    t.q[i, j, k] = t.q[i, j, k] + net_limited(t.flux_u, t.flux_v, t.flux_w, t.donor, wp.vec3i(i, j, k))


@wp.kernel
def apply_limited_fluxes(scalars: wp.array(dtype=Transported), stage: int, substep: wp.array(dtype=wp.int32)):
    """Over (scalars, nx, ny, nz), d = ``net_limited``: stage 0 writes stage = q + d, stage 1 q = (q + stage +
    d) / 2, the second stage of SSP-RK2 (Shu & Osher 1988): a convex combination, so positivity and the
    bounds of both stages carry over and the total stays exact. Each thread reads only its own cell of q
    and stage, so q may be written in place."""
    if idle(substep):
        return
    s, i, j, k = wp.tid()
    t = scalars[s]
    d = net_limited(t.flux_u, t.flux_v, t.flux_w, t.donor, wp.vec3i(i, j, k))
    if stage == 0:
        t.stage[i, j, k] = t.q[i, j, k] + d
    else:
        t.q[i, j, k] = wp.float64(0.5) * (t.q[i, j, k] + (t.stage[i, j, k] + d))


@wp.kernel
def boundary_net_inflow(
    nx: int,
    ny: int,
    nz: int,
    scalars: wp.array(dtype=Transported),
    substep: wp.array(dtype=wp.int32),
    total: wp.array(dtype=wp.float64),
):
    """total += weight * (limited flux into the domain) summed over the six boundary planes of each scalar
    with a weight, one block sum per 256 faces; launched over (scalars, 2 (ny nz + nx nz + nx ny) padded to
    the block), so that a block holds one scalar's faces."""
    s, t = wp.tid()
    sc = scalars[s]
    if idle(substep) or sc.weight == wp.float64(0.0):
        return  # the same for every thread of the block, so no thread misses the block sum below
    weight = sc.weight
    shape = wp.vec3i(nx, ny, nz)
    v = wp.float64(0.0)
    for axis in range(3):
        a1 = (axis + 1) % 3
        a2 = (axis + 2) % 3
        n1 = shape[a1]
        n2 = shape[a2]
        if t >= 0 and t < 2 * n1 * n2:
            side = t // (n1 * n2)
            r = t % (n1 * n2)
            f = wp.vec3i(0, 0, 0)
            f[a1] = r // n2
            f[a2] = r % n2
            f[axis] = side * shape[axis]
            F = wp.float64(0.0)
            if axis == 0:
                F = limited(sc.flux_u, sc.donor, 0, f)
            elif axis == 1:
                F = limited(sc.flux_v, sc.donor, 1, f)
            else:
                F = limited(sc.flux_w, sc.donor, 2, f)
            if side == 0:
                v = weight * F
            else:
                v = -weight * F
        t -= 2 * n1 * n2
    wp.tile_atomic_add(total, wp.tile_sum(wp.tile(v)), offset=(0,))


@wp.kernel
def fold_step_inflow(step: wp.array(dtype=wp.float64), total: wp.array(dtype=wp.float64)):
    """total[0] + total[1] += step[0], then step[0] = 0 for the next step (one thread).

    The boundary flux of a step is summed into ``step`` from zero (its block sums round relative to the
    step's inflow), and added to the run's cumulative inflow once, with Neumaier's compensated summation
    (Kahan-Babuska; Neumaier 1974, ZAMM 54, 39): ``total[1]`` keeps what the addition to the large running
    total ``total[0]`` rounded away. In a steady flow every step adds the same numbers in the same order,
    so the roundings of a plain running sum repeat and add up linearly instead of averaging out: sca_logo's
    budget drifted by 1.2e-15 kg (1.5e-11 of its water) over 1000 steps at the paper's resolution."""
    x = step[0]
    s = total[0]
    t = s + x
    if wp.abs(s) >= wp.abs(x):
        total[1] = total[1] + ((s - t) + x)
    else:
        total[1] = total[1] + ((x - t) + s)
    total[0] = t
    step[0] = wp.float64(0.0)


@wp.kernel
def temperature_to_heat(
    temperature: wp.array3d(dtype=float), volume: wp.float64, heat: wp.array3d(dtype=wp.float64)
):
    """Heat content per cell as T V [K m3] (rho c_p constant), the conserved form of Eq. 3."""
    i, j, k = wp.tid()
    heat[i, j, k] = wp.float64(temperature[i, j, k]) * volume


@wp.kernel
def heat_to_temperature(
    heat: wp.array3d(dtype=wp.float64),
    cell_flag: wp.array3d(dtype=wp.int32),
    inv_volume: wp.float64,
    temperature: wp.array3d(dtype=float),
):
    i, j, k = wp.tid()
    if cell_flag[i, j, k] == AIR:
        temperature[i, j, k] = float(heat[i, j, k] * inv_volume)
