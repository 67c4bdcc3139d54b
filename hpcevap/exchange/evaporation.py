"""Particle evaporation into the air (paper §6.1, §6.3; Eqs. 10, 12, 16; Algorithm 1 line 15), and the
per-cell damping of the Eq. 12 estimate shared with the texture exchange (Algorithm 2 phase 1).

Eq. 12 at the particle: dm/dtau = A_i (a + b |v|) (p_sat(T_i) - p_c), with p_c from Eq. 10 in kelvin (the
printed T - 273.15 would give zero pressure at 0 degC) on the vapour and temperature interpolated at x_i, and
|v| the air speed relative to the particle (the paper says "air velocity at the interface"; relative speed is
what drives the boundary layer, and for a resting particle both agree). Only evaporation happens on particles
(Eq. 16): condensation is realised through the textures (§6.3). The estimate of each particle is split over
its cells by alpha_ic, then balanced as in Algorithm 2 (§6.3: "a similar correction"): w_eva_i =
min(m_i / sum_c m_c<-i, 1) keeps the particle's mass, hence its weight w_i = m_i / base_mass, non-negative.
Cells only gain, so they need no factor. The particle loses exactly what the cells receive (``pair_mass``).

With latent heat on, the particle also pays L(T_i) per kg evaporated (T_i -= L dm / ((m_i - dm) C)), L at its
temperature before the step (``phase_change_latent_heat``). A second
factor caps dm so that this cooling cannot take the particle below the triple point, 273.16 K (there is no
ice model): dm <= m C (T - T_floor) / (L + C (T - T_floor)). Evaporative cooling is otherwise unbounded for
large dt, and Eq. 11 is meaningless for a liquid at absurd temperatures.

Saturation damping (an addition, config ``saturation_limiter``): Eq. 12 is explicit, and a cell fed by many
surfels with a large dt can be pushed far past saturation in one step, then oscillate. The linearised
vapour exchange of cell c decays at the rate lambda_c = R_w T_c / V_c * sum_s alpha_sc A_s k_s (the row sum of
dm_c/dtau over m_c, an upper bound on its eigenvalues), summed over the surfels whose transfer can be non-zero
in their current direction (evaporating: p_sat > p_c and water to give, k_s = a + b |v|; condensing, texels
only: p_sat < p_c and room below m_max, k_s = a), so every estimate into c is multiplied by the exact
decay factor phi_c = (1 - exp(-lambda_c dt)) / (lambda_c dt) in (0, 1]. For small dt phi_c -> 1 and Eq. 12
is unchanged; the balance factors of Algorithm 2 still bound every reservoir.
"""

from __future__ import annotations

import warp as wp

from hpcevap.air.grid import unflat_cell
from hpcevap.air.sampling import AirGridView, sample_air_velocity
from hpcevap.constants import R_WATER_VAPOR, TRIPLE_POINT_K
from hpcevap.exchange.cells import air_weight, interp_vapor_pressure
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.thermo import (
    EvaporationLaw,
    wp_latent_heat_vaporization,
    wp_saturation_vapor_pressure,
    wp_smith_rate,
)

T_FLOOR_K = TRIPLE_POINT_K
"""Evaporative cooling stops at the triple point of water [K] (no freezing is modelled)."""


@wp.func
def phase_change_latent_heat(latent_on: int, temperature_K: wp.float64) -> wp.float64:
    """L(T) [J kg-1] at the temperature of the liquid where the phase change happens (the particle, the
    texel), from ``thermo.latent_heat_vaporization``; 0 with the config's ``latent_heat`` off. L falls by 8 %
    from 20 to 100 degC (2.454e6 -> 2.257e6), so a constant L would over-cool the liquid on a hot plate."""
    if latent_on == 0:
        return wp.float64(0.0)
    return wp_latent_heat_vaporization(temperature_K)


