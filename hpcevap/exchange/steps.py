"""The launches of one exchange step, phase by phase in Algorithm 1 order (lines 12-19). Kernel launches
only: no allocation, no host reads, so the step can be captured as a CUDA graph.

``step`` runs the phases in order; line 12 (the particle / surfel <-> cell pairs every later phase reads) is
here, the heat and mass exchange with the air (lines 13, 15, 16) in ``steps_heat_mass``, the liquid particle
management (lines 17-19) in ``steps_particles``."""

from __future__ import annotations

from typing import Any

import warp as wp

from hpcevap.air.grid import clear_flag, flags_changed
from hpcevap.exchange import texture_gate
from hpcevap.exchange.cells import clear_cell_scratch
from hpcevap.exchange.neighbors import (
    mark_air_near,
    mask_static_pairs,
    particle_cell_pairs,
)
from hpcevap.exchange.steps_heat_mass import (
    heat_transfer,
    particle_evaporation,
    saturation_damping,
    texture_exchange,
)
from hpcevap.exchange.steps_particles import launch_path_force, particle_adjustment, particle_condensation
from hpcevap.launch import padded


def step(x: Any, dt: float) -> None:
    """One exchange step of ``ExchangeSystem`` x."""
    phases = x.phases
    neighbors(x)
    if "exchange.heat" in phases:
        heat_transfer(x, dt)
    damping = x.cfg.saturation_limiter and (
        "exchange.particle_evaporation" in phases or "exchange.texture" in phases
    )
    texture = "exchange.texture" in phases
    if texture and damping:
        open_texture_gate(x)  # the texels' damping stiffness is zero in steps the gate stays closed
    if damping:
        saturation_damping(x, dt)
    if "exchange.particle_evaporation" in phases:
        particle_evaporation(x, dt, damping)
    if texture:
        if "exchange.particle_evaporation" in phases or not damping:
            open_texture_gate(x)  # the particles' vapour can open it
        gated_texture_exchange(x, dt, damping)
    if "exchange.particle_condensation" in phases:
        particle_condensation(x)
    if "exchange.adjust" in phases:
        particle_adjustment(x)
    if "exchange.path_force" in phases:
        launch_path_force(x, dt)


def open_texture_gate(x: Any) -> None:
    """``x.texture_gate`` = 1 when some texel can change (``texture_gate``: wet, or cold enough for the
    most humid air to condense on it), from the air as it is now."""
    L, s, ph = x.launcher, x.surface, "exchange.texture"
    L.launch(ph, texture_gate.gate_reset, 1, [x.texture_gate, x.texture_cell_max])
    cells = x.shape[0] * x.shape[1] * x.shape[2]
    L.launch(ph, texture_gate.gate_max_cell_state, padded(cells), [x.air_view, x.texture_cell_max])
    L.launch(
        ph,
        texture_gate.gate_texels,
        padded(s.count),
        [s.texel_mass, s.texel_temperature, x.texture_cell_max, x.texture_gate],
    )
    L.launch(
        ph,
        texture_gate.gate_cold_texel,
        1,
        [x.law.formula_id, wp.float64(x.air.cell_volume), x.texture_cell_max, x.texture_gate],
    )


def gated_texture_exchange(x: Any, dt: float, damping: bool) -> None:
    """Line 16, only in steps where ``x.texture_gate`` is open; a device-side branch, so the step stays one
    graph."""

    def run() -> None:
        texture_exchange(x, dt, damping)
        x.launcher.launch("exchange.texture", texture_gate.count_step, 1, [x.texture_steps])

    wp.capture_if(x.texture_gate, on_true=run)


def neighbors(x: Any) -> None:
    """Line 12. Particles every step; static stencils re-masked in steps whose cell flags changed (liquid
    cells move; with static cell flags ``ExchangeSystem`` masks them once at set-up,
    ``mask_static_surfels``)."""
    L, ph = x.launcher, "exchange.neighbors"
    L.launch(
        ph,
        clear_cell_scratch,
        x.shape,
        [x.cell_conductance, x.cell_heat, x.cell_phi, x.cell_eva_in, x.cell_cond_out],
    )
    if x.liquid is not None:
        q = x.liquid
        L.launch(ph, mark_air_near, x.shape, [x.air.cell_flag, x.cell_air_near])
        L.launch(
            ph,
            particle_cell_pairs,
            q.capacity,
            [
                q.particle_x,
                q.particle_active,
                x.air_view,
                x.cell_air_near,
                x.particle_pair_cell,
                x.particle_pair_weight,
            ],
        )
    if not x.air.flags_static:
        L.launch(ph, clear_flag, 1, [x.masks_stale])
        cells = x.shape[0] * x.shape[1] * x.shape[2]
        L.launch(ph, flags_changed, padded(cells), [x.air.cell_flag, x.masked_flag, x.masks_stale])
        wp.capture_if(x.masks_stale, on_true=lambda: mask_static_surfels(x))


def mask_static_surfels(x: Any) -> None:
    """Line 12 for the static surfels (rigid particles, texels): their stencils keep the air cells of the
    current cell flags."""
    L, ph = x.launcher, "exchange.neighbors"
    if x.rigids is not None and "exchange.heat" in x.phases:
        L.launch(
            ph,
            mask_static_pairs,
            x.rigids.count,
            [*x.rigid_stencil, x.air_view, x.rigid_pair_cell, x.rigid_pair_weight],
        )
    if x.surface is not None:
        L.launch(
            ph,
            mask_static_pairs,
            x.surface.count,
            [*x.texel_stencil, x.air_view, x.texel_pair_cell, x.texel_pair_weight],
        )
