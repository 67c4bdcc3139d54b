"""Poisson-disk seeding positions (Bridson 2007) and the disjoint texel sets each seed draws from."""

from __future__ import annotations

import numpy as np
import pytest

from tests.surface.scenes import build, write_scene

R_SEED = 0.01

PLANE = """
[[rigid]]
shape = "plane"
point_m = [0, 0, 0]
normal = [0, 0, 1]
half_size_m = [0.08, 0.05]
[rigid.texture]
emit_particles = true
"""
GLASS_AND_BOX = """
[[rigid]]
shape = "glass"
bottom_center_m = [0, 0, 0]
radius_m = 0.04
height_m = 0.06
wall_thickness_m = 0.005
[rigid.texture]
emit_particles = true
[[rigid]]
shape = "box"
center_m = [0.2, 0, 0]
half_extents_m = [0.03, 0.02, 0.025]
[rigid.texture]
emit_particles = true
[[rigid]]
shape = "sphere"
center_m = [-0.2, 0, 0]
radius_m = 0.03
[rigid.texture]
"""


def _min_pair_distance(x: np.ndarray) -> float:
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return float(d.min())


def _check_partition(surf) -> None:
    """Every texel of an emitting rigid belongs to exactly one seed, its nearest on the chart."""
    start, texels = surf.seed_texel_start.numpy(), surf.seed_texels.numpy()
    assert start[0] == 0 and start[-1] == len(texels) and np.all(np.diff(start) >= 1)
    emitting = np.nonzero(surf.body_emits[surf.atlas.body] == 1)[0]
    # Disjoint and complete: the concatenated sets are a permutation of the emitting texels.
    np.testing.assert_array_equal(np.sort(texels), emitting)
    owner = np.repeat(np.arange(surf.seed_count), np.diff(start))
    area = surf.atlas.area
    for cid, c in enumerate(surf.charts):
        if not surf.body_emits[c.body]:
            continue
        on_chart = (texels >= c.start) & (texels < c.stop)
        # Sums of whole texel areas: the chart area to float64 round-off.
        assert area[texels[on_chart]].sum() == pytest.approx(c.analytic_area, rel=1e-12), c.name
        seeds_here = np.unique(owner[on_chart])
        if np.all(surf.seeding.chart[seeds_here] == cid):  # the usual case: the chart's own seeds
            sx = surf.seeding.surface_x[seeds_here]
            tx = surf.atlas.x[texels[on_chart]]
            d = np.linalg.norm(tx[:, None] - sx[None], axis=2)
            own = np.searchsorted(seeds_here, owner[on_chart])
            # Voronoi: a texel's own seed is (one of) its nearest; ties within round-off (1e-12 m).
            assert np.all(d[np.arange(len(tx)), own] <= d.min(1) + 1e-12)


def test_plane_seeds_keep_r_and_cover_the_chart(tmp_path):
    surf = build(write_scene(tmp_path, PLANE, spacing=R_SEED, texel=0.002))
    x = surf.seed_x.numpy().astype(np.float64)
    surf_x, n = surf.seeding.surface_x, surf.seeding.normal
    assert surf.seed_radius == R_SEED and surf.seed_offset == pytest.approx(0.5 * R_SEED)
    # The seeds' float32 copies keep r up to float32 rounding of coordinates ~0.1 m (1e-8 m).
    assert _min_pair_distance(x) >= R_SEED - 1e-7
    np.testing.assert_allclose(x, surf_x + 0.5 * R_SEED * n, atol=1e-7)  # lifted one particle radius
    np.testing.assert_allclose(n, np.broadcast_to([0.0, 0.0, 1.0], n.shape), atol=1e-12)
    # Coverage: no point of the chart is 2r or more from a seed (Bridson's maximality up to k = 30 tries;
    # texel centres at 2 mm probe the chart).
    d = np.linalg.norm(surf.atlas.x[:, None] - surf_x[None], axis=2).min(1)
    assert d.max() < 2.0 * R_SEED
    # Density: a maximal Poisson-disk set covers between pi r^2 / 4 (hexagonal packing of r/2 discs,
    # densest) and ~pi r^2 per seed on average; seeds per area must lie between those bounds.
    per_seed = 4 * 0.08 * 0.05 / surf.seed_count
    assert 0.25 * np.pi * R_SEED**2 < per_seed < np.pi * R_SEED**2
    _check_partition(surf)


def test_seeds_keep_r_across_charts_and_sets_partition_each_chart(tmp_path):
    surf = build(write_scene(tmp_path, GLASS_AND_BOX, spacing=R_SEED, texel=0.004))
    x = surf.seed_x.numpy().astype(np.float64)
    assert _min_pair_distance(x) >= R_SEED - 1e-7  # also across the glass rim and the box edges
    # Only emitting rigids (glass 0, box 1) get seeds; the sphere's texels belong to none.
    assert set(np.unique(surf.seed_body.numpy())) == {0, 1}
    assert np.all(surf.texel_seed.numpy()[surf.atlas.body == 2] == -1)
    # Every chart of the emitting bodies got its own seeds (the 5 mm rim too: a seed lifted off its middle
    # is >= r from the wall seeds' lifted positions).
    for cid, c in enumerate(surf.charts):
        if c.body in (0, 1):
            assert np.sum(surf.seeding.chart == cid) >= 1, c.name
    _check_partition(surf)


def test_mesh_seeds_keep_r_and_cover_every_triangle(tmp_path):
    from tests.surface.test_surface_atlas import _box_obj

    _box_obj(tmp_path / "box.obj")
    rigid = '[[rigid]]\nshape = "mesh"\npath = "box.obj"\n[rigid.texture]\nemit_particles = true\n'
    surf = build(write_scene(tmp_path, rigid, spacing=R_SEED, texel=0.004))
    x = surf.seed_x.numpy().astype(np.float64)
    assert _min_pair_distance(x) >= R_SEED - 1e-7  # Bridson per triangle, checked across all of them
    gap = np.linalg.norm(surf.atlas.x[:, None] - surf.seeding.surface_x[None], axis=2).min(1)
    assert gap.max() < 2.0 * R_SEED  # measured 1.04 r
    _check_partition(surf)


def test_seeds_keep_the_liquid_support_radius_from_a_flat_rim(tmp_path):
    """With a liquid, no seed lies within its support radius h of a plane's rim (an emitted particle there is
    pushed over the convex edge by the boundary pressure); the inner rectangle is still covered."""
    liquid = "[liquid]\nparticle_spacing_m = 0.01\nmin_capacity = 10\n"
    surf = build(write_scene(tmp_path, liquid + PLANE, spacing=R_SEED, texel=0.002))
    h = 2.0 * 0.01  # support_radius_factor 2 x spacing
    sx = surf.seeding.surface_x
    rim = np.minimum(0.08 - np.abs(sx[:, 0]), 0.05 - np.abs(sx[:, 1]))
    assert surf.seed_count > 0 and rim.min() >= h - 1e-12, rim.min()
    tx = surf.atlas.x
    inner = np.minimum(0.08 - np.abs(tx[:, 0]), 0.05 - np.abs(tx[:, 1])) >= h
    d = np.linalg.norm(tx[inner][:, None] - sx[None], axis=2).min(1)
    assert d.max() < 2.0 * R_SEED
    _check_partition(surf)
