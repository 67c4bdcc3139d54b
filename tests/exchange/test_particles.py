"""Particle condensation from seeds (§6.3), the device slot allocator, and merging / redistribution /
removal (§6.4, Eq. 18) on synthetic arrays: mass, momentum and heat conserved, no races, no lost mass."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap import thermo
from hpcevap.exchange.adjust import (
    DONATION_COLUMNS,
    apply_donations,
    apply_pairs,
    choose_receivers,
    donate_light_particles,
    mass_extremes,
    propose_partners,
    receiver_max_weight,
    removal_heat_demand,
    remove_light_particles,
    reset_mass_extremes,
)
from hpcevap.exchange.condensation import (
    compact_free_slots,
    emit_particles,
    mark_free_slots,
    mark_ready_seeds,
)
from hpcevap.exchange.scan import InclusiveScan
from hpcevap.launch import BLOCK, KernelLauncher, padded

from .synthetic import DEVICE, f32, f64, i32, make_grid, pairs_for, vec3


def test_inclusive_scan_matches_numpy():
    """One tile, a partial last tile, several tiles (a second level) and a third level (more than TILE
    tiles), against NumPy's cumsum: integer sums, so exact. Launches: 1 up to TILE, 3 up to TILE^2, 5
    above."""
    rng = np.random.default_rng(8)
    launcher = KernelLauncher(DEVICE)
    for n, launches in ((1, 1), (2, 1), (7, 1), (1000, 1), (1024, 1), (1025, 3), (32_768, 3), (1_050_000, 5)):
        flags = rng.integers(0, 2, n).astype(np.int32)
        scan = InclusiveScan(n, DEVICE)
        wp.copy(scan.flags, i32(flags))
        before = launcher.count("exchange.test")
        out = scan.run(launcher, "exchange.test")
        assert out is scan.result
        assert launcher.count("exchange.test") - before == launches == scan.launches()
        np.testing.assert_array_equal(out.numpy()[:n], np.cumsum(flags))
        np.testing.assert_array_equal(scan.flags.numpy(), flags)  # left as it was


def emission(
    texel_mass, texel_wet, seed_start, seed_texels, active, base_mass=1e-9, weight=0.5, exclusion=0.5
):
    launcher = KernelLauncher(DEVICE)
    cap, n_seed = len(active), len(seed_start) - 1
    act = i32(active)
    px, pv = vec3(np.zeros((cap, 3))), vec3(np.ones((cap, 3)))
    pm, pt = f64(np.where(active, base_mass, 0.0)), f32(np.full(cap, 300.0))
    tm, tw, tt = f64(texel_mass), f32(texel_wet), f32(np.linspace(280.0, 290.0, len(texel_mass)))
    free_scan, seed_scan = InclusiveScan(cap, DEVICE), InclusiveScan(n_seed, DEVICE)
    free_list, free_count = (
        wp.zeros(cap, dtype=wp.int32, device=DEVICE),
        wp.zeros(1, dtype=wp.int32, device=DEVICE),
    )
    emitted = wp.zeros(1, dtype=wp.int32, device=DEVICE)
    ss, st = i32(seed_start), i32(seed_texels)
    seed_x = vec3(np.arange(n_seed * 3).reshape(-1, 3))
    launcher.launch("x", mark_free_slots, cap, [act, free_scan.flags])
    rank = free_scan.run(launcher, "x")
    launcher.launch("x", compact_free_slots, cap, [act, rank, free_list, free_count])
    launcher.launch(
        "x",
        mark_ready_seeds,
        n_seed,
        [ss, st, tm, tw, wp.float64(weight * base_mass), exclusion, seed_scan.flags],
    )
    ready = seed_scan.run(launcher, "x")
    launcher.launch(
        "x",
        emit_particles,
        n_seed,
        [
            seed_x,
            ss,
            st,
            ready,
            free_list,
            free_count,
            wp.float64(base_mass),
            tt,
            tm,
            tw,
            px,
            pv,
            pm,
            pt,
            act,
            emitted,
        ],
    )
    return tm.numpy(), tw.numpy(), pm.numpy(), act.numpy(), px.numpy(), emitted.numpy()[0]


def test_emission_takes_exactly_the_particle_mass_from_the_seed_texels():
    # 4 seeds of 2 texels each: seed 0 holds 2 particle masses, seed 1 0.3 (below 0.5), seed 2 0.8 but wet
    # recently, seed 3 0.6. Three free slots, of which two will be used (seeds 0 and 3).
    m = np.array([1.5e-9, 0.5e-9, 0.1e-9, 0.2e-9, 0.4e-9, 0.4e-9, 0.3e-9, 0.3e-9])
    wet = np.full(8, 1e30, dtype=np.float32)
    wet[4] = 0.1
    active = np.array([1, 0, 1, 0, 0, 1])
    tm, tw, pm, act, px, emitted = emission(m, wet, [0, 2, 4, 6, 8], np.arange(8), active)
    assert emitted == 2
    np.testing.assert_array_equal(act, [1, 1, 1, 1, 0, 1])  # slots 1 and 3, in seed order
    np.testing.assert_allclose(pm[1], 1e-9, rtol=1e-15)  # seed 0: one full particle (w = 1)
    np.testing.assert_allclose(pm[3], 0.6e-9, rtol=1e-15)  # seed 3: everything it had
    np.testing.assert_allclose(px[1], [0, 1, 2]) and np.testing.assert_allclose(px[3], [9, 10, 11])
    np.testing.assert_allclose(tm[:2], m[:2] * (1 - 1 / 2.0), rtol=1e-14)  # each texel gave the same share
    assert np.all(tm[6:] == 0.0) and np.all(tm[2:6] == m[2:6])
    assert abs((tm.sum() + pm.sum()) - (m.sum() + 3e-9)) <= 1e-15 * m.sum()
    assert np.all(tw[[0, 1, 6, 7]] == 0.0)  # the new particles wet their texels


def test_emission_stops_when_slots_run_out():
    m = np.full(6, 1e-9)
    tm, _, pm, act, _, emitted = emission(
        m, np.full(6, 1e30), [0, 2, 4, 6], np.arange(6), np.array([1, 0, 1])
    )
    assert emitted == 1 and act.tolist() == [1, 1, 1]
    assert abs(tm.sum() + pm.sum() - (6e-9 + 2e-9)) <= 1e-15 * 8e-9  # the rest stays in the texture


def adjust(
    x,
    mass,
    v,
    temps,
    base_mass=1.0,
    radius=1.5,
    min_diff=0.25,
    removal=0.0,
    grid=None,
    swap=True,
    latent=True,
    heat_c=0.0,
    max_cell_heat=1e30,
    max_weight=None,
    gate=True,
):
    """The launches of steps.particle_adjustment on synthetic arrays; with a grid, also the removal into the
    air (returning the cells' heat and demand before they are applied). ``gate=False``: every particle
    queries its neighbours (extremes that open ``may_pair`` for all), the reference of the gate's test."""
    n = len(x)
    hg = wp.HashGrid(16, 16, 16, device=DEVICE)
    xs = vec3(x)
    hg.build(xs, radius)
    pm, pv, pt, act = f64(mass), vec3(v), f32(temps), i32(np.ones(n))
    area = f32(np.ones(n))
    mp, sp = wp.zeros(n, dtype=wp.int32, device=DEVICE), wp.zeros(n, dtype=wp.int32, device=DEVICE)
    merged = wp.zeros(1, dtype=wp.int32, device=DEVICE)
    inv = wp.float64(1 / base_mass)
    light = wp.float64(removal * base_mass)
    extremes = wp.zeros(2, dtype=wp.float64, device=DEVICE)
    if gate:
        wp.launch(reset_mass_extremes, dim=1, inputs=[extremes], device=DEVICE)
        wp.launch(mass_extremes, dim=padded(n), inputs=[pm, act, extremes], device=DEVICE, block_dim=BLOCK)
    else:
        extremes.assign(np.array([-0.0, np.inf]))
    md = wp.float64(min_diff)
    wp.launch(
        propose_partners,
        dim=n,
        inputs=[hg.id, xs, pm, act, radius, inv, 1, int(swap or not gate), md, extremes, mp, sp],
        device=DEVICE,
    )
    wp.launch(
        apply_pairs,
        dim=n,
        inputs=[mp, sp, inv, md, int(swap), xs, pv, pm, pt, act, area, merged],
        device=DEVICE,
    )
    pair_merges = int(merged.numpy()[0])
    donation = wp.zeros((n, DONATION_COLUMNS), dtype=wp.float64, device=DEVICE)
    receiver, donated = (wp.zeros(n, dtype=wp.int32, device=DEVICE) for _ in range(2))
    w_max = receiver_max_weight(1.0, 2.0, 0.01) if max_weight is None else max_weight  # the default liquid
    cap = wp.float64(w_max * base_mass)
    wp.launch(
        choose_receivers, dim=n, inputs=[hg.id, xs, radius, light, cap, pm, act, receiver], device=DEVICE
    )
    wp.launch(
        donate_light_particles,
        dim=n,
        inputs=[hg.id, xs, radius, cap, pv, pm, pt, area, receiver, donation, donated],
        device=DEVICE,
    )
    wp.launch(
        apply_donations, dim=n, inputs=[donation, donated, xs, pv, pm, pt, act, area, merged], device=DEVICE
    )
    out = dict(
        x=xs.numpy(),
        m=pm.numpy(),
        v=pv.numpy(),
        t=pt.numpy().astype(np.float64),
        active=act.numpy(),
        area=area.numpy(),
        merged=pair_merges,
        forced=int(merged.numpy()[0]) - pair_merges,
        donation=donation.numpy(),
        donated=donated.numpy(),
        proposals=np.concatenate([mp.numpy(), sp.numpy()]),
    )
    if grid is not None:
        pc, pw = pairs_for(grid, x)
        cell_heat = wp.zeros(grid.shape, dtype=wp.float64, device=DEVICE)
        demand = wp.zeros(grid.shape, dtype=wp.float64, device=DEVICE)
        evap = wp.zeros(grid.shape, dtype=wp.float64, device=DEVICE)
        c, lat = wp.float64(heat_c), int(latent)
        wp.launch(
            removal_heat_demand,
            dim=n,
            inputs=[pc, pw, light, c, lat, grid.view(), pm, pt, act, demand],
            device=DEVICE,
        )
        wp.launch(
            remove_light_particles,
            dim=n,
            inputs=[
                *[pc, pw, light, c, lat, wp.float64(max_cell_heat), grid.view(), demand],
                *[pm, pt, pv, act, area, evap, cell_heat],
            ],
            device=DEVICE,
        )
        out.update(
            m=pm.numpy(),
            active=act.numpy(),
            cell_heat=cell_heat.numpy(),
            evap=evap.numpy(),
            demand=demand.numpy(),
        )
    return out


def test_merge_pairs_are_mutual_and_conserve_mass_momentum_heat():
    rng = np.random.default_rng(9)
    n = 200
    x = rng.uniform(0.0, 10.0, (n, 3))
    mass = rng.uniform(0.05, 0.6, n)
    v = rng.normal(size=(n, 3))
    t = rng.uniform(280.0, 320.0, n)
    out = adjust(x, mass, v, t)
    assert out["merged"] > 0
    assert (out["active"] == 0).sum() == out["merged"]  # one slot freed per merge, none twice
    keep = out["active"] == 1
    assert abs(out["m"].sum() - mass.sum()) <= 1e-14 * mass.sum()
    assert np.all(out["m"][~keep] == 0.0) and np.all(out["m"][keep] <= 1.0 + 1e-12)  # merges obey w <= 1
    # Momentum and heat (one heat capacity: sum m T) conserved; float32 velocities and temperatures.
    np.testing.assert_allclose((out["m"][:, None] * out["v"]).sum(0), (mass[:, None] * v).sum(0), atol=1e-5)
    np.testing.assert_allclose((out["m"] * out["t"]).sum(), (mass * t.astype(np.float32)).sum(), rtol=1e-6)
    # Merges alone (Eq. 18) keep the centre of mass, up to float32 positions (1e-6 of a 10 m box).
    out = adjust(x, mass, v, t, swap=False)
    com0 = (mass[:, None] * x).sum(0) / mass.sum()
    com1 = (out["m"][:, None] * out["x"]).sum(0) / out["m"].sum()
    assert out["merged"] > 0 and np.linalg.norm(com1 - com0) < 1e-5


@pytest.mark.parametrize("swap", [True, False])
@pytest.mark.parametrize(
    "low, high, light", [(0.05, 0.6, True), (0.4, 0.7, False), (0.6, 0.84, False), (0.9, 1.0, False)]
)
def test_pairing_gate_changes_no_outcome(low, high, light, swap):
    """Particles that ``may_pair`` rules out skip their neighbour query: the outcome is the same, to the bit,
    as when every particle proposes. Weights across merging (w < 0.5, with light particles and a zero-mass
    one), redistribution near its threshold (spreads of 0.3 and 0.24 against 0.25: some, none) and
    neither; where no pair can act every particle skips."""
    rng = np.random.default_rng(int(100 * low + 10 * high) + swap)
    n = 300
    x = rng.uniform(0.0, 6.0, (n, 3))
    mass = rng.uniform(low, high, n)
    if light:
        mass[:3] = [0.01, 0.015, 0.0]
    v = rng.normal(size=(n, 3))
    t = rng.uniform(280.0, 320.0, n)
    kw = dict(removal=0.02, swap=swap)
    gated, reference = adjust(x, mass, v, t, **kw), adjust(x, mass, v, t, gate=False, **kw)
    proposals = gated.pop("proposals"), reference.pop("proposals")
    for key, value in reference.items():
        np.testing.assert_array_equal(gated[key], value, err_msg=key)
    if low < 0.5:
        assert reference["merged"] > 0
    if (low, high) == (0.4, 0.7) and swap:
        assert not np.array_equal(reference["m"], mass)  # some redistribution acted
    skipped = np.count_nonzero((proposals[0] < 0) & (proposals[1] >= 0))
    if light:  # a light particle in the extremes opens the gate for all
        assert skipped == 0
    elif low > 0.5 and not (swap and high - low > 0.25):  # no pair can act: every proposal skipped
        assert np.all(proposals[0] == -1) and skipped > n // 2
    else:  # (0.4, 0.7): w in (0.6, 0.65] can neither merge nor move 0.25 (w > 0.6 with swapping off)
        assert 0 < skipped < np.count_nonzero(proposals[1] >= 0)


def test_redistribution_equalises_a_mutual_pair_and_keeps_positions():
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out = adjust(x, [0.9, 0.3], [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], [300.0, 280.0])
    np.testing.assert_allclose(out["m"], [0.6, 0.6], rtol=1e-15)
    np.testing.assert_allclose(out["x"], x)
    np.testing.assert_allclose(out["v"][1], [0.5, 0.0, 0.0], rtol=1e-6)  # 0.3 kg at rest + 0.3 kg at 1 m/s
    np.testing.assert_allclose(out["t"][1], 290.0, rtol=1e-6)
    # Within the threshold nothing moves.
    out = adjust(x, [0.7, 0.5], np.zeros((2, 3)), [300.0, 280.0])
    np.testing.assert_allclose(out["m"], [0.7, 0.5])


def test_removed_particles_hand_all_their_mass_and_latent_heat_to_the_air():
    grid = make_grid((3, 3, 3), h=1.0, vapor=1e-3)
    # Two far-apart tiny particles (no neighbour to merge into) and one normal one; no cap on the cooling.
    x = np.array([[0.7, 0.9, 1.3], [2.2, 2.1, 1.6], [1.5, 1.5, 0.6]])
    mass = np.array([0.01, 0.015, 0.8])
    vap0 = grid.cell_vapor.numpy().sum()
    out = adjust(x, mass, np.zeros((3, 3)), [300.0] * 3, radius=0.5, removal=0.02, grid=grid)
    assert out["active"].tolist() == [0, 0, 1] and out["m"][0] == 0.0 and out["m"][1] == 0.0
    gained = grid.cell_vapor.numpy().sum() - vap0
    assert abs(gained - 0.025) <= 1e-15 and abs(out["evap"].sum() - 0.025) <= 1e-16
    latent = thermo.latent_heat_vaporization(300.0)  # L(T) at the particles' temperature; C = 0 here
    np.testing.assert_allclose(out["cell_heat"].sum(), -latent * 0.025, rtol=1e-12)
    np.testing.assert_allclose(out["demand"].sum(), latent * 0.025, rtol=1e-12)


def test_removal_only_where_every_cell_can_pay_the_summed_latent_heat():
    # Heat in units of u = L(300 K) / 100 kg (C = 0, so need = L m = 100 u per kg): cells that may give 1 u.
    # Isolated light particles: 0 at a cell centre needs 0.5 u of that cell: removed. 1 needs 1.5 u: stays.
    # 2 and 3 need 0.8 u each, 2 all from cell (2, 2, 2), 3 split 0.6 / 0.4 between (2, 2, 2) and
    # (2, 2, 1): each alone could go, together they ask 1.28 u of cell (2, 2, 2): both stay.
    u = thermo.latent_heat_vaporization(300.0) / 100.0
    grid = make_grid((3, 3, 3), h=1.0, vapor=1e-3)
    x = np.array([[0.5, 0.5, 0.5], [0.5, 2.5, 0.5], [2.5, 2.5, 2.5], [2.5, 2.5, 2.1]])
    mass = np.array([0.005, 0.015, 0.008, 0.008])
    vap0 = grid.cell_vapor.numpy().copy()
    kw = dict(radius=0.3, removal=0.02, grid=grid, max_cell_heat=u)
    out = adjust(x, mass, np.zeros((4, 3)), [300.0] * 4, **kw)
    assert out["active"].tolist() == [0, 1, 1, 1]
    np.testing.assert_allclose(out["demand"][2, 2, 2], (0.8 + 0.8 * 0.6) * u, rtol=1e-6)  # float32 positions
    gained = grid.cell_vapor.numpy() - vap0
    assert gained[0, 0, 0] == 0.005 and np.count_nonzero(gained) == 1  # the whole mass, in its one cell
    assert out["cell_heat"][0, 0, 0] == pytest.approx(-0.5 * u, rel=1e-12)
    assert np.count_nonzero(out["cell_heat"]) == 1
    assert np.all(-out["cell_heat"] <= u)  # no cell cools by more than the bound
    # A hot particle pays its latent heat itself (C (T - 273.16 K) >= L(T)): removed, no cell pays.
    grid = make_grid((3, 3, 3), h=1.0, vapor=1e-3)
    heat_c = 1.001 * thermo.latent_heat_vaporization(373.16) / 100.0
    out = adjust(x[1:2], [0.015], np.zeros((1, 3)), [373.16], heat_c=heat_c, **{**kw, "grid": grid})
    assert out["active"].tolist() == [0] and np.all(out["cell_heat"] == 0.0)


def test_light_particle_gives_its_mass_momentum_and_heat_to_its_heaviest_neighbour():
    # No pair can merge (every sum of weights > 1) and swapping is off, so only the forced merge acts:
    # light 1 sees heavy 0 (0.995) and heavy 3 (0.992) and picks 0; light 2 sees only 0; light 5 only 4.
    x = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [2, 0, 0], [6, 0, 0], [7, 0, 0]], dtype=np.float64)
    mass = np.array([0.995, 0.01, 0.015, 0.992, 0.992, 0.012])
    rng = np.random.default_rng(2)
    v = rng.normal(size=(6, 3))
    t = np.array([300.0, 280.0, 290.0, 310.0, 320.0, 330.0])
    out = adjust(x, mass, v, t, removal=0.02, swap=False)
    assert out["merged"] == 0 and out["forced"] == 3
    assert out["active"].tolist() == [1, 0, 0, 1, 1, 0] and np.all(out["m"][[1, 2, 5]] == 0.0)
    assert out["m"][4] == 0.992 + 0.012  # one donor: exactly one float64 addition
    assert out["m"][0] == 0.995 + (0.01 + 0.015)  # two donors summed in the accumulator (CPU thread order)
    assert out["m"][3] == 0.992 and np.all(out["donation"] == 0.0)  # untouched; accumulators cleared
    for r, d in ((0, [0, 1, 2]), (4, [4, 5])):
        m = mass[d]
        # Eq. 18 (mass-weighted x, v, T); float32 storage: 1e-6 relative.
        np.testing.assert_allclose(out["v"][r] * m.sum(), (m[:, None] * v[d]).sum(0), rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(out["x"][r], (m[:, None] * x[d]).sum(0) / m.sum(), atol=1e-7)
        np.testing.assert_allclose(out["t"][r], (m * t[d]).sum() / m.sum(), rtol=1e-6)
        assert out["area"][r] == len(d)  # areas add up (1 each) until the liquid recomputes them
    assert out["m"].sum() == pytest.approx(mass.sum(), rel=1e-15)
    np.testing.assert_allclose((out["m"][:, None] * out["v"]).sum(0), (mass[:, None] * v).sum(0), atol=1e-6)


def test_forced_merge_keeps_receivers_within_the_bound_and_conserves_mass_and_heat():
    """docs/stability.md: drop_notex with removal_weight 0.9999999 made most of the drop light at once and
    the forced merge left receivers near weight 2. Here a dense cloud where most particles are light: no
    receiver may end above the bound, mass and heat (sum m C T, one C) are conserved to float64 / float32
    rounding, and donors are taken in index order whatever the thread order."""
    rng = np.random.default_rng(11)
    n = 400
    x = rng.uniform(0.0, 4.0, (n, 3))
    # 70 % light (below 0.9999999), several per heavy neighbour: unbounded, receivers would reach ~1.1
    mass = np.where(rng.random(n) < 0.7, rng.uniform(0.005, 0.04, n), 1.0)
    v = rng.normal(size=(n, 3))
    t = rng.uniform(280.0, 360.0, n)
    w_max = receiver_max_weight(1.0, 2.0, 0.01)
    out = adjust(x, mass, v, t, removal=0.9999999, swap=False, radius=1.0)
    assert out["forced"] > 10  # the path under test acted
    loose = adjust(x, mass, v, t, removal=0.9999999, swap=False, radius=1.0, max_weight=2.0)
    assert loose["m"].max() > 1.05  # without the bound (the old forced merge) receivers go above it
    assert out["m"].max() <= w_max * (1.0 + 1e-15), out["m"].max()
    assert np.all(out["donated"] == 0) and np.all(out["donation"] == 0.0)  # scratch cleared for the next step
    keep = out["active"] == 1
    assert np.all(out["m"][~keep] == 0.0) and (~keep).sum() == out["merged"] + out["forced"]
    # mass: float64 sums of the same numbers in another order (1e-15 of the total)
    assert abs(out["m"].sum() - mass.sum()) <= 1e-15 * mass.sum() * 10
    # heat m C T with one C: float32 temperatures of the receivers (1e-7 relative)
    np.testing.assert_allclose((out["m"] * out["t"]).sum(), (mass * t.astype(np.float32)).sum(), rtol=1e-6)
    np.testing.assert_allclose((out["m"][:, None] * out["v"]).sum(0), (mass[:, None] * v).sum(0), atol=1e-4)
    # Several donors of one receiver, apart from each other (no pair merges: 0.999 + any of them > 1): in
    # index order 1 and 2 fit (1.029 <= 1.031); 3 would fit alone but comes after them and stays light.
    x = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.5, 0.0]])
    mass = [0.999, 0.01, 0.02, 0.005]
    out = adjust(x, mass, np.zeros((4, 3)), [300.0] * 4, removal=0.5, swap=False, radius=0.6)
    assert out["merged"] == 0 and out["active"].tolist() == [1, 0, 0, 1]
    assert out["m"][0] == pytest.approx(1.029, rel=1e-15) and out["m"][3] == 0.005


def test_zero_mass_particles_neither_merge_nor_become_nan():
    # Two active empty slots next to each other and to a normal particle: m = 0 would give a = 0 / 0.
    x = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out = adjust(x, [0.0, 0.0, 0.3], np.ones((3, 3)), [300.0] * 3, removal=0.02)
    assert out["merged"] == 0 and out["forced"] == 0
    assert np.all(np.isfinite(out["x"])) and np.all(np.isfinite(out["v"])) and np.all(np.isfinite(out["t"]))
    assert out["m"].tolist() == [0.0, 0.0, 0.3]
