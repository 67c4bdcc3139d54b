"""A droplet of 8 particles on sca_logo's mirror (surface tension and adhesion on) falls and stays there.

PCISPH's first iterations on this droplet overshoot: cohesion pulls its 8 particles together, the first
pressure it builds predicts a jump of ~1.2 h (0.7 mm) into the mirror. Its densities at those predicted
positions must count the mirror's particles near x*, which the neighbour lists of x leave out beyond their
skin (hpcevap/liquid/neighbor_list.py); when they were missed, the droplet burst at 0.3-0.5 m/s within 20
steps and left the mirror.

8 particles are below the SPH support (docs/physics.md, "Coarse liquid"; run warns below 30): the pressure
that stops cohesion's collapse (63 Pa at step 6) pushes them apart beyond h, where cohesion no longer acts,
and they end as single particles on the mirror (8.3 mm wide, max density 0.97 rho0). Before the PCISPH loop
judged its own pressures the collapse met a zero pressure and the droplet stayed at 1.4-1.9 rho0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SCENE = Path(__file__).resolve().parents[2] / "configs" / "scenes" / "sca_logo.toml"
TEST_RESOLUTION = ["air.cell_size_m=0.01", "surface.texel_size_m=0.001"]  # as tests/exchange
DROPLET = (  # 2 x 2 x 2 particles of 0.6 mm, 1.5-2.7 mm above the mirror's face (the scene itself starts dry)
    'liquid.blocks=[{shape="box", min_m=[0.05, 0.05, 0.0115], max_m=[0.0512, 0.0512, 0.0127], '
    "temperature_K=277.15}]"
)


def test_sca_logo_droplet_rests_on_the_mirror() -> None:
    from hpcevap.validation.scene_outcome import run

    d = run(str(SCENE), [*TEST_RESOLUTION, DROPLET], stop_time=0.05, every=5, keep_model=True)
    assert d["status"] == "complete", d["status"]
    liq = d["model"].liquid
    act = liq.particle_active.numpy().astype(bool)
    v = np.linalg.norm(liq.particle_v.numpy()[act], axis=1)
    block_top = 0.0127  # the droplet's block (max_m), 2.7 mm above the mirror's face
    for c in d["checks"]:
        assert c["particles"] == 8 and c["on_plane"] == 8 and c["inside_rigid"] == 0, c
        # it only falls and spreads: never above the block it starts in (a burst threw it 10 mm up)
        assert c["z_max"] < block_top, c
    # It fell 1.8 mm (free-fall speed 0.19 m/s) and lands within ~20 ms; after 50 ms its particles move at
    # 0.048 m/s at most (pushed apart at the collapse, slowed by the boundary friction, 1e-4 m2/s). A droplet
    # that burst moves at 0.16-0.5 m/s then (lists without the grid search of a prediction beyond the skin):
    # the bound lies between, twice the measured.
    assert v.max() < 0.1, v
    print(f"sca_logo droplet after {d['steps']} steps: |v|max {v.max():.4f} m/s, z {d['checks'][-1]}")
