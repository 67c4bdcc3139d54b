"""Particle seeding texture (paper §4.3, §6.3): Poisson-disk seeds and the texels each seed draws from.

Each texel of an emitting rigid belongs to exactly one seed: the nearest seed of its own chart (a discrete
Voronoi cell on the surface). The sets are disjoint and cover the chart, so emitting a particle at a seed
takes mass exactly from its own texels and every texel's water can be emitted somewhere. A chart that got
no seed (one narrower than r, all blocked by a neighbour's seeds) hands its texels to the nearest seed of
the same rigid.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hpcevap.surface.atlas import Atlas, Patch
from hpcevap.surface.neighbors import nearest
from hpcevap.surface.poisson_bridson2007 import poisson_disk_seeds


@dataclass
class Seeding:
    x: np.ndarray
    """(s, 3) lifted seeding positions [m]: where an emitted particle is placed."""
    surface_x: np.ndarray
    normal: np.ndarray
    chart: np.ndarray
    body: np.ndarray
    texel_start: np.ndarray
    """CSR (s + 1): seed s owns texels ``texels[texel_start[s]:texel_start[s + 1]]``."""
    texels: np.ndarray
    texel_seed: np.ndarray
    """(count,) the seed of every texel, -1 for texels of rigids that do not emit."""


def build_seeding(
    atlas: Atlas, emitting_bodies: set[int], r: float, lift: float, seed: int, rim_margin: float = 0.0
) -> Seeding:
    """Poisson-disk seeds on the emitting bodies' charts, and each texel's seed. Seeds keep ``rim_margin``
    from the rim of a flat face (``Patch.rim_distance``): a particle emitted within its support radius of a
    convex edge has boundary particles only below and beside it, and the Akinci boundary pressure pushes it
    over the rim (on sca_logo's mirror particles emitted 0.3 mm from the rim slid off it and fell to the
    floor of the box)."""
    rng = np.random.default_rng(seed)
    patches = [
        _away_from_rim(p, rim_margin) for p in atlas.patches if atlas.charts[p.chart].body in emitting_bodies
    ]
    x, surf, normal, chart = poisson_disk_seeds(patches, r, lift, rng)
    chart_body = np.array([c.body for c in atlas.charts], np.int32)
    body = chart_body[chart] if len(chart) else np.zeros(0, np.int32)
    texel_seed = np.full(atlas.count, -1, np.int64)
    for cid, c in enumerate(atlas.charts):
        if c.body not in emitting_bodies:
            continue
        mine = np.nonzero(chart == cid)[0]
        if len(mine) == 0:
            mine = np.nonzero(body == c.body)[0]
        if len(mine) == 0:
            continue
        # Search radius 2r: Bridson leaves no gap wider than 2r, so nearly every texel finds its seed there.
        local = nearest(atlas.x[c.start : c.stop], surf[mine], 2.0 * r)
        texel_seed[c.start : c.stop] = mine[local]
    owned = np.nonzero(texel_seed >= 0)[0]
    order = owned[np.argsort(texel_seed[owned], kind="stable")]
    counts = np.bincount(texel_seed[owned], minlength=len(x)) if len(x) else np.zeros(0, np.int64)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    return Seeding(x, surf, normal, chart, body, start, order.astype(np.int32), texel_seed.astype(np.int32))


def _away_from_rim(patch: Patch, margin: float) -> Patch:
    if patch.rim_distance is None or margin <= 0.0:
        return patch
    inside, rim = patch.inside, patch.rim_distance
    return replace(patch, inside=lambda p: inside(p) & (rim(p) >= margin))
