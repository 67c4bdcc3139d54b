"""Drops: Orthmann 2013 surface area of a spherical drop; a drop on a plate (Akinci 2013 surface tension
and adhesion, Akinci 2012 boundary) keeps its mass, does not sink through, and spreads more with adhesion."""

from __future__ import annotations

import numpy as np
import pytest

from tests.liquid.conftest import build

pytestmark = pytest.mark.xdist_group("liquid_drop")  # its fixture runs once, on one xdist worker

FREE_DROP = """
name = "free_drop"
[domain]
origin_m = [-0.02, -0.02, -0.02]
size_m = [0.04, 0.04, 0.04]
gravity_m_s2 = [0.0, 0.0, 0.0]
[time]
dt_s = 0.0005
steps = 10
[liquid]
particle_spacing_m = 0.001
[[liquid.blocks]]
shape = "sphere"
center_m = [0.0, 0.0, 0.0]
radius_m = {radius}
"""


@pytest.mark.parametrize(("radius", "low"), [(0.006, 0.85), (0.008, 0.9)])
def test_spherical_drop_area(tmp_path, radius, low):
    # sum A_i against 4 pi r^2 with r from the drop's volume (N s^3 = 4/3 pi r^3). The area is calibrated
    # on a flat lattice surface; curvature (r = 6 and 8 spacings) costs a few percent: measured 0.94 and 0.96
    # (0.89 at r = 4 s). The brief's bound is 25 %; the lower bounds here are tighter, the upper is 1.1.
    path = tmp_path / "drop.toml"
    path.write_text(FREE_DROP.format(radius=radius))
    _, _, _, liq = build(path)
    liq.step(1.0e-5)
    n = liq.initial_count
    area = liq.particle_area.numpy()[:n]
    r_eff = (3.0 * n * liq.spacing**3 / (4.0 * np.pi)) ** (1.0 / 3.0)
    ratio = area.sum() / (4.0 * np.pi * r_eff**2)
    assert low < ratio < 1.1, ratio
    # bulk particles (full neighbourhoods) carry no area: the colour gradient vanishes by symmetry
    depth = r_eff - np.linalg.norm(liq.particle_x.numpy()[:n], axis=1)
    assert area[depth > 2.5 * liq.spacing].max() < 1e-4 * area[depth < liq.spacing].mean()
    assert liq.diagnostics()["liquid_surface_area"] == pytest.approx(area.sum(), rel=1e-6)


RESTING = "liquid.blocks.0.center_m=[0.0,0.0,0.00306]"  # r + 1.1 s: resting on the plate from the start
# Capillary oscillations of a 2.5 mm water drop ring for ~1 s (tau ~ r^2 / 5 nu); nu = 2e-5 damps them
# within the 80 ms these tests run, so that the time-averaged contact radius means something.
DAMPED = "liquid.viscosity_m2_s=2.0e-5"


def _rest_on_plate(adhesion: float, steps: int = 400) -> dict:
    scene, _, _, liq = build("drop_plate", [RESTING, DAMPED, f"liquid.adhesion={adhesion}"])
    n, s = liq.initial_count, liq.spacing
    mass0 = liq.water_mass()
    dt = scene.config.time.dt_s
    zmin, radii = np.inf, []
    for k in range(steps):
        if k % scene.config.time.adaptive_every_steps == 0:
            dt = min(scene.config.time.dt_s, liq.max_stable_dt())
        liq.step(dt)
        x = liq.particle_x.numpy()[:n]
        zmin = min(zmin, float(x[:, 2].min()))
        if k >= steps // 2:
            low = x[:, 2] < 2.0 * s  # the particle layer touching the plate
            radii.append(float(np.hypot(x[low, 0], x[low, 1]).max()) if low.any() else 0.0)
    x = liq.particle_x.numpy()[:n]
    return {"liq": liq, "mass0": mass0, "zmin": zmin, "contact": float(np.mean(radii)), "x": x}


@pytest.fixture(scope="module")
def resting():
    return {beta: _rest_on_plate(beta) for beta in (0.0, 40.0)}


