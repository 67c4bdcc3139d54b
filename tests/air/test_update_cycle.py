"""Multi-rate coupling (``air.update_dt_s``, ``air/update_cycle.py``): the air advanced once every N coupled
steps by their summed time, the exchange writing into the cells in between.

What must hold: the air advances by exactly the coupled time (no time lost or doubled, a dt change included);
the water budget closes at every step, also mid-cycle (the exchange's vapour goes straight into the cells);
N = 1 is the every-step coupling to the bit; a run resumed mid-cycle is the uninterrupted run to the bit; a
run at a constant dt replays two graphs (air and no air).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from hpcevap.air.update_cycle import AirUpdateCycle
from hpcevap.config import load_scene
from hpcevap.coupled import SolverCoupled
from hpcevap.model import Model, init_warp

DEVICES = [d.alias for d in wp.get_devices()]
DROP = ("configs/scenes/drop_notex.toml", ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001"])


def test_the_air_advances_by_the_coupled_time() -> None:
    cycle = AirUpdateCycle(0.004)
    dts = [0.001] * 9 + [0.0005] * 5 + [0.003] * 4
    advanced = [cycle.advance_by(dt) for dt in dts]
    # 4 steps of 1 ms a cycle; the dt change after step 9 ends that cycle with its first 0.5 ms step
    assert [a > 0.0 for a in advanced[:9]] == [False, False, False, True] * 2 + [False]
    assert advanced[9] == pytest.approx(0.0015)
    assert math.fsum(advanced) + cycle.lag() == pytest.approx(math.fsum(dts), rel=1e-15)
    # at most update_dt at once, but for the step after a dt change: the pending time and that step
    assert all(a <= 0.004 * (1 + 1e-12) for i, a in enumerate(advanced) if i not in (9, 14))
    assert advanced[14] == pytest.approx(4 * 0.0005 + 0.003)
    # a dt above update_dt advances the air every step; the air's own bound shortens the cycle
    assert AirUpdateCycle(0.004).steps_per_update(0.005) == 1
    cycle = AirUpdateCycle(0.004)
    cycle.bound = 0.0025
    assert cycle.steps_per_update(0.001) == 2
    assert AirUpdateCycle(None).advance_by(0.001) == 0.001
    # exact multiples are not lost to rounding: 4.0 ms / 0.4 ms is 10 steps
    assert AirUpdateCycle(0.004).steps_per_update(0.0004) == 10


def test_the_cycle_state_round_trips() -> None:
    a, b = AirUpdateCycle(0.004), AirUpdateCycle(0.004)
    for _ in range(3):
        a.advance_by(0.001)
    b.restore(a.state())
    assert [a.advance_by(0.001) for _ in range(5)] == [b.advance_by(0.001) for _ in range(5)]


def _model(device: str, update_dt: float | None) -> Model:
    extra = [] if update_dt is None else [f"air.update_dt_s={update_dt}"]
    return Model.from_scene(load_scene(DROP[0], DROP[1] + extra), device)


def _state(model: Model) -> dict[str, np.ndarray]:
    liq, air = model.liquid, model.air
    return {
        "x": liq.particle_x.numpy().copy(),
        "mass": liq.particle_mass.numpy().copy(),
        "vapor": air.cell_vapor.numpy().copy(),
        "temperature": air.cell_temperature.numpy().copy(),
        "u": air.face_u.numpy().copy(),
    }


def _stepped(model: Model, steps: int, dt: float, solver: SolverCoupled | None = None) -> SolverCoupled:
    solver = solver or SolverCoupled(model)
    for _ in range(steps):
        solver.step(dt)
    wp.synchronize_device(model.device)
    return solver


def _total_water(model: Model) -> float:
    return model.air.water_mass() + model.liquid.water_mass()


@pytest.mark.parametrize("device", DEVICES)
def test_one_step_per_update_is_the_every_step_coupling(device: str) -> None:
    init_warp()
    dt = 0.0004
    runs = []
    for update_dt in (None, dt):
        model = _model(device, update_dt)
        _stepped(model, 6, dt)
        runs.append(_state(model))
    for key, every_step in runs[0].items():
        np.testing.assert_array_equal(runs[1][key], every_step, err_msg=key)


@pytest.mark.parametrize("device", DEVICES)
def test_budget_closes_mid_cycle_and_the_air_moves_what_accumulated(device: str) -> None:
    init_warp()
    dt = 0.0004
    model = _model(device, 3 * dt)
    solver = SolverCoupled(model)
    total0 = _total_water(model)
    vapor_at = []
    for step in range(9):
        _stepped(model, 1, dt, solver)
        err = _total_water(model) - total0 - model.air.inflow_total()
        assert abs(err) <= 1e-12 * total0, (step, err)
        vapor_at.append(model.air.cell_vapor.numpy().copy())
        assert model.air.diagnostics()["air_time_lag"] == pytest.approx(((step + 1) % 3) * dt, abs=1e-15)
        if step >= 2:  # the air has advanced once at least, by three steps
            assert model.air.last_dt == pytest.approx(3 * dt)
    assert model.air.cycle.pending == 0
    assert len(solver._graphs) == (2 if solver.use_graph else 0)
    # between updates only the exchange touches the cells: vapour changes only in cells next to liquid; an
    # update also moves it elsewhere (advection and diffusion spread it by at least one cell)
    changed_held = np.abs(vapor_at[4] - vapor_at[3]) > 0.0
    changed_update = np.abs(vapor_at[5] - vapor_at[4]) > 0.0
    assert changed_update.sum() > changed_held.sum()


@pytest.mark.parametrize("device", DEVICES)
def test_a_run_resumed_mid_cycle_is_the_uninterrupted_run(device: str) -> None:
    init_warp()
    dt = 0.0004
    straight = _model(device, 4 * dt)
    _stepped(straight, 10, dt)
    expected = _state(straight)

    first = _model(device, 4 * dt)
    _stepped(first, 6, dt)  # two steps into the second cycle
    saved = {s.name: {k: a.numpy().copy() for k, a in s.checkpoint_arrays().items()} for s in first.systems}
    assert saved["air"]["update_cycle"][0] == 2.0
    resumed = _model(device, 4 * dt)
    for system in resumed.systems:
        system.restore_arrays(saved[system.name])
    resumed.liquid.last_dt = dt
    _stepped(resumed, 4, dt)
    for key, value in expected.items():
        np.testing.assert_array_equal(_state(resumed)[key], value, err_msg=key)
