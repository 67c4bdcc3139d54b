"""The static texel bins (hpcevap/exchange/texel_bins.py) find every texel within the query radius, as a
brute-force search does: the wetting contact over a curved, sparse texel cloud, with particles inside,
beside and far outside the bins' box."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.exchange.texel_bins import MAX_BINS, build_texel_bins
from hpcevap.model import init_warp

from .test_wetting import contact

init_warp()

DEVICES = [d.alias for d in wp.get_devices()]


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("radius", [1.0e-3, 7.0e-3])
def test_wet_contact_marks_exactly_the_texels_within_reach(device: str, radius: float) -> None:
    rng = np.random.default_rng(3)
    # a glass wall: texels on a cylinder of radius 30 mm, 80 mm tall, unevenly spaced
    phi = rng.uniform(0.0, 2.0 * np.pi, 20000)
    z = rng.uniform(0.0, 0.08, 20000)
    texel_x = np.column_stack([0.03 * np.cos(phi), 0.03 * np.sin(phi), z]).astype(np.float32)
    # particles near the wall, inside the glass, and far outside the texels' bounding box
    particle_x = np.concatenate(
        [
            texel_x[rng.choice(len(texel_x), 40)] + rng.normal(0.0, radius, (40, 3)),
            rng.uniform(-0.02, 0.02, (20, 3)) + [0.0, 0.0, 0.04],
            [[1.0, 1.0, 1.0], [-1.0, 0.0, 0.04], [0.0, 0.0, -0.5]],
        ]
    ).astype(np.float32)
    active = np.ones(len(particle_x), dtype=np.int32)
    active[1] = 0  # an inactive particle wets nothing
    wet = contact(device, texel_x, particle_x, active, radius)
    # float32 distances, as the kernel computes them
    d = np.linalg.norm(texel_x[None, :, :] - particle_x[active == 1][:, None, :], axis=2)
    expected = (d <= np.float32(radius)).any(axis=0)
    assert expected.sum() > 50  # the near-wall particles do reach texels
    np.testing.assert_array_equal(wet, expected)


def test_a_sparse_spread_of_texels_gets_coarser_bins_not_a_huge_grid() -> None:
    # two texels 100 m apart with a 1 mm radius would need 1e15 bins of 1 mm
    x = np.array([[0.0, 0.0, 0.0], [100.0, 100.0, 100.0]], dtype=np.float32)
    bins = build_texel_bins(x, 1.0e-3, wp.get_device("cpu"))
    assert bins.nx * bins.ny * bins.nz <= MAX_BINS
    assert 1.0 / bins.inv_h >= 1.0e-3
    assert bins.start.numpy()[-1] == 2
