"""A captured and replayed step (CUDA graph, or Warp's CPU replay) equals the step launched kernel by kernel.

The whole step is one graph on every device (``coupled.SolverCoupled``); its device loops (PCISPH's and
DFSPH's iterations, the air's CG and advection sub-steps) must run inside the replay exactly as they do
launched one by one. Bit-identical is the tolerance: the same kernels on the same data in the same order.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.config import load_scene
from hpcevap.coupled import SolverCoupled
from hpcevap.model import Model, init_warp

DEVICES = [d.alias for d in wp.get_devices()]
CASES = {
    # liquid, air, rigid, texels and exchange on a 16^3 grid, ~500 particles; PCISPH
    "drop": ("configs/scenes/drop.toml", ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.002"]),
    # DFSPH's two device loops in a box tank
    "hydrostatic_dfsph": (
        "configs/scenes/hydrostatic.toml",
        ["liquid.pressure_solver=dfsph", "liquid.particle_spacing_m=0.01"],
    ),
}


def _state(model: Model) -> dict[str, np.ndarray]:
    out = {}
    liq = model.liquid
    out["x"], out["v"] = liq.particle_x.numpy(), liq.particle_v.numpy()
    out["temperature"] = liq.particle_temperature.numpy()
    if model.air is not None:
        out["vapor"], out["heat"] = model.air.cell_vapor.numpy(), model.air.heat.numpy()
    return out


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("case", sorted(CASES))
def test_replayed_step_equals_launched_step(case: str, device: str) -> None:
    init_warp()
    path, overrides = CASES[case]
    states = []
    for use_graph in (False, True):
        scene = load_scene(path, overrides)
        model = Model.from_scene(scene, device)
        solver = SolverCoupled(model, use_graph=use_graph)
        x0 = model.liquid.particle_x.numpy().copy()  # on the CPU numpy() is a view
        dt = float(scene.config.time.dt_s)
        for _ in range(12):
            solver.step(dt)
        wp.synchronize_device(device)
        assert len(solver._graphs) == (1 if use_graph else 0)
        states.append(_state(model))
    for key, launched in states[0].items():
        np.testing.assert_array_equal(states[1][key], launched, err_msg=key)
    assert np.abs(states[1]["x"] - x0).max() > 0.0  # the replay moved the particles
