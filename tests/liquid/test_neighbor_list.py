"""The per-step neighbour lists (hpcevap/liquid/neighbor_list.py) and PCISPH's densities at predicted
positions over them (hpcevap/liquid/pcisph.py) against a brute-force search."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.launch import KernelLauncher, item_lanes
from hpcevap.liquid import pcisph
from hpcevap.liquid.kernels import SphParams, cubic_dw_np, cubic_w_np
from hpcevap.liquid.neighbor_list import (
    OVERFLOWS,
    SEARCHES,
    SKIN_FRACTION,
    build_density_kernel,
    list_radius,
    list_sizes,
    make_boundary_cells,
    make_lists,
)
from hpcevap.model import init_warp

init_warp()
DEVICES = [d.alias for d in wp.get_devices()]


def _setup(device: str, n: int = 300, n_b: int = 200, max_liquid: int | None = None):
    """Jittered liquid in a box above a plate of boundary particles; lists and density built on device."""
    rng = np.random.default_rng(7)
    s, h, rho0 = 1e-3, 2e-3, 1000.0
    x = rng.uniform([0.0, 0.0, 0.5e-3], [8e-3, 8e-3, 6e-3], (n, 3))
    xb = np.column_stack([rng.uniform(0, 8e-3, n_b), rng.uniform(0, 8e-3, n_b), np.zeros(n_b)])
    mass = rng.uniform(0.5, 1.0, n) * 1e-6
    psi = rng.uniform(0.5, 1.0, n_b) * 1e-6
    active = np.ones(n, np.int32)
    active[::10] = 0  # inactive slots are neither listed nor neighbours
    launcher = KernelLauncher(device)
    f32 = lambda a: wp.array(a.astype(np.float32), dtype=wp.vec3, device=device)  # noqa: E731
    px, bx = f32(x), f32(xb)
    grid = wp.HashGrid(8, 8, 8, device=device)
    grid.build(px, list_radius(h))
    params = SphParams()
    params.h, params.rest_density, params.base_mass, params.has_rigid = h, rho0, 1e-6, 1
    nl = make_lists(n, s, s, h, device)
    if max_liquid is not None:
        nl.max_liquid = max_liquid
    cells = make_boundary_cells(xb, h, device)
    overflow = wp.zeros(2, dtype=wp.int32, device=device)
    density = wp.zeros(n, dtype=float, device=device)
    args = [grid.id, px, wp.array(mass, dtype=wp.float64, device=device), wp.array(active, device=device)]
    args += [bx, wp.array(psi.astype(np.float32), device=device), params, cells, nl, overflow, density]
    launcher.launch("liquid.neighbours", build_density_kernel, n, args)
    x32 = x.astype(np.float32).astype(np.float64)
    return x32, xb, mass, psi, active, h, nl, overflow, density, (launcher, args, grid)


def _edge(d: np.ndarray, r: float) -> set[int]:
    """Indices whose distance lies within float32 rounding of r (either side of it)."""
    return set(np.flatnonzero(np.abs(d - r) < 1e-6 * r))


@pytest.mark.parametrize("device", DEVICES)
def test_lists_and_density_match_brute_force(device: str) -> None:
    x, xb, mass, psi, active, h, nl, overflow, density, _ = _setup(device)
    n, cap, radius = len(x), nl.capacity, list_radius(h)
    count, skin, index = nl.liquid_count.numpy(), nl.skin_count.numpy(), nl.liquid_index.numpy()
    bcount, bskin = nl.boundary_count.numpy(), nl.boundary_skin_count.numpy()
    bindex = nl.boundary_index.numpy()
    grad, gsum, bsum = nl.liquid_grad.numpy(), nl.grad_sum.numpy(), nl.boundary_grad_sum.numpy()
    assert overflow.numpy()[OVERFLOWS] == 0
    assert nl.radius == pytest.approx(radius) and nl.skin == pytest.approx(radius - h)
    xb32 = xb.astype(np.float32).astype(np.float64)
    rho = density.numpy()
    for i in range(n):
        if not active[i]:
            assert count[i] == 0 and skin[i] == 0 and bcount[i] == 0 and bskin[i] == 0
            continue
        d = np.linalg.norm(x[i] - x, axis=1)
        edge = _edge(d, h) | _edge(d, radius)
        inner = set(np.flatnonzero((d < h) & (active != 0)))
        shell = set(np.flatnonzero((d >= h) & (d < radius) & (active != 0)))
        got = {int(index[k * cap + i]) for k in range(count[i])}
        got_skin = {int(index[(nl.max_liquid - 1 - k) * cap + i]) for k in range(skin[i])}
        assert got - edge == inner - edge
        assert got_skin - edge == shell - edge
        db = np.linalg.norm(x[i] - xb32, axis=1)
        bedge = _edge(db, h) | _edge(db, radius)
        bgot = {int(bindex[k * cap + i]) for k in range(bcount[i])}
        bgot_skin = {int(bindex[(nl.max_boundary - 1 - k) * cap + i]) for k in range(bskin[i])}
        assert bgot - bedge == set(np.flatnonzero(db < h)) - bedge
        assert bgot_skin - bedge == set(np.flatnonzero((db >= h) & (db < radius))) - bedge
        # Eq. 6 in float64 against the float32 kernel sum: 1e-5 relative covers the float32 accumulation
        ref = np.sum(mass * cubic_w_np(d, h) * (active != 0)) + np.sum(psi * cubic_w_np(db, h))
        assert rho[i] == pytest.approx(ref, rel=1e-5)
        # stored m_j grad W_ij and their sum
        js = np.array(sorted(got))
        xij = x[i] - x[js]
        r = np.linalg.norm(xij, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            g = np.where(r[:, None] > 0, xij * (cubic_dw_np(r, h) / r)[:, None], 0.0) * mass[js, None]
        stored = {int(index[k * cap + i]): grad[k * cap + i] for k in range(count[i])}
        scale = np.abs(g).sum() + 1e-30
        assert np.abs(np.array([stored[j] for j in js]) - g).sum() < 1e-5 * scale
        assert np.abs(gsum[i] - g.sum(0)).sum() < 1e-5 * scale
        # the boundary's psi_b grad W_ib over the plate particles within h
        xib = x[i] - xb32
        with np.errstate(invalid="ignore", divide="ignore"):
            gb = np.where(db[:, None] > 0, xib * (cubic_dw_np(db, h) / db)[:, None], 0.0) * psi[:, None]
        # 1e-5 of the terms' magnitudes as above, and of one term at the steepest |dW/dr|: a plate particle
        # just inside h adds a vanishing term whose float32 (1 - r/h)^2 is off by ~1e-4 of itself
        steep = psi.max() * np.abs(cubic_dw_np(np.linspace(0.0, h, 201), h)).max()
        assert np.abs(bsum[i] - gb.sum(0)).sum() < 1e-5 * (np.abs(gb).sum() + steep)


@pytest.mark.parametrize("device", DEVICES)
def test_boundary_rows_that_share_a_table_row(device: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # a table of 1/64 row per occupied cell (16 rows for the 576 cells over the plate): ~36 share each row,
    # and the lists must still hold exactly the plate particles within h and R of each liquid particle
    import hpcevap.liquid.neighbor_list as neighbor_list

    monkeypatch.setattr(neighbor_list, "BOUNDARY_TABLE_LOAD", 1 / 64)
    x, xb, _, _, active, h, nl, overflow, _, (_, args, _) = _setup(device)
    assert args[7].mask + 1 <= 16  # the cells' table: a power of two
    cap, radius = nl.capacity, list_radius(h)
    bcount, bskin, bindex = (
        nl.boundary_count.numpy(),
        nl.boundary_skin_count.numpy(),
        nl.boundary_index.numpy(),
    )
    xb32 = xb.astype(np.float32).astype(np.float64)
    assert overflow.numpy()[OVERFLOWS] == 0
    for i in np.flatnonzero(active):
        db = np.linalg.norm(x[i] - xb32, axis=1)
        bedge = _edge(db, h) | _edge(db, radius)
        got = {int(bindex[k * cap + i]) for k in range(bcount[i])}
        got_skin = {int(bindex[(nl.max_boundary - 1 - k) * cap + i]) for k in range(bskin[i])}
        assert got - bedge == set(np.flatnonzero(db < h)) - bedge
        assert got_skin - bedge == set(np.flatnonzero((db >= h) & (db < radius))) - bedge


@pytest.mark.parametrize("device", DEVICES)
def test_full_lists_count_what_they_leave_out(device: str) -> None:
    x, _, _, _, active, h, nl, overflow, _, _ = _setup(device, max_liquid=5)
    count, skin = nl.liquid_count.numpy(), nl.skin_count.numpy()
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    found = ((d < list_radius(h)) & (active[None] != 0)).sum(1) * (active != 0)
    # every particle keeps min(found, 5) of its neighbours within R (inside h or in the skin, both filling
    # the same 5 slots from either end); the rest is counted
    assert np.all(count + skin == np.minimum(found, 5))
    assert overflow.numpy()[OVERFLOWS] == int(np.sum(np.maximum(found - 5, 0)))


def _lane_counts(device: str, n: int) -> list[int]:
    """The pressure pass's lanes per particle to test: one, and what ``item_lanes`` gives n particles (32 on
    a GPU, 1 on the CPU)."""
    return sorted({1, item_lanes(wp.get_device(device), n)})


def _predicted_density(device: str, shift: np.ndarray, lanes: int) -> tuple[np.ndarray, np.ndarray, int]:
    """rho* from PCISPH's pressure pass at x* = x + shift (lists of x), ``lanes`` threads per particle, and
    the brute-force sum at x*."""
    x, xb, mass, psi, active, h, nl, overflow, _, (launcher, args, grid) = _setup(device)
    n = len(x)
    x_pred = (x + shift).astype(np.float32)
    params = args[6]
    # delta = 1 and rho0 -> 0: the pressure pass leaves the candidate p_i = rho*_i - rho0 = rho*_i
    params.rest_density = 1e-9
    solver_state = wp.zeros(pcisph.SOLVER_STATE_SIZE, dtype=wp.int32, device=device)
    err = np.zeros(pcisph.SOLVER_ERROR_SIZE, np.float32)
    d = np.linalg.norm(shift, axis=1) * (active != 0)
    err[pcisph.DISPLACEMENT] = d.max()  # as the accelerations' pass leaves it
    solver_error = wp.array(err, dtype=float, device=device)
    pressure = wp.zeros(n, dtype=float, device=device)
    pressure_next = wp.zeros(n, dtype=float, device=device)
    grid_id, px, m, act, bx, bpsi, _, cells = args[:8]
    launcher.launch(
        "liquid.pressure",
        pcisph.pcisph_pressure_kernel,
        (n, lanes),
        [grid_id, px, wp.array(x_pred, dtype=wp.vec3, device=device), m, act, bx, bpsi, cells, nl, params,
         1.0, solver_state, pressure, solver_error, overflow, pressure_next,
         wp.zeros(n, dtype=float, device=device)],
        block_dim=lanes,
    )  # fmt: skip
    xp = x_pred.astype(np.float64)
    xb32 = xb.astype(np.float32).astype(np.float64)
    dl = np.linalg.norm(xp[:, None] - xp[None], axis=2)
    db = np.linalg.norm(xp[:, None] - xb32[None], axis=2)
    ref = (mass[None] * cubic_w_np(dl, h) * (active[None] != 0)).sum(1) + (psi[None] * cubic_w_np(db, h)).sum(
        1
    )
    act_b = active != 0
    del grid  # the hash grid (args hold only its id) lived until the launch
    return pressure_next.numpy()[act_b], ref[act_b], int(overflow.numpy()[SEARCHES])


@pytest.mark.parametrize("device", DEVICES)
def test_predicted_densities_within_the_skin_use_the_lists(device: str) -> None:
    # every particle moved by less than half the skin: each pair within h at x* is in the lists
    rng = np.random.default_rng(3)
    h = 2e-3
    v = rng.normal(size=(300, 3))
    shift = 0.45 * SKIN_FRACTION * h * v / np.linalg.norm(v, axis=1)[:, None]
    for lanes in _lane_counts(device, len(shift)):
        got, ref, searches = _predicted_density(device, shift, lanes)
        assert searches == 0
        # float32 sums against float64: 1e-5 relative (as above), in any order the lanes add them
        np.testing.assert_allclose(got, ref, rtol=1e-5)


@pytest.mark.parametrize("device", DEVICES)
def test_predicted_densities_beyond_the_skin_search_the_grids(device: str) -> None:
    # a prediction that overshoots (PCISPH's first iterations on a droplet): some particles move 0.6-1.2 h,
    # most towards the plate under them, far beyond the skin; the pass must still see every pair within h
    rng = np.random.default_rng(4)
    h = 2e-3
    shift = rng.normal(scale=0.02 * h, size=(300, 3))
    far = rng.choice(300, 40, replace=False)
    shift[far] = rng.uniform(0.6 * h, 1.2 * h, (40, 1)) * np.array([0.3, -0.2, -0.93])
    for lanes in _lane_counts(device, len(shift)):
        got, ref, searches = _predicted_density(device, shift, lanes)
        np.testing.assert_allclose(got, ref, rtol=1e-5)
        assert searches > 0


def _lattice_neighbours(spacing: float, radius: float) -> int:
    """Points of a cubic lattice of ``spacing`` within distance < radius of a lattice point (itself too)."""
    n = int(np.ceil(radius / spacing)) + 1
    r = np.arange(-n, n + 1) * spacing
    x = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    return int(np.count_nonzero(np.linalg.norm(x, axis=1) < radius))


def test_slots_cover_a_compressed_lattice() -> None:
    # The slots are 1.6x the mean count within R = 1.1 h = 2.2 s (4/3 pi 2.2^3 = 44.6): 72. A lattice's
    # count is 33 there and jumps to 57 once compressed by 2 % (the shell at sqrt(5) s crosses R); a
    # lattice compressed isotropically by 10 % (spacing 0.9 s, far beyond PCISPH's 1 % tolerance) still
    # fits, as did the dam break's most crowded particle (docs/performance.md).
    s, h = 1e-3, 2e-3
    max_liquid, max_boundary = list_sizes(s, s, h)
    assert max_liquid == max_boundary == 72
    assert _lattice_neighbours(s, list_radius(h)) == 33
    assert _lattice_neighbours(0.98 * s, list_radius(h)) == 57
    assert _lattice_neighbours(0.9 * s, list_radius(h)) <= max_liquid
