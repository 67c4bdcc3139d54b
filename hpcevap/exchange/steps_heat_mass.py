"""Exchange step, the heat and mass exchange with the air: Algorithm 1 lines 13 (heat, Eqs. 13-15), 15
(particle evaporation, Eqs. 12, 16, with the saturation damping) and 16 (texture exchange, Algorithm 2).
Kernel launches only: no allocation, no host reads (see ``hpcevap.exchange.steps``)."""

from __future__ import annotations

from typing import Any

import warp as wp

from hpcevap.exchange import evaporation, gather, heat, texture
from hpcevap.exchange.cells import apply_cell_heat


def _heat_sets(x: Any) -> list[tuple]:
    """(n, pair_cell, pair_weight, G, Q, area, kappa, half length, mass, c, fixed, temperature, x, delta) per
    set; delta = the surfel's own share of the path to the air (hpcevap.exchange.heat: r_s for liquid, 0 for a
    rigid surface sample)."""
    sets = []
    if x.liquid is not None:
        q = x.liquid
        sets.append(
            (
                q.capacity,
                x.particle_pair_cell,
                x.particle_pair_weight,
                x.particle_pair_conductance,
                x.particle_pair_heat,
                q.particle_area,
                x.liquid_kappa,
                x.liquid_half_length,
                q.particle_mass,
                x.liquid_c,
                x.liquid_fixed,
                q.particle_temperature,
                q.particle_x,
                x.liquid_half_length,
            )
        )
    if x.rigids is not None:
        r = x.rigids
        sets.append(
            (
                r.count,
                x.rigid_pair_cell,
                x.rigid_pair_weight,
                x.rigid_pair_conductance,
                x.rigid_pair_heat,
                r.rigid_area,
                r.rigid_conductivity,
                0.5 * float(r.spacing_m),
                x.rigid_mass,
                r.rigid_heat_capacity,
                r.rigid_fixed,
                r.rigid_temperature,
                r.rigid_x,
                0.0,
            )
        )
    return sets


def heat_transfer(x: Any, dt: float) -> None:
    """Line 13, Eqs. 13-15: all conductances first (the cells' shares), then every pair's heat once."""
    L, a, ph = x.launcher, x.air, "exchange.heat"
    sets = _heat_sets(x)
    for n, pc, pw, g, _, area, kappa, half, *_, sx, inside in sets:
        L.launch(
            ph,
            heat.heat_conductance,
            n,
            [
                pc,
                pw,
                sx,
                area,
                kappa,
                half,
                inside,
                x.air_length,
                a.air_conductivity,
                x.air_view,
                g,
                x.cell_conductance,
            ],
        )
    for n, pc, _, g, q, _, _, _, mass, c, fixed, temp, *_ in sets:
        L.launch(
            ph,
            heat.heat_flux,
            n,
            [
                pc,
                g,
                x.cell_conductance,
                x.cell_capacity,
                mass,
                c,
                fixed,
                dt,
                x.air_view,
                temp,
                q,
                x.cell_heat,
            ],
        )
    L.launch(ph, apply_cell_heat, x.shape, [x.cell_heat, a.cell_temperature, x.cell_capacity])


def saturation_damping(x: Any, dt: float) -> None:
    a = x.air
    L = x.launcher
    rest = [x.air_view, x.law, x.cell_phi]
    if "exchange.particle_evaporation" in x.phases:
        q = x.liquid
        # Particles never condense (Eq. 16): can_condense = 0, and their mass stands in for the unused m_max.
        L.launch(
            "exchange.particle_evaporation",
            evaporation.vapor_stiffness,
            q.capacity,
            [
                x.particle_pair_cell,
                x.particle_pair_weight,
                q.particle_x,
                q.particle_v,
                q.particle_area,
                q.particle_temperature,
                q.particle_mass,
                q.particle_mass,
                0,
                *rest,
            ],
        )
    if "exchange.texture" in x.phases:
        s, g, ph = x.surface, x.texel_gather, "exchange.texture"
        texels = [
            x.texel_pair_cell,
            x.texel_pair_weight,
            s.texel_x,
            x.texel_v,
            s.texel_area,
            s.texel_temperature,
            s.texel_mass,
            s.texel_max_mass,
            1,
            x.air_view,
            x.law,
        ]

        def texel_stiffness() -> None:
            if g is None:
                L.launch(ph, evaporation.vapor_stiffness, s.count, [*texels, x.cell_phi])
            else:
                L.launch(ph, evaporation.vapor_stiffness_per_surfel, s.count, [*texels, x.texel_k])
                g.launch(
                    L,
                    ph,
                    gather.gather_stiffness,
                    [x.texel_pair_cell, x.texel_pair_weight, x.texel_k, *x.shape[1:], x.cell_phi],
                )

        # A closed gate (``texture_gate``, opened just before) means every texel's stiffness is zero.
        wp.capture_if(x.texture_gate, on_true=texel_stiffness)
    ph = "exchange.texture" if "exchange.texture" in x.phases else "exchange.particle_evaporation"
    L.launch(ph, evaporation.saturation_damping, x.shape, [a.cell_temperature, x.volume, dt, x.cell_phi])