@wp.func
def surfel_stiffness(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    s: int,
    surfel_x: wp.array(dtype=wp.vec3),
    surfel_v: wp.array(dtype=wp.vec3),
    surfel_area: wp.array(dtype=wp.float32),
    surfel_temperature: wp.array(dtype=wp.float32),
    surfel_mass: wp.array(dtype=wp.float64),
    surfel_max_mass: wp.array(dtype=wp.float64),
    can_condense: int,
    air: AirGridView,
    law: EvaporationLaw,
) -> wp.float64:
    """A_s (a + b |v|) of surfel s [kg s-1 Pa-1], its d(rate) / d(p_c) before the split over its cells by
    alpha_sc; 0 when its transfer cannot be non-zero this step. A surfel that cannot exchange (a dry texel or
    an empty particle with p_sat > p_c, a full texel or any particle with p_sat < p_c: particles never
    condense, Eq. 16) adds nothing to the cell's decay rate; counting it would damp the surfels that do
    exchange for no reason. The b term belongs to evaporation only (Eq. 17 drops it when condensing). The
    same p_c and p_sat as the rate kernels (particle_evaporation_estimate, texel_estimate_balance) decide the
    direction."""
    if surfel_area[s] <= wp.float32(0.0) or air_weight(pair_weight, s) <= wp.float64(0.0):
        return wp.float64(0.0)
    p_c = interp_vapor_pressure(pair_cell, pair_weight, s, air)  # Eq. 10 in kelvin
    p_sat = wp_saturation_vapor_pressure(wp.float64(surfel_temperature[s]), law.formula_id)
    m = surfel_mass[s]
    slope = wp.float64(0.0)
    if p_sat > p_c and m > wp.float64(0.0):
        rel = sample_air_velocity(air, surfel_x[s]) - surfel_v[s]
        slope = law.a + law.b * wp.float64(wp.length(rel))  # evaporating: Eq. 16, a + b |v|
    elif can_condense != 0 and p_sat < p_c and m < surfel_max_mass[s]:
        slope = law.a  # condensing: Eq. 17, b = 0
    if slope <= wp.float64(0.0):
        return wp.float64(0.0)
    return wp.float64(surfel_area[s]) * slope


@wp.kernel
def vapor_stiffness(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    surfel_x: wp.array(dtype=wp.vec3),
    surfel_v: wp.array(dtype=wp.vec3),
    surfel_area: wp.array(dtype=wp.float32),
    surfel_temperature: wp.array(dtype=wp.float32),
    surfel_mass: wp.array(dtype=wp.float64),
    surfel_max_mass: wp.array(dtype=wp.float64),
    can_condense: int,
    air: AirGridView,
    law: EvaporationLaw,
    cell_stiffness: wp.array3d(dtype=wp.float64),
):
    """sum_s alpha_sc A_s (a + b |v|) per cell [kg s-1 Pa-1] (``surfel_stiffness``), added pair by pair
    (float64 atomics): liquid particles, whose pairs change every step, and texels without a cell-major
    gather (``ExchangeSystem.texel_gather``, the CPU)."""
    s = wp.tid()
    k = surfel_stiffness(
        pair_cell,
        pair_weight,
        s,
        surfel_x,
        surfel_v,
        surfel_area,
        surfel_temperature,
        surfel_mass,
        surfel_max_mass,
        can_condense,
        air,
        law,
    )
    if k <= wp.float64(0.0):
        return
    for n in range(PAIRS):
        c = pair_cell[s * PAIRS + n]
        if c >= 0:
            ijk = unflat_cell(c, air.ny, air.nz)
            wp.atomic_add(cell_stiffness, ijk[0], ijk[1], ijk[2], pair_weight[s * PAIRS + n] * k)


@wp.kernel
def vapor_stiffness_per_surfel(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    surfel_x: wp.array(dtype=wp.vec3),
    surfel_v: wp.array(dtype=wp.vec3),
    surfel_area: wp.array(dtype=wp.float32),
    surfel_temperature: wp.array(dtype=wp.float32),
    surfel_mass: wp.array(dtype=wp.float64),
    surfel_max_mass: wp.array(dtype=wp.float64),
    can_condense: int,
    air: AirGridView,
    law: EvaporationLaw,
    surfel_k: wp.array(dtype=wp.float64),
):
    """``surfel_stiffness`` per surfel, for the cell-major gather (hpcevap.exchange.gather) that sums
    alpha_sc k_s into the cells: texels, whose stencils are static, on a GPU."""
    s = wp.tid()
    surfel_k[s] = surfel_stiffness(
        pair_cell,
        pair_weight,
        s,
        surfel_x,
        surfel_v,
        surfel_area,
        surfel_temperature,
        surfel_mass,
        surfel_max_mass,
        can_condense,
        air,
        law,
    )


@wp.kernel
def saturation_damping(
    cell_temperature: wp.array3d(dtype=wp.float32),
    cell_volume: wp.float64,
    dt: float,
    cell_stiffness: wp.array3d(dtype=wp.float64),
):
    """In place: stiffness -> phi_c = (1 - exp(-x)) / x with x = lambda_c dt (see module docstring)."""
    i, j, k = wp.tid()
    lam = (
        cell_stiffness[i, j, k]
        * wp.float64(R_WATER_VAPOR)
        * wp.float64(cell_temperature[i, j, k])
        / cell_volume
    )
    x = lam * wp.float64(dt)
    phi = wp.float64(1.0) - x * wp.float64(0.5) + x * x / wp.float64(6.0)
    if x > wp.float64(1.0e-4):
        phi = (wp.float64(1.0) - wp.exp(-x)) / x
    cell_stiffness[i, j, k] = phi


@wp.func
def damping_of(cell_phi: wp.array3d(dtype=wp.float64), c: int, ny: int, nz: int, use: int) -> wp.float64:
    if use == 0:
        return wp.float64(1.0)
    ijk = unflat_cell(c, ny, nz)
    return cell_phi[ijk[0], ijk[1], ijk[2]]


