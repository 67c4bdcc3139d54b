"""Dynamic particle adjustment (paper §6.4 after Winchenbach et al. 2017, Eq. 18; Algorithm 1 line 18).

Weights are w_i = m_i / base_mass. Pairing is race-free and deterministic: every active particle proposes
one neighbour within the radius (``propose_partners``), and a pair acts only if the proposal is mutual; the
lower index of the pair does all the writing (``apply_pairs``), so each particle is touched by one thread.
A particle that no pair could act with, judged from the step's lightest and heaviest mass (``may_pair``),
proposes no one without searching: most steps of a scene whose weights stay close.

- Merge: i proposes its lightest neighbour j with w_i + w_j <= 1 (ties: lower index). The merged particle
  keeps i's slot with m = m_i + m_j and the mass-weighted averages of x (Eq. 18), v (momentum conserved) and
  T (heat m C T conserved, one liquid heat capacity); j is deactivated with zero mass.
- Redistribute: otherwise i proposes the neighbour whose weight differs most from its own. A mutual pair
  whose weights differ by more than ``min_difference`` moves (w_H - (w_H + w_L) / 2) base_mass from the
  heavier H to the lighter L (§6.4), so both end at their mean weight; L takes the mass-weighted v and T of
  what it receives. Departure from the paper: L keeps its position. Eq. 18 applied to L would pull a nearly
  empty L onto H (x_L' -> x_H as w_L -> 0), two particles at one point, which SPH pressure cannot resolve;
  mass, momentum and heat are conserved either way.
- Light particles (w < ``removal_weight``, an addition: the paper notes that very small particles penetrate
  rigids, §8) that did not merge above are handled after the pairs, in two steps:
  1. Forced merge (``choose_receivers``, ``donate_light_particles``, ``apply_donations``): a light particle
     with a liquid neighbour of weight >= removal_weight within the radius hands its whole mass, momentum,
     heat (m C T, one heat capacity) and area to the heaviest such neighbour that it alone leaves within
     the receiver bound (ties: lower index; the heaviest, so that the Eq. 18 shift of the receiver's
     position is smallest). The receiver takes the Eq. 18 mass-weighted x, v, T. A receiver may be chosen
     by several donors; it takes them in index order while its weight stays within the bound
     (``receiver_max_weight``: the density a heavier particle adds at itself, (w - 1) W(0), within the
     pressure solver's tolerance of the rest density), and the later ones stay light this step (they find
     another receiver, or become vapour, or try again). Without the bound, thresholds near 1 made most of
     a drop light at once and left receivers near weight 2: the drop exploded (docs/stability.md). Each
     donor decides alone, from masses and indices that no thread of that kernel writes (its receiver's
     other donors are found by a neighbour query around the receiver), so the outcome is the same on every
     device and thread order; the accepted m, m x, m v, m T are summed by float64 atomics into a
     per-receiver accumulator that a third kernel applies and clears, and there the donors are emptied.
     Nothing becomes vapour: no latent heat.
  2. Removal into the air (``removal_heat_demand``, ``remove_light_particles``) of a light particle with no
     such neighbour that touches air. Turning the liquid into vapour at once needs its latent heat L m.
     The particle's own heat above the triple point, m C (T_i - 273.16 K), pays first (the floor of the
     evaporation cap); the rest, L m - m C (T_i - 273.16 K), comes from the receiving cells, split by
     alpha_ic. Charged without limit this is L m / (rho_air c_p V_c) = 632 K for one w = 0.02 particle at
     the drop scene's test resolution (2 mm spacing, 8 mm cells) if one cell takes it all; measured, a cell
     went to -158 K. So the removal happens only if every receiving cell, with the demands of all this
     step's candidates summed (float64 atomics, a first kernel), cools by at most
     ``REMOVAL_MAX_COOLING_K`` = 1 K: removal is a shortcut for the last steps of a particle's
     evaporation, and 1 K is small next to the scenes' temperature contrasts (tens of K) and keeps the
     cell far from the spurious saturation a large cooling causes. A particle that fails the check stays
     liquid and tries again next step (its cells regain heat by transfer and diffusion, it merges when it
     meets liquid, and Eq. 12 shrinks it where it has an area; note an isolated particle's Orthmann area
     is 0). At the drop scene's test resolution the bound admits particles below ~1e-4 base masses.
     Without latent heat the demand is zero and every such particle is removed. No mass is ever deleted: a
     particle that touches no air cell stays until it merges.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.air.grid import unflat_cell
from hpcevap.air.sampling import AirGridView
from hpcevap.exchange.evaporation import T_FLOOR_K, phase_change_latent_heat
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.liquid.initial import lattice_sum
from hpcevap.liquid.kernels import cubic_w_np

REMOVAL_MAX_COOLING_K = 1.0
"""The most one step's removals of light particles may cool a receiving air cell [K] (module docstring)."""

