"""Paper Fig. 3: one particle resting at a vertical wall, unmodified, with its footprint, and with
moderate and fast downward velocity, ray-cast on every device; the images are written for a look."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from hpcevap.config.geometry import Plane
from hpcevap.geometry.shapes_device import DeviceShapes
from hpcevap.render.implicit_surface_zhu_bridson2005 import (
    MODE_DYNAMIC,
    MODE_FOOTPRINT,
    MODE_PLAIN,
    SurfaceParticles,
    WallCorrection,
    build_band,
)
from hpcevap.render.marching_cubes import extract_mesh
from hpcevap.render.raycast import Camera, Lights, RenderSettings, SceneGeometry, render, to_srgb8
from hpcevap.render.scene_view import materials, rigid_triangles
from tests.render.test_implicit_surface import R, S

DEVICES = [d.alias for d in wp.get_devices()]
CELL = R / 8
FIG3 = [
    ("unmodified", MODE_PLAIN, 0.0),
    ("footprint", MODE_FOOTPRINT, 0.0),
    ("moderate", MODE_DYNAMIC, 0.05),
    ("fast", MODE_DYNAMIC, 0.4),
]


@pytest.mark.parametrize("device", DEVICES)
def test_fig3_sequence(device: str, tmp_path: Path) -> None:
    wall = Plane(
        shape="plane",
        name="wall",
        point_m=(0, 0, 0),
        normal=(1, 0, 0),
        half_size_m=(0.004, 0.004),
        thickness_m=0.002,
    )
    shapes = DeviceShapes([wall], Path("."), device)
    rv, rf, rb = rigid_triangles([wall], Path("."))
    # profile view along the wall, the wall on the left; a bright sky so that the water reads
    cam = Camera(eye=(0.0009, -0.009, 0.0), target=(0.0009, 0.0, 0.0), fov_deg=18.0)
    lights = Lights(
        sun_radiance=1.0,
        sun_direction=(1.0, -0.6, 0.8),
        sky_zenith=(0.45, 0.55, 0.75),
        sky_horizon=(0.8, 0.8, 0.85),
        ground=(0.3, 0.28, 0.25),
    )
    settings = RenderSettings(
        width=96, height=72, samples=1, shadow_samples=1, ao_samples=2, ao_distance_m=0.002
    )
    out = Path(os.environ.get("HPCEVAP_TEST_IMAGES", tmp_path))
    out.mkdir(parents=True, exist_ok=True)
    images, widths = [], []
    for name, mode, speed in FIG3:
        particles = SurfaceParticles(
            np.array([[0.5 * R, 0.0, 0.0]]),
            np.ones(1),
            S,
            velocity=np.array([[0.0, 0.0, -speed]]),
            kernel_radius_factor=1.5,
        )
        # Fig. 3 omits the restriction to |xbar - xbar_p| < rbar; alpha_base = 90 deg as the footprint
        corr = WallCorrection(
            mode,
            restrict=False,
            static_angle_rad=[math.pi / 2],
            advancing_coefficient=[1.0],
            receding_coefficient=[1.0],
        )
        mesh = extract_mesh(build_band(particles, CELL, shapes=shapes, correction=corr, device=device)).host()
        frame = render(
            SceneGeometry(rv, rf, rb, materials([wall]), mesh.vertices, mesh.normals, mesh.triangles),
            cam,
            lights,
            settings,
            device=device,
        )
        rgb8 = to_srgb8(frame.rgb)
        from PIL import Image

        Image.fromarray(rgb8).save(out / f"fig3_{name}_{device.replace(':', '')}.png")
        images.append(rgb8)
        at_wall = mesh.vertices[mesh.vertices[:, 0] < 0.02 * R]  # the footprint on the wall
        widths.append(np.ptp(at_wall[:, 1]) if len(at_wall) else 0.0)
    # the picture changes with each correction
    for a in range(len(images)):
        for b in range(a + 1, len(images)):
            assert np.mean(np.abs(images[a].astype(float) - images[b].astype(float))) > 0.5
    # unmodified: the sphere cut by the wall, footprint radius sqrt(r^2 - (r/2)^2) = 0.87 r; the extruded
    # footprint has radius r; dynamic angles at 90 deg static keep the side (p = 0) at r as well. The mesh's
    # vertices on the wall sit on grid lines inside the contact circle: up to one cell short at each end.
    cell = CELL
    assert 2 * math.sqrt(0.75) * R - 2 * cell <= widths[0] <= 2 * math.sqrt(0.75) * R
    assert 2 * R - 2 * cell <= widths[1] <= 2 * R
    assert 2 * R - 2 * cell <= widths[2] <= 2 * R
