"""The static surfels' pairs are re-masked only in steps whose cell flags changed (hpcevap/exchange/steps.py,
``neighbors``), and are then always those of the current flags."""

from __future__ import annotations

import numpy as np

from hpcevap.exchange import steps

from .scenes import run


def test_pairs_are_those_of_the_current_flags_and_unchanged_flags_skip_the_masking():
    # The drop falls 1 cm onto the plate (~45 ms) and spreads: its liquid cells change in some steps, not in
    # others. 150 steps of 0.4 ms (the liquid's stable bound at this resolution: 0.48 ms).
    b = run("drop", 0)
    x = b.model.exchange
    launches = [0]

    def count(phase: str) -> None:
        launches[0] += phase == "exchange.neighbors"

    x.launcher.on_launch = count
    per_step = []
    for _ in range(150):
        launches[0] = 0
        for s in b.model.systems:
            s.step(4.0e-4)
        per_step.append(launches[0])
    x.launcher.on_launch = None
    per_step = np.array(per_step)
    # the scratch cleared, the cells near air marked, the particles paired, the stale flag cleared, the flags
    # compared: 5 launches; with the masking 2 more (rigids and texels)
    assert set(per_step) <= {5, 7}, per_step
    assert (per_step == 7).any() and (per_step == 5).any(), per_step
    pairs = [a.numpy().copy() for a in (x.texel_pair_cell, x.texel_pair_weight, x.rigid_pair_cell)]
    steps.mask_static_surfels(x)  # what masking with the current flags gives
    again = [a.numpy() for a in (x.texel_pair_cell, x.texel_pair_weight, x.rigid_pair_cell)]
    for got, want in zip(pairs, again, strict=True):
        np.testing.assert_array_equal(got, want)
