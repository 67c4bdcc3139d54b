"""A rigid plate holds liquid dropped on it (issue: liquid fell through the drop scenes' plate).

A single particle and a 100-particle block fall 1 cm onto a plate at the adaptive dt, at 1 ms and at the
drop scenes' maximum dt (4 ms), with the drop scenes' surface tension, adhesion and boundary friction. At
every step no particle centre may be inside the plate (host signed distance) or outside the domain. At the
adaptive dt the single particle ends resting on the plate and the pressure boundary holds it alone (the
position safeguard never acts); above the force bound, and for the block, SPH splashes and the safeguard may
act (and counts it).
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.geometry.shapes import signed_distance
from hpcevap.simulation import quantised_dt
from tests.liquid.conftest import build

DEVICES = [d.alias for d in wp.get_devices()]

PLATE = """
name = "plate_drop"
[domain]
origin_m = [-0.02, -0.02, -0.012]
size_m = [0.04, 0.04, 0.04]
[time]
dt_s = 0.004
steps = 10
[liquid]
particle_spacing_m = 0.001
surface_tension = 1.0
adhesion = 0.1
boundary_viscosity_m2_s = 1.0e-4
[[liquid.blocks]]
shape = "box"
min_m = {lo}
max_m = {hi}
[[rigid]]
name = "plate"
shape = "plane"
point_m = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
half_size_m = [0.015, 0.015]
"""

S = 0.001
BLOCKS = {
    "single": ([-0.5 * S, -0.5 * S, 0.01], [0.5 * S, 0.5 * S, 0.01 + S]),
    "block100": ([-2.5 * S, -2.5 * S, 0.01], [2.5 * S, 2.5 * S, 0.01 + 4 * S]),
}


def _build(tmp_path, block: str, device: str):
    lo, hi = BLOCKS[block]
    path = tmp_path / "plate.toml"
    path.write_text(PLATE.format(lo=lo, hi=hi))
    scene, _, _, liq = build(path, device=device)
    return scene, liq


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("block", ["single", "block100"])
@pytest.mark.parametrize("fixed_dt", [None, 0.001, 0.004], ids=["adaptive", "dt_1ms", "dt_max"])
def test_dropped_liquid_stays_on_the_plate(tmp_path, device, block, fixed_dt):
    scene, liq = _build(tmp_path, block, device)
    n = liq.initial_count
    assert n == (1 if block == "single" else 100)
    dt_max = scene.config.time.dt_s
    adaptive = fixed_dt is None
    t, step, dts = 0.0, 0, []
    # mean mechanical energy per unit mass after each step [J kg-1]; the time of the impact; the highest
    # particle centre from then on [m]
    energy, impact, risen = [], None, 0.0
    while t < 0.2:  # the fall takes 45 ms; the rest is settling
        if not adaptive:
            dt = fixed_dt
        elif step % 5 == 0:
            dt = quantised_dt(dt_max, liq.max_stable_dt())
        liq.step(dt)
        t, step = t + dt, step + 1
        dts.append(dt)
        x = liq.particle_x.numpy()[:n].astype(np.float64)
        sd = signed_distance(scene.config.rigid[0], x, scene.directory)
        assert sd.min() >= 0.0, (step, sd.min())
        eps = 1e-6  # float32 positions against the float64 domain faces
        assert np.all(np.abs(x[:, :2]) <= 0.02 + eps), step
        assert np.all((x[:, 2] >= -0.012 - eps) & (x[:, 2] <= 0.028 + eps)), step
        v = liq.particle_v.numpy()[:n].astype(np.float64)
        energy.append((t, 0.5 * (v * v).sum(axis=1).mean() + 9.81 * x[:, 2].mean()))
        impact = energy[-1] if impact is None and x[:, 2].min() < 2.0 * S else impact
        risen = risen if impact is None else max(risen, x[:, 2].max())
    if not adaptive:
        # Above the force bound (0.48 ms here) SPH splashes (at 4 ms the block's energy rises 8-fold):
        # what this test holds at a fixed dt is that nothing passed through the plate.
        return
    # The impact dissipates: 30 ms after the liquid reaches the plate its mechanical energy stays below
    # half its value then (measured for the block: 0.118 at the contact, below 0.04 J/kg from 17 ms on; the
    # single particle comes to rest), and no splashed particle rises to the 10 mm the liquid fell from
    # (before the PCISPH loop judged its own pressures, the block rebounded to 2 cm; measured since: 8.5 mm
    # at most, the block's top at the contact, 6.7 mm from 5 ms after it, 2.7 mm after 70 ms; 9.1 mm at
    # most with the mirrored boundary term).
    assert impact is not None
    late = [e for t_e, e in energy if t_e > impact[0] + 0.03]
    assert max(late) < 0.5 * impact[1], (max(late), impact)
    assert risen < 0.01, risen
    if block != "single":
        return
    corrections = int(liq.corrections.numpy()[0])
    v = liq.particle_v.numpy()[:n]
    # resting on the plate: well below the 10 mm it fell from (the block is 4 layers thick), not off its edge
    assert x[:, 2].max() < 8.0 * S and x[:, 2].mean() < 3.5 * S and np.abs(x[:, :2]).max() < 0.015
    assert np.abs(v[:, 2]).max() < 0.1
    assert max(dts) < dt_max  # the cohesion bound at 1 mm is below 4 ms ...
    assert corrections == 0  # ... and there the pressure boundary holds on its own
