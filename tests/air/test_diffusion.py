"""Heat diffusion of a Gaussian against the analytic heat-kernel solution: backward Euler (a PCG solve) at
dt kappa / h^2 = 0.16, forward Euler (no solve) where ``diffusion_scheme = "auto"`` allows it (<= 1/12)."""

from __future__ import annotations

import numpy as np

from hpcevap.air.system import AirSystem
from tests.air.helpers import make_air, set_array

KAPPA = 1.0e-3  # m2 s-1: large so that the blob spreads visibly in ~1 s (the scheme is linear in kappa)
SIGMA0 = 0.05  # m
AMPLITUDE = 40.0  # K above ambient, so float32 storage (~3e-5 K at 300 K) stays below the errors measured
END_TIME = 1.2  # s: sigma grows from 0.05 to 0.07 m


def _max_error(nx: int, steps_at_40: int = 12, scheme: str = "auto") -> tuple[float, AirSystem]:
    """A planar Gaussian T(x) on nx x 2 x 2 cells (walls 7 sigma away), dt ~ h^2 so that the O(dt)
    time error and the O(h^2) space error shrink together (dt kappa / h^2 = 0.16 at 12 steps at 40 cells,
    0.08 at 24); max |T - T_exact| at the end, and the air."""
    h = 1.0 / nx
    steps = int(round(steps_at_40 * (nx / 40) ** 2))
    dt = END_TIME / steps
    air = make_air(
        "humid_box",
        [
            f"air.cell_size_m={h!r}",
            f"domain.size_m=[1.0, {2 * h!r}, {2 * h!r}]",
            "air.blob=[]",
            "air.solve_flow=false",
            f"air.thermal_diffusivity_m2_s={KAPPA}",
            "air.vapor_diffusivity_m2_s=0.0",
            f"air.diffusion_scheme={scheme}",
        ],
    )
    t_amb = air.ambient_temperature
    x = air.geometry.centres(0) - 0.5
    profile = np.broadcast_to(np.exp(-(x**2) / (2 * SIGMA0**2))[:, None, None], air.shape)
    set_array(air.cell_temperature, (t_amb + AMPLITUDE * profile).astype(np.float32))
    for _ in range(steps):
        air.step(dt)
    s2 = SIGMA0**2 + 2 * KAPPA * END_TIME
    exact = t_amb + AMPLITUDE * np.sqrt(SIGMA0**2 / s2) * np.exp(-(x**2) / (2 * s2))
    return float(np.abs(air.cell_temperature.numpy()[:, 0, 0] - exact).max()), air


def test_gaussian_diffusion_converges_at_second_order() -> None:
    runs = [_max_error(nx) for nx in (40, 80, 160)]
    errors = [e for e, _ in runs]
    assert all(air.advection.diffusion_iterations(air.last_dt) > 0 for _, air in runs)  # backward Euler
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print(f"max errors {errors} K, observed orders {orders}")
    # Backward Euler is O(dt) and the 7-point Laplacian O(h^2); with dt ~ h^2 both give order 2. Measured
    # about 2.0; 1.8 leaves room for the float32 temperature round-off without accepting a first-order bug.
    assert errors[0] < 0.05 * AMPLITUDE
    assert np.all(orders > 1.8)


def test_forward_euler_diffusion_converges_at_second_order_and_stays_bounded() -> None:
    """At dt kappa / h^2 = 0.08 (<= 1/12) ``auto`` diffuses without a solve: forward Euler, O(dt) + O(h^2),
    order 2 with dt ~ h^2 as above; its update is a convex combination of neighbours, so the temperatures
    stay within the initial [ambient, ambient + 40 K] (float32 storage: ~3e-5 K), and the heat content is
    conserved (the face fluxes apply with opposite signs; float32 temperatures round ~1e-7 of it)."""
    runs = [_max_error(nx, steps_at_40=24) for nx in (40, 80, 160)]
    errors = [e for e, _ in runs]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print(f"forward Euler: max errors {errors} K, observed orders {orders}")
    assert all(air.advection.diffusion_iterations(air.last_dt) == 0 for _, air in runs)
    assert errors[0] < 0.05 * AMPLITUDE
    assert np.all(orders > 1.8)
    # Against backward Euler at the same dt. Leading errors per unit time, both ~ kappa h^2 u_xxxx: the
    # 3-point Laplacian's +1/12 and the time error -c/2 (forward) or +c/2 (backward), c = dt kappa / h^2;
    # at c = 0.08 forward Euler's (1/12 - c/2) / (1/12 + c/2) = 0.351 of backward Euler's.
    implicit, _ = _max_error(80, steps_at_40=24, scheme="implicit")
    c = (END_TIME / 24) * KAPPA * 40**2  # dt kappa / h^2 at 40 cells (the same at every nx)
    predicted = (1 / 12 - c / 2) / (1 / 12 + c / 2)
    assert abs(errors[1] / implicit - predicted) < 0.05, (errors[1] / implicit, predicted)
    air = runs[0][1]
    t = air.cell_temperature.numpy().astype(np.float64)
    t_amb = air.ambient_temperature
    assert t.min() >= t_amb - 1e-4 and t.max() <= t_amb + AMPLITUDE + 1e-4
    x = air.geometry.centres(0) - 0.5
    start = t_amb + AMPLITUDE * np.exp(-(x**2) / (2 * SIGMA0**2))
    assert abs(t[:, 0, 0].sum() - start.sum()) <= 1e-6 * start.sum()
