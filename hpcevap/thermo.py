"""Thermodynamics of water vapour: saturation pressure, vapour pressure, evaporation rate, latent heat and
the boiling point.

Every function exists twice with identical constants: a NumPy version (``saturation_vapor_pressure``) for
set-up, diagnostics and tests, and a ``@wp.func`` version (``wp_*``) for kernels. Temperatures are kelvin
everywhere; Eq. 10 and Eq. 11 of the paper are written in Celsius and are converted here.

One pair differs on purpose: ``wp_saturation_vapor_pressure`` is what the kernels put into Eq. 12 as the
*surface* saturation pressure, so it is clamped at the ambient pressure (its NumPy twin is
``surface_saturation_pressure``), while ``saturation_vapor_pressure`` is the bare formula (relative humidity,
air set-up, docs). A liquid surface at the ambient pressure ``P_ATMOSPHERE`` cannot hold a vapour pressure
above it: at T_boil it boils instead (``hpcevap.exchange.boiling``), and the 476 kPa that Wagner-Pruss gives
at the 150 degC plate of ``drop_notex`` is not a pressure the surface can push into the air.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import warp as wp

from hpcevap.constants import (
    LATENT_HEAT_VAPORIZATION,
    P_ATMOSPHERE,
    R_WATER_VAPOR,
    TRIPLE_POINT_K,
    ZERO_CELSIUS_K,
)

SaturationFormula = Literal["magnus", "iapws"]
SATURATION_FORMULAS: tuple[str, ...] = ("magnus", "iapws")
FORMULA_ID = {"magnus": 0, "iapws": 1}

# Eq. 11 (Magnus form, coefficients of Rogers & Yau 1996 as printed in the paper).
MAGNUS_P0 = 611.2  # Pa
MAGNUS_A = 17.62
MAGNUS_B = 243.12  # degC

# Wagner & Pruss (1993), "International equations for the saturation properties of ordinary water
# substance", J. Phys. Chem. Ref. Data 22, 783: the saturation-pressure equation adopted by IAPWS (1992),
# consistent with IAPWS-95 to better than 0.01 % from 273.16 K to the critical point.
WP_TC = 647.096  # K
WP_PC = 22.064e6  # Pa
WP_A = (-7.85951783, 1.84408259, -11.7866497, 22.6807411, -15.9618719, 1.80122502)
WP_A1, WP_A2, WP_A3, WP_A4, WP_A5, WP_A6 = WP_A  # scalars: Warp kernels cannot index a Python tuple
WP_EXP = (1.0, 1.5, 3.0, 3.5, 4.0, 7.5)

FORMULA_TEMPERATURE_RANGE_K = (TRIPLE_POINT_K, WP_TC)
"""Where p_sat and L(T) of liquid water hold: the triple point (no ice is modelled) to the critical point
(above it tau < 0 and the Wagner-Pruss series is undefined). The physical-bound monitors report
temperatures outside it; the saturation adjustment leaves such cells alone."""

# The saturated-liquid and saturated-vapour density equations of the same paper (Wagner & Pruss 1993, the
# IAPWS 1992 "Revised Supplementary Release on Saturation Properties of Ordinary Water Substance", Eqs. 2,
# 3): rho'/rho_c = 1 + sum b_k tau^(WP_B_EXP k) and ln(rho''/rho_c) = sum c_k tau^(WP_C_EXP k), with
# rho_c = 322 kg m-3. With the p_sat equation above and Clausius-Clapeyron they give the latent heat
# (``latent_heat_vaporization``).
WP_RHOC = 322.0  # kg m-3
WP_B = (1.99274064, 1.09965342, -0.510839303, -1.75493479, -45.5170352, -6.74694450e5)
WP_B_EXP = (1.0 / 3.0, 2.0 / 3.0, 5.0 / 3.0, 16.0 / 3.0, 43.0 / 3.0, 110.0 / 3.0)
WP_C = (-2.03150240, -2.68302940, -5.38626492, -17.2991605, -44.7586581, -63.9201063)
WP_C_EXP = (2.0 / 6.0, 4.0 / 6.0, 8.0 / 6.0, 18.0 / 6.0, 37.0 / 6.0, 71.0 / 6.0)
# Scalars for the @wp.func versions, folded here in float64 (arithmetic on Python constants inside a kernel
# would be done in float32).
WP_B1, WP_B2, WP_B3, WP_B4, WP_B5, WP_B6 = WP_B
WP_BE1, WP_BE2, WP_BE3, WP_BE4, WP_BE5, WP_BE6 = WP_B_EXP
WP_C1, WP_C2, WP_C3, WP_C4, WP_C5, WP_C6 = WP_C
WP_CE1, WP_CE2, WP_CE3, WP_CE4, WP_CE5, WP_CE6 = WP_C_EXP
WP_DA1, WP_DA2, WP_DA3, WP_DA4, WP_DA5, WP_DA6 = (a * e for a, e in zip(WP_A, WP_EXP, strict=True))

# Default Eq. 12 coefficients: the Carrier/ASHRAE correlation that Shah (2014) and Smith et al. (1994) test
# against pool data, W = A (0.089 + 0.0782 V) (p_w - p_a) / Y with p in kPa, V in m s-1, Y in kJ kg-1 and
# W in kg s-1. In SI (p in Pa, Y = 2454 kJ kg-1): a = 0.089 / (1000 Y), b = 0.0782 / (1000 Y).
SMITH_A_DEFAULT = 0.089 / (1.0e3 * LATENT_HEAT_VAPORIZATION / 1.0e3)  # kg m-2 s-1 Pa-1
SMITH_B_DEFAULT = 0.0782 / (1.0e3 * LATENT_HEAT_VAPORIZATION / 1.0e3)  # kg m-3 Pa-1 (per m s-1 of wind)


def saturation_vapor_pressure(temperature_K, formula: SaturationFormula = "magnus"):
    """Saturation vapour pressure over liquid water [Pa].

    Parameters
    ----------
    temperature_K : float or array
        Surface temperature [K].
    formula : {"magnus", "iapws"}
        ``"magnus"`` is the paper's Eq. 11 exactly (drifts above IAPWS by several percent above 100 degC);
        ``"iapws"`` is the Wagner-Pruss equation, within 0.01 % of IAPWS-95 from 0.01 to 373.946 degC.
    """
    t = np.asarray(temperature_K, dtype=np.float64)
    if formula == "magnus":
        tc = t - ZERO_CELSIUS_K
        return MAGNUS_P0 * np.exp(MAGNUS_A * tc / (MAGNUS_B + tc))
    if formula == "iapws":
        tau = 1.0 - t / WP_TC
        a1, a2, a3, a4, a5, a6 = WP_A
        s = a1 * tau + a2 * tau**1.5 + a3 * tau**3 + a4 * tau**3.5 + a5 * tau**4 + a6 * tau**7.5
        return WP_PC * np.exp(WP_TC / t * s)
    raise ValueError(f"formula must be one of {SATURATION_FORMULAS}, got {formula!r}")


def surface_saturation_pressure(
    temperature_K, formula: SaturationFormula = "magnus", ambient_Pa=P_ATMOSPHERE
):
    """The p_sat that Eq. 12 uses at a liquid or wet surface [Pa]: ``saturation_vapor_pressure`` clamped at
    the ambient pressure, i.e. p_sat(min(T, T_boil)) (p_sat rises monotonically, and p_sat(T_boil) is the
    ambient pressure by definition of T_boil). NumPy twin of ``wp_saturation_vapor_pressure``."""
    return np.minimum(saturation_vapor_pressure(temperature_K, formula), ambient_Pa)


def _wp_sums(tau):
    """S(tau) = sum a_k tau^e_k of the Wagner-Pruss p_sat equation and dS/dtau."""
    s = sum(a * tau**e for a, e in zip(WP_A, WP_EXP, strict=True))
    ds = sum(a * e * tau ** (e - 1.0) for a, e in zip(WP_A, WP_EXP, strict=True))
    return s, ds


def boiling_temperature(formula: SaturationFormula = "iapws", pressure_Pa: float = P_ATMOSPHERE) -> float:
    """Boiling temperature [K] at ``pressure_Pa``: the saturation formula in use inverted, p_sat(T_b) = p.

    ``"magnus"`` inverts Eq. 11 in closed form (99.33 degC at 1 atm: Magnus drifts above 100 degC, see
    ``saturation_vapor_pressure``); ``"iapws"`` solves Wagner-Pruss by Newton's method on ln p_sat (373.124 K
    at 101325 Pa, as IAPWS-95 gives: the normal boiling point of water on ITS-90 is 99.974 degC).
    """
    p = float(pressure_Pa)
    if formula == "magnus":
        x = np.log(p / MAGNUS_P0)
        if not 0.0 < x < MAGNUS_A:
            raise ValueError(f"pressure {p} Pa is outside the range of Eq. 11")
        return float(ZERO_CELSIUS_K + MAGNUS_B * x / (MAGNUS_A - x))
    if formula != "iapws":
        raise ValueError(f"formula must be one of {SATURATION_FORMULAS}, got {formula!r}")
    if not saturation_vapor_pressure(273.16, "iapws") <= p < WP_PC:
        raise ValueError(f"pressure {p} Pa is outside the liquid-vapour line (triple to critical point)")
    target = np.log(p / WP_PC)
    t = boiling_temperature("magnus", min(p, 1.0e6))  # within ~1 K below 1 MPa: Newton needs a few steps
    for _ in range(50):
        s, ds = _wp_sums(1.0 - t / WP_TC)
        ln_pr = WP_TC / t * s
        step = (ln_pr - target) / (-(ln_pr + ds) / t)  # d ln p_sat / dT = -(ln(p/p_c) + S'(tau)) / T
        t -= step
        if abs(step) < 1.0e-12 * t:
            return float(t)
    raise RuntimeError("boiling_temperature: Newton did not converge")  # pragma: no cover


def latent_heat_vaporization(temperature_K):
    """Latent heat of vaporisation of water L(T) [J kg-1], from Clausius-Clapeyron

        L = T (dp_sat / dT) (1 / rho'' - 1 / rho')

    with p_sat, rho' (saturated liquid) and rho'' (saturated vapour) from the IAPWS 1992 saturation
    equations (Wagner & Pruss 1993, J. Phys. Chem. Ref. Data 22, 783, Eqs. 1-3; the same p_sat equation as
    the ``"iapws"`` formula). The release's own h'' - h' (its Eqs. 6, 7) is this same expression, since
    h = alpha + T / rho dp/dT with a common alpha. Measured against IAPWS-95 (the ``iapws`` package):
    within 1.5e-4 relative over 0.01-100 degC (largest at the triple point), 1.0e-4 from 10 to 200 degC
    (tests/foundation/test_thermo.py). L(20 degC) = 2.4538e6, L(100 degC) = 2.2567e6 J kg-1.

    Henderson-Sellers (1984), 1.91846e6 (T / (T - 33.91))^2, the usual atmospheric fit, was not taken: it is
    2.9 % high at 100 degC, where boiling needs it. Above the critical point L = 0.
    """
    t = np.asarray(temperature_K, dtype=np.float64)
    tau = np.maximum(1.0 - t / WP_TC, 0.0)
    s, ds = _wp_sums(tau)
    ln_pr = WP_TC / t * s
    dp_dt = -WP_PC * np.exp(ln_pr) / t * (ln_pr + ds)
    rho_liquid = WP_RHOC * (1.0 + sum(b * tau**e for b, e in zip(WP_B, WP_B_EXP, strict=True)))
    rho_vapor = WP_RHOC * np.exp(sum(c * tau**e for c, e in zip(WP_C, WP_C_EXP, strict=True)))
    return t * dp_dt * (1.0 / rho_vapor - 1.0 / rho_liquid)


def vapor_pressure(vapor_mass_kg, volume_m3, temperature_K):
    """Partial pressure of water vapour [Pa] from the ideal gas law, Eq. 10 done in kelvin.

    The paper writes ``m R_w (T_c - 273.15 degC) / V`` with T_c in Celsius, which would give zero pressure at
    0 degC. The ideal gas law needs the absolute temperature, so this is ``m R_w T / V`` with T in kelvin.
    """
    return np.asarray(vapor_mass_kg) * R_WATER_VAPOR * np.asarray(temperature_K) / np.asarray(volume_m3)


def saturation_vapor_density(temperature_K, formula: SaturationFormula = "magnus"):
    """Vapour density at saturation [kg m-3] (Eq. 10 solved for m / V)."""
    return saturation_vapor_pressure(temperature_K, formula) / (R_WATER_VAPOR * np.asarray(temperature_K))


def smith_rate(area_m2, p_sat_Pa, p_vapor_Pa, speed_m_s, a=SMITH_A_DEFAULT, b=SMITH_B_DEFAULT):
    """Signed mass rate [kg s-1] leaving a surface, Eq. 12 with the split of Eqs. 16-17.

    Positive is evaporation, using ``a + b |v|``; negative is condensation, where the wind term is dropped
    (b = 0, Eq. 17) because wind cannot drive condensation.
    """
    dp = np.asarray(p_sat_Pa) - np.asarray(p_vapor_Pa)
    coeff = np.where(dp > 0.0, a + b * np.asarray(speed_m_s), a)
    return np.asarray(area_m2) * coeff * dp


# ----------------------------------------------------------------------------------------------------------
# Warp versions: same constants; formula_id 0 = magnus, 1 = iapws (see FORMULA_ID).


@wp.func
def wagner_pruss_series(tau: wp.float64) -> wp.float64:
    """sum_k a_k tau^e_k of Wagner & Pruss 1993 (ln(p_sat / p_c) = T_c / T times this)."""
    return (
        wp.float64(WP_A1) * tau
        + wp.float64(WP_A2) * wp.pow(tau, wp.float64(1.5))
        + wp.float64(WP_A3) * tau * tau * tau
        + wp.float64(WP_A4) * wp.pow(tau, wp.float64(3.5))
        + wp.float64(WP_A5) * tau * tau * tau * tau
        + wp.float64(WP_A6) * wp.pow(tau, wp.float64(7.5))
    )


@wp.func
def wp_saturation_vapor_pressure_bare(temperature_K: wp.float64, formula_id: int) -> wp.float64:
    """``saturation_vapor_pressure``: the formula itself, unclamped."""
    if formula_id == 0:
        tc = temperature_K - wp.float64(ZERO_CELSIUS_K)
        return wp.float64(MAGNUS_P0) * wp.exp(wp.float64(MAGNUS_A) * tc / (wp.float64(MAGNUS_B) + tc))
    tau = wp.float64(1.0) - temperature_K / wp.float64(WP_TC)
    s = wagner_pruss_series(tau)
    return wp.float64(WP_PC) * wp.exp(wp.float64(WP_TC) / temperature_K * s)


@wp.func
def wp_saturation_vapor_pressure(temperature_K: wp.float64, formula_id: int) -> wp.float64:
    """The surface p_sat of Eq. 12 (``surface_saturation_pressure``): the formula clamped at the ambient
    pressure P_ATMOSPHERE, i.e. p_sat(min(T, T_boil)). Every Eq. 12 kernel (particle evaporation, texels,
    the saturation damping) reads p_sat through here, so the clamp holds for all of them."""
    return wp.min(wp_saturation_vapor_pressure_bare(temperature_K, formula_id), wp.float64(P_ATMOSPHERE))


@wp.func
def wp_latent_heat_vaporization(temperature_K: wp.float64) -> wp.float64:
    """``latent_heat_vaporization``: Clausius-Clapeyron on the IAPWS 1992 saturation equations [J kg-1]."""
    t = temperature_K
    tau = wp.max(wp.float64(1.0) - t / wp.float64(WP_TC), wp.float64(0.0))
    s = wagner_pruss_series(tau)
    ds = (
        wp.float64(WP_DA1)
        + wp.float64(WP_DA2) * wp.pow(tau, wp.float64(0.5))
        + wp.float64(WP_DA3) * tau * tau
        + wp.float64(WP_DA4) * wp.pow(tau, wp.float64(2.5))
        + wp.float64(WP_DA5) * tau * tau * tau
        + wp.float64(WP_DA6) * wp.pow(tau, wp.float64(6.5))
    )
    ln_pr = wp.float64(WP_TC) / t * s
    dp_dt = -wp.float64(WP_PC) * wp.exp(ln_pr) / t * (ln_pr + ds)
    rho_l = (
        wp.float64(1.0)
        + wp.float64(WP_B1) * wp.pow(tau, wp.float64(WP_BE1))
        + wp.float64(WP_B2) * wp.pow(tau, wp.float64(WP_BE2))
        + wp.float64(WP_B3) * wp.pow(tau, wp.float64(WP_BE3))
        + wp.float64(WP_B4) * wp.pow(tau, wp.float64(WP_BE4))
        + wp.float64(WP_B5) * wp.pow(tau, wp.float64(WP_BE5))
        + wp.float64(WP_B6) * wp.pow(tau, wp.float64(WP_BE6))
    )
    ln_rv = (
        wp.float64(WP_C1) * wp.pow(tau, wp.float64(WP_CE1))
        + wp.float64(WP_C2) * wp.pow(tau, wp.float64(WP_CE2))
        + wp.float64(WP_C3) * wp.pow(tau, wp.float64(WP_CE3))
        + wp.float64(WP_C4) * wp.pow(tau, wp.float64(WP_CE4))
        + wp.float64(WP_C5) * wp.pow(tau, wp.float64(WP_CE5))
        + wp.float64(WP_C6) * wp.pow(tau, wp.float64(WP_CE6))
    )
    rc = wp.float64(WP_RHOC)
    return t * dp_dt * (wp.float64(1.0) / (rc * wp.exp(ln_rv)) - wp.float64(1.0) / (rc * rho_l))


@wp.func
def wp_vapor_pressure(
    vapor_mass_kg: wp.float64, volume_m3: wp.float64, temperature_K: wp.float64
) -> wp.float64:
    """Eq. 10 in kelvin."""
    return vapor_mass_kg * wp.float64(R_WATER_VAPOR) * temperature_K / volume_m3


@wp.func
def wp_smith_rate(
    area_m2: wp.float64,
    p_sat_Pa: wp.float64,
    p_vapor_Pa: wp.float64,
    speed_m_s: wp.float64,
    a: wp.float64,
    b: wp.float64,
) -> wp.float64:
    """Eq. 12 with Eqs. 16-17: signed, positive = evaporation; b = 0 when condensing."""
    dp = p_sat_Pa - p_vapor_Pa
    coeff = a
    if dp > wp.float64(0.0):
        coeff = a + b * speed_m_s
    return area_m2 * coeff * dp


@wp.struct
class EvaporationLaw:
    """Eqs. 11-12 as kernel arguments: the p_sat formula (``FORMULA_ID``) and Smith's a, b."""

    formula_id: int
    a: wp.float64
    """[kg m-2 s-1 Pa-1]"""
    b: wp.float64
    """[kg m-3 Pa-1], per m s-1 of air speed"""


def evaporation_law(formula: SaturationFormula, a: float, b: float) -> EvaporationLaw:
    law = EvaporationLaw()
    law.formula_id = FORMULA_ID[formula]
    law.a = wp.float64(a)
    law.b = wp.float64(b)
    return law
