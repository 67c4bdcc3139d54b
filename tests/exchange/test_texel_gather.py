"""The cell-major gather of the texel pairs (hpcevap.exchange.gather) adds into the air cells what the
per-pair atomics add: the same float64 numbers, summed per cell in another order.

On the CPU (one lane per cell) the gather adds each cell's pairs in ascending pair index, starting from the
cell's value, which is the order of the single-threaded atomics: equal bits is the tolerance there. On a GPU
the lanes' partial sums are combined by a tree, so a cell's sum of n terms may differ by up to ~n eps of the
sum of their magnitudes, and the air's own GPU reductions (block sums added by atomics in whatever order the
blocks finish) round differently in every run; the pressure PCG stops at its tolerance from whichever
iterate that gives, so the two runs' flows, and the vapour they carry, drift apart by more than rounding:
2.9e-11 of the largest vapour after 6 steps of sca_logo_tex on an H100. A relative 1e-8 of each field's
largest value on a GPU (equal bits on the CPU) leaves room for that and still sees a wrong pair set, which
is far outside it: leaving out one of sca_logo's 47,800 candidates moved the vapour by 5e-6 of its largest
cell and the texel masses by 2e-5 over these 6 steps, the first stencil alone by 2e-3 and 7e-3."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.config import load_scene
from hpcevap.exchange.gather import CellGather, stencil_candidates
from hpcevap.exchange.neighbors import PAIRS
from hpcevap.model import Model

from .scenes import SCENES, TEST_RESOLUTION, Budget
from .synthetic import make_grid
from .test_mass_exchange import run_algorithm2

DEVICES = [d.alias for d in wp.get_devices()]


def _same(a: np.ndarray, b: np.ndarray, device: str, what: str) -> None:
    if wp.get_device(device).is_cpu:
        np.testing.assert_array_equal(a, b, err_msg=what)
    else:
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-8 * max(np.abs(b).max(), 1e-300), err_msg=what)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dt", [1e-3, 1e9])
def test_algorithm2_gathered_equals_pair_by_pair(device: str, dt: float) -> None:
    # Many texels over few cells, some cells dry, some texels empty or full (the adversarial set-up of
    # test_mass_exchange, 25 texels a cell); at 1e9 s every balance factor binds somewhere.
    rng = np.random.default_rng(6)
    n = 600
    x = rng.uniform(0.0, 0.03, (n, 3))
    m_max = rng.uniform(0.0, 1e-8, n)
    m_t = m_max * rng.choice([0.0, 0.3, 1.0], n)
    t_t = rng.uniform(273.2, 423.15, n)
    area = rng.uniform(1e-5, 1e-4, n)
    out = {}
    for mode in ("atomic", "gather", "gather again"):
        grid = make_grid((3, 3, 3), vapor=2e-8, rng=np.random.default_rng(7), device=device)
        m1, w_c, ev, co, _ = run_algorithm2(
            grid, x, m_t, m_max, t_t, area, dt, device=device, gather=mode != "atomic"
        )
        out[mode] = {"texel": m1, "w_cond": w_c, "evap": ev, "cond": co, "vapor": grid.cell_vapor.numpy()}
    for what, ref in out["atomic"].items():
        _same(out["gather"][what], ref, device, what)
        # Deterministic on every device: no atomics, a fixed order.
        np.testing.assert_array_equal(out["gather again"][what], out["gather"][what], err_msg=what)


def test_the_candidates_of_a_pair_are_its_two_stencil_cells_in_air() -> None:
    # Texel 0: corner 0 names cell 5 in both stencils (listed once), corner 1 a solid cell (dropped) in the
    # first; the second stencil names cells 7 and 9.
    stencil = np.full((2, 2, PAIRS), -1, np.int32)
    stencil[0, 0, :2] = [5, 3]
    stencil[0, 1, :2] = [5, 7]
    stencil[1, 1, 0] = 9
    flag = np.zeros(10, np.int32)
    flag[3] = 1
    c = stencil_candidates(stencil.reshape(-1), flag)
    assert c.shape == (2, PAIRS, 2)
    assert c[0, 0].tolist() == [5, -1] and c[0, 1].tolist() == [-1, 7] and c[1, 0].tolist() == [-1, 9]
    g = CellGather(c, wp.get_device("cpu"))
    assert g.count == 3 and g.cell.numpy()[:3].tolist() == [5, 7, 9]
    assert g.start.numpy().tolist() == [0, 1, 2, 3]
    assert g.pair.numpy()[:3].tolist() == [0, 1, 8]  # p = t * PAIRS + n, ascending per cell


def _run(name: str, device: str, gather: bool, steps: int) -> Budget:
    model = Model.from_scene(load_scene(SCENES / f"{name}.toml", TEST_RESOLUTION[name]), device)
    x = model.exchange
    x.texel_gather = x.texel_cell_gather() if gather else None
    b = Budget(model)
    vap, liq, tex, fog, inflow = b.parts()
    b.initial = vap + liq + tex + fog - inflow
    dt = model.scene.config.time.dt_s
    for _ in range(steps):
        for s in model.systems:
            s.step(dt)
        b.record()
    return b


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", ["sca_logo_tex", "sca_logo"])
def test_a_mirror_gathered_equals_pair_by_pair(name: str, device: str) -> None:
    # sca_logo_tex has static cell flags (the masked pairs are the candidates), sca_logo's liquid slots make
    # them change (both stencils are); warm humid air condenses on the cold mirror in both.
    runs = {gather: _run(name, device, gather, 6) for gather in (False, True)}
    atomic, gathered = runs[False].model, runs[True].model
    assert gathered.exchange.texel_gather.count > 0
    fields = {
        "cell_vapor": lambda m: m.air.cell_vapor,
        "texel_mass": lambda m: m.surface.texel_mass,
        "cell_condensed": lambda m: m.exchange.cell_condensed,
        "cell_evaporated": lambda m: m.exchange.cell_evaporated,
        "cell_temperature": lambda m: m.air.cell_temperature,
    }
    for what, get in fields.items():
        _same(get(gathered).numpy(), get(atomic).numpy(), device, what)
    assert gathered.surface.water_mass() > 0.0  # texels condensed
    for b in runs.values():  # the budget closes as in test_scenes (each transfer still one float64 number)
        assert max(abs(e) for e in b.errors) < 1e-12 and min(b.minima) >= 0.0
