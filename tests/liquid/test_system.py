"""LiquidSystem plumbing: phases, capacity slots, PCISPH iteration control, checkpoint arrays, stability
bound, pressure solver across resolutions."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.constants import GRAVITY
from tests.liquid.conftest import build

DEVICES = [d.alias for d in wp.get_devices()]


def test_phases_and_launches_in_algorithm_order():
    _, launcher, _, liq = build("hydrostatic")
    assert liq.phases[0] == "liquid.move" and liq.phases[-1] == "liquid.area"
    before = dict(launcher.counts)
    liq.step(1.0e-3)
    ran = [p for p in launcher.counts if launcher.counts[p] > before.get(p, 0)]
    assert set(ran) <= set(liq.phases) and "liquid.pressure" in ran
    # init, warm-start accel (with the largest displacement), 4 per iteration run (pressure, its block
    # reduction, check with the tally on the last, acceleration + prediction + displacement, keeping the
    # judged pressures once converged; a capture_while loop: graph-capturable)
    iterations = int(liq.solver_state.numpy()[0])
    assert 3 <= iterations < liq.cfg.pressure_max_iterations
    assert launcher.counts["liquid.pressure"] - before.get("liquid.pressure", 0) == 2 + 4 * iterations


def test_capacity_and_inactive_slots_are_skipped():
    _, _, _, liq = build("dam_break")
    n, cap = liq.initial_count, liq.capacity
    assert cap == int(np.ceil(n * liq.cfg.capacity_factor)) and cap > n
    mass = liq.particle_mass.numpy()
    assert np.all(mass[n:] == 0.0) and liq.water_mass() == pytest.approx(n * liq.base_mass, rel=1e-12)
    # deactivate particle 0 (as the exchange does after handing its mass elsewhere) ...
    act = liq.particle_active.numpy()
    act[0] = 0
    m = liq.particle_mass.numpy()
    m[0] = 0.0
    liq.particle_active.assign(act)
    liq.particle_mass.assign(m)
    # ... and activate a free slot at a new position inside the tank (a condensed particle)
    x = liq.particle_x.numpy()
    x[n] = (0.2, 0.013, 0.01)
    liq.particle_x.assign(x)
    act[n] = 1
    m[n] = 0.5 * liq.base_mass  # w = 0.5 (paper §4.1)
    liq.particle_active.assign(act)
    liq.particle_mass.assign(m)
    liq.step(5.0e-4)
    x = liq.particle_x.numpy()
    assert np.linalg.norm(x[0]) > 100.0  # parked far outside, zero mass and velocity
    assert liq.particle_mass.numpy()[0] == 0.0 and np.all(liq.particle_v.numpy()[0] == 0.0)
    assert liq.particle_area.numpy()[0] == 0.0
    assert liq.diagnostics()["particle_count"] == n
    # the new particle takes part: it has an SPH density of its own weighted mass plus the floor's psi
    rho_new = liq.particle_density.numpy()[n]
    assert 0.0 < rho_new < liq.liquid_density
    liq.step(5.0e-4)  # and it falls: the forces of one step move it in the next (Algorithm 1 line 2)
    assert liq.particle_x.numpy()[n, 2] < 0.01
    assert liq.water_mass() == pytest.approx((n - 0.5) * liq.base_mass, rel=1e-12)


@pytest.mark.parametrize(("tol", "expect"), [(0.4, "min"), (1.0e-9, "max")])
def test_pcisph_iteration_control(tol, expect):
    # a loose tolerance stops at the minimum; an unreachable one runs to the cap (later launches no-ops).
    # The column starts with its hydrostatic pressures: the first 5 steps' predictions are compressed
    # nowhere (0 < any tolerance), so the check is made at step 8, once the collapse compresses the foot.
    _, _, _, liq = build(
        "dam_break", [f"liquid.pressure_tolerance={tol}", "liquid.pressure_max_iterations=7"]
    )
    for _ in range(8):
        liq.step(5.0e-4)
    it = liq.diagnostics()["pressure_iterations"]
    assert it == (liq.cfg.pressure_min_iterations if expect == "min" else 7)


def test_checkpoint_arrays_and_stability_bound():
    _, _, _, liq = build("dam_break")
    arrays = liq.checkpoint_arrays()
    for key in ("particle_x", "particle_v", "particle_mass", "particle_temperature", "particle_active",
                "particle_pressure"):  # fmt: skip
        assert key in arrays and arrays[key].shape[0] == liq.capacity
    assert arrays["particle_mass"].dtype == wp.float64
    liq.step(5.0e-4)
    dt = liq.max_stable_dt()
    # the column is at rest: the bound is the force limit 0.25 sqrt(h / g) ~ 8 ms or below, never zero
    assert 1.0e-4 < dt < 0.25 * np.sqrt(liq.support_radius / 9.0) * 1.01


@pytest.mark.parametrize("device", DEVICES)
def test_the_dt_bound_reduces_the_active_particles_motion_on_the_device(device):
    """max |v| and max |a| (the CFL and force bounds' inputs) are reduced by a kernel, not read to the host:
    they equal NumPy's over the active particles; an inactive slot's motion does not count."""
    _, _, _, liq = build("dam_break", device=device)
    rng = np.random.default_rng(3)
    n, cap = liq.initial_count, liq.capacity
    v = rng.normal(0.0, 0.3, (cap, 3)).astype(np.float32)
    a = rng.normal(0.0, 20.0, (cap, 3)).astype(np.float32)
    pa = rng.normal(0.0, 20.0, (cap, 3)).astype(np.float32)
    v[n] = a[n] = 1.0e6  # a free slot (parked): ignored
    for arr, values in ((liq.particle_v, v), (liq.particle_accel, a), (liq.particle_pressure_accel, pa)):
        arr.assign(values)
    liq.max_stable_dt()
    v2, a2, any_active = liq.motion_extrema.numpy()
    # float32 squares summed in the same order on both sides: equal to a few ulp
    np.testing.assert_allclose(v2, (v[:n] ** 2).sum(1).max(), rtol=1e-6)
    np.testing.assert_allclose(a2, ((a[:n] + pa[:n]) ** 2).sum(1).max(), rtol=1e-6)
    assert any_active == 1.0
    cfl = liq.cfg.cfl_factor * liq.spacing / np.sqrt((v[:n] ** 2).sum(1).max())
    assert liq.max_stable_dt() <= cfl * (1 + 1e-6)


@pytest.mark.parametrize("spacing", [0.005, 0.004])
def test_pressure_solver_across_resolutions(spacing):
    # ARCHITECTURE.md: PCISPH blew up on some resolutions in SPlisHSPlasH. 80 steps of the dam break at two
    # spacings: the solver converges and nobody explodes (kinetic energy stays below the potential energy
    # the column can release, m g a / 2; leading particle no faster than free fall from 2a, 2 sqrt(g a)).
    scene, _, _, liq = build("dam_break", [f"liquid.particle_spacing_m={spacing}"])
    n = liq.initial_count
    for _ in range(80):
        liq.step(5.0e-4)
    d = liq.diagnostics()
    m = n * liq.base_mass
    assert d["liquid_kinetic_energy"] < 0.5 * m * 9.81 * 0.05
    assert d["pressure_iterations"] < liq.cfg.pressure_max_iterations
    assert d["max_density_error"] < 0.05
    v = np.linalg.norm(liq.particle_v.numpy()[:n], axis=1)
    assert v.max() < 2.0 * np.sqrt(9.81 * 0.05 * 2.0)


def test_dry_start_has_room_for_condensation(tmp_path):
    # no fluid block: no particle, min_capacity free slots, nothing to step over but the launches still run
    path = tmp_path / "dry.toml"
    path.write_text(
        'name = "dry"\n[domain]\nsize_m = [0.1, 0.1, 0.1]\n[time]\ndt_s = 0.001\nsteps = 1\n'
        "[liquid]\nparticle_spacing_m = 0.005\nmin_capacity = 64\n"
    )
    _, _, _, liq = build(path)
    assert liq.initial_count == 0 and liq.capacity == 64
    liq.step(1.0e-3)
    assert liq.water_mass() == 0.0 and liq.diagnostics()["particle_count"] == 0
    # particles may be emitted in any step: the bound is a particle at rest's, at most the force bound of
    # gravity alone (Monaghan 1992), not "none" (at the scene's dt the first emitted ones were thrown off)
    bound = liq.max_stable_dt()
    assert bound is not None and 0.0 < bound <= 0.25 * np.sqrt(liq.support_radius / GRAVITY)
