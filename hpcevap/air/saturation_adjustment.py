"""Bulk condensation of supersaturated air into cell condensate (fog) by saturation adjustment.

The paper condenses water only on surfaces (§6: "evaporation and condensation only take place at rigid and
liquid surfaces"), so air that is cooled below its dew point, or fed by a surface hotter than itself, holds
any amount of vapour: a 90 degC pool in a 20 degC box reached a mean relative humidity of 3.66 (issue 9).
Here every air cell is brought back to saturation at the end of each step, the standard warm-cloud
"all-or-nothing" saturation adjustment (Kessler 1969, Meteor. Monogr. 10(32); Soong & Ogura 1973,
J. Atmos. Sci. 30, 879): vapour above saturation becomes condensate held in the cell (fog, ``cell_fog``
[kg], float64), releasing its
latent heat into the cell's air; fog in a sub-saturated cell evaporates again, taking the latent heat back,
until the cell is saturated or the fog is gone. Condensate is in equilibrium with the vapour (no
supersaturation, no droplet growth law): the time scale of droplet growth in fog, seconds, is shorter than
what the coarse air grid resolves.

Per air cell, with m_v vapour, m_f fog, T_0 the temperature before the adjustment, C = rho_air c_p V_c the
heat capacity of the cell's air (as everywhere in the air and the exchange, ``exchange/cells.py``) and
L_0 = L(T_0) (Clausius-Clapeyron on the IAPWS 1992 saturation equations, ``thermo.latent_heat_vaporization``):
the condensed mass d (negative: evaporated fog) solves

    f(d) = m_v - d - m_sat(T_0 + L_0 d / C) = 0,    m_sat(T) = p_sat(T) V_c / (R_w T)   (Eq. 10 in kelvin),

with p_sat the scene's saturation formula (the bare formula, as the relative humidity uses). Because latent
heat changes T and p_sat(T) with it, d is found by Newton's method on f: f' = -1 - m_sat'(T) L_0 / C < 0, and
m_sat is convex in T, so f is concave and decreasing; from d = 0 the iterates reach the root from above
after at most the first step and converge quadratically (the first step cannot exceed m_v - m_sat(T_0), so
the vapour stays positive). Where the root lies below -m_f the fog evaporates completely (d = -m_f).
L_0 is held at T_0 for the step, so the energy exchanged is one float64 number E = L_0 d: the vapour loses
d, the fog gains d, the air gains E (T = T_0 + E / C); ``tallies[2]`` (``fog_latent_heat_released``) sums E
in float64. A cycle condensing and re-evaporating at one temperature returns exactly what it took.

Fog is carried with the air: ``AirSystem``'s scalar advection moves it in the same conservative, bounded,
positive flux form and sub-steps as the vapour (``advection.py``), and fog leaving through open faces is
booked into ``boundary_inflow`` as vapour is, so the water budget (vapour + liquid + texel water + fog)
closes to round-off. It does not diffuse (droplets' Brownian diffusivity is ~1e-11 m2 s-1) and does not
settle (a 10 um droplet falls at ~3 mm s-1; not modelled), and it does not rain out.

Only air cells are adjusted; the vapour and fog frozen in a solid or liquid cell wait as the vapour does
(``air/system.py``). Cells colder than the triple point or above the critical point are left alone (the
saturation formulas do not hold there; the physical-bound monitors report such temperatures).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import warp as wp
import xarray as xr

from hpcevap.air.grid import AIR
from hpcevap.config import LoadedScene
from hpcevap.constants import R_WATER_VAPOR
from hpcevap.launch import KernelLauncher
from hpcevap.system import System
from hpcevap.thermo import (
    FORMULA_ID,
    FORMULA_TEMPERATURE_RANGE_K,
    wp_latent_heat_vaporization,
    wp_saturation_vapor_pressure_bare,
)

NEWTON_ITERATIONS = 12
"""Upper bound on Newton steps per cell; a cell stops when a step changes d by < 1e-14 of its water."""


@wp.func
def saturation_mass(temperature_K: wp.float64, volume: wp.float64, formula_id: int) -> wp.float64:
    """m_sat = p_sat(T) V / (R_w T) [kg]: the vapour a cell holds at saturation (Eq. 10 solved for m)."""
    p = wp_saturation_vapor_pressure_bare(temperature_K, formula_id)
    return p * volume / (wp.float64(R_WATER_VAPOR) * temperature_K)


@wp.func
def adjustment(
    vapor: wp.float64,
    fog: wp.float64,
    temperature_K: wp.float64,
    volume: wp.float64,
    heat_capacity: wp.float64,
    formula_id: int,
) -> wp.vec2d:
    """(d, L_0): the mass d [kg] that condenses (d < 0: fog that evaporates) so that the cell ends saturated
    or without fog, and the latent heat L_0 = L(T_0) [J kg-1] it is paid at (module docstring)."""
    latent = wp_latent_heat_vaporization(temperature_K)
    k = latent / heat_capacity  # K per kg condensed
    d = wp.float64(0.0)
    excess = vapor - saturation_mass(temperature_K, volume, formula_id)
    if excess <= wp.float64(0.0) and fog <= wp.float64(0.0):
        return wp.vec2d(d, latent)
    if excess < wp.float64(0.0):
        # sub-saturated with fog: does evaporating all of it still leave the cell below saturation?
        t_dry = temperature_K - k * fog
        if vapor + fog <= saturation_mass(t_dry, volume, formula_id):
            return wp.vec2d(-fog, latent)
    scale = vapor + fog
    for _ in range(NEWTON_ITERATIONS):
        t = temperature_K + k * d
        ms = saturation_mass(t, volume, formula_id)
        # d m_sat / dT as a centred difference (+-1 mK) of m_sat itself, for either formula: its ~1e-7
        # relative error only slows the last digits of Newton, the root is that of f
        dt_fd = wp.float64(1.0e-3)
        dms = (
            saturation_mass(t + dt_fd, volume, formula_id) - saturation_mass(t - dt_fd, volume, formula_id)
        ) / (wp.float64(2.0) * dt_fd)
        f = vapor - d - ms
        step = f / (wp.float64(1.0) + dms * k)
        d = d + step
        if wp.abs(step) <= wp.float64(1.0e-14) * scale:
            break
    d = wp.min(wp.max(d, -fog), vapor)
    return wp.vec2d(d, latent)


@wp.kernel
def saturation_adjustment_kernel(
    cell_flag: wp.array3d(dtype=wp.int32),
    volume: wp.float64,
    heat_capacity: wp.float64,
    formula_id: int,
    t_min: wp.float64,
    t_max: wp.float64,
    cell_vapor: wp.array3d(dtype=wp.float64),
    cell_fog: wp.array3d(dtype=wp.float64),
    cell_temperature: wp.array3d(dtype=wp.float32),
    tallies: wp.array(dtype=wp.float64),
):
    """One fused pass over the cells: Newton on f(d), then d out of the vapour, into the fog, and L_0 d into
    the air, the same float64 numbers once; tallies += (condensed, evaporated, latent heat released)."""
    i, j, k = wp.tid()
    if cell_flag[i, j, k] != AIR:
        return
    t0 = wp.float64(cell_temperature[i, j, k])
    if not (t0 >= t_min and t0 < t_max):
        return
    vapor = cell_vapor[i, j, k]
    fog = cell_fog[i, j, k]
    r = adjustment(vapor, fog, t0, volume, heat_capacity, formula_id)
    d = r[0]
    if d == wp.float64(0.0):
        return
    energy = r[1] * d  # J released into the air (negative: taken from it)
    cell_vapor[i, j, k] = vapor - d
    cell_fog[i, j, k] = fog + d
    cell_temperature[i, j, k] = wp.float32(t0 + energy / heat_capacity)
    if d > wp.float64(0.0):
        wp.atomic_add(tallies, 0, d)
    else:
        wp.atomic_add(tallies, 1, -d)
    wp.atomic_add(tallies, 2, energy)


class SaturationAdjustment(System):
    """Fog: cell condensate of supersaturated air, a fourth water reservoir (``fog_water_mass``)."""

    name: ClassVar[str] = "fog"
    phases: ClassVar[tuple[str, ...]] = ("fog.saturation_adjustment",)
    budget_variable: ClassVar[str | None] = "fog_water_mass"
    variables: ClassVar[dict[str, dict[str, str]]] = {  # fog_water_mass: output.variables.BUDGET_VARIABLES
        "fog_condensed_mass": {
            "units": "kg",
            "long_name": "cumulative vapour turned into fog by saturation adjustment",
        },
        "fog_evaporated_mass": {
            "units": "kg",
            "long_name": "cumulative fog evaporated back into vapour by saturation adjustment",
        },
        "fog_latent_heat_released": {
            "units": "J",
            "long_name": "cumulative latent heat the saturation adjustment put into the air (net)",
        },
        "fog_density_max": {
            "units": "kg m-3",
            "long_name": "largest fog (condensate) density of a cell",
            "standard_name": "mass_concentration_of_cloud_liquid_water_in_air",
        },
    }

    def __init__(self, scene: LoadedScene, launcher: KernelLauncher, air: Any) -> None:
        super().__init__(launcher)
        self.air = air
        dev = self.device
        self.cell_fog = wp.zeros(air.shape, dtype=wp.float64, device=dev)
        self.tallies = wp.zeros(3, dtype=wp.float64, device=dev)
        """[condensed, evaporated, latent heat released] since the start of the run (float64)."""
        self.heat_capacity = air.air_density * air.air_heat_capacity * air.cell_volume  # J K-1 per cell
        self.formula_id = FORMULA_ID[air.formula]
        nozzles = max(len(air.cfg.inflow), 1)
        self.nozzle_fog = wp.zeros(nozzles, dtype=wp.float64, device=dev)  # inflow and ambient air are clear
        air.advection.carry(self.cell_fog, self.nozzle_fog, 0.0)

    def step(self, dt: float) -> None:
        air = self.air
        self.launcher.launch(
            "fog.saturation_adjustment",
            saturation_adjustment_kernel,
            air.shape,
            [
                air.cell_flag,
                wp.float64(air.cell_volume),
                wp.float64(self.heat_capacity),
                self.formula_id,
                wp.float64(FORMULA_TEMPERATURE_RANGE_K[0]),
                wp.float64(FORMULA_TEMPERATURE_RANGE_K[1]),
                air.cell_vapor,
                self.cell_fog,
                air.cell_temperature,
                self.tallies,
            ],
        )

    def water_mass(self) -> float:
        return float(np.sum(self.cell_fog.numpy(), dtype=np.float64))

    def diagnostics(self) -> dict[str, float]:
        fog = self.cell_fog.numpy()
        t = self.tallies.numpy()
        return {
            "fog_condensed_mass": float(t[0]),
            "fog_evaporated_mass": float(t[1]),
            "fog_latent_heat_released": float(t[2]),
            "fog_density_max": float(fog.max() / self.air.cell_volume),
        }

    def fields(self) -> xr.Dataset:
        g = self.air.geometry
        dims = ("x", "y", "z")
        coords = {
            name: (
                name,
                g.centres(i),
                {"units": "m", "axis": name.upper(), "long_name": f"cell centre {name}"},
            )
            for i, name in enumerate(dims)
        }
        fog = (dims, self.cell_fog.numpy() / self.air.cell_volume, dict(self.variables["fog_density_max"]))
        fog[2]["long_name"] = "fog (condensate) density"
        return xr.Dataset({"fog_density": fog}, coords=coords)

    def checkpoint_arrays(self) -> dict[str, wp.array]:
        return {"cell_fog": self.cell_fog, "tallies": self.tallies}
