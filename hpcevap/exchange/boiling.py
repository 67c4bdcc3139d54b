"""Boiling at the ambient pressure (an addition: the paper has no boiling; phase ``exchange.boil``).

Liquid at the ambient pressure P_ATMOSPHERE cannot be warmer than its boiling point
T_b = p_sat^-1(P_ATMOSPHERE) (``thermo.boiling_temperature``, the scene's saturation formula inverted:
373.124 K with Wagner-Pruss, 372.48 K with Magnus). Without this step the 150 degC plate of ``drop_notex``
heats particles past it, and Eq. 12 was fed p_sat up to 476 kPa. Heat that arrives beyond T_b goes into
vaporisation instead: for each active particle i with T_i > T_b,

    dm_i = min(m_i C (T_i - T_b) / L(T_b), m_i),    T_i <- T_b,

so the particle's excess sensible heat m_i C (T_i - T_b) is exactly the latent heat L(T_b) dm_i of the mass it
loses (L from ``thermo.latent_heat_vaporization``, Clausius-Clapeyron on the IAPWS 1992 saturation equations).
Energy: m C T = (m - dm) C T_b + dm (C T_b + L(T_b)); the vapour leaves with the liquid enthalpy C T_b plus L,
as evaporated mass does in ``hpcevap.exchange.evaporation`` (there it leaves at T_i with L, the particle pays
L dm and the air receives the vapour mass but no heat). The air gets only the vapour here as well.

Mass: dm_i is split over the particle's air cells by the same pairs and weights alpha_ic as Eq. 12
(``hpcevap.exchange.neighbors``), computed once in float64 and applied with opposite signs by evaporation's
own ``particle_evaporation_apply`` (latent heat 0: the temperature is set here), which also tallies it as
evaporated (``cell_evaporated``) and deactivates a particle it empties. Only the cap dm_i = m_i (reached at
T_i - T_b > L / C = 540 K, never in practice) would lose the heat beyond vaporising the whole particle.

A particle with no air cell among its pairs has nowhere to send vapour and is not boiled: it stays superheated
and counts in the ``superheated_particle_count`` diagnostic until the pairs give it an air cell. The
temperature stored is T_b rounded down to float32 (particle temperatures are float32), and dm_i is computed
against that stored value, so the energy identity above holds for the numbers kept.

The step runs before Eq. 12 (``steps_heat_mass.particle_evaporation``), so Eq. 12 sees T <= T_b; the
saturation damping launched just before it reads p_sat through ``thermo.wp_saturation_vapor_pressure``, which
is clamped at P_ATMOSPHERE = p_sat(T_b) and so gives the same p_sat for a superheated particle as for one at
T_b. It needs latent heat (``exchange.latent_heat``): without it a phase change costs no energy and there is
no excess to turn into vapour.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import warp as wp

from hpcevap import thermo
from hpcevap.air.grid import unflat_cell
from hpcevap.air.sampling import AirGridView
from hpcevap.exchange.cells import air_weight
from hpcevap.exchange.evaporation import particle_evaporation_apply
from hpcevap.exchange.neighbors import PAIRS

PHASE = "exchange.boil"


@wp.kernel
def boil_estimate(
    pair_cell: wp.array(dtype=wp.int32),
    pair_weight: wp.array(dtype=wp.float64),
    particle_mass: wp.array(dtype=wp.float64),
    particle_active: wp.array(dtype=wp.int32),
    heat_capacity: wp.float64,
    t_boil: wp.float64,
    latent_boil: wp.float64,
    air: AirGridView,
    particle_temperature: wp.array(dtype=wp.float32),
    pair_mass: wp.array(dtype=wp.float64),
    cell_boiled: wp.array3d(dtype=wp.float64),
):
    """dm_i alpha_ic per pair (every slot written: the apply kernel reads them all), T_i <- T_b."""
    i = wp.tid()
    m = particle_mass[i]
    t = wp.float64(particle_temperature[i])
    dm = wp.float64(0.0)
    if (
        particle_active[i] != 0
        and m > wp.float64(0.0)
        and t > t_boil
        and air_weight(pair_weight, i) > wp.float64(0.0)
    ):
        dm = wp.min(m * heat_capacity * (t - t_boil) / latent_boil, m)
        particle_temperature[i] = wp.float32(t_boil)
    last = wp.int32(-1)  # a dynamic variable: Warp needs it declared so to change it in a loop
    for n in range(PAIRS):
        if pair_cell[i * PAIRS + n] >= 0 and pair_weight[i * PAIRS + n] > wp.float64(0.0):
            last = n
    given = wp.float64(0.0)
    for n in range(PAIRS):
        p = i * PAIRS + n
        c = pair_cell[p]
        e = wp.float64(0.0)
        if dm > wp.float64(0.0) and c >= 0 and n <= last:
            # The last cell takes the exact remainder, so the pairs sum to dm_i: a capped particle empties to
            # zero (not to an ulp), and the energy identity holds for the mass actually moved.
            e = dm * pair_weight[p]
            if n == last:
                e = wp.max(dm - given, wp.float64(0.0))
            given += e
            ijk = unflat_cell(c, air.ny, air.nz)
            wp.atomic_add(cell_boiled, ijk[0], ijk[1], ijk[2], e)
        pair_mass[p] = e


class Boiling:
    """The boiling point, L(T_b) and the step's scratch of one ``ExchangeSystem`` (built only with liquid,
    evaporation and latent heat on: otherwise no array is allocated and no kernel launched)."""

    def __init__(self, x: Any, formula: thermo.SaturationFormula) -> None:
        q, dev = x.liquid, x.device
        t_b = thermo.boiling_temperature(formula)
        t32 = np.float32(t_b)
        if float(t32) > t_b:  # round down: the stored temperature never exceeds T_b
            t32 = np.nextafter(t32, np.float32(0.0))
        self.t_boil = float(t32)
        """Boiling temperature at P_ATMOSPHERE as stored in the float32 particle temperatures [K]."""
        self.latent = float(thermo.latent_heat_vaporization(self.t_boil))
        """L(T_b) [J kg-1]: 2.2567e6 at 373.124 K."""
        self.heat_capacity = float(q.liquid_heat_capacity)
        self.pair_mass = wp.zeros(max(q.capacity, 1) * PAIRS, dtype=wp.float64, device=dev)
        self.cell_boiled = wp.zeros(tuple(x.shape), dtype=wp.float64, device=dev)
        """Cumulative water [kg] that boiled into each air cell (also counted in ``cell_evaporated``)."""

    def step(self, x: Any) -> None:
        """Launches only (graph-capturable): the estimate, then evaporation's transfer with L = 0."""
        L, q, a = x.launcher, x.liquid, x.air_view
        L.launch(
            PHASE,
            boil_estimate,
            q.capacity,
            [
                x.particle_pair_cell,
                x.particle_pair_weight,
                q.particle_mass,
                q.particle_active,
                wp.float64(self.heat_capacity),
                wp.float64(self.t_boil),
                wp.float64(self.latent),
                a,
                q.particle_temperature,
                self.pair_mass,
                self.cell_boiled,
            ],
        )
        L.launch(
            PHASE,
            particle_evaporation_apply,
            q.capacity,
            [
                x.particle_pair_cell,
                self.pair_mass,
                wp.float64(self.heat_capacity),
                0,  # no latent cooling there: boil_estimate has set T_i = T_b
                a,
                q.particle_mass,
                q.particle_temperature,
                q.particle_v,
                q.particle_area,
                q.particle_active,
                x.cell_evaporated,
            ],
        )

    def diagnostics(self, x: Any) -> dict[str, float]:
        q = x.liquid
        active = q.particle_active.numpy() != 0
        hot = q.particle_temperature.numpy()[active].astype(np.float64) > self.t_boil
        return {
            "boiled_mass_total": float(np.sum(self.cell_boiled.numpy(), dtype=np.float64)),
            "superheated_particle_count": float(np.count_nonzero(hot)),
        }


VARIABLES: dict[str, dict[str, str]] = {
    "boiled_mass_total": {
        "units": "kg",
        "long_name": "cumulative water boiled into the air (part of the evaporated water)",
    },
    "superheated_particle_count": {
        "units": "1",
        "long_name": "active liquid particles above the boiling point (only those touching no air cell)",
    },
}
