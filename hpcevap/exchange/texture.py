"""Sub-particle evaporation and condensation between texels and air cells: Algorithm 2 of the paper (§6.2;
Algorithm 1 line 16), in float64.

Phase 1 (lines 1-6): for every (texel t, cell c) pair the estimates m_eva_c<-t = evaRate(c, t) dtau (Eq. 16)
and m_cond_t<-c = condRate(c, t) dtau (Eq. 17, b = 0), where the rate is Eq. 12 with the cell quantities
interpolated at x_t (§6.1) and split over the cells by alpha_tc; optionally damped per cell (see
hpcevap.exchange.evaporation, "saturation damping").
Phase 2 (lines 7-17): w_eva_t = min(m_t / sum_c m_eva, 1) keeps the texel non-negative, w_cond_t =
min((m_max_t - m_t) / sum_c m_cond, 1) keeps it below m_max_t, and per cell w_cond_c keeps the vapour
non-negative. Line 16 is printed as min((m_c - sum_t m_eva_c<-t) / sum_t m_cond_t<-c, 1); but m_eva_c<-t
flows INTO the cell, so subtracting it is a sign slip (it can make w_cond_c negative, i.e. "condense" a
negative mass). The physically right bound on the cell after the update, m_c + E_c - w C_c >= 0, is
w_cond_c = min((m_c + E_c) / C_c, 1), which we use.
Phase 3 (lines 18-23): each pair's net transfer d = m_cond w_cond_c - m_eva is computed once; the texel adds
sum_c d, each cell subtracts its d.

The per-cell sums (E_c and C_c of line 16, the cells' side of lines 18-23, the cumulative tallies) are added
by the texel kernels pair by pair with ``scatter`` = 1 (float64 atomics: on the CPU, where nothing
contends), else after them by a cell-major gather over the static texel pairs (hpcevap.exchange.gather: on a
GPU, where thousands of atomics on one cell address serialise), the texel kernels then writing per-pair
values only.

Latent heat (config ``latent_heat``): the phase change happens at the texel, so the latent heat of the net
transfer, L(T_t) sum_c d at the texel's temperature, is given to (condensation) or taken from (evaporation)
the rigid particle nearest to the texel, whose temperature the texel reads through Eq. 7. A
fixed-temperature rigid is a reservoir and absorbs it unchanged (documented, not tallied).
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import unflat_cell
from hpcevap.air.sampling import AirGridView, sample_air_velocity
from hpcevap.exchange.cells import air_weight, interp_vapor_pressure
from hpcevap.exchange.evaporation import damping_of, phase_change_latent_heat
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.thermo import EvaporationLaw, wp_saturation_vapor_pressure, wp_smith_rate

PairValues = wp.types.vector(length=PAIRS, dtype=wp.float64)
"""A texel's per-pair values, kept in registers."""

PairCells = wp.types.vector(length=PAIRS, dtype=wp.int32)
"""A texel's pair cells, kept in registers."""


@wp.kernel
def texel_estimate_balance(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    texel_x: wp.array(dtype=wp.vec3),
    texel_area: wp.array(dtype=wp.float32),
    texel_temperature: wp.array(dtype=wp.float32),
    texel_mass: wp.array(dtype=wp.float64),
    texel_max_mass: wp.array(dtype=wp.float64),
    air: AirGridView,
    law: EvaporationLaw,
    cell_phi: wp.array3d(dtype=wp.float64),
    use_damping: int,
    dt: float,
    scatter: int,
    pair_eva: wp.array(dtype=wp.float64),
    pair_cond: wp.array(dtype=wp.float64),
    cell_eva_in: wp.array3d(dtype=wp.float64),
    cell_cond_out: wp.array3d(dtype=wp.float64),
):
    """Algorithm 2 lines 1-14 for texel t (its pairs are its own), plus, with ``scatter``, the per-cell sums
    line 16 needs (else ``gather.gather_balance`` adds them)."""
    t = wp.tid()
    rate = wp.float64(0.0)
    if air_weight(pair_weight, t) > wp.float64(0.0) and texel_area[t] > wp.float32(0.0):
        p_c = interp_vapor_pressure(pair_cell, pair_weight, t, air)  # Eq. 10 in kelvin
        p_sat = wp_saturation_vapor_pressure(wp.float64(texel_temperature[t]), law.formula_id)
        speed = wp.float64(wp.length(sample_air_velocity(air, texel_x[t])))
        rate = wp_smith_rate(wp.float64(texel_area[t]), p_sat, p_c, speed, law.a, law.b)  # Eq. 12
    eva_rate = wp.max(rate, wp.float64(0.0))  # Eq. 16
    cond_rate = -wp.min(rate, wp.float64(0.0))  # Eq. 17 (wp_smith_rate already drops b when condensing)
    # Phase 1, lines 1-6. The pairs' estimates stay in registers until phase 2 scales them: written once.
    sum_eva = wp.float64(0.0)
    sum_cond = wp.float64(0.0)
    cells = PairCells()
    eva = PairValues()
    cond = PairValues()
    for n in range(PAIRS):
        c = pair_cell[t * PAIRS + n]
        cells[n] = c
        if c >= 0:
            share = (
                pair_weight[t * PAIRS + n]
                * wp.float64(dt)
                * damping_of(cell_phi, c, air.ny, air.nz, use_damping)
            )
            eva[n] = eva_rate * share
            cond[n] = cond_rate * share
        sum_eva += eva[n]
        sum_cond += cond[n]
    # Phase 2, lines 8-9 (a ratio over an empty sum is 1: nothing to scale).
    m_t = texel_mass[t]
    w_eva = wp.float64(1.0)
    if sum_eva > wp.float64(0.0):
        w_eva = wp.min(m_t / sum_eva, wp.float64(1.0))
    w_cond = wp.float64(1.0)
    if sum_cond > wp.float64(0.0):
        w_cond = wp.min(wp.max(texel_max_mass[t] - m_t, wp.float64(0.0)) / sum_cond, wp.float64(1.0))
    # Lines 10-13, and the sums over t of line 16.
    for n in range(PAIRS):
        p = t * PAIRS + n
        c = cells[n]
        e = wp.float64(0.0)
        k = wp.float64(0.0)
        if c >= 0:
            e = eva[n] * w_eva
            k = cond[n] * w_cond
            if scatter != 0:
                ijk = unflat_cell(c, air.ny, air.nz)
                if e > wp.float64(0.0):
                    wp.atomic_add(cell_eva_in, ijk[0], ijk[1], ijk[2], e)
                if k > wp.float64(0.0):
                    wp.atomic_add(cell_cond_out, ijk[0], ijk[1], ijk[2], k)
        pair_eva[p] = e
        pair_cond[p] = k


