"""Heat transfer between particles (liquid and rigid) and air cells (paper §5.1, Eqs. 13-15; Algorithm 1
line 13).

Eq. 13 is Fourier's law, but as printed (dT/dtau = -kappa A dT / (rho C)) it lacks a length and a volume, so
Eqs. 14-15 do not have the units of a temperature rate. We use the dimensioned form of the same idea: the
heat flow between surfel s and cell c is Q_sc / dt = G_sc (T_c - T_s), with the conductance of two layers in
series (the surfel's half r_s and the air between the interface and the point where the air temperature is
known, l_air)

    G_sc = alpha_sc A_s / (r_s / kappa_s + l_air / kappa_air).

For r_s / kappa_s = l_air / kappa_air this is alpha A 2 kappa_s kappa_air / ((kappa_s + kappa_air) l), the
harmonic mean the paper writes as 4 kappa_i kappa_c / (kappa_i + kappa_c) (a factor 2 from the
Cleary-Monaghan kernel form it borrows).

The conduction length follows the cells actually paired. The surfel sees the air temperature
sum_c alpha_sc T_c; with the weights summing to one that is, for any linear temperature field, exactly the
temperature at y_s = sum_c alpha_sc x_c (x_c the cell centres), so Fourier's law across the air is the
flux over the distance from the interface to y_s:

    d_s = max(|y_s - x_s|, h / 2),   l_air = max(d_s - delta_s, h / 4),

delta_s the part of that path inside the surfel's own material: r_s for a liquid particle (its free surface
lies half a spacing beyond its centre), 0 for a rigid particle (a surface sample: the path from it to the
air is all air). Using the centroid y_s rather than each cell's distance keeps the distance normal to the
interface: for a full stencil the tangential offsets cancel (a plate sample paired one cell out gets the
1.5 h of the cell centres above it, not their diagonal). The floor h / 2: the surfel's own cell is never
air (Algorithm 1 line 7 makes a cell holding a liquid particle liquid, one holding a rigid particle solid),
so every paired cell centre is at least h / 2 from x_s along some axis; y_s comes closer only when air lies
on opposite sides of a sheet one cell thin. The former fixed l_air = h / 2 was that minimum, so it gave up
to 3x the heat where the paired cell centre is 1.5 h away (a surfel whose trilinear stencil holds no air
and pairs one cell further out, hpcevap.exchange.neighbors). h / 4 only guards particles coarser than the
cells. Config ``heat_length_m`` (when set) replaces l_air by a fixed length.

The sign: as printed, Eq. 14 gives dT_i/dtau ~ (T_i - T_c), which heats a particle that is already hotter
than the air (and Eq. 15 likewise for cells); heat flows from hot to cold, so the particle gains
G (T_c - T_s) and the cell the same heat with the opposite sign. Eq. 15's note is kept: the conserved
quantity is heat, sum m C T, not temperature.

Each pair's heat is computed ONCE (``pair_heat``, float64) and added to the surfel (its own thread) and,
with the opposite sign, to the cell (float64 atomics); temperatures change only by Q / (m C).

Stability for any dt: a surfel talks to up to 8 cells and a cell to many surfels, so each pair uses the
exact exponential decay of a two-body exchange whose capacities are the shares G_sc / G_s of the surfel's and
G_sc / G_c of the cell's heat capacity (G_s, G_c the total conductances). The decay rate of that pair is
lambda = G_s / C_s + G_c / C_c for every pair of s and c, and
Q = G (T_c - T_s) (1 - exp(-lambda dt)) / lambda.
Then each new temperature is a convex combination of the old ones (max principle): no overshoot past the
equilibrium, and for small dt it reduces to Q = G (T_c - T_s) dt. A fixed-temperature rigid has 1 / C_s = 0.
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import unflat_cell
from hpcevap.air.sampling import AirGridView
from hpcevap.exchange.neighbors import PAIRS


@wp.func
def air_path_length(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    s: int,
    x_s: wp.vec3,
    inside: float,
    air: AirGridView,
) -> wp.float64:
    """l_air = max(max(|y_s - x_s|, h / 2) - inside, h / 4), y_s = sum_c alpha_sc x_c (module docstring)."""
    h = wp.float64(air.h)
    off = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    for n in range(PAIRS):
        c = pair_cell[s * PAIRS + n]
        if c >= 0:
            ijk = unflat_cell(c, air.ny, air.nz)
            centre = (
                air.origin + wp.vec3(float(ijk[0]) + 0.5, float(ijk[1]) + 0.5, float(ijk[2]) + 0.5) * air.h
            )
            off += pair_weight[s * PAIRS + n] * wp.vec3d(centre - x_s)
    d = wp.max(wp.length(off), wp.float64(0.5) * h)
    return wp.max(d - wp.float64(inside), wp.float64(0.25) * h)


@wp.kernel
def heat_conductance(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    surfel_x: wp.array(dtype=wp.vec3),
    surfel_area: wp.array(dtype=wp.float32),
    surfel_conductivity: wp.array(dtype=wp.float32),
    surfel_half_length: float,
    surfel_inside: float,
    air_length: float,
    air_conductivity: float,
    air: AirGridView,
    pair_conductance: wp.array(dtype=wp.float64),
    cell_conductance: wp.array3d(dtype=wp.float64),
):
    """G_sc for every pair, and G_c = sum_s G_sc per cell (the cell's share denominators). ``air_length`` > 0
    fixes l_air (config ``heat_length_m``); 0 takes it from the paired cells (``air_path_length``), with
    ``surfel_inside`` = delta_s."""
    s = wp.tid()
    l_air = wp.float64(air_length)
    if air_length <= 0.0:
        l_air = air_path_length(pair_cell, pair_weight, s, surfel_x[s], surfel_inside, air)
    resistance = wp.float64(surfel_half_length) / wp.float64(surfel_conductivity[s]) + l_air / wp.float64(
        air_conductivity
    )
    for n in range(PAIRS):
        p = s * PAIRS + n
        c = pair_cell[p]
        g = wp.float64(0.0)
        if c >= 0:
            g = pair_weight[p] * wp.float64(surfel_area[s]) / resistance
            ijk = unflat_cell(c, air.ny, air.nz)
            wp.atomic_add(cell_conductance, ijk[0], ijk[1], ijk[2], g)
        pair_conductance[p] = g


@wp.kernel
def heat_flux(
    pair_cell: wp.array(dtype=wp.int32),
    pair_conductance: wp.array(dtype=wp.float64),
    cell_conductance: wp.array3d(dtype=wp.float64),
    cell_heat_capacity: wp.float64,
    surfel_mass: wp.array(dtype=wp.float64),
    surfel_heat_capacity: wp.array(dtype=wp.float32),
    surfel_fixed: wp.array(dtype=wp.int32),
    dt: float,
    air: AirGridView,
    surfel_temperature: wp.array(dtype=wp.float32),
    pair_heat: wp.array(dtype=wp.float64),
    cell_heat: wp.array3d(dtype=wp.float64),
):
    """Eqs. 14-15 per pair, computed once: the surfel gains Q, the cell loses Q (heat flows hot -> cold)."""
    s = wp.tid()
    g_s = wp.float64(0.0)
    for n in range(PAIRS):
        g_s += pair_conductance[s * PAIRS + n]
    capacity = surfel_mass[s] * wp.float64(surfel_heat_capacity[s])
    inv_c_s = wp.float64(0.0)
    if surfel_fixed[s] == 0 and capacity > wp.float64(0.0):
        inv_c_s = wp.float64(1.0) / capacity
    t_s = wp.float64(surfel_temperature[s])
    h = wp.float64(dt)
    gained = wp.float64(0.0)
    for n in range(PAIRS):
        p = s * PAIRS + n
        c = pair_cell[p]
        q = wp.float64(0.0)
        if (
            c >= 0
            and pair_conductance[p] > wp.float64(0.0)
            and (surfel_fixed[s] != 0 or inv_c_s > wp.float64(0.0))
        ):
            ijk = unflat_cell(c, air.ny, air.nz)
            lam = g_s * inv_c_s + cell_conductance[ijk[0], ijk[1], ijk[2]] / cell_heat_capacity
            x = lam * h
            # (1 - exp(-x)) / lambda, with its series near 0 so tiny lambda dt keeps full precision.
            decay = h * (wp.float64(1.0) - x * wp.float64(0.5) + x * x / wp.float64(6.0))
            if x > wp.float64(1.0e-4):
                decay = (wp.float64(1.0) - wp.exp(-x)) / lam
            q = pair_conductance[p] * (wp.float64(air.cell_temperature[ijk[0], ijk[1], ijk[2]]) - t_s) * decay
            wp.atomic_add(cell_heat, ijk[0], ijk[1], ijk[2], -q)
        pair_heat[p] = q
        gained += q
    if inv_c_s > wp.float64(0.0):
        surfel_temperature[s] = wp.float32(t_s + gained * inv_c_s)
