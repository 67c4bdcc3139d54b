"""Saturation adjustment (bulk condensation into fog) against its defining equations, cell by cell.

The final state of an adjusted cell must satisfy two equations exactly (up to the float32 storage of T):
saturation, m_v = m_sat(T_1), and energy, C (T_1 - T_0) = L(T_0) (m_v0 - m_v) with C = rho_air c_p V. The
reference root is found here independently, by bisection on the NumPy thermodynamics (hpcevap.thermo).
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.air.saturation_adjustment import saturation_adjustment_kernel
from hpcevap.constants import AIR_DENSITY, AIR_HEAT_CAPACITY
from hpcevap.thermo import (
    FORMULA_ID,
    FORMULA_TEMPERATURE_RANGE_K,
    latent_heat_vaporization,
    saturation_vapor_density,
)

DEVICES = [d.alias for d in wp.get_devices()]
H = 0.01  # cell edge [m]
V = H**3
C = AIR_DENSITY * AIR_HEAT_CAPACITY * V  # J K-1


def m_sat(t: float, formula: str) -> float:
    return float(saturation_vapor_density(t, formula)) * V


def reference(vapor: float, fog: float, t0: float, formula: str) -> float:
    """d with m_v - d = m_sat(T_0 + L_0 d / C), clipped to [-fog, vapor], by 200 bisections (exact to
    float64 resolution of the bracket)."""
    k = float(latent_heat_vaporization(t0)) / C

    def f(d: float) -> float:
        return vapor - d - m_sat(t0 + k * d, formula)

    lo, hi = -fog, vapor
    if f(lo) <= 0.0:
        return lo  # all the fog evaporates and the cell is still not saturated
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def adjust(cells: list[tuple[float, float, float]], formula: str, device: str) -> tuple[np.ndarray, ...]:
    n = len(cells)
    vap = wp.array(np.array([c[0] for c in cells]).reshape(n, 1, 1), dtype=wp.float64, device=device)
    fog = wp.array(np.array([c[1] for c in cells]).reshape(n, 1, 1), dtype=wp.float64, device=device)
    tmp = wp.array(
        np.array([c[2] for c in cells], np.float32).reshape(n, 1, 1), dtype=wp.float32, device=device
    )
    flag = wp.zeros((n, 1, 1), dtype=wp.int32, device=device)
    tallies = wp.zeros(3, dtype=wp.float64, device=device)
    lo, hi = FORMULA_TEMPERATURE_RANGE_K
    wp.launch(
        saturation_adjustment_kernel,
        dim=(n, 1, 1),
        inputs=[flag, V, C, FORMULA_ID[formula], lo, hi, vap, fog, tmp, tallies],
        device=device,
    )
    return vap.numpy().ravel(), fog.numpy().ravel(), tmp.numpy().ravel().astype(np.float64), tallies.numpy()


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formula", ["iapws", "magnus"])
def test_adjusted_cells_are_saturated_and_conserve_energy_and_water(device: str, formula: str) -> None:
    cases = [
        (1.5 * m_sat(293.15, formula), 0.0, 293.15),  # supersaturated, no fog: condenses
        (3.66 * m_sat(300.0, formula), 0.0, 300.0),  # issue 9's pool_box mean RH
        (0.8 * m_sat(290.0, formula), 0.3 * m_sat(290.0, formula), 290.0),  # fog evaporates partly
        (0.5 * m_sat(290.0, formula), 1.0e-3 * m_sat(290.0, formula), 290.0),  # all fog evaporates
        (0.7 * m_sat(280.0, formula), 0.0, 280.0),  # sub-saturated, clear: nothing happens
    ]
    vap, fog, t1, tallies = adjust(cases, formula, device)
    t1_exact = []
    for n, (v0, f0, t0) in enumerate(cases):
        d = reference(v0, f0, float(np.float32(t0)), formula)
        L0 = float(latent_heat_vaporization(float(np.float32(t0))))
        # water: what the vapour lost the fog gained, to float64 rounding of the two additions
        assert abs((vap[n] + fog[n]) - (v0 + f0)) <= 4e-16 * (v0 + f0)
        assert fog[n] >= 0.0 and vap[n] >= 0.0
        # the root: Newton agrees with bisection to 1e-10 of the cell's water (Newton stops at 1e-14; the
        # float32 T_0 is the same for both)
        assert abs((v0 - vap[n]) - d) <= 1e-10 * (v0 + f0), n
        # energy: C dT = L_0 d; T_1 is stored in float32, one ulp (3e-5 K at 300 K) of the dT
        assert abs(C * (t1[n] - np.float32(t0)) - L0 * d) <= C * 3.1e-5, n
        t1_exact.append(float(np.float32(t0)) + L0 * d / C)
        if fog[n] > 0.0:
            # saturated at the final temperature; the float32 T_1 moves m_sat by d ln m_sat / dT (~0.06 K-1)
            # times one ulp: 2e-6 relative
            assert vap[n] == pytest.approx(m_sat(t1[n], formula), rel=3e-6), n
        else:
            assert vap[n] <= m_sat(t1[n], formula) * (1 + 3e-6), n
    assert fog[0] > 0.0 and fog[1] > 0.0 and fog[3] == 0.0 and fog[4] == 0.0
    assert t1[0] > 293.15 and t1[2] < 290.0  # condensation warms, evaporation cools
    assert vap[4] == cases[4][0] and t1[4] == np.float32(280.0)
    # tallies: condensed, evaporated, latent heat (float64), as the cells saw them
    d_all = np.array([c[0] for c in cases]) - vap
    assert tallies[0] == pytest.approx(d_all[d_all > 0].sum(), rel=1e-14)
    assert tallies[1] == pytest.approx(-d_all[d_all < 0].sum(), rel=1e-14)
    heat = C * (np.array(t1_exact) - np.array([np.float32(c[2]) for c in cases], np.float64))
    assert tallies[2] == pytest.approx(heat.sum(), rel=1e-12)


@pytest.mark.parametrize("device", DEVICES)
def test_an_adjusted_cell_is_a_fixed_point(device: str) -> None:
    """Adjusting the adjusted state again changes it by no more than the float32 rounding of T_1 allows
    (m_sat moves by ~2e-6 per ulp of T): saturation adjustment is a projection onto saturation."""
    v0, t0 = 1.2 * m_sat(295.0, "iapws"), 295.0
    vap, fog, t1, _ = adjust([(v0, 0.0, t0)], "iapws", device)
    vap2, fog2, t2, _ = adjust([(vap[0], fog[0], float(t1[0]))], "iapws", device)
    assert abs(vap2[0] - vap[0]) <= 3e-6 * vap[0]
    assert abs(t2[0] - t1[0]) <= 2 * 3.1e-5
    assert vap2[0] + fog2[0] == pytest.approx(v0, rel=4e-16)


def test_fog_is_carried_with_the_air_and_booked_at_open_faces() -> None:
    """Fog rides the air's conservative transport (the adjustment is not run here, so fog is a passive
    scalar): it stays non-negative, drifts downstream, and what leaves through the open face is booked in
    boundary_inflow with the vapour, so vapour + fog - inflow is conserved to round-off."""
    from hpcevap.config import load_scene
    from hpcevap.model import Model
    from tests.air.helpers import SCENES, set_array

    model = Model.from_scene(load_scene(SCENES / "humid_channel.toml", ["air.cell_size_m=0.0625"]), "cpu")
    air, fog = model.air, model.extra[0]
    assert fog.name == "fog"
    puff = np.zeros(air.shape)
    puff[10:13, 1:3, 1:3] = 1.0e-6  # kg per cell, a block of fog 3 cells before the outlet (16 x 4 x 4)
    set_array(fog.cell_fog, puff)
    start = air.water_mass() + fog.water_mass()
    x = air.geometry.centres(0)
    centroid0 = float(np.sum(puff.sum(axis=(1, 2)) * x) / puff.sum())
    worst = 0.0
    for _ in range(150):
        air.step(0.02)
        q = fog.cell_fog.numpy()
        assert q.min() >= 0.0
        inflow = air.inflow_total()
        total = air.water_mass() + fog.water_mass()
        worst = max(worst, abs(total - start - inflow) / total)
    q = fog.cell_fog.numpy()
    # float64 face fluxes enter cells and the accumulator with one value each: round-off only
    assert worst < 1e-12
    assert float(np.sum(q.sum(axis=(1, 2)) * x) / q.sum()) > centroid0 + air.cell_size  # carried downstream
    assert fog.water_mass() < 0.99 * puff.sum()  # and some of it out through the open x_max face