@wp.kernel
def particle_evaporation_estimate(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_area: wp.array(dtype=wp.float32),
    particle_active: wp.array(dtype=wp.int32),
    air: AirGridView,
    law: EvaporationLaw,
    cell_phi: wp.array3d(dtype=wp.float64),
    use_damping: int,
    heat_capacity: wp.float64,
    latent_on: int,
    dt: float,
    pair_mass: wp.array(dtype=wp.float64),
):
    """Eq. 16 per (particle, cell) pair times dt, then the particle's balance factor (reads cells only)."""
    i = wp.tid()
    m = particle_mass[i]
    ok = particle_active[i] != 0 and m > wp.float64(0.0) and particle_area[i] > wp.float32(0.0)
    rate = wp.float64(0.0)
    if ok and air_weight(pair_weight, i) > wp.float64(0.0):
        p_c = interp_vapor_pressure(pair_cell, pair_weight, i, air)  # Eq. 10 in kelvin
        t_i = wp.float64(particle_temperature[i])
        p_sat = wp_saturation_vapor_pressure(t_i, law.formula_id)  # Eq. 11 (or IAPWS) at the particle
        rel = sample_air_velocity(air, particle_x[i]) - particle_v[i]
        speed = wp.float64(wp.length(rel))
        rate = wp.max(
            wp_smith_rate(wp.float64(particle_area[i]), p_sat, p_c, speed, law.a, law.b), wp.float64(0.0)
        )
    total = wp.float64(0.0)
    for n in range(PAIRS):
        p = i * PAIRS + n
        c = pair_cell[p]
        e = wp.float64(0.0)
        if rate > wp.float64(0.0) and c >= 0:
            e = rate * wp.float64(dt) * pair_weight[p] * damping_of(cell_phi, c, air.ny, air.nz, use_damping)
        pair_mass[p] = e
        total += e
    if total > wp.float64(0.0):
        w = wp.min(m / total, wp.float64(1.0))  # Algorithm 2 line 8 for a particle: keep m_i >= 0
        t_i = wp.float64(particle_temperature[i])
        latent = phase_change_latent_heat(latent_on, t_i)
        if latent > wp.float64(0.0):
            head = wp.max(t_i - wp.float64(T_FLOOR_K), wp.float64(0.0))
            cap = m * heat_capacity * head / (latent + heat_capacity * head)
            w = wp.min(w, cap / total)
        for n in range(PAIRS):
            pair_mass[i * PAIRS + n] = pair_mass[i * PAIRS + n] * w


@wp.kernel
def particle_evaporation_apply(
    pair_cell: wp.array(dtype=wp.int32),
    pair_mass: wp.array(dtype=wp.float64),
    heat_capacity: wp.float64,
    latent_on: int,
    air: AirGridView,
    particle_mass: wp.array(dtype=wp.float64),
    particle_temperature: wp.array(dtype=wp.float32),
    particle_v: wp.array(dtype=wp.vec3),
    particle_area: wp.array(dtype=wp.float32),
    particle_active: wp.array(dtype=wp.int32),
    cell_evaporated: wp.array3d(dtype=wp.float64),
):
    """The particle loses sum_c m_c<-i, each cell (``air.cell_vapor``) gains its m_c<-i: the same float64
    numbers, once. A particle emptied here (w_eva_i = 1, possible without latent heat) is deactivated: an
    active particle of zero mass would give 0/0 weights in the merge (Eq. 18) and a zero SPH volume."""
    i = wp.tid()
    lost = wp.float64(0.0)
    for n in range(PAIRS):
        p = i * PAIRS + n
        e = pair_mass[p]
        if e > wp.float64(0.0):
            ijk = unflat_cell(pair_cell[p], air.ny, air.nz)
            wp.atomic_add(air.cell_vapor, ijk[0], ijk[1], ijk[2], e)
            wp.atomic_add(cell_evaporated, ijk[0], ijk[1], ijk[2], e)
            lost += e
    if lost > wp.float64(0.0):
        # w_eva_i = m_i / sum can leave -1 ulp of m_i by rounding: clamp that ulp, not a real mass.
        remaining = wp.max(particle_mass[i] - lost, wp.float64(0.0))
        particle_mass[i] = remaining
        if remaining <= wp.float64(0.0):
            particle_v[i] = wp.vec3(0.0)
            particle_area[i] = 0.0
            particle_active[i] = 0
        t_i = wp.float64(particle_temperature[i])
        latent = phase_change_latent_heat(latent_on, t_i)
        if latent > wp.float64(0.0) and remaining > wp.float64(0.0):
            # The remaining liquid supplies the latent heat of what left (energy: -L(T_i) dm).
            t = t_i - latent * lost / (remaining * heat_capacity)
            particle_temperature[i] = wp.float32(t)
