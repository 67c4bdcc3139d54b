"""Vapour and heat move only with a divergence-free field (system.py projects before the scalar step), so the
humid_channel nozzle switching on at step 1 and a cell of the moving jet turning liquid between steps make no
hot, cold or humid spots: the flux form's maximum principle holds up to the divergence the projection leaves.

Before the reorder the scalars moved with the last projection's field after the BCs had changed it: step 1
reached 390 K from a hottest input of 303.15 K, and a jet cell turning liquid gave 303 -> 354 K upstream and
304 -> 262 K downstream in one step (measured on this 32 x 8 x 8 channel).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from hpcevap.air.system import AirSystem
from tests.air.helpers import make_air


class Bounds:
    """[lo, hi] of temperature and vapour density over the initial air and every inflow (nozzles, ambient
    air entering at open faces). advection.py: each limited stage at nu <= cfl is a convex combination of
    neighbours for a divergence-free field; a leftover divergence d widens the range by a factor
    1 + dt |d| per step, so after steps with sum dt |d| = D the range is [lo e^-D, hi e^D]. Diffusion is
    forward Euler at dt D / h^2 <= 1/12 (a convex combination) or a backward-Euler M-matrix solve (its own
    maximum principle) stopped at ||r|| <= tol ||b||: with A's least eigenvalue >= 1 its error is at most
    tol sqrt(n) max|b| per step. Temperatures are stored in float32:
    one ulp more."""

    def __init__(self, air: AirSystem) -> None:
        self.air = air
        t = air.cell_temperature.numpy().astype(np.float64)
        rho = air.cell_vapor.numpy() / air.cell_volume
        t_in = [n.temperature_K for n in air.cfg.inflow] + [air.ambient_temperature]
        rho_in = list(air.nozzle_vapor_density.numpy()) + [air.ambient_vapor_density]
        self.t = (min(t.min(), *t_in), max(t.max(), *t_in))
        self.rho = (min(rho.min(), *rho_in), max(rho.max(), *rho_in))
        self.divergence = 0.0  # D
        self.steps = 0
        self.worst_t = 0.0  # largest excursion outside [lo, hi] seen [K]

    def step(self, dt: float) -> None:
        air = self.air
        air.step(dt)
        # The faces the scalars just moved with: the step's projection, for the step's cell flags.
        self.divergence += air.max_divergence()
        self.steps += 1
        air_cells = air.cell_flag.numpy() == 0
        t = air.cell_temperature.numpy()[air_cells].astype(np.float64)
        rho = air.cell_vapor.numpy()[air_cells] / air.cell_volume
        self.worst_t = max(self.worst_t, t.max() - self.t[1], self.t[0] - t.min())
        grow = math.exp(self.divergence)
        solve = self.steps * air.cfg.diffusion_tolerance * math.sqrt(air_cells.size)
        t_slack = float(np.spacing(np.float32(self.t[1]))) + solve * self.t[1]
        assert t.max() <= self.t[1] * grow + t_slack, (self.steps, t.max())
        assert t.min() >= self.t[0] / grow - t_slack, (self.steps, t.min())
        assert rho.max() <= self.rho[1] * (grow + solve), (self.steps, rho.max())
        assert rho.min() >= self.rho[0] * (1.0 / grow - solve), (self.steps, rho.min())


def _channel_with_liquid() -> tuple[AirSystem, SimpleNamespace]:
    """humid_channel (32 x 8 x 8) with one liquid particle slot, free at first."""
    base = make_air("humid_channel")
    liquid = SimpleNamespace(
        capacity=1,
        particle_x=wp.zeros(1, dtype=wp.vec3, device="cpu"),
        particle_active=wp.zeros(1, dtype=wp.int32, device="cpu"),
    )
    return AirSystem(base.scene, base.launcher, liquid=liquid), liquid


def test_nozzle_start_is_bounded() -> None:
    air = make_air("humid_channel")
    bounds = Bounds(air)
    for _ in range(20):
        bounds.step(0.02)
    print(f"sum dt|div u| {bounds.divergence:.2e}, worst excursion {bounds.worst_t:.2e} K")
    # The air really moved the nozzle's warm air in (else the bound would hold trivially).
    t = air.cell_temperature.numpy()
    assert t.max() > air.ambient_temperature + 5.0
    # Every diagnostic (advection_substeps, advection_courant, advection_time_fraction included) has the CF
    # metadata that the NetCDF writer needs (interfaces.md).
    from hpcevap.output.variables import BUDGET_VARIABLES

    meta = BUDGET_VARIABLES | air.variables
    d = air.diagnostics()
    assert set(d) <= set(meta) and all("units" in meta[key] for key in d)


def test_jet_cell_turning_liquid_is_bounded() -> None:
    air, liquid = _channel_with_liquid()
    m0 = air.water_mass()
    dt = 0.02
    for _ in range(61):
        air.step(dt)
    bounds = Bounds(air)  # from the spun-up state, so that only the liquid cell is tested here
    # The fastest cell on the nozzle's axis, a few cells downstream: the jet runs through it.
    h = air.cell_size
    j, k = (int(c / h) for c in air.cfg.inflow[0].center_m)
    u = air.face_u.numpy()
    i = 6
    assert 0.5 * (u[i, j, k] + u[i + 1, j, k]) > 0.2  # nu ~ 0.15 per face: what piled up before the fix
    t_up, t_down = air.cell_temperature.numpy()[[i - 1, i + 1], j, k]
    origin = np.asarray(air.geometry.origin)
    for cell in ((i, j, k), (i + 1, j, k)):  # turns liquid, then the liquid moves one cell downstream
        wp.copy(liquid.particle_x, wp.array([origin + (np.array(cell) + 0.5) * h], dtype=wp.vec3))
        liquid.particle_active.fill_(1)
        bounds.step(dt)
        assert air.cell_flag.numpy()[cell] == 2
    liquid.particle_active.fill_(0)  # and leaves: the cell is air again, with the state it kept
    for _ in range(3):
        bounds.step(dt)
    t = air.cell_temperature.numpy()
    print(f"upstream {t_up:.2f} -> {t[i - 1, j, k]:.2f} K, downstream {t_down:.2f} -> {t[i + 1, j, k]:.2f} K")
    print(f"sum dt|div u| {bounds.divergence:.2e}, worst excursion {bounds.worst_t:.2e} K")
    # Liquid cells keep their vapour and nothing is moved into them: the budget still closes to round-off.
    inflow = air.diagnostics()["boundary_water_inflow"]
    assert abs(air.water_mass() - m0 - inflow) <= 1e-12 * air.water_mass()


@pytest.mark.parametrize("device", [d.alias for d in wp.get_devices()])
def test_scalars_moved_together_move_as_each_alone(device: str) -> None:
    """The advection moves all its scalars in the same launches (one thread per scalar and face or cell). A
    further scalar with the vapour's cells, nozzle densities and ambient density must then end equal to the
    vapour to the bit, the vapour and heat of the same run equal those of a run without it to the bit,
    and the booked inflow be the vapour's twice (round-off of the longer sum only): no scalar reads
    another's slot, scratch or weight. humid_channel at dt = 0.02 s: its nozzle blows in through the x_min
    face and air leaves through the open x_max face; at least two sub-steps a step, so that the later ones
    run too. The vapour's diffusion is off: the twin, like the fog, is only advected."""
    knobs = ["air.advection_substeps=2", "air.vapor_diffusivity_m2_s=0"]
    alone = make_air("humid_channel", knobs, device=device)
    both = make_air("humid_channel", knobs, device=device)
    twin = wp.clone(both.cell_vapor)
    both.advection.carry(twin, both.nozzle_vapor_density, both.ambient_vapor_density)
    substeps = 0
    for _ in range(40):
        alone.step(0.02)
        both.step(0.02)
        substeps = max(substeps, both.advection.last()[0])
    assert substeps >= 2
    np.testing.assert_array_equal(twin.numpy(), both.cell_vapor.numpy())
    np.testing.assert_array_equal(both.cell_vapor.numpy(), alone.cell_vapor.numpy())
    np.testing.assert_array_equal(both.cell_temperature.numpy(), alone.cell_temperature.numpy())
    one = alone.inflow_total()
    assert one > 0.0  # the nozzle's vapour came in
    assert both.inflow_total() == pytest.approx(2.0 * one, rel=1e-12, abs=0.0)
