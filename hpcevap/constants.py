"""Physical constants in SI units. Each one says where it comes from."""

ZERO_CELSIUS_K = 273.15
"""Kelvin at 0 degC [K]."""

TRIPLE_POINT_K = 273.16
"""Triple point of water [K] (ITS-90): the coldest liquid water the model has (no ice)."""

R_WATER_VAPOR = 461.52
"""Specific gas constant of water vapour [J kg-1 K-1]: R / M_w = 8.314462618 / 0.018015268 (IAPWS-95)."""

R_DRY_AIR = 287.05
"""Specific gas constant of dry air [J kg-1 K-1] (Rogers & Yau 1996)."""

P_ATMOSPHERE = 101325.0
"""Standard atmosphere [Pa]."""

GRAVITY = 9.80665
"""Standard gravity [m s-2]."""

LATENT_HEAT_VAPORIZATION = 2.454e6
"""Latent heat of vaporisation of water at 20 degC [J kg-1] (Rogers & Yau 1996, Table 2.1): only in the
conversion of Carrier's Eq. 12 coefficients (thermo.SMITH_A_DEFAULT); phase changes pay L(T)."""

WATER_DENSITY = 998.2
"""Liquid water at 20 degC [kg m-3]."""

WATER_HEAT_CAPACITY = 4182.0
"""Specific heat of liquid water at 20 degC [J kg-1 K-1]."""

WATER_CONDUCTIVITY = 0.598
"""Thermal conductivity of liquid water at 20 degC [W m-1 K-1]."""

AIR_DENSITY = 1.204
"""Dry air at 20 degC and 1 atm [kg m-3]."""

AIR_HEAT_CAPACITY = 1005.0
"""Specific heat of air at constant pressure [J kg-1 K-1]."""

AIR_CONDUCTIVITY = 0.0257
"""Thermal conductivity of air at 20 degC [W m-1 K-1]."""

AIR_THERMAL_DIFFUSIVITY = AIR_CONDUCTIVITY / (AIR_DENSITY * AIR_HEAT_CAPACITY)
"""Thermal diffusivity of air at 20 degC [m2 s-1] (about 2.1e-5)."""

VAPOR_DIFFUSIVITY_AIR = 2.42e-5
"""Binary diffusion coefficient of water vapour in air at 20 degC, 1 atm [m2 s-1].

Bolz & Tuve (1976), CRC Handbook of Tables for Applied Engineering Science; 2.5e-5 at 25 degC."""
