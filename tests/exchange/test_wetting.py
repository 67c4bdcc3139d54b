"""Wetting history (§6.3, Wang et al. 2005): the texels under a drop resting on a textured plate are marked
wet (issue 8). Particles rest about one spacing s above the rigid's surface samples (0.9-1.1 s under a settled
drop); the former contact distance 0.75 s marked almost none of the texels beneath them."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.config.exchange import ExchangeConfig
from hpcevap.exchange.condensation import wet_contact
from hpcevap.exchange.texel_bins import build_texel_bins, texel_lanes
from hpcevap.model import init_warp

init_warp()
DEVICES = [d.alias for d in wp.get_devices()]
"""Every device present: the kernels must run on each."""

S = 0.0005
"""Particle spacing [m] (the paper's Drop)."""


def wet_texels(device: str, heights: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """(wet flag per texel, texel positions): a 7 x 7 patch of particles at spacing S, resting at
    ``heights`` [m] above a plate z = 0 textured with texels of S / 4."""
    t = (np.arange(-40, 40) + 0.5) * 0.25 * S
    tx, ty = np.meshgrid(t, t, indexing="ij")
    texel_x = np.column_stack([tx.ravel(), ty.ravel(), np.zeros(tx.size)])
    p = np.arange(-3, 4) * S
    px, py = np.meshgrid(p, p, indexing="ij")
    particle_x = np.column_stack([px.ravel(), py.ravel(), heights])
    active = np.ones(len(particle_x), dtype=np.int32)
    return contact(device, texel_x, particle_x, active, factor * S), texel_x


def contact(
    device: str, texel_x: np.ndarray, particle_x: np.ndarray, active: np.ndarray, radius: float
) -> np.ndarray:
    """The texels that ``wet_contact`` marks wet (float32 positions, as the systems hold them), launched as
    ExchangeSystem launches it: static bins, a block of ``texel_lanes`` per particle."""
    dev = wp.get_device(device)
    texel_x = texel_x.astype(np.float32)
    bins = build_texel_bins(texel_x, radius, dev)
    lanes = texel_lanes(dev)
    wet_time = wp.full(len(texel_x), 100.0, dtype=wp.float32, device=device)
    wp.launch(
        wet_contact,
        dim=(len(particle_x), lanes),
        block_dim=lanes,
        inputs=[
            bins,
            wp.array(texel_x, dtype=wp.vec3, device=device),
            wp.array(particle_x.astype(np.float32), dtype=wp.vec3, device=device),
            wp.array(active.astype(np.int32), dtype=wp.int32, device=device),
            radius,
            wet_time,
        ],
        device=device,
    )
    return wet_time.numpy() == 0.0


@pytest.mark.parametrize("device", DEVICES)
def test_particles_resting_one_spacing_up_mark_the_texels_beneath(device):
    rng = np.random.default_rng(3)
    factor = ExchangeConfig().wet_contact_factor  # the shipped default
    for heights in (np.full(49, 1.0 * S), np.full(49, 1.1 * S), rng.uniform(0.9, 1.1, 49) * S):
        wet, x = wet_texels(device, heights, factor)
        # The drop's footprint: the S x S patch each particle stands for, 7 S square.
        footprint = np.all(np.abs(x[:, :2]) < 3.5 * S, axis=1)
        assert wet[footprint].all(), (
            heights[0],
            np.count_nonzero(wet[footprint]),
            np.count_nonzero(footprint),
        )
        # ... and beyond it at most one spacing (the contact line is uncertain by about that much anyway).
        assert not wet[np.any(np.abs(x[:, :2]) > 4.5 * S, axis=1)].any()
    # The former 0.75 s: particles one spacing up touch no texel at all.
    wet, x = wet_texels(device, np.full(49, 1.0 * S), 0.75)
    assert not wet.any()
