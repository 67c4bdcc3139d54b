"""Dam break (configs/scenes/dam_break.toml) against Martin & Moyce 1952, n^2 = 2 (height 2a)."""

from __future__ import annotations

import numpy as np
import pytest

from hpcevap.validation.martin_moyce import COLUMN_WIDTH_M as A  # column width a [m]
from hpcevap.validation.martin_moyce import MARTIN_MOYCE_N2_2 as MARTIN_MOYCE
from tests.liquid.conftest import build

pytestmark = pytest.mark.xdist_group("dam_break")  # its fixture runs once, on one xdist worker


@pytest.fixture(scope="module")
def run():
    scene, _, _, liq = build("dam_break")
    g = abs(scene.config.domain.gravity_m_s2[2])
    n = liq.initial_count
    t, dt, k = 0.0, scene.config.time.dt_s, 0
    times, fronts = [0.0], [liq.front_position()]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    stopped_at = None
    mass = liq.particle_mass.numpy()[:n].astype(np.float64)

    def energies() -> tuple[float, float]:  # kinetic and potential energy [J]
        x, v = liq.particle_x.numpy()[:n].astype(np.float64), liq.particle_v.numpy()[:n].astype(np.float64)
        return 0.5 * float(mass @ (v * v).sum(axis=1)), g * float(mass @ x[:, 2])

    e0 = energies()
    energy = []  # (kinetic, potential released) every 10 steps
    while t < 0.3:
        if k % scene.config.time.adaptive_every_steps == 0:  # what the Simulation does with adaptive = true
            dt = min(scene.config.time.dt_s, liq.max_stable_dt())
        liq.step(dt)
        t += dt
        k += 1
        if k % 10 == 0:
            x = liq.particle_x.numpy()[:n]
            lo, hi = np.minimum(lo, x.min(0)), np.maximum(hi, x.max(0))
            times.append(t)
            fronts.append(liq.front_position())
            kinetic, potential = energies()
            energy.append((kinetic, e0[1] - potential))
            if liq.should_stop():
                stopped_at = t
                break
    T = np.asarray(times) * np.sqrt(2.0 * g / A)
    return liq, T, np.asarray(fronts) / A, lo, hi, stopped_at, np.asarray(energy)


def test_front_starts_at_a_and_advances_monotonically(run):
    _, _, Z, *_ = run
    # the first layer sits 1.1 s from the back wall instead of s / 2 (liquid/initial.py): Z0 = 1 - 0.6 s / a
    assert Z[0] == pytest.approx(1.0, abs=0.07)
    # monotone up to the particle noise of the leading particle: never back by more than a quarter spacing
    assert np.all(np.diff(Z) > -0.25 * 0.005 / A)
    assert Z[-1] > 5.0


def test_front_follows_martin_moyce(run):
    # Coarse (a = 10 spacings, quasi-2-D): within 15 % of the experiment for 0.8 <= T <= 3.1. Measured
    # ahead of it everywhere: +8.8 % at T = 1.2, +8.7 % at T = 1.4, +9.2 % at T = 2.2 (the worst), +5.0 % at
    # T = 3.1, 7.4 % rms;
    # SPH surges lead the experiment, whose gate took time to lift.
    _, T, Z, *_ = run
    ref = MARTIN_MOYCE[MARTIN_MOYCE[:, 0] >= 0.8]
    sim = np.interp(ref[:, 0], T, Z)
    rel = (sim - ref[:, 1]) / ref[:, 1]
    assert np.all(np.abs(rel) < 0.15), np.round(rel, 3)


def test_no_leak_and_stops_at_far_wall(run):
    liq, _, _, lo, hi, stopped_at, _ = run
    q = 0.25 * liq.spacing  # tank inner faces: x = 0, 0.3; y = 0, 0.026; z = 0
    assert lo[0] > q and lo[1] > q and lo[2] > q
    assert hi[0] < 0.3 - q and hi[1] < 0.026 - q
    assert liq.diagnostics()["particle_count"] == liq.initial_count
    assert stopped_at is not None  # should_stop(): front reached stop_when_front_reaches_m = 0.295 m
    assert liq.front_position() >= 0.295


def test_the_collapse_gains_no_energy(run):
    # Energy: the column's kinetic energy can only come from the potential energy it releases (viscosity
    # and the boundary friction take some away). With the boundary pressure mirrored (p_b = p_i, twice
    # Akinci's term) it did net work on the liquid: kinetic energy 1.35x the potential released after
    # 0.15 s. With Akinci's own term, the transpose of the density constraint (liquid/pcisph.py): measured
    # 0.93-0.99x throughout. 1 % for the float32 positions and the released energy's start near zero.
    *_, energy = run
    kinetic, released = energy[:, 0], energy[:, 1]
    late = released > 0.1 * released.max()
    assert np.all(kinetic[late] <= 1.01 * released[late]), np.round(kinetic[late] / released[late], 3)
