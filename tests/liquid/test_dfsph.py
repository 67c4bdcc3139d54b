"""DFSPH (liquid/dfsph.py): a deep column at water's viscosity does not gain kinetic energy, its pressure is
hydrostatic, and dropped liquid does not pass through a plate.

The tank is the `hydrostatic` scene's column (16 layers, 8 cm of water at s = 5 mm, pressure tolerance
0.01) in a smaller box (8 x 5 columns) whose walls sit at 1.05 s from the outer columns (the rest
clearance, liquid/initial.py), at nu = 1e-6 and boundary nu = 1e-6, adaptive dt, 0.3 s.
PCISPH in the same tank (measured, with Akinci's single boundary term since 8b64414): vrms 0.195 m/s at
26 ms, then no growth (0.145 at most after 0.25 s), the top 4.4 mm above its start: it fails only the peak
bound below. With the mirrored boundary term it grew from 0.14 m/s at 25 ms to 0.82 m/s at 0.21 s, the top
layer splashing to the domain's lid at 0.12 m.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.geometry.shapes import signed_distance
from hpcevap.simulation import quantised_dt
from tests.liquid.conftest import build
from tests.liquid.test_boundary_holds import BLOCKS, PLATE

DEVICES = [d.alias for d in wp.get_devices()]
PLATE_S = 0.001  # the plate scene's spacing

S = 0.005
NZ = 16
CLEARANCE = 1.05 * S


def tank_size(nx: int, ny: int) -> tuple[float, float]:
    """Inner width and depth of a tank of nx x ny lattice columns at the rest clearance from its walls."""
    return (nx - 1) * S + 2 * CLEARANCE, (ny - 1) * S + 2 * CLEARANCE


def _wall(name: str, point: tuple, normal: tuple, half: tuple) -> str:
    return (
        f'[[rigid]]\nname = "{name}"\nshape = "plane"\npoint_m = {list(point)}\nnormal = {list(normal)}\n'
        f"half_size_m = {list(half)}\n"
    )


def tank_scene(solver: str, nx: int, ny: int, tolerance: float) -> str:
    (w, d), e = tank_size(nx, ny), 0.5 * S
    return (
        'name = "tank"\n[domain]\norigin_m = [-0.01, -0.01, -0.01]\n'
        f"size_m = [{w + 0.02}, {d + 0.02}, 0.13]\n"
        "[time]\ndt_s = 0.001\nstop_time_s = 0.3\n"
        f"[liquid]\nparticle_spacing_m = {S}\nviscosity_m2_s = 1.0e-6\nboundary_viscosity_m2_s = 1.0e-6\n"
        f'pressure_tolerance = {tolerance}\npressure_solver = "{solver}"\npressure_max_iterations = 100\n'
        f'[[liquid.blocks]]\nshape = "box"\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [{w}, {d}, {NZ * S}]\n'
        + _wall("floor", (w / 2, d / 2, 0.0), (0, 0, 1), (w / 2 + e, d / 2 + e))
        + _wall("x0", (0.0, d / 2, 0.06), (1, 0, 0), (d / 2 + e, 0.06))
        + _wall("x1", (w, d / 2, 0.06), (-1, 0, 0), (d / 2 + e, 0.06))
        + _wall("y0", (w / 2, 0.0, 0.06), (0, 1, 0), (w / 2 + e, 0.06))
        + _wall("y1", (w / 2, d, 0.06), (0, -1, 0), (w / 2 + e, 0.06))
    )


def run_tank(path, device: str, t_end: float, average_from: float) -> dict:
    """Step the tank at the adaptive dt; per-step vrms, top, mean density, extent; time-averaged p and z."""
    scene, _, _, liq = build(path, device=device)
    n = liq.initial_count
    mass0 = liq.water_mass()
    t, k, dt = 0.0, 0, scene.config.time.dt_s
    times, vrms, ztop, rho_mean, xmin, xmax = [], [], [], [], np.full(3, np.inf), np.full(3, -np.inf)
    p_sum, z_sum, count = np.zeros(n), np.zeros(n), 0
    while t < t_end:
        if k % 5 == 0:
            dt = quantised_dt(scene.config.time.dt_s, liq.max_stable_dt())
        liq.step(dt)
        t, k = t + dt, k + 1
        x, v = liq.particle_x.numpy()[:n], liq.particle_v.numpy()[:n]
        rho = liq.particle_density.numpy()[:n]
        times.append(t)
        vrms.append(float(np.sqrt((v.astype(np.float64) ** 2).sum(1).mean())))
        ztop.append(float(x[:, 2].max()))
        inner = x[:, 2] < x[:, 2].max() - 2.0 * S  # below the free surface layers
        rho_mean.append(float(rho[inner].mean()) / liq.liquid_density)
        xmin, xmax = np.minimum(xmin, x.min(0)), np.maximum(xmax, x.max(0))
        if t > average_from:
            p_sum += liq.particle_pressure.numpy()[:n]
            z_sum += x[:, 2]
            count += 1
    return {
        "scene": scene,
        "liq": liq,
        "mass0": mass0,
        "t": np.array(times),
        "vrms": np.array(vrms),
        "ztop": np.array(ztop),
        "rho_mean": np.array(rho_mean),
        "xmin": xmin,
        "xmax": xmax,
        "p": p_sum / count,
        "z": z_sum / count,
        "x": liq.particle_x.numpy()[:n].copy(),
    }


NARROW = (8, 5)


@pytest.fixture(scope="module", params=DEVICES)
def tank(request, tmp_path_factory):
    """8 x 5 columns at the shared pressure tolerance (1 % mean compression), 0.3 s."""
    path = tmp_path_factory.mktemp("tank") / "tank.toml"
    path.write_text(tank_scene("dfsph", *NARROW, tolerance=0.01))
    return run_tank(path, request.param, 0.3, 0.15)


def test_deep_column_does_not_gain_energy(tank):
    # The column settles from its lattice start (the first layer moves towards the floor while its pressure
    # builds: the Akinci boundary term pushes with p_i alone, liquid/dfsph.py): measured peak 0.096 m/s rms
    # at 54 ms, then it decays (at most 0.076 m/s after 0.25 s); at nu = 1e-6 nothing damps that settling
    # motion within 0.3 s. PCISPH: 0.195 m/s at 26 ms (0.82 m/s with the mirrored boundary term). Bounds:
    # 1.5x the measured peak, and no growth after 0.1 s.
    t, vrms = tank["t"], tank["vrms"]
    assert vrms.max() < 0.15
    assert vrms[t > 0.25].max() <= vrms[t < 0.1].max()
    # the free surface stays within one spacing of its start (PCISPH: 4.4 mm above it; 4.0 cm with the
    # mirrored boundary term)
    assert tank["ztop"].max() < (NZ - 1 + 1.05) * S + S


def test_column_stays_incompressible_and_in_the_tank(tank):
    # Mean density below the surface layers within 1.5 % of rho0 at every step (measured: 0.989 rho0 at
    # worst, in the first 10 ms while the initial pressure settles, within 0.25 % after 50 ms), no particle
    # leaves or comes nearer a wall than a quarter spacing (measured 0.45 s at the closest), mass exactly
    # conserved (float64 masses, no particle lost).
    liq = tank["liq"]
    w, d = tank_size(*NARROW)
    assert np.all(np.abs(tank["rho_mean"] - 1.0) < 0.015)
    assert np.all(np.abs(tank["rho_mean"][tank["t"] > 0.05] - 1.0) < 0.005)
    q = 0.25 * S
    assert np.all(tank["xmin"] > q)
    assert tank["xmax"][0] < w - q and tank["xmax"][1] < d - q
    assert liq.diagnostics()["particle_count"] == liq.initial_count
    assert liq.water_mass() == tank["mass0"]


@pytest.mark.parametrize("device", DEVICES)
def test_pressure_is_hydrostatic(tmp_path, device):
    # 10 x 7 columns at DFSPH's own tolerance (Bender & Koschier's 0.01 %: at 1 % the density pass stops
    # after its 3 minimum sweeps and the solve is not converged; measured there: interior columns at 0.75-0.82
    # of rho0 g depth, the wall columns carrying the rest). Time-averaged over 0.1-0.2 s, in the columns
    # more than 2.5 s from every wall (out of the boundary's reach, h = 2 s), below the surface layer and
    # above the floor layer, the pressure grows linearly with depth with slope rho0 g. Measured: +5.7 %,
    # rms residual 5.4 % of the bottom pressure; 8 %: the column still sloshes at ~0.07 m/s rms and the SPH
    # gradient of a linear field is 2 % steep on the lattice. The wall columns sit at ~1.46 rho0 g depth
    # (Akinci's boundary term pushes with p_i / rho0^2, not the mirrored 2 p_i of PCISPH): checked as such.
    nx, ny = 10, 7
    path = tmp_path / "tank.toml"
    path.write_text(tank_scene("dfsph", nx, ny, tolerance=1.0e-4))
    run = run_tank(path, device, 0.2, 0.1)
    liq, p, z, x = run["liq"], run["p"], run["z"], run["x"]
    w, d = tank_size(nx, ny)
    rho_g = liq.liquid_density * abs(run["scene"].config.domain.gravity_m_s2[2])
    depth = z.max() - z
    wall = np.minimum(np.minimum(x[:, 0], w - x[:, 0]), np.minimum(x[:, 1], d - x[:, 1]))
    sel = (depth > 1.5 * S) & (z > 2.0 * S)
    inner = sel & (wall > 2.5 * S)
    slope, intercept = np.polyfit(depth[inner], p[inner], 1)
    assert slope == pytest.approx(rho_g, rel=0.08)
    resid = p[inner] - (slope * depth[inner] + intercept)
    assert np.sqrt(np.mean(resid**2)) < 0.08 * p[inner].max()
    outer = sel & (wall < 1.5 * S)
    assert 1.2 < np.median(p[outer] / (rho_g * (depth[outer] + 0.5 * S))) < 1.8


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("block", ["single", "block100"])
@pytest.mark.parametrize("fixed_dt", [None, 0.004], ids=["adaptive", "dt_max"])
def test_dropped_liquid_stays_on_the_plate(tmp_path, device, block, fixed_dt):
    # tests/liquid/test_boundary_holds.py under DFSPH: no particle centre inside the plate at any step, none
    # outside the domain; at the adaptive dt the liquid ends on the plate.
    lo, hi = BLOCKS[block]
    path = tmp_path / "plate.toml"
    path.write_text(PLATE.format(lo=lo, hi=hi).replace("[liquid]\n", '[liquid]\npressure_solver = "dfsph"\n'))
    scene, _, _, liq = build(path, device=device)
    assert liq.cfg.pressure_solver == "dfsph"
    n = liq.initial_count
    dt_max = scene.config.time.dt_s
    t, step, z_after = 0.0, 0, 0.0
    while t < 0.2:
        if fixed_dt is not None:
            dt = fixed_dt
        elif step % 5 == 0:
            dt = quantised_dt(dt_max, liq.max_stable_dt())
        liq.step(dt)
        t, step = t + dt, step + 1
        x = liq.particle_x.numpy()[:n].astype(np.float64)
        sd = signed_distance(scene.config.rigid[0], x, scene.directory)
        assert sd.min() >= 0.0, (step, sd.min())
        eps = 1e-6
        assert np.all(np.abs(x[:, :2]) <= 0.02 + eps), step
        assert np.all((x[:, 2] >= -0.012 - eps) & (x[:, 2] <= 0.028 + eps)), step
        if t > 0.07:  # the fall takes 45 ms
            z_after = max(z_after, float(x[:, 2].max()))
    if fixed_dt is None:
        # no rebound: after the impact nothing rises above 5 mm (measured: 2.7 mm for the block, 0.5 mm for
        # the lone particle; PCISPH's block 2.7 mm too, test_boundary_holds.py)
        assert z_after < 5.0 * PLATE_S


def test_restart_from_checkpoint_arrays_is_bit_identical(tmp_path):
    # The divergence pass's warm start (p^v dt) and its iteration state are in checkpoint_arrays: a system
    # rebuilt from them continues bit for bit (CPU: one thread, kernels in index order; docs/physics.md).
    path = tmp_path / "tank.toml"
    path.write_text(tank_scene("dfsph", 4, 3, tolerance=0.01))

    def steps(liq, k: int) -> None:
        for _ in range(k):
            liq.step(1.0e-3)

    *_, liq = build(path)
    steps(liq, 20)
    saved = {k: a.numpy().copy() for k, a in liq.checkpoint_arrays().items()}
    assert {"dfsph_impulse_div", "dfsph_div_state"} <= saved.keys()
    assert np.any(saved["dfsph_impulse_div"] > 0.0)  # the column is moving: p^v is in use
    steps(liq, 10)
    *_, again = build(path)
    for k, a in again.checkpoint_arrays().items():
        a.assign(saved[k])
    steps(again, 10)
    for k in ("particle_x", "particle_v", "particle_pressure"):
        assert np.array_equal(getattr(liq, k).numpy(), getattr(again, k).numpy()), k