DONATION_COLUMNS = 9
"""Per-receiver float64 accumulator: m, m x (3), m v (3), m T, area."""


def receiver_max_weight(spacing: float, support_radius: float, pressure_tolerance: float) -> float:
    """Largest weight a forced merge may leave a receiver at: in a filled lattice of weight-1 particles a
    particle of weight w raises the SPH density at itself by (w - 1) W(0) base masses, a share
    (w - 1) W(0) / sum_j W_ij of the rest density; kept within ``liquid.pressure_tolerance`` it is a
    density error the pressure solver tolerates anyway. At the default support radius of 2 spacings
    W(0) / sum_j W_ij = 0.318, so the bound is 1 + 0.01 / 0.318 = 1.031."""
    share = float(cubic_w_np(np.zeros(1), support_radius)[0]) / lattice_sum(spacing, support_radius)
    return 1.0 + pressure_tolerance / share


@wp.kernel
def reset_mass_extremes(extremes: wp.array(dtype=wp.float64)):
    """extremes = (-inf, -inf): the start of ``mass_extremes``' maxima (one thread)."""
    extremes[0] = wp.float64(-wp.inf)
    extremes[1] = wp.float64(-wp.inf)


@wp.kernel
def mass_extremes(
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    extremes: wp.array(dtype=wp.float64),
):
    """extremes[0] = max(extremes[0], -m), extremes[1] = max(extremes[1], m) over the active particles of
    m > 0 (those ``propose_partners`` pairs): the lightest mass is -extremes[0]. Launched over whole blocks
    (``launch.padded``), one atomic pair per block."""
    t = wp.tid()
    neg = wp.float64(-wp.inf)
    pos = wp.float64(-wp.inf)
    if t < particle_mass.shape[0]:
        m = particle_mass[t]
        if particle_active[t] != 0 and m > wp.float64(0.0):
            neg = -m
            pos = m
    block_neg = wp.tile_max(wp.tile(neg))
    block_pos = wp.tile_max(wp.tile(pos))
    if t % wp.block_dim() == 0:
        wp.atomic_max(extremes, 0, block_neg[0])
        wp.atomic_max(extremes, 1, block_pos[0])


@wp.kernel
def light_present(
    extremes: wp.array(dtype=wp.float64), light_mass: wp.float64, gate: wp.array(dtype=wp.int32)
):
    """gate = 1 if the lightest particle of ``mass_extremes`` is below ``light_mass`` (one thread). The pairs
    applied after the extremes never make a particle lighter (a merge adds, a redistribution leaves both at
    their mean), so with gate 0 no particle is light when the forced merge and the removal run."""
    gate[0] = wp.where(-extremes[0] < light_mass, 1, 0)


