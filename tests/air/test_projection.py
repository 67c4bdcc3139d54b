"""Pressure projection (Eq. 1): PCG drives the discrete divergence down by the requested tolerance."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.air import kernels as K
from tests.air.helpers import make_air

SMALL = ["air.cell_size_m=0.041666666666666664"]  # 12^3 cells of the 0.5 m humid box


@pytest.mark.parametrize(
    ("loop", "preconditioner"),
    [
        ("capture_while", "jacobi"),
        ("fixed", "jacobi"),
        ("capture_while", "multigrid"),
        ("fixed", "multigrid"),
    ],
)
def test_divergence_after_projection(loop: str, preconditioner: str) -> None:
    air = make_air(
        "humid_box",
        [
            *SMALL,
            f"air.pcg_loop={loop}",
            "air.pcg_tolerance=1e-8",
            f"air.pcg_preconditioner={preconditioner}",
        ],
    )
    dt = 0.02
    for _ in range(10):
        air.step(dt)
    # |div u*| dt before the projection, recovered from its right-hand side b = -(rho / dt) div u*.
    before = float(np.abs(air.rhs.numpy()).max()) * dt * dt / air.air_density
    d = air.diagnostics()
    assert before > 1e-6  # buoyancy really made a divergent field to remove
    assert 1 <= d["pcg_iterations"] < air.cfg.pcg_max_iterations
    assert d["pcg_residual"] <= 1e-8
    # ||r|| <= 1e-8 ||b|| in the 2-norm bounds the max-norm of the divergence left by sqrt(n) * 1e-8 of its
    # 2-norm before, i.e. well under 1e-5 of the max before on a 1728-cell grid; float32 faces add ~1e-7.
    assert d["max_divergence"] <= 1e-5 * before + 1e-7 * d["cfl_number"]


def test_tighter_tolerance_needs_more_iterations() -> None:
    its, res = [], []
    for tol in (1e-3, 1e-8):
        air = make_air("humid_box", [*SMALL, f"air.pcg_tolerance={tol}"])
        for _ in range(3):
            air.step(0.02)
        d = air.diagnostics()
        its.append(d["pcg_iterations"])
        res.append(d["pcg_residual"])
        assert d["pcg_residual"] <= tol
    assert its[1] > its[0] and res[1] < res[0]


@pytest.mark.parametrize("device", [d.alias for d in wp.get_devices()])
def test_pressure_guess_is_the_last_two_solutions_extrapolated(device: str) -> None:
    """``pressure_rhs`` with ``extrapolate``: p <- 2 p_n - p_(n-1) once two solutions exist (``solves`` >= 2),
    p unchanged before; p_previous <- p_n either way. Exact in float64 on every cell."""
    rng = np.random.default_rng(3)
    shape = (5, 4, 3)
    faces = [wp.zeros(tuple(n + (a == b) for b, n in enumerate(shape)), dtype=float, device=device)
             for a in range(3)]  # fmt: skip
    flag = wp.zeros(shape, dtype=wp.int32, device=device)
    p_n, p_before = rng.standard_normal(shape), rng.standard_normal(shape)
    for solves, guess in ((1, p_n), (2, 2.0 * p_n - p_before)):
        p = wp.array(p_n, dtype=wp.float64, device=device)
        previous = wp.array(p_before, dtype=wp.float64, device=device)
        count = wp.array([solves], dtype=wp.int32, device=device)
        b = wp.zeros(shape, dtype=wp.float64, device=device)
        wp.launch(K.pressure_rhs, shape, [*faces, flag, 1.0, 1, count, p, previous, b], device=device)
        np.testing.assert_array_equal(p.numpy(), guess)
        np.testing.assert_array_equal(previous.numpy(), p_n)


def test_extrapolated_guess_takes_fewer_iterations_to_the_same_tolerance() -> None:
    """A buoyant flow evolving smoothly (the humid box's warm blob rising): from 2 p_n - p_(n-1) the first
    residual is O(dt^2) where the last pressure leaves O(dt), so the same tolerance takes fewer PCG
    iterations; the flows stay equal to what the tolerance allows."""
    runs = {}
    for guess in ("last", "extrapolated"):
        air = make_air("humid_box", [*SMALL, f"air.pressure_guess={guess}"])
        its = []
        for _ in range(30):
            air.step(0.02)
            its.append(air.diagnostics()["pcg_iterations"])
            assert air.diagnostics()["pcg_residual"] <= air.cfg.pcg_tolerance
        runs[guess] = (sum(its[5:]), air.face_w.numpy().astype(np.float64))
    # 12^3 cells converge fast from either guess (5 iterations a step from the last pressure): at least half
    # an iteration a step fewer (measured: one; at 64^3 in the drop 5.4 -> 2.4)
    assert runs["extrapolated"][0] <= runs["last"][0] - 0.5 * 25, runs
    w_last, w_extr = runs["last"][1], runs["extrapolated"][1]
    # each step's divergence is left at <= 1e-6 of its right-hand side; over 30 steps of a laminar flow the
    # two differ by far less than 1e-3 of the flow itself
    assert np.abs(w_extr - w_last).max() <= 1e-3 * np.abs(w_last).max()
