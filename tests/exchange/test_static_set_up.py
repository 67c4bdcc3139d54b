"""Work whose result a scene fixes at set-up is done once there, not every step: without liquid the cell flags
are the static flags for the whole run (no classification, no re-masking of the surfel pairs, multigrid
levels built once, no wetting history), and with every rigid fixed no texel books latent heat into a rigid
(no ``apply_rigid_heat``). The launch tests failed while every step launched that work."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import xarray as xr

from hpcevap.config import load_scene
from hpcevap.exchange import steps
from hpcevap.model import Model
from hpcevap.simulation import Simulation
from hpcevap.surface.system import NEVER_WET_S
from tests.exchange.scenes import SCENES, TEST_RESOLUTION

FLAG_WORK = ("reset_flags", "mark_liquid", "flags_changed", "mask_static_pairs", "advance_wetting_history")
PREPARE = ("face_weights", "coarsen_flags", "coarsen_weights", "level_diagonal")  # Multigrid.prepare


def _model(name: str, *extra: str) -> Model:
    return Model.from_scene(load_scene(SCENES / f"{name}.toml", [*TEST_RESOLUTION[name], *extra]), "cpu")


def _counted_step(model: Model, dt: float) -> Counter[str]:
    """Launches per kernel name in one step of dt."""
    seen: Counter[str] = Counter()
    launch = model.launcher.launch

    def spy(phase, kernel, *args, **kwargs):
        seen[kernel.key] += 1
        return launch(phase, kernel, *args, **kwargs)

    model.launcher.launch = spy
    try:
        for s in model.systems:
            s.step(dt)
    finally:
        model.launcher.launch = launch
    return seen


def _kernels_per_step(model: Model) -> Counter[str]:
    """Launches per kernel name in one step at the scene's dt, after a first step."""
    dt = model.scene.config.time.dt_s
    for s in model.systems:
        s.step(dt)
    return _counted_step(model, dt)


def test_without_liquid_the_step_launches_no_flag_work() -> None:
    for name in ("pool_box", "sca_logo_tex"):
        m = _model(name)
        assert m.liquid is None and m.air.flags_static and not m.surface.tracks_wetting
        assert m.air.pressure_solver.preconditioner is not None  # the multigrid is in use
        k = _kernels_per_step(m)
        assert all(k[n] == 0 for n in (*FLAG_WORK, *PREPARE)), (name, k)
        assert k["pcg_matvec"] > 0 and k["texel_update"] == 1  # the solves and Algorithm 2 still run
        # The texels keep the history nothing reads (as adding dt to NEVER_WET_S left it in float32).
        np.testing.assert_array_equal(m.surface.texel_wet_time.numpy(), np.float32(NEVER_WET_S))


def test_with_liquid_the_flag_work_runs_every_step() -> None:
    m = _model("drop")
    assert m.liquid is not None and not m.air.flags_static and m.surface.tracks_wetting
    k = _kernels_per_step(m)
    assert k["reset_flags"] == k["mark_liquid"] == k["advance_wetting_history"] == 1, k
    # the flags compared twice, for the multigrid's levels and the static surfels' pairs, each of which is
    # then rebuilt in a step whose flags changed (tests/exchange/test_mask_gate.py)
    assert k["flags_changed"] == 2, k
    assert k["mask_static_pairs"] in (0, 2), k
    levels = m.air.pressure_solver.preconditioner.levels
    assert (k["face_weights"], k["level_diagonal"]) in ((0, 0), (1, levels)), k


def test_the_multigrid_levels_are_rebuilt_when_and_only_when_the_flags_changed() -> None:
    """``Multigrid.prepare`` launches its level kernels only in steps whose cell flags differ from those of
    its last preparation, and its levels are then those of the current flags: over the drop's first 60
    steps (falling 1 cm onto the plate and spreading) some steps rebuild and some do not, and at the end the
    level arrays equal a preparation from scratch."""
    m = _model("drop")
    mg = m.air.pressure_solver.preconditioner
    dt = 4.0e-4
    rebuilt = [_counted_step(m, dt)["level_diagonal"] > 0 for _ in range(60)]
    assert any(rebuilt) and not all(rebuilt), rebuilt
    got = [a.numpy().copy() for a in (*mg.diag, *mg.flag[1:])]
    mg.prepared_flag.fill_(-1)  # a preparation from scratch with the current flags
    a = m.air
    mg.prepare(a.cell_flag, a.open_count, **a.pressure_operator())
    for g, want in zip(got, (*mg.diag, *mg.flag[1:]), strict=True):
        np.testing.assert_array_equal(g, want.numpy())


