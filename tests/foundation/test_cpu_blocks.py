"""The GPU's block code on the CPU: with ``wp.config.enable_cpu_blocks`` Warp runs a CPU block of n threads as
n cooperative fibers, so the kernels that split an item over lanes (``launch.item_lanes``: the liquid's
neighbour-list passes, the texel queries, the emission seeds, the cell-major texel gathers) and the one-block
``fused_cycle`` of the multigrid's coarse levels take the paths they take on a GPU. Four liquid and texture
scenes at test resolution run 15 steps that way, in a fresh interpreter (the flag is process-wide and part
of each module's build), and once more here with one lane a block; the two must agree to rounding.

Why the tolerances: the lanes only reorder sums (a tile_sum over lanes against one lane's running sum), so
the states differ by rounding that grows over the steps. Measured after 15 steps: positions 3e-9 m
(drop) and 1.8e-7 m (glass, 2,520 particles), cell vapour 1.7e-15 kg against 4.4e-9 kg at most, texel
mass 8e-27 kg against 4e-13 kg. The bounds are a thousandth of the particle spacing and 1e-6 of the
largest value: far above rounding, far below what a wrong lane (a neighbour missed or counted twice, an
unsynchronised block) changes, which is a whole particle's share of a sum.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hpcevap.model import Model
from tests.exchange.scenes import run

ROOT = Path(__file__).resolve().parents[2]
SCENES = ("drop", "sca_logo", "glass", "sca_logo_tex")
STEPS = 15

BLOCKS_RUN = """
import sys
import numpy as np
import warp as wp

wp.config.enable_cpu_blocks = True
from tests.exchange.scenes import run
from tests.foundation.test_cpu_blocks import state

out = {}
for name in sys.argv[2:]:
    b = run(name, %d, [])
    m = b.model
    mg = m.air.pressure_solver.preconditioner
    out[name + "_fused_threads"] = np.array(mg.fused_threads)
    out[name + "_budget"] = np.array(max(abs(e) for e in b.errors))
    if m.liquid is not None:
        out[name + "_lanes"] = np.array(m.liquid.lanes)
    if m.surface is not None:
        out[name + "_gather"] = np.array(m.exchange.texel_gather is not None)
    for key, value in state(m).items():
        out[name + "_" + key] = value
np.savez(sys.argv[1], **out)
"""


def state(m: Model) -> dict[str, np.ndarray]:
    """What the comparison reads of a model after the steps."""
    s = {"vapor": m.air.cell_vapor.numpy(), "T": m.air.cell_temperature.numpy()}
    if m.surface is not None:
        s["tex"] = m.surface.texel_mass.numpy()
    if m.liquid is not None:
        s["x"] = m.liquid.particle_x.numpy()
        s["m"] = m.liquid.particle_mass.numpy()
        s["active"] = m.liquid.particle_active.numpy()
    return {k: v.copy() for k, v in s.items()}


@pytest.mark.xdist_group("cpu_blocks")
def test_block_paths_on_cpu_fibers_agree_with_one_lane(tmp_path: Path) -> None:
    out = tmp_path / "blocks.npz"
    proc = subprocess.run(
        [sys.executable, "-c", BLOCKS_RUN % STEPS, str(out), *SCENES],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=1200,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    blocks = np.load(out)
    for name in SCENES:
        # the block paths were taken: several lanes where a GPU has them
        assert int(blocks[name + "_fused_threads"]) > 1, name
        if name + "_lanes" in blocks.files:
            assert int(blocks[name + "_lanes"]) > 1, name
        if name + "_gather" in blocks.files:
            assert bool(blocks[name + "_gather"]), name
        assert float(blocks[name + "_budget"]) < 1e-12, name  # the exchanges still balance
        b = run(name, STEPS, [])
        one = state(b.model)
        spacing = b.model.liquid.spacing if b.model.liquid is not None else None
        for key, ref in one.items():
            got = blocks[name + "_" + key]
            assert got.shape == ref.shape, (name, key)
            if key == "active":
                assert np.array_equal(got, ref), name
            elif key == "x":
                live = one["active"] != 0  # none yet in SCA Logo, whose droplets have not formed
                assert np.all(np.abs(got[live] - ref[live]) <= 1e-3 * spacing), name
            else:
                scale = max(float(np.abs(ref).max()), 1e-300)
                assert np.abs(got.astype(np.float64) - ref).max() <= 1e-6 * scale, (name, key)
