"""The paper's scenes (§8) at test resolution through all their systems: the water budget closes every step,
no reservoir goes negative, no texel exceeds m_max, and each scene shows its physics."""

from __future__ import annotations

import numpy as np
import pytest

from .scenes import relative_humidity, run

ALL = ["drop", "drop_notex", "pool_box", "sca_logo_tex", "sca_logo", "glass"]


@pytest.mark.parametrize("name", ALL)
def test_scene_budget_closes_every_step(name):
    """A water-budget check only, over each scene's first 4 steps at test resolution: mass is conserved and
    no reservoir leaves its bounds. It asserts nothing about what the scene shows; that is in
    test_scene_outcomes.py and the scene tests below."""
    b = run(name, 4)
    # (vapour + liquid + texels + fog - initial - boundary inflow) / total: each transfer is one float64
    # number added to one reservoir and taken from another, and each reservoir is a NumPy (pairwise) float64
    # sum over at most 1e4 cells, texels or particles, so a step leaves a few ulps (~1e-16) of the total;
    # measured <= 4.5e-16 in all six scenes. 1e-12 is about N eps for N = 1e4 (the bound even of a naive
    # sum), so a systematic leak of 3e-13 of the total per step would show.
    assert max(abs(e) for e in b.errors) < 1e-12
    assert min(b.minima) >= 0.0  # no negative cell vapour, particle or texel mass, no texel above m_max
    assert b.model.exchange.phases[0] == "exchange.neighbors"


def test_pool_box_humidity_rises_to_saturation_and_stops():
    # Still air (the flow solver is off: vapour moves by diffusion) so that 5 s steps are legitimate; the
    # saturation damping keeps Algorithm 2 from overshooting.
    still = ["air.solve_flow=false"]
    warm = run("pool_box", 120, still, dt=5.0)
    rh = relative_humidity(warm.model)
    assert np.nanmax(rh) <= 1.0 + 1e-3  # never (noticeably) supersaturated
    assert np.nanmean(rh) > 0.97  # from 5 % to saturated in 10 minutes of 10 cm diffusion
    v = np.array(warm.vapor)
    assert np.all(np.diff(v) >= -1e-18)  # humidity only rises
    late, early = v[-1] - v[-11], v[10] - v[0]
    assert late < 0.1 * early  # and stops: the uptake in the last 50 s is a tenth of the first 50 s
    assert max(abs(e) for e in warm.errors) < 1e-9
    cold = run("pool_box", 10, [*still, "rigid.0.temperature_K=283.15"], dt=5.0)
    assert cold.vapor[-1] - cold.initial < 0.8 * (
        warm.vapor[9] - warm.initial
    )  # p_sat(10 C) / p_sat(20 C) = 0.52


def test_drop_loses_mass_monotonically_and_faster_on_a_hot_plate():
    # 0.2 s (480 adaptive steps of 0.42 ms): the plate has warmed the lowest particles by several kelvin
    # (conduction through a 3 mm drop takes a minute), and p_sat grows ~6 % per kelvin. Measured 1.12x the
    # 20 degC plate's loss (1.38x was measured on a drop that was falling through its plate, issue 8).
    hot = run("drop", 480)
    liq = np.array(hot.liquid)
    assert np.all(np.diff(liq) <= 0.0) and liq[-1] < liq[0]  # only evaporation (no texel emits: no seeds)
    cool = run("drop", 480, ["rigid.0.temperature_K=293.15"])
    lost_hot = hot.model.exchange.diagnostics()["evaporated_mass_total"]
    lost_cool = cool.model.exchange.diagnostics()["evaporated_mass_total"]
    assert lost_hot > 1.02 * lost_cool > 0.0
    assert max(abs(e) for e in hot.errors + cool.errors) < 1e-9


def test_sca_logo_texels_emit_particles_conservatively():
    # The emission mechanics (mass taken from the seed's texels, w <= 1, budget) with pre-filled texels; that
    # the shipped scene emits within its run is measured at paper resolution (docs/scenes.md).
    b = run(
        "sca_logo",
        3,
        ["rigid.0.texture.max_water_mass_kg_m2=2.0", "rigid.0.texture.initial_water_mass_kg_m2=1.5"],
    )
    d = b.model.exchange.diagnostics()
    assert d["particles_emitted_total"] > 0
    q = b.model.liquid
    active = q.particle_active.numpy() == 1
    assert np.all(q.particle_mass.numpy()[active] > 0.0) and np.all(q.particle_mass.numpy()[~active] == 0.0)
    assert np.all(q.particle_mass.numpy() <= q.base_mass * (1 + 1e-12))
    assert max(abs(e) for e in b.errors) < 1e-9 and min(b.minima) >= 0.0


