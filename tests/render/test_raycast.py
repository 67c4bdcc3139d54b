"""The ray caster's optics against closed forms: Fresnel reflectance, and a Lambertian plate's radiance."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from hpcevap.config.geometry import Plane
from hpcevap.render.raycast import (
    KIND_DIFFUSE,
    Camera,
    Lights,
    Material,
    RenderSettings,
    SceneGeometry,
    fresnel_dielectric,
    render,
)
from hpcevap.render.scene_view import rigid_triangles

DEVICES = [d.alias for d in wp.get_devices()]


@wp.kernel
def fresnel_kernel(cos_i: wp.array(dtype=float), eta_i: float, eta_t: float, out: wp.array(dtype=float)):
    k = wp.tid()
    out[k] = fresnel_dielectric(cos_i[k], eta_i, eta_t)


def fresnel_np(theta: np.ndarray, n1: float, n2: float) -> np.ndarray:
    """Born & Wolf: R = (R_s + R_p) / 2 from the angles of incidence and refraction (Snell)."""
    sin_t = n1 / n2 * np.sin(theta)
    tir = sin_t >= 1.0
    theta_t = np.arcsin(np.clip(sin_t, -1.0, 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        rs = (np.sin(theta - theta_t) / np.sin(theta + theta_t)) ** 2
        rp = (np.tan(theta - theta_t) / np.tan(theta + theta_t)) ** 2
    r = 0.5 * (rs + rp)
    r = np.where(theta == 0.0, ((n1 - n2) / (n1 + n2)) ** 2, r)
    return np.where(tir, 1.0, r)


@pytest.mark.parametrize("device", DEVICES)
def test_fresnel(device: str) -> None:
    theta = np.linspace(0.0, math.radians(89.0), 90)
    for n1, n2 in ((1.0, 1.333), (1.333, 1.0), (1.0, 1.5)):
        c = wp.array(np.cos(theta).astype(np.float32), dtype=float, device=device)
        out = wp.empty(len(theta), dtype=float, device=device)
        wp.launch(fresnel_kernel, len(theta), inputs=[c, n1, n2, out], device=device)
        np.testing.assert_allclose(out.numpy(), fresnel_np(theta, n1, n2), atol=2e-5)  # float32
    assert fresnel_np(np.array([0.0]), 1.0, 1.333)[0] == pytest.approx(0.0204, abs=1e-4)


@pytest.mark.parametrize("device", DEVICES)
def test_lambertian_plate_radiance(device: str) -> None:
    """Straight down on a grey plate in an open sky, sun at the zenith: L = albedo (E_sun + E_sky / pi)
    with E_sky / pi = the cosine-weighted mean sky = 0.2 horizon + 0.8 zenith (the sky blends horizon to
    zenith by sqrt(cos theta), and E[sqrt(cos theta)] = 4/5 for cosine-distributed directions)."""
    plate = Plane(shape="plane", point_m=(0, 0, 0), normal=(0, 0, 1), half_size_m=(1.0, 1.0))
    v, f, b = rigid_triangles([plate], Path("."))
    albedo = 0.5
    lights = Lights(sun_direction=(0, 0, 1), sun_radiance=1.2, sun_angular_radius_deg=0.5,
                    sky_zenith=(0.1, 0.2, 0.3), sky_horizon=(0.4, 0.4, 0.4))  # fmt: skip
    settings = RenderSettings(width=32, height=32, samples=4, shadow_samples=2, ao_samples=16,
                              ao_distance_m=0.01)  # fmt: skip
    geo = SceneGeometry(v, f, b, [Material(KIND_DIFFUSE, (albedo,) * 3)])
    frame = render(geo, Camera(eye=(0, 0, 0.1), target=(0, 0.0001, 0), fov_deg=20), lights, settings, device)
    expected = albedo * (1.2 * math.cos(math.radians(0.25)) + 0.2 * np.array([0.4, 0.4, 0.4])
                         + 0.8 * np.array([0.1, 0.2, 0.3]))  # fmt: skip
    # 1024 pixels x 4 samples x 16 occlusion rays: the mean sky term to ~0.3 %; sun cone cos within 1e-4
    np.testing.assert_allclose(frame.rgb.reshape(-1, 3).mean(0), expected, rtol=0.01)
