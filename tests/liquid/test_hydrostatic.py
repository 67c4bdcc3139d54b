"""Water at rest in a tank (configs/scenes/hydrostatic.toml): start-up state, PCISPH density error,
hydrostatic pressure p = rho0 g depth, no leaks."""

from __future__ import annotations

import numpy as np
import pytest

from tests.liquid.conftest import build

pytestmark = pytest.mark.xdist_group("hydrostatic")  # its fixture runs once, on one xdist worker

STEPS = 250
AVERAGE_FROM = 100  # settle 0.1 s first: the top layer (0.83 rho0, no pressure) sinks into the one below


@pytest.fixture(scope="module")
def run():
    scene, _, rigids, liq = build("hydrostatic")
    n = liq.initial_count
    liq.update_density()  # densities of the start-up state
    rho_start = liq.particle_density.numpy()[:n].copy()
    dt = scene.config.time.dt_s
    diags, p_sum, x_sum, count = [], np.zeros(n), np.zeros((n, 3)), 0
    xmin = np.full(3, np.inf)
    xmax = np.full(3, -np.inf)
    for k in range(STEPS):
        liq.step(dt)
        diags.append(liq.diagnostics())
        x = liq.particle_x.numpy()[:n]
        xmin, xmax = np.minimum(xmin, x.min(0)), np.maximum(xmax, x.max(0))
        if k >= AVERAGE_FROM:
            p_sum += liq.particle_pressure.numpy()[:n]
            x_sum += x
            count += 1
    x_mean = x_sum / count
    return scene, liq, rho_start, diags, p_sum / count, x_mean[:, 2], x_mean, (xmin, xmax)


def test_start_up_state_is_at_rest_density(run):
    # The first layer is placed at the rest-density clearance from the walls (liquid/initial.py), so no
    # particle starts compressed; flush placement gives 1.55 rho0 here. 0.5 % allows the corners, where two
    # walls' boundary particles overlap.
    _, liq, rho_start, *_ = run
    assert rho_start.max() / liq.liquid_density < 1.005
    assert liq.wall_clearance / liq.spacing == pytest.approx(1.05, abs=0.03)  # layered boundary


def test_density_error_under_tolerance(run):
    # Every step that converged before the iteration cap has a mean compression below the tolerance (the
    # solver's own stopping rule, read back from the device); it must converge in most steps (measured: 242
    # of 250 at tolerance 1e-4, mean 11.1 iterations; median worst-particle compression 0.18 %).
    scene, liq, _, diags, *_ = run
    tol = scene.config.liquid.pressure_tolerance
    cap = scene.config.liquid.pressure_max_iterations
    converged = [d for d in diags if d["pressure_iterations"] < cap]
    assert len(converged) >= 0.9 * len(diags)
    assert max(d["mean_density_error"] for d in converged) <= tol
    # and the worst particle stays within 3 % of rest density (incompressible to SPH accuracy)
    assert np.median([d["max_density_error"] for d in diags]) < 0.03


def test_pressure_is_hydrostatic(run):
    # Time-averaged over 0.15 s, in the columns more than 2.5 s from every wall (out of the boundary's
    # reach, h = 2 s), below the surface layer and above the floor layer, the pressure grows linearly with
    # depth with slope rho0 g. Measured: +1.6 %, rms residual 4.3 % of the bottom pressure (the column still
    # breathes: PCISPH is as stiff as its tolerance). The columns next to a wall sit at ~1.55 rho0 g depth:
    # Akinci's boundary term pushes with p_i / rho0^2 (liquid/pcisph.py), so the first layer carries more;
    # checked as such, as for DFSPH (tests/liquid/test_dfsph.py).
    scene, liq, _, _, p, z, x, _ = run
    g = abs(scene.config.domain.gravity_m_s2[2])
    s = liq.spacing
    depth = z.max() - z
    wall = np.minimum(np.minimum(x[:, 0], 0.096 - x[:, 0]), np.minimum(x[:, 1], 0.046 - x[:, 1]))
    sel = (depth > 1.5 * s) & (z > 2.0 * s)  # below the surface layer, above the floor layer
    inner = sel & (wall > 2.5 * s)
    slope, intercept = np.polyfit(depth[inner], p[inner], 1)
    assert slope == pytest.approx(liq.liquid_density * g, rel=0.05)
    resid = p[inner] - (slope * depth[inner] + intercept)
    assert np.sqrt(np.mean(resid**2)) < 0.06 * p[inner].max()
    outer = sel & (wall < 1.5 * s)
    assert 1.2 < np.median(p[outer] / (liq.liquid_density * g * (depth[outer] + 0.5 * s))) < 1.8


def test_no_particle_leaves_or_penetrates(run):
    # Tank inner faces at x = 0, 0.096, y = 0, 0.046, z = 0: every particle stays inside, and no closer to a
    # wall than a quarter spacing (the boundary pressure keeps them near the 1.1 s rest clearance).
    _, liq, _, diags, _, _, _, (xmin, xmax) = run
    q = 0.25 * liq.spacing
    assert np.all(xmin > q)
    assert xmax[0] < 0.096 - q and xmax[1] < 0.046 - q
    assert xmax[2] < 0.09  # nothing splashes out of a resting pool (top layer at 0.0755)
    assert all(d["particle_count"] == liq.initial_count for d in diags)
