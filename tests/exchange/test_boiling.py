"""Boiling (hpcevap.exchange.boiling): liquid above T_boil turns its excess heat into vapour, conserving water
and energy; a drop on the 150 degC plate of drop_notex is held at the boiling point."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hpcevap import thermo
from hpcevap.config import load_scene
from hpcevap.exchange.boiling import Boiling
from hpcevap.exchange.evaporation import particle_evaporation_apply
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.launch import KernelLauncher
from hpcevap.model import Model

from .scenes import SCENES, TEST_RESOLUTION
from .synthetic import DEVICE, f32, f64, i32, make_grid, pairs_for, vec3

C_WATER = 4182.0
FLOAT32_ULP_373K = 2.0**-15  # spacing of float32 numbers between 256 and 512 K: 3.05e-5 K


def synthetic_exchange(mass, temps, active, unpaired=()):
    """The few attributes Boiling reads of an ExchangeSystem, on a 2 x 2 x 2 air grid."""
    n = len(mass)
    grid = make_grid((2, 2, 2), h=0.01, vapor=1e-9)
    rng = np.random.default_rng(3)
    x = rng.uniform(0.004, 0.016, (n, 3))
    pc, pw = pairs_for(grid, x)
    w = pw.numpy().reshape(n, PAIRS)
    w[list(unpaired)] = 0.0  # a particle whose pairs hold no air cell
    pw.assign(w.reshape(-1))
    liquid = SimpleNamespace(
        capacity=n,
        liquid_heat_capacity=C_WATER,
        particle_mass=f64(mass),
        particle_temperature=f32(temps),
        particle_active=i32(active),
        particle_v=vec3(np.ones((n, 3))),
        particle_area=f32(np.full(n, 1e-5)),
    )
    ex = SimpleNamespace(
        liquid=liquid,
        device=DEVICE,
        shape=grid.shape,
        launcher=KernelLauncher(DEVICE),
        air_view=grid.view(),
        particle_pair_cell=pc,
        particle_pair_weight=pw,
        cell_evaporated=f64(np.zeros(grid.shape)),
    )
    return ex, grid


def test_boil_step_turns_the_excess_heat_into_vapour():
    probe = Boiling(synthetic_exchange([1e-6], [300.0], [1])[0], "iapws")
    t_b, lat = probe.t_boil, probe.latent
    assert t_b <= thermo.boiling_temperature("iapws") < t_b + FLOAT32_ULP_373K  # float32, rounded down
    assert lat == pytest.approx(thermo.latent_heat_vaporization(373.124), rel=1e-6)
    # below, just above, well above, so far above that the whole particle boils (T - T_b > L / C = 540 K),
    # inactive, touching no air
    temps = np.array([350.0, t_b + 0.5, t_b + 20.0, t_b + 600.0, t_b + 5.0, t_b + 5.0], dtype=np.float32)
    mass = np.array([1e-6, 2e-6, 1e-6, 1e-6, 1e-6, 1e-6])
    active = np.array([1, 1, 1, 1, 0, 1])
    ex, grid = synthetic_exchange(mass, temps, active, unpaired=[5])
    b = Boiling(ex, "iapws")
    water0 = mass.sum() + grid.cell_vapor.numpy().sum()
    b.step(ex)
    q = ex.liquid
    m1, t1 = q.particle_mass.numpy(), q.particle_temperature.numpy().astype(np.float64)
    dm = mass - m1
    t0 = temps.astype(np.float64)
    expected = mass * C_WATER * (t0 - t_b) / lat
    np.testing.assert_allclose(dm[1:3], expected[1:3], rtol=1e-12)
    assert np.all(t1[1:3] == t_b)
    # Energy of the numbers kept: m C T = m' C T_b + dm (C T_b + L(T_b)).
    np.testing.assert_allclose(
        mass[1:3] * C_WATER * t0[1:3], m1[1:3] * C_WATER * t_b + dm[1:3] * (C_WATER * t_b + lat), rtol=1e-14
    )
    # Capped at the particle's mass, emptied and deactivated by evaporation's own apply path.
    assert m1[3] == 0.0 and q.particle_active.numpy()[3] == 0 and q.particle_area.numpy()[3] == 0.0
    # Untouched: below T_b, inactive, no air cell.
    for i in (0, 4, 5):
        assert m1[i] == mass[i] and t1[i] == t0[i]
    # Water: every kg the particles lost is in the cells, once; tallied as boiled and as evaporated.
    vapour = grid.cell_vapor.numpy().sum()
    assert abs(m1.sum() + vapour - water0) <= 1e-15 * water0
    boiled = b.cell_boiled.numpy().sum()
    assert boiled == pytest.approx(dm.sum(), rel=1e-14)
    assert ex.cell_evaporated.numpy().sum() == pytest.approx(boiled, rel=1e-14)
    assert ex.launcher.counts["exchange.boil"] == 2


def drop_model(*extra: str) -> Model:
    return Model.from_scene(
        load_scene(SCENES / "drop_notex.toml", [*TEST_RESOLUTION["drop_notex"], *extra]), DEVICE
    )


@pytest.mark.parametrize("off", ["exchange.evaporation=false", "exchange.latent_heat=false"])
def test_boiling_launches_only_with_liquid_evaporation_and_latent_heat(off):
    model = drop_model(off)
    assert model.exchange.boiling is None and "exchange.boil" not in model.exchange.phases
    model.exchange.step(0.004)
    assert model.launcher.count("exchange.boil") == 0
    d = model.exchange.diagnostics()
    assert "boiled_mass_total" not in d and "cell_boiled" not in model.exchange.checkpoint_arrays()


def test_drop_on_the_hot_plate_is_held_at_the_boiling_point():
    """drop_notex at test resolution (142 particles of 1 mm, 16^3 cells, plate fixed at 423.15 K), the drop
    started just below T_b so that it reaches it within the test: 200 steps of 4 ms. Removal of light
    particles is off (it pays part of its latent heat from the air: a different account); merges and
    redistribution conserve m C T and stay on.

    Energy of the liquid, E = sum m C T: heat in (from the plate by Eq. 9 conduction in the liquid step, and
    from the air by Eqs. 13-15) = change of E + the enthalpy the vapour took, sum dm (C T + L), with T and L
    those of each transfer (Eq. 12: the particle's T before the transfer and L at that T; boiling: T_b and
    L(T_b)). The air gets the vapour mass and no heat, as the model defines it.
    Tolerance: particle temperatures are float32; each step rounds a particle's T at most 4 times (liquid
    conduction, air heat, Eq. 12 cooling, a merge), each by <= m C T 2^-24."""
    model = drop_model("liquid.blocks.0.temperature_K=372.5", "exchange.removal_weight=0.0")
    q, x, air = model.liquid, model.exchange, model.air
    c, dt, steps = q.liquid_heat_capacity, model.scene.config.time.dt_s, 200
    t_b = x.boiling.t_boil
    assert "exchange.boil" in x.phases

    vapour_enthalpy = {"exchange.particle_evaporation": 0.0, "exchange.boil": 0.0}
    launch = model.launcher.launch

    def counting_launch(phase, kernel, dim, inputs, *args, **kwargs):
        if kernel is not particle_evaporation_apply:
            return launch(phase, kernel, dim, inputs, *args, **kwargs)
        m0 = q.particle_mass.numpy().copy()
        t0 = q.particle_temperature.numpy().astype(np.float64)  # boiling has set T_b already
        launch(phase, kernel, dim, inputs, *args, **kwargs)
        if phase == "exchange.particle_evaporation":  # L at each particle's T before the transfer
            lat = thermo.latent_heat_vaporization(t0.astype(np.float32).astype(np.float64))
        else:
            lat = x.boiling.latent
        vapour_enthalpy[phase] += float(np.sum((m0 - q.particle_mass.numpy()) * (c * t0 + lat)))

    model.launcher.launch = counting_launch

    def energy() -> float:
        return float(np.sum(q.particle_mass.numpy() * c * q.particle_temperature.numpy().astype(np.float64)))

    def water() -> float:  # vapour, liquid and the fog the boiled vapour makes in the cells above the drop
        return air.water_mass() + q.water_mass() + sum(s.water_mass() for s in model.extra)

    w0, e0 = water(), energy()
    n0 = int(np.count_nonzero(q.particle_active.numpy()))
    from_plate = from_air = 0.0
    hottest, mass_error, unpaired_hot = 0.0, 0.0, 0
    for _ in range(steps):
        e = energy()
        q.step(dt)
        from_plate += energy() - e  # liquid-liquid conduction sums to zero (P_ij = -P_ji)
        for system in model.systems[1:]:
            system.step(dt)
        from_air += float(np.sum(x.particle_pair_heat.numpy()))
        act = q.particle_active.numpy() != 0
        paired = x.particle_pair_weight.numpy().reshape(-1, PAIRS).sum(axis=1) > 0.0
        t = q.particle_temperature.numpy().astype(np.float64)
        hottest = max(hottest, t[act & paired].max())
        unpaired_hot = int(np.count_nonzero(act & ~paired & (t > t_b)))
        assert x.diagnostics()["superheated_particle_count"] == unpaired_hot
        mass_error = max(mass_error, abs(water() - w0) / w0)

    d = x.diagnostics()
    boiled, evaporated = d["boiled_mass_total"], d["evaporated_mass_total"]
    # It boils (measured: 1.5e-6 kg boiled, 2.8e-6 kg by Eq. 12, of 1.39e-4 kg of drop; heat in 4.05 J).
    assert boiled > 1e-7 and evaporated > boiled
    assert hottest <= t_b + FLOAT32_ULP_373K  # a merge of two particles at T_b may round up one ulp
    assert mass_error < 1e-14  # float64 round-off of the sums (measured 5e-16)
    heat_in = from_plate + from_air
    change = energy() - e0
    out = vapour_enthalpy["exchange.particle_evaporation"] + vapour_enthalpy["exchange.boil"]
    tol = 4 * steps * n0 * q.base_mass * c * t_b * 2.0**-24
    assert heat_in > 1.0  # J: the plate heats the drop
    assert abs(heat_in - (change + out)) <= tol, (heat_in, change, out, tol)
