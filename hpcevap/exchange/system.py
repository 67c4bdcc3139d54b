"""ExchangeSystem: phase 3 of Algorithm 1, the heat and mass coupling of air, liquid, rigids and texels.

Phases, in Algorithm 1 order, only those whose systems exist (``phases`` is set per instance):

  exchange.neighbors              line 12: particle <-> cell pairs (every step), texel / rigid stencils masked
  exchange.heat                   line 13: Eqs. 13-15, liquid and rigid particles <-> cells
  exchange.boil                   (addition) liquid above T_boil -> vapour in its cells, before line 15
  exchange.particle_evaporation   line 15: Eqs. 12, 16, liquid -> cells (with the saturation damping)
  exchange.texture                line 16: Algorithm 2, texels <-> cells, latent heat into the rigids
  exchange.particle_condensation  line 17: wetting contact, free-slot and seed scans, emission (§6.3)
  exchange.adjust                 line 18: merging, redistribution, forced merge / removal of light particles
  exchange.path_force             line 19: tangential pull along wet texels

Line 14 (rigid -> texel temperature, Eq. 7) is the surface system's. ``step`` only launches kernels; the
mass that crossed between the air and the liquid or texture is tallied per cell in float64
(``cell_evaporated``, ``cell_condensed``), summed on the host only in ``diagnostics``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import warp as wp
import xarray as xr

from hpcevap import hashgrid, thermo
from hpcevap.air.sampling import air_grid_view
from hpcevap.config import LoadedScene
from hpcevap.exchange import boiling, steps
from hpcevap.exchange.adjust import DONATION_COLUMNS, REMOVAL_MAX_COOLING_K, receiver_max_weight
from hpcevap.exchange.gather import CellGather, stencil_candidates
from hpcevap.exchange.neighbors import PAIRS, static_stencil
from hpcevap.exchange.scan import InclusiveScan
from hpcevap.exchange.texel_bins import build_texel_bins, texel_lanes
from hpcevap.launch import KernelLauncher, one_lane
from hpcevap.system import System


class ExchangeSystem(System):
    name: ClassVar[str] = "exchange"
    variables: ClassVar[dict[str, dict[str, str]]] = {
        "evaporated_mass_total": {"units": "kg", "long_name": "cumulative water evaporated into the air"},
        "condensed_mass_total": {"units": "kg", "long_name": "cumulative water condensed from the air"},
        "particles_emitted_total": {
            "units": "1",
            "long_name": "cumulative liquid particles condensed from texels",
        },
        "particles_merged_total": {"units": "1", "long_name": "cumulative liquid particle merges"},
        "texture_exchange_steps": {
            "units": "1",
            "long_name": "cumulative steps in which Algorithm 2 ran (skipped where no texel can change)",
        },
        **boiling.VARIABLES,
    }

    def __init__(
        self,
        scene: LoadedScene,
        launcher: KernelLauncher,
        rigids: Any | None = None,
        air: Any | None = None,
        liquid: Any | None = None,
        surface: Any | None = None,
    ) -> None:
        super().__init__(launcher)
        if air is None:
            raise ValueError("the exchange couples to the air: air is required")
        cfg = self.cfg = scene.config.exchange
        th = scene.config.thermo
        dev = self.device
        self.air, self.liquid, self.surface = air, liquid, surface
        self.rigids = rigids if rigids is not None and rigids.count > 0 else None
        if surface is not None and surface.count == 0:
            self.surface = surface = None
        self.law = thermo.evaporation_law(
            th.saturation_formula, th.evaporation_a_kg_m2_s_Pa, th.evaporation_b_kg_m3_Pa
        )
        self.air_view = air_grid_view(air)  # references to the air's arrays: valid every step
        self.latent_on = int(cfg.latent_heat)  # L(T) at the liquid's temperature (phase_change_latent_heat)
        self.shape = tuple(air.shape)
        self.h = float(air.cell_size)
        self.volume = wp.float64(air.cell_volume)
        self.cell_capacity = wp.float64(air.air_density * air.cell_volume * air.air_heat_capacity)
        # 0: the air-side conduction length follows the cells each surfel is paired with (exchange/heat.py).
        self.air_length = cfg.heat_length_m if cfg.heat_length_m is not None else 0.0

        z3 = lambda: wp.zeros(self.shape, dtype=wp.float64, device=dev)  # noqa: E731
        self.cell_conductance, self.cell_heat, self.cell_phi = z3(), z3(), z3()
        self.cell_eva_in, self.cell_cond_out, self.cell_w_cond = z3(), z3(), z3()
        self.cell_evaporated, self.cell_condensed = z3(), z3()
        """Cumulative water [kg] that entered (evaporated) / left (condensed) each air cell: state."""
        self.particles_emitted = wp.zeros(1, dtype=wp.int32, device=dev)
        self.particles_merged = wp.zeros(1, dtype=wp.int32, device=dev)
        self.texture_gate = wp.zeros(1, dtype=wp.int32, device=dev)
        """1 when some texel can change this step (``texture_gate``): Algorithm 2 runs only then"""
        self.texture_cell_max = wp.zeros(3, dtype=wp.float64, device=dev)
        """the largest vapour mass [kg] and temperature [K] over the air cells (the gate's bound on p_c), and
        the coldest texel's temperature [K]"""
        self.texture_steps = wp.zeros(1, dtype=wp.int32, device=dev)
        """steps in which Algorithm 2 ran (a diagnostic of the skip)"""

        def pairs(n: int, *names: str, dtype: Any = wp.float64) -> None:
            for nm in names:
                setattr(self, nm, wp.zeros(max(n, 1) * PAIRS, dtype=dtype, device=dev))

        if liquid is not None:
            n = liquid.capacity
            pairs(n, "particle_pair_cell", dtype=wp.int32)
            pairs(
                n,
                "particle_pair_weight",
                "particle_pair_conductance",
                "particle_pair_heat",
                "particle_pair_mass",
            )
            self.cell_air_near = wp.zeros(self.shape, dtype=wp.int32, device=dev)
            """1 where an air cell lies within one cell (neighbors.mark_air_near), scratch"""
            self.liquid_c = wp.full(n, liquid.liquid_heat_capacity, dtype=wp.float32, device=dev)
            self.liquid_kappa = wp.full(n, liquid.liquid_conductivity, dtype=wp.float32, device=dev)
            self.liquid_fixed = wp.zeros(n, dtype=wp.int32, device=dev)
            self.liquid_half_length = 0.5 * float(liquid.spacing)
            self.grid = getattr(liquid, "grid", None)
            self.own_grid = self.grid is None
            if self.own_grid:
                self.grid = wp.HashGrid(128, 128, 128, device=dev)
        if self.rigids is not None:
            r = self.rigids
            self.rigid_stencil = self._stencil(r.x_host, r.normal_host)
            pairs(r.count, "rigid_pair_cell", dtype=wp.int32)
            pairs(r.count, "rigid_pair_weight", "rigid_pair_conductance", "rigid_pair_heat")
            # The same rigid heat capacity as the liquid's Cleary-Monaghan heat (Akinci volume), else a shell
            # one particle spacing thick under each particle's area.
            rho = r.rigid_density.numpy().astype(np.float64)
            vol = getattr(liquid, "rigid_volume", None) if liquid is not None else None
            vol = vol.numpy().astype(np.float64) if vol is not None and vol.shape[0] == r.count else None
            if vol is None:
                vol = r.rigid_area.numpy().astype(np.float64) * r.spacing_m
            self.rigid_mass = wp.array(rho * vol, dtype=wp.float64, device=dev)
            self.rigid_heat = wp.zeros(r.count, dtype=wp.float64, device=dev)
        else:
            self.rigid_heat = wp.zeros(
                1, dtype=wp.float64, device=dev
            )  # one unused element keeps the kernel signature without rigids
        if surface is not None:
            self.texel_stencil = self._stencil(surface.texel_x.numpy(), surface.texel_normal.numpy())
            pairs(surface.count, "texel_pair_cell", dtype=wp.int32)
            pairs(surface.count, "texel_pair_weight", "texel_pair_eva", "texel_pair_cond", "texel_pair_net")
            self.texel_v = wp.zeros(surface.count, dtype=wp.vec3, device=dev)
            self.texel_k = wp.zeros(surface.count, dtype=wp.float64, device=dev)
            """A_t (a + b |v|) per texel (``evaporation.surfel_stiffness``) for ``gather.gather_stiffness``"""
            # Latent heat of texel exchange goes to the texel's closest rigid particle (every texel has one
            # when its body has rigid particles), not only to texels without an Eq. 7 neighbourhood; -1 (no
            # heat booked) where that particle holds its temperature: a fixed rigid is a reservoir whose heat
            # apply_rigid_heat would discard, and no diagnostic reads it.
            nearest = getattr(surface, "texel_closest_rigid", None)
            receiver = np.full(surface.count, -1, np.int32)
            if nearest is not None and self.rigids is not None and cfg.latent_heat:
                closest = nearest.numpy()
                free = closest >= 0
                free[free] = self.rigids.rigid_fixed.numpy()[closest[free]] == 0
                receiver[free] = closest[free]
            self.texel_rigid = wp.array(receiver, dtype=wp.int32, device=dev)
        self.emits = bool(
            liquid is not None
            and surface is not None
            and cfg.particle_condensation
            and surface.seed_count > 0
        )
        if liquid is not None and surface is not None:
            self.contact_radius = cfg.wet_contact_factor * float(liquid.spacing)
            texel_radius = max(self.contact_radius, float(liquid.support_radius))
            self.texel_bins = build_texel_bins(surface.texel_x.numpy(), texel_radius, dev)
            self.texel_lanes = texel_lanes(dev)
        if self.emits:
            self.free_scan = InclusiveScan(liquid.capacity, dev)
            self.seed_scan = InclusiveScan(surface.seed_count, dev)
            self.free_list = wp.zeros(liquid.capacity, dtype=wp.int32, device=dev)
            self.free_count = wp.zeros(1, dtype=wp.int32, device=dev)
        if liquid is not None:
            self.merge_partner = wp.zeros(liquid.capacity, dtype=wp.int32, device=dev)
            self.swap_partner = wp.zeros(liquid.capacity, dtype=wp.int32, device=dev)
            self.mass_extremes = wp.zeros(2, dtype=wp.float64, device=dev)  # adjust.mass_extremes
            self.light_gate = wp.zeros(1, dtype=wp.int32, device=dev)  # adjust.light_present
            # Light-particle handling (hpcevap.exchange.adjust): per-receiver donations and per-cell latent
            # heat demand, both zero between steps (their consumers clear them).
            self.donation = wp.zeros((liquid.capacity, DONATION_COLUMNS), dtype=wp.float64, device=dev)
            self.receiver = wp.zeros(liquid.capacity, dtype=wp.int32, device=dev)
            self.donated = wp.zeros(liquid.capacity, dtype=wp.int32, device=dev)
            lc = liquid.cfg
            self.receiver_max_mass = wp.float64(
                receiver_max_weight(liquid.spacing, liquid.support_radius, lc.pressure_tolerance)
                * liquid.base_mass
            )
            self.cell_removal_demand = z3()
            self.removal_max_cell_heat = wp.float64(
                REMOVAL_MAX_COOLING_K * air.air_density * air.cell_volume * air.air_heat_capacity
            )
        # Boiling (hpcevap.exchange.boiling) only where Eq. 12 runs on particles and latent heat is on.
        self.boiling = (
            boiling.Boiling(self, th.saturation_formula)
            if liquid is not None and cfg.evaporation and cfg.latent_heat
            else None
        )
        self.phases = self._phases()
        self.rigid_heat_on = self.rigids is not None and bool(cfg.latent_heat) and not self.rigids.all_fixed
        """Some rigid particle takes latent heat from its texels (``texel_rigid``): only then does the step
        apply and clear ``rigid_heat`` (with every rigid fixed nothing is ever added to it)."""
        self.masked_flag = wp.full(self.shape, -1, dtype=wp.int32, device=dev)
        """The cell flags the static surfels' pairs were last masked with (-1: not yet)."""
        self.masks_stale = wp.zeros(1, dtype=wp.int32, device=dev)
        """1 in a step whose cell flags differ from ``masked_flag``: the masking runs then only."""
        if air.flags_static:
            steps.mask_static_surfels(self)  # line 12 once: the cell flags never change (AirSystem)
        gather = "exchange.texture" in self.phases and not one_lane(dev)
        self.texel_gather = self.texel_cell_gather() if gather else None
        """Cell-major lists of the texel pairs (hpcevap.exchange.gather), on a GPU (and on CPU blocks of
        several lanes, ``launch.one_lane``). None: the texel kernels
        add into the cells pair by pair, as on the CPU, where Warp's ``atomic_add`` is a plain add on one
        thread, nothing contends and texel order keeps the few cells a texture touches in cache; there the
        gather's cell-major walk over the pair arrays only added passes (docs/performance.md)."""

    def _stencil(self, x: np.ndarray, normal: np.ndarray) -> tuple[wp.array, wp.array]:
        """§4.4: static surfels get their stencils once, on the host."""
        o = self.air.grid_origin
        cells, weights = static_stencil(x, normal, (o[0], o[1], o[2]), self.h, self.shape)
        return (
            wp.array(cells, dtype=wp.int32, device=self.device),
            wp.array(weights, dtype=wp.float64, device=self.device),
        )

    def texel_cell_gather(self) -> CellGather:
        """The cell-major lists of the texel pairs, on the host: the texel stencils are static (§4.4), and
        with static cell flags so are the masked pairs (``mask_static_surfels`` ran at set-up). Built once
        at set-up on a GPU (``texel_gather``); on the CPU only where a caller sets it, e.g. to check the
        gather against the pair-by-pair sums."""
        if self.air.flags_static:
            cells = self.texel_pair_cell.numpy().reshape(-1, PAIRS, 1)
        else:
            cells = stencil_candidates(self.texel_stencil[0].numpy(), self.air.static_flag.numpy())
        return CellGather(cells, self.device)

    def _phases(self) -> tuple[str, ...]:
        c, liq, srf = self.cfg, self.liquid is not None, self.surface is not None
        out = ["exchange.neighbors"]
        if c.heat and (liq or self.rigids is not None):
            out.append("exchange.heat")
        if self.boiling is not None:
            out.append("exchange.boil")
        if c.evaporation and liq:
            out.append("exchange.particle_evaporation")
        if c.texture_exchange and srf:
            out.append("exchange.texture")
        if liq and srf:
            out.append("exchange.particle_condensation")
        if liq and (c.merge or c.redistribute or c.removal_weight > 0.0):
            out.append("exchange.adjust")
        if liq and srf and c.path_force_m_s2 > 0.0:
            out.append("exchange.path_force")
        return tuple(out)

    # -- stepping ------------------------------------------------------------------------------------------
    def step_hash_grids(self) -> list[hashgrid.StepGrid]:
        if self.liquid is None or not self.own_grid:
            return []  # the liquid's grid, which the liquid system rebuilds
        return [hashgrid.StepGrid(self.grid, self.liquid.particle_x, float(self.liquid.support_radius))]

    def step(self, dt: float) -> None:
        steps.step(self, float(dt))

    # -- diagnostics (host reads) --------------------------------------------------------------------------
    def diagnostics(self) -> dict[str, float]:
        return {
            "evaporated_mass_total": float(np.sum(self.cell_evaporated.numpy(), dtype=np.float64)),
            "condensed_mass_total": float(np.sum(self.cell_condensed.numpy(), dtype=np.float64)),
            "particles_emitted_total": float(self.particles_emitted.numpy()[0]),
            "particles_merged_total": float(self.particles_merged.numpy()[0]),
            **(
                {"texture_exchange_steps": float(self.texture_steps.numpy()[0])}
                if "exchange.texture" in self.phases
                else {}
            ),
            **(self.boiling.diagnostics(self) if self.boiling is not None else {}),
        }

    def fields(self) -> xr.Dataset | None:
        """Cumulative evaporated / condensed mass per air cell, on the air grid's CF coordinates."""
        if self.air is None:
            return None
        coords = {
            axis: (axis, self.air.geometry.centres(i), {"units": "m", "axis": axis.upper()})
            for i, axis in enumerate("xyz")
        }
        attrs_e = {"units": "kg", "long_name": "cumulative mass evaporated into the cell"}
        attrs_c = {"units": "kg", "long_name": "cumulative mass condensed out of the cell"}
        return xr.Dataset(
            {
                "cell_evaporated": (("x", "y", "z"), self.cell_evaporated.numpy(), attrs_e),
                "cell_condensed": (("x", "y", "z"), self.cell_condensed.numpy(), attrs_c),
            },
            coords=coords,
        )

    def checkpoint_arrays(self) -> dict[str, wp.array]:
        return {
            "cell_evaporated": self.cell_evaporated,
            "cell_condensed": self.cell_condensed,
            "particles_emitted": self.particles_emitted,
            "particles_merged": self.particles_merged,
            "texture_steps": self.texture_steps,
            **({"cell_boiled": self.boiling.cell_boiled} if self.boiling is not None else {}),
        }
