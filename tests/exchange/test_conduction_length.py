"""Particle / rigid <-> air conduction (Eqs. 13-15) over the distance to the cell actually paired, and the
nearest-air-cell fallback of particles whose trilinear stencil holds no air (issue 8).

Fourier's law across two layers in series: Q / dt = A (T_c - T_s) / (r_s / kappa_s + l_air / kappa_air), with
l_air the distance from the surfel's interface to the point y_s = sum_c alpha_sc x_c whose temperature the
paired cells give (hpcevap.exchange.heat). Single columns of cells keep every distance exact."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.constants import AIR_CONDUCTIVITY, AIR_DENSITY, AIR_HEAT_CAPACITY, WATER_CONDUCTIVITY
from hpcevap.exchange.heat import heat_conductance, heat_flux
from hpcevap.exchange.neighbors import (
    PAIRS,
    mark_air_near,
    mask_static_pairs,
    particle_cell_pairs,
    static_stencil,
)
from hpcevap.model import init_warp

from .synthetic import Grid

init_warp()
DEVICES = [d.alias for d in wp.get_devices()]
"""Every device present: the kernels must run on each."""

H = 0.002
"""Cell edge [m] (the paper's Drop)."""
R_S = 2.5e-4
"""Half the particle spacing [m] (0.5 mm particles)."""
STEEL = 16.0
"""Rigid conductivity [W m-1 K-1]."""


def column(device: str, flags: list[int], temperature: float = 293.15) -> Grid:
    """A 1 x 1 x n grid of cell edge H with the given cell flags (0 air, 1 solid, 2 liquid), still air."""
    n = len(flags)
    f = np.asarray(flags, dtype=np.int32).reshape(1, 1, n)
    return Grid(
        (1, 1, n),
        H,
        wp.vec3(0.0, 0.0, 0.0),
        wp.zeros((1, 1, n), dtype=wp.float64, device=device),
        wp.full((1, 1, n), temperature, dtype=wp.float32, device=device),
        wp.array(f, dtype=wp.int32, device=device),
        wp.zeros((2, 1, n), dtype=wp.float32, device=device),
        wp.zeros((1, 2, n), dtype=wp.float32, device=device),
        wp.zeros((1, 1, n + 1), dtype=wp.float32, device=device),
    )


def particle_pairs(device: str, grid: Grid, x: np.ndarray):
    n = len(x)
    pc = wp.zeros(n * PAIRS, dtype=wp.int32, device=device)
    pw = wp.zeros(n * PAIRS, dtype=wp.float64, device=device)
    view = grid.view()
    near = wp.zeros(view.cell_flag.shape, dtype=wp.int32, device=device)
    wp.launch(mark_air_near, dim=near.shape, inputs=[view.cell_flag, near], device=device)
    wp.launch(
        particle_cell_pairs,
        dim=n,
        inputs=[
            wp.array(x.astype(np.float32), dtype=wp.vec3, device=device),
            wp.ones(n, dtype=wp.int32, device=device),
            view,
            near,
            pc,
            pw,
        ],
        device=device,
    )
    return pc, pw


def one_pair_heat(device, grid, pc, pw, x, kappa, inside, t_s, mass, fixed, dt):
    """Heat into one surfel [J] from the exchange's own kernels (geometric l_air: air_length = 0)."""
    c_cell = AIR_DENSITY * grid.volume * AIR_HEAT_CAPACITY
    g = wp.zeros(PAIRS, dtype=wp.float64, device=device)
    q = wp.zeros(PAIRS, dtype=wp.float64, device=device)
    cell_g = wp.zeros(grid.shape, dtype=wp.float64, device=device)
    cell_q = wp.zeros(grid.shape, dtype=wp.float64, device=device)
    wp.launch(
        heat_conductance,
        dim=1,
        inputs=[
            pc,
            pw,
            wp.array(np.asarray(x, np.float32).reshape(1, 3), dtype=wp.vec3, device=device),
            wp.full(1, 1.0e-6, dtype=wp.float32, device=device),  # A_s = 1 mm2
            wp.full(1, kappa, dtype=wp.float32, device=device),
            R_S,
            inside,
            0.0,
            AIR_CONDUCTIVITY,
            grid.view(),
            g,
            cell_g,
        ],
        device=device,
    )
    wp.launch(
        heat_flux,
        dim=1,
        inputs=[
            pc,
            g,
            cell_g,
            wp.float64(c_cell),
            wp.full(1, mass, dtype=wp.float64, device=device),
            wp.full(1, 4182.0, dtype=wp.float32, device=device),
            wp.full(1, fixed, dtype=wp.int32, device=device),
            dt,
            grid.view(),
            wp.full(1, t_s, dtype=wp.float32, device=device),
            q,
            cell_q,
        ],
        device=device,
    )
    q, cell_q = q.numpy(), cell_q.numpy()
    assert q.sum() == -cell_q.sum()  # one pair: computed once, applied with opposite signs
    return q.sum(), g.numpy().sum(), c_cell


def fourier(length_air: float, kappa: float) -> float:
    """G = A / (r_s / kappa_s + l_air / kappa_air) for A = 1 mm2."""
    return 1.0e-6 / (R_S / kappa + length_air / AIR_CONDUCTIVITY)


@pytest.mark.parametrize("device", DEVICES)
def test_particle_with_a_liquid_stencil_pairs_with_the_nearest_air_cell(device):
    # Liquid up to z = 3h, air above. A particle at z = 2.3 h is in the inner half of the top liquid cell:
    # its trilinear stencil (cells 1 and 2) is all liquid. It falls back to cell 3 (centre 3.5 h), 1.2 h
    # above it; before, it had no pair and neither evaporated nor exchanged heat.
    grid = column(device, [2, 2, 2, 0, 0, 0])
    x = np.array([[0.5 * H, 0.5 * H, 2.3 * H]])
    pc, pw = particle_pairs(device, grid, x)
    cells, w = pc.numpy(), pw.numpy()
    assert set(cells[cells >= 0]) == {3}
    np.testing.assert_allclose(w.sum(), 1.0, rtol=1e-14)
    # Heat: Fourier's law over the actual distance, 1.2 h from the particle centre, of which r_s is liquid.
    dt, t_s = 1.0e-3, 353.15
    q, g, c_cell = one_pair_heat(device, grid, pc, pw, x[0], WATER_CONDUCTIVITY, R_S, t_s, 1.0e-6, 0, dt)
    g_exact = fourier(1.2 * H - R_S, WATER_CONDUCTIVITY)
    np.testing.assert_allclose(g, g_exact, rtol=1e-5)  # float32 positions
    lam = g_exact * (1.0 / (1.0e-6 * 4182.0) + 1.0 / c_cell)
    np.testing.assert_allclose(q, g_exact * (293.15 - t_s) * (1 - np.exp(-lam * dt)) / lam, rtol=1e-5)
    # The former fixed h / 2 gave (r_s / k_w + (h / 2) / k_air) / (r_s / k_w + (1.2 h - r_s) / k_air) = 2.1x.
    assert fourier(0.5 * H, WATER_CONDUCTIVITY) / g > 2.0


@pytest.mark.parametrize("device", DEVICES)
def test_particle_with_air_in_its_stencil_conducts_over_the_distance_to_it(device):
    # Particle at z = 1.8 h in liquid cell 1, air from cell 2 (centre 2.5 h): trilinear pair, 0.7 h away.
    grid = column(device, [2, 2, 0, 0])
    x = np.array([[0.5 * H, 0.5 * H, 1.8 * H]])
    pc, pw = particle_pairs(device, grid, x)
    assert set(pc.numpy()[pc.numpy() >= 0]) == {2}
    _, g, _ = one_pair_heat(device, grid, pc, pw, x[0], WATER_CONDUCTIVITY, R_S, 353.15, 1.0e-6, 0, 1.0e-3)
    np.testing.assert_allclose(g, fourier(0.7 * H - R_S, WATER_CONDUCTIVITY), rtol=1e-5)


@pytest.mark.parametrize("device", DEVICES)
def test_plate_sample_paired_one_cell_out_conducts_over_one_and_a_half_cells(device):
    # A fixed-temperature plate whose surface sample sits on the face z = h; the cells on both sides (0, 1)
    # are solid, so the first stencil has no air and the second (one cell out along n) pairs with cell 2,
    # whose centre is 1.5 h above the surface: the air path is 1.5 h (a surface sample has no own share of
    # it). The former fixed h / 2 gave 3.0x this heat (steel's own r_s / kappa is negligible).
    grid = column(device, [1, 1, 0, 0])
    x = np.array([[0.5 * H, 0.5 * H, 1.0 * H]])
    cells, weights = static_stencil(x, np.array([[0.0, 0.0, 1.0]]), (0.0, 0.0, 0.0), H, grid.shape)
    pc = wp.zeros(PAIRS, dtype=wp.int32, device=device)
    pw = wp.zeros(PAIRS, dtype=wp.float64, device=device)
    wp.launch(
        mask_static_pairs,
        dim=1,
        inputs=[
            wp.array(cells, dtype=wp.int32, device=device),
            wp.array(weights, dtype=wp.float64, device=device),
            grid.view(),
            pc,
            pw,
        ],
        device=device,
    )
    assert set(pc.numpy()[pc.numpy() >= 0]) == {2}
    dt, t_s = 1.0e-3, 423.15
    q, g, c_cell = one_pair_heat(device, grid, pc, pw, x[0], STEEL, 0.0, t_s, 1.0, 1, dt)
    g_exact = fourier(1.5 * H, STEEL)
    np.testing.assert_allclose(g, g_exact, rtol=1e-5)
    lam = g_exact / c_cell  # a reservoir: 1 / C_s = 0
    np.testing.assert_allclose(q, g_exact * (293.15 - t_s) * (1 - np.exp(-lam * dt)) / lam, rtol=1e-5)
    assert fourier(0.5 * H, STEEL) / g > 2.9


@pytest.mark.parametrize("device", DEVICES)
def test_fallback_reaches_every_particle_within_a_cell_of_air_and_weights_sum_to_one(device):
    # A liquid slab (z < 4 h) under air in a 6 x 6 x 8 grid; particles anywhere in the top two liquid cell
    # layers' inner parts, i.e. within about one cell of the first air cell centre. Every one must pair with
    # air cells only, weights summing to one; a particle two cells deep has no air near and no pair.
    flags = np.zeros((6, 6, 8), dtype=np.int32)
    flags[:, :, :4] = 2
    grid = Grid(
        (6, 6, 8),
        H,
        wp.vec3(0.0, 0.0, 0.0),
        wp.zeros((6, 6, 8), dtype=wp.float64, device=device),
        wp.full((6, 6, 8), 293.15, dtype=wp.float32, device=device),
        wp.array(flags, dtype=wp.int32, device=device),
        wp.zeros((7, 6, 8), dtype=wp.float32, device=device),
        wp.zeros((6, 7, 8), dtype=wp.float32, device=device),
        wp.zeros((6, 6, 9), dtype=wp.float32, device=device),
    )
    rng = np.random.default_rng(8)
    near = np.column_stack([rng.uniform(0.5, 5.5, (200, 2)) * H, rng.uniform(2.6, 4.0, 200) * H])
    deep = np.column_stack([rng.uniform(0.5, 5.5, (20, 2)) * H, rng.uniform(0.5, 1.4, 20) * H])
    pc, pw = particle_pairs(device, grid, np.vstack([near, deep]))
    cells, w = pc.numpy().reshape(-1, PAIRS), pw.numpy().reshape(-1, PAIRS)
    k = np.unravel_index(np.maximum(cells, 0), grid.shape)[2]
    assert np.all((cells < 0) | (k >= 4))  # air cells only
    np.testing.assert_allclose(w[:200].sum(axis=1), 1.0, rtol=1e-14)
    assert np.all(w[200:] == 0.0) and np.all(cells[200:] < 0)
    # The fallback is an interpolation at x (a wide tent): its weighted cell centre lies right above x.
    centres = (np.stack(np.unravel_index(np.maximum(cells[:200], 0), grid.shape), axis=-1) + 0.5) * H
    y = np.einsum("pk,pkd->pd", w[:200], centres)
    inner = np.all((near[:, :2] > 1.5 * H) & (near[:, :2] < 4.5 * H), axis=1)  # no domain edge in the block
    assert np.all(np.abs(y[inner, :2] - near[inner, :2]) < 0.5 * H)
    assert np.all(y[:, 2] > near[:, 2])