def test_the_set_up_products_are_what_a_step_would_recompute() -> None:
    m = _model("pool_box")
    a, x = m.air, m.exchange
    mg = a.pressure_solver.preconditioner
    for _ in range(5):
        for s in m.systems:
            s.step(m.scene.config.time.dt_s)

    def snapshot() -> dict[str, bytes]:
        arrays = {"cell_flag": a.cell_flag, "static_flag": a.static_flag}
        arrays |= {n: getattr(x, n) for n in ("texel_pair_cell", "texel_pair_weight")}
        arrays |= {n: getattr(x, n) for n in ("rigid_pair_cell", "rigid_pair_weight")}
        for lv in range(mg.levels):
            arrays |= {f"diag{lv}": mg.diag[lv], **{f"w{lv}{i}": w for i, w in enumerate(mg.weights[lv])}}
            if lv:
                arrays[f"flag{lv}"] = mg.flag[lv]
        return {n: arr.numpy().tobytes() for n, arr in arrays.items()}

    kept = snapshot()
    assert kept["cell_flag"] == kept["static_flag"]
    steps.mask_static_surfels(x)
    mg.prepared = None  # forget the preparation, so that prepare launches again
    mg.prepare(a.cell_flag, a.open_count, **a.pressure_operator())
    assert snapshot() == kept


def test_fixed_rigids_take_no_latent_heat_and_free_ones_do() -> None:
    fixed = _model("pool_box")
    x = fixed.exchange
    assert fixed.rigids.all_fixed and x.cfg.latent_heat and not x.rigid_heat_on
    assert np.all(x.texel_rigid.numpy() == -1)
    k = _kernels_per_step(fixed)
    assert k["texel_update"] == 1 and k["apply_rigid_heat"] == 0
    assert np.all(x.rigid_heat.numpy() == 0.0)

    free = _model("pool_box", "rigid.0.fixed_temperature=false")
    x = free.exchange
    assert not free.rigids.all_fixed and x.rigid_heat_on
    np.testing.assert_array_equal(x.texel_rigid.numpy(), free.surface.texel_closest_rigid.numpy())
    t0 = free.rigids.rigid_temperature.numpy().copy()
    k = _kernels_per_step(free)
    assert k["texel_update"] == 1 and k["apply_rigid_heat"] == 1
    assert np.any(free.rigids.rigid_temperature.numpy() < t0)  # the evaporating pool cools its rigid


def _state(model: Model) -> dict[str, np.ndarray]:
    out = {f"{s.name}/{k}": a.numpy() for s in model.systems for k, a in s.checkpoint_arrays().items()}
    x = model.exchange
    out |= {n: getattr(x, n).numpy() for n in ("texel_pair_weight", "rigid_pair_weight", "texel_rigid")}
    out["rigid_temperature"] = model.rigids.rigid_temperature.numpy()
    out["cell_flag"] = model.air.cell_flag.numpy()
    mg = model.air.pressure_solver.preconditioner
    out |= {f"diag{lv}": d.numpy() for lv, d in enumerate(mg.diag)}
    return out


def test_a_resumed_run_without_liquid_equals_the_uninterrupted_run(tmp_path: Path) -> None:
    full = _model("pool_box")
    Simulation(full, tmp_path / "full", stop_step=12).run()
    Simulation(_model("pool_box"), tmp_path / "split", stop_step=6).run()
    second = _model("pool_box")
    sim = Simulation(second, tmp_path / "split", stop_step=12)
    sim.resume()
    assert sim.step_count == 6
    sim.run()
    a, b = _state(full), _state(second)
    assert set(a) == set(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    da = xr.open_dataset(tmp_path / "full" / "diagnostics.nc", decode_times=False)
    db = xr.open_dataset(tmp_path / "split" / "diagnostics.nc", decode_times=False)
    for name in da.data_vars:
        if name not in ("wall_time", "wall_time_per_step", "steps_per_second"):
            np.testing.assert_array_equal(da[name].values, db[name].values, err_msg=name)
