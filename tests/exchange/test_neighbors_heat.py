"""Neighbourhoods (§4.4) and particle <-> cell heat (Eqs. 13-15): weights, conservation, stability."""

from __future__ import annotations

import numpy as np
import warp as wp

from hpcevap.constants import AIR_CONDUCTIVITY, AIR_DENSITY, AIR_HEAT_CAPACITY, WATER_CONDUCTIVITY
from hpcevap.exchange.cells import apply_cell_heat
from hpcevap.exchange.heat import heat_conductance, heat_flux
from hpcevap.exchange.neighbors import PAIRS, mask_static_pairs, particle_cell_pairs, static_stencil

from .synthetic import DEVICE, f32, f64, i32, make_grid, pairs_for, vec3


def test_trilinear_weights_reproduce_linear_field_and_skip_non_air():
    rng = np.random.default_rng(1)
    grid = make_grid((4, 4, 4), h=0.01)
    x = rng.uniform(0.005, 0.035, (50, 3))  # inside the cell-centre hull: full stencils
    pc, pw = pairs_for(grid, x)
    cells, w = pc.numpy().reshape(-1, PAIRS), pw.numpy().reshape(-1, PAIRS)
    centres = (np.stack(np.unravel_index(np.maximum(cells, 0), (4, 4, 4)), axis=-1) + 0.5) * 0.01
    # Trilinear interpolation is exact for a linear field: sum_c alpha_c x_c = x (float32 positions: 1e-6 m).
    np.testing.assert_allclose(np.einsum("pk,pkd->pd", w, centres), x, atol=1e-6)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=1e-14)
    # Mark half the grid solid: those cells vanish from every stencil, the rest renormalise to 1.
    flags = np.zeros((4, 4, 4), dtype=np.int32)
    flags[:2] = 1
    grid = make_grid((4, 4, 4), h=0.01, flags=flags)
    pc, pw = pairs_for(grid, x)
    cells, w = pc.numpy().reshape(-1, PAIRS), pw.numpy().reshape(-1, PAIRS)
    ii = np.unravel_index(np.maximum(cells, 0), (4, 4, 4))[0]
    assert np.all((cells < 0) | (ii >= 2))
    touching = (cells >= 0).any(axis=1)
    np.testing.assert_allclose(w[touching].sum(axis=1), 1.0, rtol=1e-14)
    assert np.all(w[~touching] == 0.0)