@wp.func
def may_pair(
    m_i: wp.float64,
    extremes: wp.array(dtype=wp.float64),
    inv_base_mass: wp.float64,
    do_merge: int,
    do_swap: int,
    min_difference: wp.float64,
) -> bool:
    """Whether a pair with i can act in ``apply_pairs`` at all, from the step's lightest and heaviest mass
    alone: a merge needs some w_j with w_i + w_j <= 1, a redistribution some m_j with
    |m_i - m_j| / base_mass > min_difference. Both tests are monotone in m_j (rounded float64 operations
    are), so the extremes decide them exactly for every neighbour; a particle that cannot pair skips its
    neighbour query. Its proposals are then -1 where they would have named a partner, which changes no
    outcome: a pair with i would not act, and its partner, whose own proposal names i, acts with no one
    either way."""
    m_lo = -extremes[0]
    m_hi = extremes[1]
    merge = do_merge != 0 and m_i * inv_base_mass + m_lo * inv_base_mass <= wp.float64(1.0)
    spread = wp.max(wp.abs(m_i - m_lo), wp.abs(m_i - m_hi)) * inv_base_mass
    swap = do_swap != 0 and spread > min_difference
    return merge or swap


@wp.kernel
def propose_partners(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    radius: float,
    inv_base_mass: wp.float64,
    do_merge: int,
    do_swap: int,
    min_difference: wp.float64,
    extremes: wp.array(dtype=wp.float64),
    merge_partner: wp.array(dtype=wp.int32),
    swap_partner: wp.array(dtype=wp.int32),
):
    """Each particle's merge and redistribution proposals (module docstring); ``extremes`` from
    ``mass_extremes`` of this step's masses."""
    i = wp.tid()
    merge_partner[i] = -1
    swap_partner[i] = -1
    # A zero-mass particle (emptied by evaporation this step, deactivated only at the next apply) would give
    # 0 / 0 mass fractions in Eq. 18: it neither proposes nor is proposed.
    if particle_active[i] == 0 or particle_mass[i] <= wp.float64(0.0):
        return
    if not may_pair(particle_mass[i], extremes, inv_base_mass, do_merge, do_swap, min_difference):
        return
    x = particle_x[i]
    w_i = particle_mass[i] * inv_base_mass
    best_merge = int(-1)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    best_merge_w = wp.float64(2.0)
    best_swap = int(-1)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    best_swap_d = wp.float64(-1.0)
    q = wp.hash_grid_query(grid, x, radius)
    j = int(0)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    while wp.hash_grid_query_next(q, j):
        ok = j != i and particle_active[j] != 0 and particle_mass[j] > wp.float64(0.0)
        if ok and wp.length(particle_x[j] - x) <= radius:
            w_j = particle_mass[j] * inv_base_mass
            if do_merge != 0 and w_i + w_j <= wp.float64(1.0):
                if w_j < best_merge_w or (w_j == best_merge_w and j < best_merge):
                    best_merge = j
                    best_merge_w = w_j
            d = wp.abs(w_i - w_j)
            if d > best_swap_d or (d == best_swap_d and j < best_swap):
                best_swap = j
                best_swap_d = d
    merge_partner[i] = best_merge
    swap_partner[i] = best_swap


@wp.func
def mutual(partner: wp.array(dtype=wp.int32), i: int) -> int:
    """The partner of i if the proposal is returned, else -1."""
    j = partner[i]
    if j >= 0:
        if partner[j] == i:
            return j
    return -1


