"""Particle evaporation (Eqs. 12, 16) and Algorithm 2 (texels <-> cells) on synthetic arrays: exact mass
conservation, reservoir bounds and balance factors, including adversarial time steps."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap import thermo
from hpcevap.constants import R_WATER_VAPOR
from hpcevap.exchange.evaporation import (
    particle_evaporation_apply,
    particle_evaporation_estimate,
    saturation_damping,
    vapor_stiffness,
    vapor_stiffness_per_surfel,
)
from hpcevap.exchange.gather import CellGather, gather_balance, gather_stiffness, gather_update
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.exchange.texture import cell_condensation_factor, texel_estimate_balance, texel_update
from hpcevap.launch import KernelLauncher

from .synthetic import DEVICE, f32, f64, i32, make_grid, pairs_for, vec3

A = wp.float64(thermo.SMITH_A_DEFAULT)
B = wp.float64(thermo.SMITH_B_DEFAULT)
C_WATER = 4182.0


LAW = thermo.evaporation_law("iapws", thermo.SMITH_A_DEFAULT, thermo.SMITH_B_DEFAULT)


def evaporate(grid, x, mass, temps, area, dt, latent=False, damping=True, v=None, device=DEVICE):
    """Eq. 16 estimate, balance and transfer for particles at x with velocities v (default at rest)."""
    n = len(x)
    pc, pw = pairs_for(grid, x, device=device)
    xs = vec3(x, device)
    vs = vec3(np.zeros((n, 3)) if v is None else v, device)
    m, t, ar, act = f64(mass, device), f32(temps, device), f32(area, device), i32(np.ones(n), device)
    phi = wp.zeros(grid.shape, dtype=wp.float64, device=device)
    if damping:
        wp.launch(
            vapor_stiffness,
            dim=n,
            inputs=[pc, pw, xs, vs, ar, t, m, m, 0, grid.view(), LAW, phi],
            device=device,
        )
        wp.launch(
            saturation_damping,
            dim=grid.shape,
            inputs=[grid.cell_temperature, wp.float64(grid.volume), dt, phi],
            device=device,
        )
    pm = wp.zeros(n * PAIRS, dtype=wp.float64, device=device)
    evap = wp.zeros(grid.shape, dtype=wp.float64, device=device)
    wp.launch(
        particle_evaporation_estimate,
        dim=n,
        inputs=[
            pc,
            pw,
            xs,
            vs,
            m,
            t,
            ar,
            act,
            grid.view(),
            LAW,
            phi,
            int(damping),
            wp.float64(C_WATER),
            int(latent),
            dt,
            pm,
        ],
        device=device,
    )
    wp.launch(
        particle_evaporation_apply,
        dim=n,
        inputs=[
            pc,
            pm,
            wp.float64(C_WATER),
            int(latent),
            grid.view(),
            m,
            t,
            vs,
            ar,
            act,
            evap,
        ],
        device=device,
    )
    return m.numpy(), t.numpy().astype(np.float64), pm.numpy(), evap.numpy(), act.numpy()


def test_particle_evaporation_matches_eq12_for_small_dt():
    grid = make_grid((1, 1, 1), h=0.01, vapor=2e-9, temperature=293.15)
    x = np.array([[0.005, 0.005, 0.005]])
    dt = 1e-4
    m, _, pm, evap, _ = evaporate(grid, x, [1e-6], [353.15], [1e-5], dt, damping=False)
    p_c = 2e-9 * R_WATER_VAPOR * np.float32(293.15) / 1e-6
    expected = thermo.smith_rate(
        1e-5, thermo.saturation_vapor_pressure(np.float32(353.15), "iapws"), p_c, 0.0
    )
    np.testing.assert_allclose(pm.sum(), expected * dt, rtol=1e-6)  # float32 temperatures
    assert 1e-6 - m[0] == pytest.approx(pm.sum(), rel=1e-12)
    np.testing.assert_allclose(grid.cell_vapor.numpy()[0, 0, 0], 2e-9 + pm.sum(), rtol=1e-15)


@pytest.mark.parametrize("dt", [1e-3, 1e3, 1e9])
@pytest.mark.parametrize("latent", [False, True])
def test_particle_evaporation_conserves_mass_and_keeps_particles_non_negative(dt, latent):
    rng = np.random.default_rng(4)
    n = 30
    grid = make_grid((3, 3, 3), vapor=1e-9, rng=np.random.default_rng(5))
    x = rng.uniform(0.0, 0.03, (n, 3))
    mass = rng.uniform(0.0, 1e-7, n)
    temps = rng.uniform(290.0, 370.0, n)
    total0 = mass.sum() + grid.cell_vapor.numpy().sum()
    m, t, pm, evap, _ = evaporate(grid, x, mass, temps, rng.uniform(1e-6, 1e-5, n), dt, latent=latent)
    total1 = m.sum() + grid.cell_vapor.numpy().sum()
    assert abs(total1 - total0) <= 1e-14 * total0  # float64 round-off of ~300 additions
    np.testing.assert_allclose(evap.sum(), mass.sum() - m.sum(), rtol=1e-12)
    assert np.all(m >= 0.0) and np.all(grid.cell_vapor.numpy() >= 0.0)
    assert np.all(m <= mass)  # particles only evaporate (condensation goes through the texture, §6.3)
    if latent:
        # Energy: the remaining liquid paid exactly L(T_i) dm at its own temperature (2.45e6 J/kg at 290 K,
        # 2.28e6 at 370 K: a constant L would miss by up to 7 %), and none was cooled below 273.16 K.
        lost = mass - m
        t0 = temps.astype(np.float32).astype(np.float64)
        paid = m * C_WATER * (t0 - t)
        sel = m > 0
        latent_heat = thermo.latent_heat_vaporization(t0)
        np.testing.assert_allclose(paid[sel], latent_heat[sel] * lost[sel], rtol=2e-3, atol=1e-12)
        assert t.min() >= 273.16 - 1e-3


def run_algorithm2(grid, x_t, m_t, m_max, t_t, area, dt, damping=True, device=DEVICE, gather=False):
    """Algorithm 2 (with the stiffness of the damping) on the texels at x_t: the cells' sums pair by pair
    (atomics) or, with ``gather``, by the cell-major gather over the pairs (hpcevap.exchange.gather)."""
    n = len(x_t)
    pc, pw = pairs_for(grid, x_t, device=device)
    g = CellGather(pc.numpy().reshape(n, PAIRS, 1), wp.get_device(device)) if gather else None
    launcher = KernelLauncher(device)
    ny, nz = grid.shape[1:]
    mt, mmax = f64(m_t, device), f64(m_max, device)
    xs, ar, tt = vec3(x_t, device), f32(area, device), f32(t_t, device)
    phi = wp.zeros(grid.shape, dtype=wp.float64, device=device)
    if damping:
        texels = [pc, pw, xs, vec3(np.zeros((n, 3)), device), ar, tt, mt, mmax, 1, grid.view(), LAW]
        if g is None:
            wp.launch(vapor_stiffness, dim=n, inputs=[*texels, phi], device=device)
        else:
            k = wp.zeros(n, dtype=wp.float64, device=device)
            wp.launch(vapor_stiffness_per_surfel, dim=n, inputs=[*texels, k], device=device)
            g.launch(launcher, "exchange.texture", gather_stiffness, [pc, pw, k, ny, nz, phi])
        wp.launch(
            saturation_damping,
            dim=grid.shape,
            inputs=[grid.cell_temperature, wp.float64(grid.volume), dt, phi],
            device=device,
        )
    pe, pcond, pnet = (wp.zeros(n * PAIRS, dtype=wp.float64, device=device) for _ in range(3))
    e_in, c_out, w_c, ev, co = (wp.zeros(grid.shape, dtype=wp.float64, device=device) for _ in range(5))
    wp.launch(
        texel_estimate_balance,
        dim=n,
        inputs=[
            pc,
            pw,
            xs,
            ar,
            tt,
            mt,
            mmax,
            grid.view(),
            LAW,
            phi,
            int(damping),
            dt,
            int(g is None),
            pe,
            pcond,
            e_in,
            c_out,
        ],
        device=device,
    )
    if g is not None:
        g.launch(launcher, "exchange.texture", gather_balance, [pc, pe, pcond, ny, nz, e_in, c_out])
    wp.launch(
        cell_condensation_factor, dim=grid.shape, inputs=[grid.cell_vapor, e_in, c_out, w_c], device=device
    )
    rigid_heat = wp.zeros(1, dtype=wp.float64, device=device)
    wp.launch(
        texel_update,
        dim=n,
        inputs=[
            pc,
            pe,
            pcond,
            w_c,
            mmax,
            i32(np.zeros(n), device),
            tt,
            1,
            int(g is None),
            grid.view(),
            mt,
            pnet,
            ev,
            co,
            rigid_heat,
        ],
        device=device,
    )
    if g is not None:
        g.launch(
            launcher,
            "exchange.texture",
            gather_update,
            [pc, pnet, pe, pcond, w_c, ny, nz, grid.cell_vapor, ev, co],
        )
    return mt.numpy(), w_c.numpy(), ev.numpy(), co.numpy(), rigid_heat.numpy()[0]


@pytest.mark.parametrize("dt", [1e-3, 10.0, 1e9])
@pytest.mark.parametrize("damping", [True, False])
def test_algorithm2_bounds_and_conservation_adversarial(dt, damping):
    rng = np.random.default_rng(6)
    n = 60
    flags = np.zeros((3, 3, 3), dtype=np.int32)
    flags[0, 0, :] = 1
    # Cells from bone dry to supersaturated, texels from 0 to 150 degC, some empty, some full.
    grid = make_grid((3, 3, 3), vapor=2e-8, rng=np.random.default_rng(7), flags=flags)
    x = rng.uniform(0.0, 0.03, (n, 3))
    m_max = rng.uniform(0.0, 1e-8, n)
    m_t = m_max * rng.choice([0.0, 0.3, 1.0], n)
    t_t = rng.uniform(273.2, 423.15, n)
    total0 = m_t.sum() + grid.cell_vapor.numpy().sum()
    m1, w_c, ev, co, latent_net = run_algorithm2(
        grid, x, m_t, m_max, t_t, rng.uniform(1e-5, 1e-4, n), dt, damping
    )
    cells = grid.cell_vapor.numpy()
    total1 = m1.sum() + cells.sum()
    assert abs(total1 - total0) <= 1e-14 * total0  # round-off of a few hundred float64 additions
    assert np.all(m1 >= 0.0) and np.all(m1 <= m_max)  # exact: the ulp clamp in texel_update
    assert np.all(cells >= -1e-15 * total0)  # line 16 bounds the cell to round-off
    assert np.all((w_c >= 0.0) & (w_c <= 1.0))
    # What texels gained is what cells lost; the cumulative tallies agree with it.
    np.testing.assert_allclose(m1.sum() - m_t.sum(), co.sum() - ev.sum(), rtol=1e-9, atol=1e-24)
    # The latent heat handed to the (single) rigid is each texel's net condensed mass times L at that
    # texel's temperature (2.50e6 J/kg at 0 degC to 2.11e6 at 150 degC).
    latent = thermo.latent_heat_vaporization(t_t.astype(np.float32).astype(np.float64))
    np.testing.assert_allclose(latent_net, np.sum(latent * (m1 - m_t)), rtol=1e-9, atol=1e-18)
    if dt >= 10.0:
        # With huge steps some reservoir binds: empty texels, full texels or dry cells.
        assert np.any(m1 == 0.0) or np.any(m1 == m_max) or np.any(w_c < 1.0)


def test_algorithm2_cell_factor_binds_for_a_dry_cell():
    # One cold texel under one supersaturated cell (1400 Pa against p_sat(275 K) = 698 Pa) and a huge dt:
    # condensation is limited by the cell's vapour, which all ends in the texel.
    grid = make_grid((1, 1, 1), h=0.01, vapor=1e-8, temperature=303.15)
    m1, w_c, _, co, _ = run_algorithm2(
        grid, np.array([[0.005, 0.005, 0.005]]), [0.0], [1.0], [275.0], [1e-2], 1e6, damping=False
    )
    assert 0.0 < w_c[0, 0, 0] < 1.0
    np.testing.assert_allclose(m1[0], 1e-8, rtol=1e-12)
    assert grid.cell_vapor.numpy()[0, 0, 0] == pytest.approx(0.0, abs=1e-23)


def test_algorithm2_texel_factors_bind():
    # A hot texel with little water under dry air empties exactly; a cold texel near m_max fills exactly.
    grid = make_grid((1, 1, 1), h=0.01, vapor=0.0, temperature=293.15)
    m1, *_ = run_algorithm2(
        grid, np.array([[0.005] * 3]), [1e-12], [1.0], [350.0], [1e-2], 100.0, damping=False
    )
    assert m1[0] == 0.0
    np.testing.assert_allclose(grid.cell_vapor.numpy()[0, 0, 0], 1e-12, rtol=1e-12)
    grid = make_grid((1, 1, 1), h=0.01, vapor=1e-5, temperature=293.15)
    m1, *_ = run_algorithm2(
        grid, np.array([[0.005] * 3]), [0.9e-7], [1e-7], [275.0], [1e-2], 100.0, damping=False
    )
    assert m1[0] == 1e-7
    np.testing.assert_allclose(grid.cell_vapor.numpy()[0, 0, 0], 1e-5 - 1e-8, rtol=1e-12)


def test_saturation_damping_relaxes_towards_saturation_without_overshoot():
    # A saturating texel pool under one closed cell, huge steps: the cell approaches rho_sat V, not beyond.
    t = 293.15
    sat = thermo.saturation_vapor_density(np.float32(t), "iapws") * 1e-6
    grid = make_grid((1, 1, 1), h=0.01, vapor=0.0, temperature=t)
    history = []
    for _ in range(8):
        m1, *_ = run_algorithm2(grid, np.array([[0.005] * 3]), [1.0], [2.0], [t], [1e-4], 5.0)
        history.append(grid.cell_vapor.numpy()[0, 0, 0] / sat)
    h = np.array(history)
    assert np.all(np.diff(h) > 0.0) and h[-1] <= 1.0 + 1e-6 and h[-1] > 0.5


def test_evaporation_deactivates_the_particles_it_empties():
    # Without latent heat and with a huge dt the balance factor w = 1 empties hot particles over dry air:
    # they must leave the active set (a zero-mass active particle gives 0 / 0 in the merge, Eq. 18).
    grid = make_grid((1, 1, 1), h=0.01, vapor=0.0, temperature=293.15)
    x = np.array([[0.003, 0.005, 0.005], [0.007, 0.005, 0.005]])
    m, _, _, evap, active = evaporate(grid, x, [1e-9, 2e-9], [350.0, 350.0], [1e-5, 1e-5], 1e6, damping=False)
    assert np.all(m == 0.0) and active.tolist() == [0, 0]
    # All of it reached the cell, up to the ulp that w = m / total may leave (clamped on the particle).
    np.testing.assert_allclose([grid.cell_vapor.numpy()[0, 0, 0], evap.sum()], 3e-9, rtol=1e-15)


def test_saturation_damping_counts_only_surfels_that_can_exchange():
    # One cell at 50 % RH (p_c ~ 1170 Pa), 1 m/s wind; p_sat(330 K) ~ 17 kPa > p_c > p_sat(275 K) ~ 700 Pa.
    # Texels: 0 evaporates (a + b|v|), 1 would evaporate but is dry, 2 would condense but is full, 3 condenses
    # (a only). Particles: one evaporates, one is cold (particles never condense, Eq. 16).
    t_air, dt = 293.15, 0.5
    grid = make_grid((1, 1, 1), h=0.01, vapor=8.6e-9, temperature=t_air, wind=1.0)
    x = np.full((4, 3), 0.005)
    area = np.array([1e-4, 2e-4, 3e-4, 4e-4])
    pc, pw = pairs_for(grid, x)
    phi = wp.zeros(grid.shape, dtype=wp.float64, device=DEVICE)
    texel = [vec3(x), vec3(np.zeros((4, 3))), f32(area), f32([330.0, 330.0, 275.0, 275.0])]
    mass = [f64([0.5, 0.0, 1.0, 0.5]), f64([1.0] * 4)]
    wp.launch(vapor_stiffness, 4, inputs=[pc, pw, *texel, *mass, 1, grid.view(), LAW, phi], device=DEVICE)
    particle = [vec3(x[:2]), vec3(np.zeros((2, 3))), f32([5e-4, 6e-4]), f32([330.0, 275.0])]
    pm = f64([1e-9, 1e-9])
    wp.launch(vapor_stiffness, 2, inputs=[pc, pw, *particle, pm, pm, 0, grid.view(), LAW, phi], device=DEVICE)
    a, b = float(A), float(B)
    expected = 1e-4 * (a + b * 1.0) + 4e-4 * a + 5e-4 * (a + b * 1.0)
    np.testing.assert_allclose(phi.numpy()[0, 0, 0], expected, rtol=1e-6)  # float32 areas and wind
    wp.launch(
        saturation_damping,
        grid.shape,
        inputs=[grid.cell_temperature, wp.float64(1e-6), dt, phi],
        device=DEVICE,
    )
    lam = expected * R_WATER_VAPOR * t_air / 1e-6
    np.testing.assert_allclose(phi.numpy()[0, 0, 0], (1 - np.exp(-lam * dt)) / (lam * dt), rtol=1e-6)