def test_particles_deep_in_the_liquid_skip_the_fallback_search_and_nothing_else_changes():
    """``mark_air_near`` lets a particle whose 8 stencil cells have no air within one cell skip the 4 x 4 x 4
    fallback search, which could find none: the pairs are the same to the bit as with the search done for
    every particle. A 10^3 grid whose inner 6^3 is liquid (2) with a few solid cells, particles everywhere
    in the domain: some at the surface fall back, the deep ones skip."""
    rng = np.random.default_rng(4)
    shape = (10, 10, 10)
    flags = np.zeros(shape, dtype=np.int32)
    flags[2:8, 2:8, 2:8] = 2
    flags[rng.random(shape) < 0.05] = 1
    grid = make_grid(shape, h=0.01, flags=flags)
    x = rng.uniform(0.0, 0.1, (3000, 3))
    view = grid.view()
    out = []
    for near in (None, np.ones(shape, dtype=np.int32)):
        if near is None:
            pc, pw = pairs_for(grid, x)
        else:
            pc = wp.zeros(len(x) * PAIRS, dtype=wp.int32, device=DEVICE)
            pw = wp.zeros(len(x) * PAIRS, dtype=wp.float64, device=DEVICE)
            inputs = [vec3(x), i32(np.ones(len(x))), view, i32(near), pc, pw]
            wp.launch(particle_cell_pairs, dim=len(x), inputs=inputs, device=DEVICE)
        out.append((pc.numpy(), pw.numpy()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    cells = out[0][0].reshape(-1, PAIRS)
    g = np.floor(x / 0.01 - 0.5).astype(int)
    stencil_air = np.zeros(len(x), bool)
    for d in np.ndindex(2, 2, 2):
        c = g + np.array(d)
        inside = np.all((c >= 0) & (c < 10), axis=1)
        cc = np.clip(c, 0, 9)
        stencil_air |= inside & (flags[cc[:, 0], cc[:, 1], cc[:, 2]] == 0)
    fell_back = ~stencil_air & (cells >= 0).any(axis=1)
    deep = np.all((x > 0.035) & (x < 0.065), axis=1)
    assert fell_back.sum() > 20 and deep.sum() > 20 and np.all(cells[deep] == -1)


def test_static_stencil_falls_back_one_cell_out_along_the_normal():
    flags = np.zeros((3, 3, 3), dtype=np.int32)
    flags[:, :, :2] = 1  # a solid floor two cells thick; a texel on its top face at z = 0.02 m
    grid = make_grid((3, 3, 3), h=0.01, flags=flags)
    x = np.array([[0.015, 0.015, 0.012]])
    cells, weights = static_stencil(x, np.array([[0.0, 0.0, 1.0]]), (0, 0, 0), 0.01, (3, 3, 3))
    pc = wp.zeros(PAIRS, dtype=wp.int32, device=DEVICE)
    pw = wp.zeros(PAIRS, dtype=wp.float64, device=DEVICE)
    wp.launch(
        mask_static_pairs,
        dim=1,
        inputs=[i32(cells), f64(weights), grid.view(), pc, pw],
        device=DEVICE,
    )
    c = pc.numpy()
    assert np.all(np.unravel_index(c[c >= 0], (3, 3, 3))[2] == 2)  # only the air layer
    np.testing.assert_allclose(pw.numpy().sum(), 1.0, rtol=1e-14)


def run_heat(grid, x, temps, mass, area, fixed, dt):
    n = len(x)
    pc, pw = pairs_for(grid, x)
    g = wp.zeros(n * PAIRS, dtype=wp.float64, device=DEVICE)
    q = wp.zeros(n * PAIRS, dtype=wp.float64, device=DEVICE)
    cell_g = wp.zeros(grid.shape, dtype=wp.float64, device=DEVICE)
    cell_q = wp.zeros(grid.shape, dtype=wp.float64, device=DEVICE)
    t = f32(temps)
    c_cell = AIR_DENSITY * grid.volume * AIR_HEAT_CAPACITY
    wp.launch(
        heat_conductance,
        dim=n,
        inputs=[
            pc,
            pw,
            vec3(x),
            f32(area),
            f32(np.full(n, WATER_CONDUCTIVITY)),
            5e-4,
            5e-4,
            grid.h
            / 2,  # a fixed air-side length (heat_length_m); test_conduction_length.py tests the geometric one
            AIR_CONDUCTIVITY,
            grid.view(),
            g,
            cell_g,
        ],
        device=DEVICE,
    )
    wp.launch(
        heat_flux,
        dim=n,
        inputs=[
            pc,
            g,
            cell_g,
            wp.float64(c_cell),
            f64(mass),
            f32(np.full(n, 4182.0)),
            i32(fixed),
            dt,
            grid.view(),
            t,
            q,
            cell_q,
        ],
        device=DEVICE,
    )
    cell_sum = cell_q.numpy().copy()  # apply_cell_heat clears the sums after applying them
    wp.launch(
        apply_cell_heat,
        dim=grid.shape,
        inputs=[cell_q, grid.cell_temperature, wp.float64(c_cell)],
        device=DEVICE,
    )
    return t.numpy().astype(np.float64), q.numpy(), cell_sum, c_cell


def test_heat_is_conserved_flows_hot_to_cold_and_never_overshoots():
    rng = np.random.default_rng(2)
    n = 40
    x = rng.uniform(0.0, 0.03, (n, 3))
    mass = rng.uniform(1e-7, 2e-7, n)
    area = rng.uniform(1e-6, 3e-6, n)
    temps = rng.uniform(280.0, 360.0, n)
    for dt in (1e-3, 1e6):  # an ordinary step and an absurd one: the exponential decay keeps both bounded
        grid = make_grid((3, 3, 3), rng=np.random.default_rng(3))
        t_cell0 = grid.cell_temperature.numpy().astype(np.float64)
        t_new, q, cell_q, c_cell = run_heat(grid, x, temps, mass, area, np.zeros(n), dt)
        # Each Q is applied once with opposite signs: sum over pairs = -sum over cells to float64 round-off.
        assert abs(q.sum() + cell_q.sum()) <= 1e-12 * np.abs(q).sum()
        # Sum m C T (particles) + rho V C T (cells) is unchanged. Temperatures are float32 (ulp 3e-5 K at
        # 300 K), so the bound is the float32 rounding of every temperature times its heat capacity.
        h0 = (mass * 4182.0 * temps.astype(np.float32)).sum() + c_cell * t_cell0.sum()
        h1 = (mass * 4182.0 * t_new).sum() + c_cell * grid.cell_temperature.numpy().astype(np.float64).sum()
        ulp = 3.1e-5 * ((mass * 4182.0).sum() + c_cell * t_cell0.size)
        assert abs(h1 - h0) <= ulp
        # Heat flows from hot to cold: a particle hotter than every cell around it only loses heat.
        pc, _ = pairs_for(grid, x)
        hottest = t_cell0.max()
        assert np.all(q.reshape(n, PAIRS).sum(axis=1)[temps > hottest] < 0.0)
        # Max principle: nothing leaves the range of the initial temperatures (no overshoot, any dt).
        lo, hi = min(temps.min(), t_cell0.min()), max(temps.max(), t_cell0.max())
        t_cell1 = grid.cell_temperature.numpy()
        assert t_new.min() >= lo - 1e-3 and t_new.max() <= hi + 1e-3
        assert t_cell1.min() >= lo - 1e-3 and t_cell1.max() <= hi + 1e-3


def test_heat_relaxes_one_pair_to_the_analytic_exponential():
    # One particle in the centre of one air cell of a 1x1x1 grid: dT/dt = -G (1/C_p + 1/C_c) dT, exactly.
    grid = make_grid((1, 1, 1), h=0.01, temperature=293.15)
    x = np.array([[0.005, 0.005, 0.005]])
    m, a, dt = np.array([1e-6]), np.array([2e-5]), 0.5
    t_new, q, _, c_cell = run_heat(grid, x, [353.15], m, a, [0], dt)
    g = a[0] / (5e-4 / WATER_CONDUCTIVITY + 0.005 / AIR_CONDUCTIVITY)
    c_p = m[0] * 4182.0
    lam = g * (1 / c_p + 1 / c_cell)
    q_exact = g * (293.15 - 353.15) * (1 - np.exp(-lam * dt)) / lam
    np.testing.assert_allclose(q.sum(), q_exact, rtol=1e-6)  # float32 input temperatures
    assert t_new[0] < 353.15 and grid.cell_temperature.numpy()[0, 0, 0] > 293.15


def test_fixed_temperature_rigid_heats_the_air_and_stays_put():
    grid = make_grid((2, 2, 2), h=0.01, temperature=293.15)
    x = np.array([[0.01, 0.01, 0.01]])
    t_new, q, _, c_cell = run_heat(grid, x, [423.15], [1e-3], [1e-4], [1], 1e9)
    assert t_new[0] == np.float32(423.15)
    # With a reservoir and a huge dt the cells reach the plate temperature and not beyond (float32).
    np.testing.assert_allclose(grid.cell_temperature.numpy(), 423.15, atol=1e-3)