@wp.kernel
def apply_pairs(
    merge_partner: wp.array(dtype=wp.int32),
    swap_partner: wp.array(dtype=wp.int32),
    inv_base_mass: wp.float64,
    min_difference: wp.float64,
    do_swap: int,
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_active: wp.array(dtype=wp.int32),
    particle_area: wp.array(dtype=wp.float32),
    merged: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    if particle_active[i] == 0:
        return
    j = mutual(merge_partner, i)  # -1 everywhere when merging is off (propose_partners)
    if j > i:
        # Eq. 18 with weights proportional to masses.
        m_i = particle_mass[i]
        m_j = particle_mass[j]
        m = m_i + m_j
        a = m_i / m
        b = m_j / m
        particle_x[i] = wp.vec3(
            wp.float32(a * wp.float64(particle_x[i][0]) + b * wp.float64(particle_x[j][0])),
            wp.float32(a * wp.float64(particle_x[i][1]) + b * wp.float64(particle_x[j][1])),
            wp.float32(a * wp.float64(particle_x[i][2]) + b * wp.float64(particle_x[j][2])),
        )
        particle_v[i] = float(a) * particle_v[i] + float(b) * particle_v[j]
        t = a * wp.float64(particle_temperature[i]) + b * wp.float64(particle_temperature[j])
        particle_temperature[i] = wp.float32(t)
        particle_mass[i] = m
        particle_area[i] = particle_area[i] + particle_area[j]
        particle_mass[j] = wp.float64(0.0)
        particle_v[j] = wp.vec3(0.0)
        particle_area[j] = 0.0
        particle_active[j] = 0
        wp.atomic_add(merged, 0, 1)
        return
    if do_swap == 0 or j >= 0:
        return  # swapping is off, or i merges with a lower index, whose thread does the work
    k = mutual(swap_partner, i)
    if k > i and mutual(merge_partner, k) < 0:
        m_i = particle_mass[i]
        m_k = particle_mass[k]
        if wp.abs(m_i - m_k) * inv_base_mass > min_difference:
            heavy = wp.where(m_i > m_k, i, k)
            light = wp.where(m_i > m_k, k, i)
            m_h = particle_mass[heavy]
            m_l = particle_mass[light]
            delta = wp.float64(0.5) * (m_h - m_l)  # w_H - (w_H + w_L) / 2, in kg
            m_new = m_l + delta
            a = m_l / m_new
            b = delta / m_new
            particle_v[light] = float(a) * particle_v[light] + float(b) * particle_v[heavy]
            t = a * wp.float64(particle_temperature[light]) + b * wp.float64(particle_temperature[heavy])
            particle_temperature[light] = wp.float32(t)
            particle_mass[light] = m_new
            particle_mass[heavy] = m_h - delta


@wp.kernel
def choose_receivers(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    radius: float,
    removal_mass: wp.float64,
    max_mass: wp.float64,
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    receiver: wp.array(dtype=wp.int32),
):
    """Forced merge, first kernel: each light particle's heaviest non-light neighbour that it alone keeps
    within ``max_mass`` (-1: none). Reads only; writes its own slot of ``receiver``."""
    i = wp.tid()
    receiver[i] = -1
    m = particle_mass[i]
    if particle_active[i] == 0 or m <= wp.float64(0.0) or m >= removal_mass:
        return
    x = particle_x[i]
    best = int(-1)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    best_m = wp.float64(0.0)
    q = wp.hash_grid_query(grid, x, radius)
    j = int(0)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    while wp.hash_grid_query_next(q, j):
        if j != i and particle_active[j] != 0 and wp.length(particle_x[j] - x) <= radius:
            m_j = particle_mass[j]
            fits = m_j + m <= max_mass
            if fits and m_j >= removal_mass and (m_j > best_m or (m_j == best_m and j < best)):
                best = j
                best_m = m_j
    receiver[i] = best


@wp.kernel
def donate_light_particles(
    grid: wp.uint64,
    particle_x: wp.array(dtype=wp.vec3),
    radius: float,
    max_mass: wp.float64,
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_area: wp.array(dtype=wp.float32),
    receiver: wp.array(dtype=wp.int32),
    donation: wp.array2d(dtype=wp.float64),
    donated: wp.array(dtype=wp.int32),
):
    """Forced merge, second kernel: a light particle joins its receiver if the receiver's mass plus all
    donors of that receiver up to its own index stays within ``max_mass`` (its fellow donors are within the
    radius of the receiver), and then adds its m, m x, m v, m T, area to the receiver's accumulator and marks
    itself in ``donated``. Writes no particle array: every donor reads the masses of the others."""
    i = wp.tid()
    r = receiver[i]
    if r < 0:
        return
    xr = particle_x[r]
    m = particle_mass[i]
    total = particle_mass[r] + m
    q = wp.hash_grid_query(grid, xr, radius)
    k = int(0)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    while wp.hash_grid_query_next(q, k):
        if k < i and receiver[k] == r and wp.length(particle_x[k] - xr) <= radius:
            total += particle_mass[k]
    if total > max_mass:
        return
    x = particle_x[i]
    v = particle_v[i]
    wp.atomic_add(donation, r, 0, m)
    for d in range(3):
        wp.atomic_add(donation, r, 1 + d, m * wp.float64(x[d]))
        wp.atomic_add(donation, r, 4 + d, m * wp.float64(v[d]))
    wp.atomic_add(donation, r, 7, m * wp.float64(particle_temperature[i]))
    wp.atomic_add(donation, r, 8, wp.float64(particle_area[i]))
    donated[i] = 1


@wp.kernel
def apply_donations(
    donation: wp.array2d(dtype=wp.float64),
    donated: wp.array(dtype=wp.int32),
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_active: wp.array(dtype=wp.int32),
    particle_area: wp.array(dtype=wp.float32),
    merged: wp.array(dtype=wp.int32),
):
    """Forced merge, third kernel: a donor is emptied and deactivated; a receiver takes Eq. 18 with all its
    donors at once, in float64. Donors and receivers are different particles, each thread writes its own;
    clears ``donated`` and the row."""
    i = wp.tid()
    if donated[i] != 0:
        donated[i] = 0
        particle_mass[i] = wp.float64(0.0)
        particle_v[i] = wp.vec3(0.0)
        particle_area[i] = 0.0
        particle_active[i] = 0
        wp.atomic_add(merged, 0, 1)
        return
    given = donation[i, 0]
    if given <= wp.float64(0.0):
        return
    m = particle_mass[i]
    total = m + given
    x = particle_x[i]
    v = particle_v[i]
    for d in range(3):
        x[d] = wp.float32((m * wp.float64(x[d]) + donation[i, 1 + d]) / total)
        v[d] = wp.float32((m * wp.float64(v[d]) + donation[i, 4 + d]) / total)
    particle_x[i] = x
    particle_v[i] = v
    t = (m * wp.float64(particle_temperature[i]) + donation[i, 7]) / total
    particle_temperature[i] = wp.float32(t)
    particle_area[i] = wp.float32(wp.float64(particle_area[i]) + donation[i, 8])
    particle_mass[i] = total
    for c in range(DONATION_COLUMNS):
        donation[i, c] = wp.float64(0.0)


@wp.func
def removal_need(
    m: wp.float64, temperature: wp.float32, heat_capacity: wp.float64, latent_on: int
) -> wp.float64:
    """Latent heat [J] the air must supply to turn a particle of mass m into vapour: L m less the particle's
    own heat above the triple point (the same floor as the evaporation cap)."""
    t = wp.float64(temperature)
    head = wp.max(t - wp.float64(T_FLOOR_K), wp.float64(0.0))
    return wp.max(phase_change_latent_heat(latent_on, t) * m - m * heat_capacity * head, wp.float64(0.0))


@wp.func
def removal_candidate(
    i: int,
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    removal_mass: wp.float64,
) -> int:
    """1 for an active light particle that touches air (after the forced merge: it has no receiver)."""
    m = particle_mass[i]
    if particle_active[i] == 0 or m <= wp.float64(0.0) or m >= removal_mass:
        return 0
    touches = wp.float64(0.0)
    for n in range(PAIRS):
        touches += pair_weight[i * PAIRS + n]
    if touches <= wp.float64(0.0):
        return 0
    return 1


@wp.kernel
def removal_heat_demand(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    removal_mass: wp.float64,
    heat_capacity: wp.float64,
    latent_on: int,
    air: AirGridView,
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_active: wp.array(dtype=wp.int32),
    cell_demand: wp.array3d(dtype=wp.float64),
):
    """Every candidate's latent-heat demand on its cells, alpha_ic (L m - own heat), summed per cell."""
    i = wp.tid()
    if removal_candidate(i, particle_mass, particle_active, pair_weight, removal_mass) == 0:
        return
    need = removal_need(particle_mass[i], particle_temperature[i], heat_capacity, latent_on)
    if need <= wp.float64(0.0):
        return
    for n in range(PAIRS):
        c = pair_cell[i * PAIRS + n]
        if c >= 0:
            ijk = unflat_cell(c, air.ny, air.nz)
            wp.atomic_add(cell_demand, ijk[0], ijk[1], ijk[2], need * pair_weight[i * PAIRS + n])


@wp.kernel
def remove_light_particles(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    removal_mass: wp.float64,
    heat_capacity: wp.float64,
    latent_on: int,
    max_cell_heat: wp.float64,
    air: AirGridView,
    cell_demand: wp.array3d(dtype=wp.float64),
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_v: wp.array(dtype=wp.vec3),
    particle_active: wp.array(dtype=wp.int32),
    particle_area: wp.array(dtype=wp.float32),
    cell_evaporated: wp.array3d(dtype=wp.float64),
    cell_heat: wp.array3d(dtype=wp.float64),
):
    """A candidate whose cells can all pay the summed demand (<= max_cell_heat = REMOVAL_MAX_COOLING_K times
    the cell's heat capacity) becomes vapour in them (``air.cell_vapor``), split by alpha_ic, and they pay its
    need; cells pay at most the summed demand, as some candidates may stay. Reads cell_demand, writes
    cell_heat: race-free."""
    i = wp.tid()
    if removal_candidate(i, particle_mass, particle_active, pair_weight, removal_mass) == 0:
        return
    m = particle_mass[i]
    need = removal_need(m, particle_temperature[i], heat_capacity, latent_on)
    last = -1
    for n in range(PAIRS):
        c = pair_cell[i * PAIRS + n]
        if c >= 0:
            last = n
            ijk = unflat_cell(c, air.ny, air.nz)
            if need > wp.float64(0.0) and cell_demand[ijk[0], ijk[1], ijk[2]] > max_cell_heat:
                return  # this cell would cool by more than the bound: stay liquid for now
    given = wp.float64(0.0)
    for n in range(PAIRS):
        c = pair_cell[i * PAIRS + n]
        if c >= 0:
            part = m * pair_weight[i * PAIRS + n]
            if n == last:
                part = m - given  # the last share takes the rounding remainder: exactly m leaves
            given += part
            ijk = unflat_cell(c, air.ny, air.nz)
            wp.atomic_add(air.cell_vapor, ijk[0], ijk[1], ijk[2], part)
            wp.atomic_add(cell_evaporated, ijk[0], ijk[1], ijk[2], part)
            if need > wp.float64(0.0):
                wp.atomic_add(cell_heat, ijk[0], ijk[1], ijk[2], -need * pair_weight[i * PAIRS + n])
    particle_mass[i] = wp.float64(0.0)
    particle_v[i] = wp.vec3(0.0)
    particle_area[i] = 0.0
    particle_active[i] = 0


@wp.kernel
def apply_removal_heat(
    cell_heat: wp.array3d(dtype=wp.float64),
    cell_demand: wp.array3d(dtype=wp.float64),
    cell_temperature: wp.array3d(dtype=wp.float32),
    cell_heat_capacity: wp.float64,
):
    """The cells' side of the removals' latent heat (as cells.apply_cell_heat), and the demand cleared for
    the next step."""
    i, j, k = wp.tid()
    q = cell_heat[i, j, k]
    if q != wp.float64(0.0):
        cell_temperature[i, j, k] = wp.float32(wp.float64(cell_temperature[i, j, k]) + q / cell_heat_capacity)
        cell_heat[i, j, k] = wp.float64(0.0)
    cell_demand[i, j, k] = wp.float64(0.0)