def test_drop_keeps_mass_and_does_not_sink(resting):
    for run in resting.values():
        liq = run["liq"]
        assert liq.water_mass() == run["mass0"]  # float64 sum of untouched particle masses: exact
        assert liq.diagnostics()["particle_count"] == liq.initial_count
        # the plate's top face is z = 0, the rest clearance ~1.05 s: no particle comes within 0.4 s of it
        # (measured lowest: 0.74 s without adhesion; 0.48 s with beta = 40, 400 times the shipped 0.1, in a
        # transient while adhesion spreads the drop, steps 120-160, 0.84 s again by the end)
        assert run["zmin"] > 0.4 * liq.spacing
        # and on the 16 mm plate: surface tension holds the drop together, nothing splashes off
        assert np.hypot(run["x"][:, 0], run["x"][:, 1]).max() < 0.008


def test_adhesion_spreads_the_drop(resting):
    # Akinci 2013 adhesion pulls the liquid onto the plate: measured contact radius 2.80 mm without and
    # 4.74 mm with beta = 40 (time-averaged over the last 40 ms). Require 10 %.
    assert resting[40.0]["contact"] > 1.10 * resting[0.0]["contact"]
    # without adhesion the drop keeps roughly its radius (2.44 mm from its volume) as contact radius
    assert resting[0.0]["contact"] < 0.0032


def test_a_lone_particle_is_a_free_sphere(tmp_path):
    """No neighbour: the colour gradient vanishes by symmetry, so the area is that of a sphere of the
    particle's own volume (4 pi r^2, V = 4/3 pi r^3), not zero; a lone droplet must be able to evaporate."""
    path = tmp_path / "drop.toml"
    path.write_text(FREE_DROP.format(radius=0.0004))  # below one spacing: a single particle
    _, _, _, liq = build(path)
    liq.step(1.0e-5)
    n = liq.initial_count
    assert n == 1
    volume = float(liq.particle_mass.numpy()[0]) / liq.liquid_density
    r = (3.0 * volume / (4.0 * np.pi)) ** (1.0 / 3.0)
    assert liq.particle_area.numpy()[0] == pytest.approx(4.0 * np.pi * r**2, rel=1e-5)


@pytest.mark.parametrize("device", [d.alias for d in __import__("warp").get_devices()])
def test_a_drop_of_14_particles_stays_whole_on_its_plate(device: str) -> None:
    """drop_notex at 2 mm spacing (the test sweep's resolution): 14 particles, a support radius larger than
    the drop. Its surface tension pulls the particles together; PCISPH must hold them apart. With the
    unjudged last pressure update the pressures hunted to zero every other step: the drop collapsed to
    1.5 rho0 within 11 steps (0.6 ms each) and its bottom particle burst off the plate at 5 m/s, whatever
    the dt (at 0.2 ms, 12.8 m/s). Now, over 150 steps (0.1 s, adaptive dt): no particle faster than 1 m/s
    (measured: up to 0.66 m/s while the drop first meets the plate, under 0.41 m/s after step 25 - it
    wobbles under its surface tension), none inside the plate or off it, no SPH density above 1.05 rho0 at
    any step (measured at most 0.9995 rho0)."""
    from hpcevap.liquid.kernels import cubic_w_np

    scene, _, _, liq = build("drop_notex", ["liquid.particle_spacing_m=0.002"], device=device)
    n, h = liq.initial_count, liq.support_radius
    assert n == 14
    dt = scene.config.time.dt_s
    m = liq.particle_mass.numpy()[:n]
    for k in range(150):
        if k % scene.config.time.adaptive_every_steps == 0:
            dt = min(scene.config.time.dt_s, liq.max_stable_dt())
        liq.step(dt)
        x = liq.particle_x.numpy()[:n].astype(np.float64)
        speed = np.linalg.norm(liq.particle_v.numpy()[:n], axis=1)
        assert speed.max() < 1.0, (k, speed.max())
        assert x[:, 2].min() > 0.0 and np.abs(x[:, :2]).max() < 0.018, k
        rho = (m[None] * cubic_w_np(np.linalg.norm(x[:, None] - x[None], axis=2), h)).sum(1)
        assert rho.max() < 1.05 * liq.liquid_density, (k, rho.max())
    assert liq.diagnostics()["boundary_corrections"] == 0