def particle_evaporation(x: Any, dt: float, damping: bool) -> None:
    """Line 15: Eqs. 12, 16 with the particle balance factor, then the once-computed transfer. Boiling
    (``exchange.boil``) first, so that Eq. 12 sees no liquid above T_boil."""
    if x.boiling is not None:
        x.boiling.step(x)
    L, q, ph = x.launcher, x.liquid, "exchange.particle_evaporation"
    c = wp.float64(q.liquid_heat_capacity)
    L.launch(
        ph,
        evaporation.particle_evaporation_estimate,
        q.capacity,
        [
            x.particle_pair_cell,
            x.particle_pair_weight,
            q.particle_x,
            q.particle_v,
            q.particle_mass,
            q.particle_temperature,
            q.particle_area,
            q.particle_active,
            x.air_view,
            x.law,
            x.cell_phi,
            int(damping),
            c,
            x.latent_on,
            dt,
            x.particle_pair_mass,
        ],
    )
    L.launch(
        ph,
        evaporation.particle_evaporation_apply,
        q.capacity,
        [
            x.particle_pair_cell,
            x.particle_pair_mass,
            c,
            x.latent_on,
            x.air_view,
            q.particle_mass,
            q.particle_temperature,
            q.particle_v,
            q.particle_area,
            q.particle_active,
            x.cell_evaporated,
        ],
    )


def texture_exchange(x: Any, dt: float, damping: bool) -> None:
    """Line 16: Algorithm 2 phases 1-3, then the latent heat into the rigid particles. The cells' sums by
    the cell-major gather (``x.texel_gather``), else pair by pair in the texel kernels (``scatter``)."""
    L, a, s, g, ph = x.launcher, x.air, x.surface, x.texel_gather, "exchange.texture"
    scatter = int(g is None)
    L.launch(
        ph,
        texture.texel_estimate_balance,
        s.count,
        [
            x.texel_pair_cell,
            x.texel_pair_weight,
            s.texel_x,
            s.texel_area,
            s.texel_temperature,
            s.texel_mass,
            s.texel_max_mass,
            x.air_view,
            x.law,
            x.cell_phi,
            int(damping),
            dt,
            scatter,
            x.texel_pair_eva,
            x.texel_pair_cond,
            x.cell_eva_in,
            x.cell_cond_out,
        ],
    )
    if g is not None:
        g.launch(
            L,
            ph,
            gather.gather_balance,
            [
                x.texel_pair_cell,
                x.texel_pair_eva,
                x.texel_pair_cond,
                *x.shape[1:],
                x.cell_eva_in,
                x.cell_cond_out,
            ],
        )
    L.launch(
        ph,
        texture.cell_condensation_factor,
        x.shape,
        [a.cell_vapor, x.cell_eva_in, x.cell_cond_out, x.cell_w_cond],
    )
    L.launch(
        ph,
        texture.texel_update,
        s.count,
        [
            x.texel_pair_cell,
            x.texel_pair_eva,
            x.texel_pair_cond,
            x.cell_w_cond,
            s.texel_max_mass,
            x.texel_rigid,
            s.texel_temperature,
            x.latent_on,
            scatter,
            x.air_view,
            s.texel_mass,
            x.texel_pair_net,
            x.cell_evaporated,
            x.cell_condensed,
            x.rigid_heat,
        ],
    )
    if g is not None:
        g.launch(
            L,
            ph,
            gather.gather_update,
            [
                x.texel_pair_cell,
                x.texel_pair_net,
                x.texel_pair_eva,
                x.texel_pair_cond,
                x.cell_w_cond,
                *x.shape[1:],
                a.cell_vapor,
                x.cell_evaporated,
                x.cell_condensed,
            ],
        )
    if x.rigid_heat_on:
        r = x.rigids
        L.launch(
            ph,
            texture.apply_rigid_heat,
            r.count,
            [x.rigid_mass, r.rigid_heat_capacity, r.rigid_fixed, x.rigid_heat, r.rigid_temperature],
        )