def test_glass_condenses_outside_and_keeps_its_liquid():
    b = run("glass", 10)
    s = b.model.surface
    x, n, mass = s.texel_x.numpy(), s.texel_normal.numpy(), s.texel_mass.numpy()
    radial = x[:, :2] - np.array([0.112, 0.112])
    outward = np.einsum("ij,ij->i", n[:, :2], radial) > 0.0  # outer wall (and nothing inside the liquid)
    r = np.linalg.norm(radial, axis=1)
    outer = outward & (r > 0.029)
    assert mass[outer].sum() > 0.0
    # The inner wall under the liquid is shielded by it. At the 14 mm test cells the air cells just above
    # the liquid surface still reach the top of the inner wall's stencils, so it is not exactly dry; per
    # unit area it must hold clearly less than the outer wall in the stream (measured: 2.5x less).
    area = s.texel_area.numpy()
    inner = (~outward) & (x[:, 2] < 0.0755) & (r < 0.028)
    assert mass[outer].sum() / area[outer].sum() > 1.5 * mass[inner].sum() / area[inner].sum()
    liq = np.array(b.liquid)
    assert abs(liq[-1] - liq[0]) <= 1e-6 * liq[0]  # a cold liquid at rest does not evaporate (§8)
    assert max(abs(e) for e in b.errors) < 1e-9


def test_isolated_light_particle_never_cools_the_air_below_the_bound():
    # The reviewer's case: the drop at test resolution, one particle moved into free air (one cell centre:
    # all its vapour and latent heat would go to one cell) at w = 0.019 < removal_weight. Removing it at once
    # needs L m / (rho c_p V_c) = 600 K of that cell (it used to reach -158 K): it must stay. At w = 1e-5 it
    # needs 0.3 K and goes. Nothing else in this exchange step cools the air (the plate and the drop are at
    # or above the air temperature; evaporating particles pay L themselves), so the air may cool only by the
    # bound REMOVAL_MAX_COOLING_K; float32 temperatures: 1e-4 K.
    from hpcevap.config import load_scene
    from hpcevap.exchange.adjust import REMOVAL_MAX_COOLING_K
    from hpcevap.model import Model

    from .scenes import SCENES, TEST_RESOLUTION

    model = Model.from_scene(load_scene(SCENES / "drop.toml", TEST_RESOLUTION["drop"]), "cpu")
    q, air = model.liquid, model.air
    i = int(np.flatnonzero(q.particle_active.numpy())[0])
    t0 = air.cell_temperature.numpy()[air.cell_flag.numpy() == 0].min()

    def total() -> float:
        return air.water_mass() + q.water_mass() + model.surface.water_mass()

    for w, stays in ((0.019, True), (1e-5, False)):
        x, m, area = q.particle_x.numpy(), q.particle_mass.numpy(), q.particle_area.numpy()
        x[i], m[i], area[i] = (0.02, 0.02, 0.01), w * q.base_mass, 0.0  # isolated: Orthmann area 0
        q.particle_x.assign(x), q.particle_mass.assign(m), q.particle_area.assign(area)
        before = total()
        model.exchange.step(0.004)
        t = air.cell_temperature.numpy()[air.cell_flag.numpy() == 0]
        assert t.min() > 250.0 and t.min() >= t0 - REMOVAL_MAX_COOLING_K - 1e-4
        assert bool(q.particle_active.numpy()[i]) == stays
        if stays:
            assert q.particle_mass.numpy()[i] == w * q.base_mass  # nothing evaporated, nothing deleted
        assert abs(total() - before) <= 1e-14 * before  # float64 round-off of the sums
        assert np.nanmax(relative_humidity(model)) < 1.0


def test_the_light_particle_kernels_run_only_in_steps_with_a_light_particle():
    """``adjust.light_present`` gates the forced merge and the removal on the step's lightest particle: the
    drop at test resolution, all its particles near weight 1, launches none of their kernels; with one
    particle at w = 0.01 (below removal_weight 0.02) it launches them (the gate reads the masses before the
    pairs act, and no pair makes a particle lighter)."""
    from collections import Counter

    from hpcevap.config import load_scene
    from hpcevap.model import Model

    from .scenes import SCENES, TEST_RESOLUTION

    model = Model.from_scene(load_scene(SCENES / "drop.toml", TEST_RESOLUTION["drop"]), "cpu")
    q, x = model.liquid, model.exchange
    launch = x.launcher.launch
    for w in (None, 0.01):
        if w is not None:
            m = q.particle_mass.numpy()
            i = int(np.flatnonzero(q.particle_active.numpy())[len(m) // 4])
            m[i] = w * q.base_mass
            q.particle_mass.assign(m)
        seen: Counter[str] = Counter()

        def spy(phase, kernel, *args, _seen=seen, **kwargs):
            _seen[kernel.key] += 1
            return launch(phase, kernel, *args, **kwargs)

        x.launcher.launch = spy
        try:
            model.exchange.step(0.0004)
        finally:
            x.launcher.launch = launch
        light_kernels = ("choose_receivers", "donate_light_particles", "removal_heat_demand")
        assert all(seen[k] == (0 if w is None else 1) for k in light_kernels), seen
        assert seen["apply_removal_heat"] == 1  # the cells' side is applied every step
        if w is not None:  # its pair (the neighbour most unlike it) shared their mass first: not light now
            assert q.particle_mass.numpy()[i] > 0.4 * q.base_mass
