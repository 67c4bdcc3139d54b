"""Exchange step, the liquid particle management: Algorithm 1 lines 17 (condensation into particles), 18
(merging, redistribution, light-particle removal) and 19 (path force). Kernel launches only: no allocation,
no host reads (see ``hpcevap.exchange.steps``)."""

from __future__ import annotations

from typing import Any

import warp as wp

from hpcevap import hashgrid
from hpcevap.exchange import adjust, condensation
from hpcevap.exchange.path_force import path_force
from hpcevap.launch import one_lane, padded


def particle_condensation(x: Any) -> None:
    """Line 17: wetting contact (texels under particles), then emission at the ready seeds."""
    L, q, s, ph = x.launcher, x.liquid, x.surface, "exchange.particle_condensation"
    L.launch(
        ph,
        condensation.wet_contact,
        (q.capacity, x.texel_lanes),
        [x.texel_bins, s.texel_x, q.particle_x, q.particle_active, x.contact_radius, s.texel_wet_time],
        block_dim=x.texel_lanes,
    )
    if not x.emits:
        return
    L.launch(ph, condensation.mark_free_slots, q.capacity, [q.particle_active, x.free_scan.flags])
    free_rank = x.free_scan.run(L, ph)
    L.launch(
        ph,
        condensation.compact_free_slots,
        q.capacity,
        [q.particle_active, free_rank, x.free_list, x.free_count],
    )
    threshold = wp.float64(x.cfg.emission_weight * q.base_mass)
    lanes = 1 if one_lane(L.device) else condensation.SEED_LANES
    L.launch(
        ph,
        condensation.mark_ready_seeds,
        (s.seed_count, lanes),
        [
            s.seed_texel_start,
            s.seed_texels,
            s.texel_mass,
            s.texel_wet_time,
            threshold,
            float(x.cfg.wet_exclusion_s),
            x.seed_scan.flags,
        ],
        block_dim=lanes,
    )
    ready = x.seed_scan.run(L, ph)
    L.launch(
        ph,
        condensation.emit_particles,
        (s.seed_count, lanes),
        [
            s.seed_x,
            s.seed_texel_start,
            s.seed_texels,
            ready,
            x.free_list,
            x.free_count,
            wp.float64(q.base_mass),
            s.texel_temperature,
            s.texel_mass,
            s.texel_wet_time,
            q.particle_x,
            q.particle_v,
            q.particle_mass,
            q.particle_temperature,
            q.particle_active,
            x.particles_emitted,
        ],
        block_dim=lanes,
    )


def particle_adjustment(x: Any) -> None:
    """Line 18: mutual-proposal merging and redistribution, then removal of particles below the threshold."""
    L, a, q, c, ph = x.launcher, x.air, x.liquid, x.cfg, "exchange.adjust"
    if x.own_grid:
        hashgrid.build(x.grid, q.particle_x, float(q.support_radius))
    inv = wp.float64(1.0 / q.base_mass)
    radius = c.adjust_radius_factor * float(q.support_radius)
    # what a merge or a donation changes (adjust.apply_pairs, adjust.apply_donations)
    moved = [
        q.particle_x,
        q.particle_v,
        q.particle_mass,
        q.particle_temperature,
        q.particle_active,
        q.particle_area,
    ]
    L.launch(ph, adjust.reset_mass_extremes, 1, [x.mass_extremes])
    L.launch(
        ph, adjust.mass_extremes, padded(q.capacity), [q.particle_mass, q.particle_active, x.mass_extremes]
    )
    L.launch(
        ph,
        adjust.propose_partners,
        q.capacity,
        [
            x.grid.id,
            q.particle_x,
            q.particle_mass,
            q.particle_active,
            radius,
            inv,
            int(c.merge),
            int(c.redistribute),
            wp.float64(c.redistribute_min_difference),
            x.mass_extremes,
            x.merge_partner,
            x.swap_partner,
        ],
    )
    L.launch(
        ph,
        adjust.apply_pairs,
        q.capacity,
        [
            x.merge_partner,
            x.swap_partner,
            inv,
            wp.float64(c.redistribute_min_difference),
            int(c.redistribute),
            *moved,
            x.particles_merged,
        ],
    )
    if c.removal_weight > 0.0:
        light = wp.float64(c.removal_weight * q.base_mass)
        heat_c = wp.float64(q.liquid_heat_capacity)
        # Forced merge of light particles into a heavier neighbour, then removal of the isolated ones where
        # the air can pay their latent heat (hpcevap.exchange.adjust); only in a step with a particle lighter
        # than the threshold (``adjust.light_present``), else those kernels would change nothing.
        L.launch(ph, adjust.light_present, 1, [x.mass_extremes, light, x.light_gate])

        def light_particles() -> None:
            L.launch(
                ph,
                adjust.choose_receivers,
                q.capacity,
                [
                    x.grid.id,
                    q.particle_x,
                    radius,
                    light,
                    x.receiver_max_mass,
                    q.particle_mass,
                    q.particle_active,
                    x.receiver,
                ],
            )
            L.launch(
                ph,
                adjust.donate_light_particles,
                q.capacity,
                [
                    x.grid.id,
                    q.particle_x,
                    radius,
                    x.receiver_max_mass,
                    q.particle_v,
                    q.particle_mass,
                    q.particle_temperature,
                    q.particle_area,
                    x.receiver,
                    x.donation,
                    x.donated,
                ],
            )
            L.launch(
                ph,
                adjust.apply_donations,
                q.capacity,
                [
                    x.donation,
                    x.donated,
                    *moved,
                    x.particles_merged,
                ],
            )
            pairs = [x.particle_pair_cell, x.particle_pair_weight]
            L.launch(
                ph,
                adjust.removal_heat_demand,
                q.capacity,
                [
                    *pairs,
                    light,
                    heat_c,
                    x.latent_on,
                    x.air_view,
                    q.particle_mass,
                    q.particle_temperature,
                    q.particle_active,
                    x.cell_removal_demand,
                ],
            )
            L.launch(
                ph,
                adjust.remove_light_particles,
                q.capacity,
                [
                    *pairs,
                    light,
                    heat_c,
                    x.latent_on,
                    x.removal_max_cell_heat,
                    x.air_view,
                    x.cell_removal_demand,
                    q.particle_mass,
                    q.particle_temperature,
                    q.particle_v,
                    q.particle_active,
                    q.particle_area,
                    x.cell_evaporated,
                    x.cell_heat,
                ],
            )

        wp.capture_if(x.light_gate, on_true=light_particles)
        L.launch(
            ph,
            adjust.apply_removal_heat,
            x.shape,
            [x.cell_heat, x.cell_removal_demand, a.cell_temperature, x.cell_capacity],
        )


def launch_path_force(x: Any, dt: float) -> None:
    L, q, s = x.launcher, x.liquid, x.surface
    L.launch(
        "exchange.path_force",
        path_force,
        (q.capacity, x.texel_lanes),
        [
            x.texel_bins,
            s.texel_x,
            s.texel_normal,
            s.texel_mass,
            s.texel_max_mass,
            s.texel_wet_time,
            q.particle_x,
            q.particle_active,
            float(q.support_radius),
            float(x.cfg.wet_exclusion_s),
            float(x.cfg.path_force_m_s2),
            dt,
            q.particle_v,
        ],
        block_dim=x.texel_lanes,
    )