@wp.kernel
def cell_condensation_factor(
    cell_vapor: wp.array3d(dtype=wp.float64),
    cell_eva_in: wp.array3d(dtype=wp.float64),
    cell_cond_out: wp.array3d(dtype=wp.float64),
    cell_w_cond: wp.array3d(dtype=wp.float64),
):
    """Algorithm 2 lines 15-17 with the sign of line 16 corrected: w_cond_c = min((m_c + E_c) / C_c, 1)."""
    i, j, k = wp.tid()
    demand = cell_cond_out[i, j, k]
    w = wp.float64(1.0)
    if demand > wp.float64(0.0):
        supply = wp.max(cell_vapor[i, j, k] + cell_eva_in[i, j, k], wp.float64(0.0))
        w = wp.min(supply / demand, wp.float64(1.0))
    cell_w_cond[i, j, k] = w


@wp.kernel
def texel_update(
    pair_cell: wp.array(dtype=wp.int32),
    pair_eva: wp.array(dtype=wp.float64),
    pair_cond: wp.array(dtype=wp.float64),
    cell_w_cond: wp.array3d(dtype=wp.float64),
    texel_max_mass: wp.array(dtype=wp.float64),
    texel_rigid: wp.array(dtype=wp.int32),
    texel_temperature: wp.array(dtype=wp.float32),
    latent_on: int,
    scatter: int,
    air: AirGridView,
    texel_mass: wp.array(dtype=wp.float64),
    pair_net: wp.array(dtype=wp.float64),
    cell_evaporated: wp.array3d(dtype=wp.float64),
    cell_condensed: wp.array3d(dtype=wp.float64),
    rigid_heat: wp.array(dtype=wp.float64),
):
    """Algorithm 2 lines 18-23: d = m_cond w_cond_c - m_eva once per pair; texel += d, and, with ``scatter``,
    cell -= d and the tallies, else d is stored per pair (``pair_net``) for ``gather.gather_update``: the
    cell takes the very number the texel adds (recomputed there, a GPU may fuse m_cond w_cond_c - m_eva
    into one FMA in one kernel and not in the other)."""
    t = wp.tid()
    net = wp.float64(0.0)
    for n in range(PAIRS):
        p = t * PAIRS + n
        c = pair_cell[p]
        if c >= 0:
            ijk = unflat_cell(c, air.ny, air.nz)
            cond = pair_cond[p] * cell_w_cond[ijk[0], ijk[1], ijk[2]]
            eva = pair_eva[p]
            d = cond - eva
            if scatter != 0:
                if d != wp.float64(0.0):
                    wp.atomic_add(air.cell_vapor, ijk[0], ijk[1], ijk[2], -d)
                if eva > wp.float64(0.0):
                    wp.atomic_add(cell_evaporated, ijk[0], ijk[1], ijk[2], eva)
                if cond > wp.float64(0.0):
                    wp.atomic_add(cell_condensed, ijk[0], ijk[1], ijk[2], cond)
            else:
                pair_net[p] = d
            net += d
    if net != wp.float64(0.0):
        # The balance factors bound m_t to [0, m_max] exactly in real arithmetic; rounding of the sums can
        # leave one ulp outside, which is clamped (an ulp, not a mass).
        texel_mass[t] = wp.min(wp.max(texel_mass[t] + net, wp.float64(0.0)), texel_max_mass[t])
        r = texel_rigid[t]
        if latent_on != 0 and r >= 0:
            latent = phase_change_latent_heat(latent_on, wp.float64(texel_temperature[t]))
            wp.atomic_add(rigid_heat, r, latent * net)  # condensation (net > 0) warms the rigid


@wp.kernel
def apply_rigid_heat(
    rigid_mass: wp.array(dtype=wp.float64),
    rigid_heat_capacity: wp.array(dtype=wp.float32),
    rigid_fixed: wp.array(dtype=wp.int32),
    rigid_heat: wp.array(dtype=wp.float64),
    rigid_temperature: wp.array(dtype=wp.float32),
):
    """Latent heat from the texels into the rigid particles (fixed ones are reservoirs); clears the sums."""
    r = wp.tid()
    q = rigid_heat[r]
    if q != wp.float64(0.0) and rigid_fixed[r] == 0:
        c = rigid_mass[r] * wp.float64(rigid_heat_capacity[r])
        rigid_temperature[r] = wp.float32(wp.float64(rigid_temperature[r]) + q / c)
    rigid_heat[r] = wp.float64(0.0)
