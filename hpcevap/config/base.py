"""Shared pieces of the scene schema: strict, frozen sections whose errors name the key."""

from __future__ import annotations

import re
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from hpcevap.constants import ZERO_CELSIUS_K
from hpcevap.thermo import WP_TC

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegativeFloat = Annotated[float, Field(ge=0.0)]
PositiveInt = Annotated[int, Field(gt=0)]
NonNegativeInt = Annotated[int, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0.0, le=1.0)]

NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}")


def _name_is_not_a_path(name: str) -> str:
    if not NAME_PATTERN.fullmatch(name):
        raise ValueError(
            "must be a name, not a path: 1 to 100 letters, digits and _ . + -, not starting with . + -"
        )
    return name


Name = Annotated[str, AfterValidator(_name_is_not_a_path)]
"""A scene's or a sweep's ``name``: it names a directory (runs/<name>-<hash>, runs/sweeps/<name>)."""

TEMPERATURE_MIN_K = ZERO_CELSIUS_K
"""Lowest temperature a scene may set: 0 degC. Water below it would be ice, which is not modelled (the
saturation formulas are those over liquid water, and evaporative cooling stops at the triple point)."""
TEMPERATURE_MAX_K = WP_TC
"""Highest temperature (exclusive): the critical point of water, where the Wagner-Pruss saturation
equation and the latent heat L(T) end (above it tau < 0 and tau^1.5 is not a number)."""


def _physical_temperature(value: float) -> float:
    if not TEMPERATURE_MIN_K <= value < TEMPERATURE_MAX_K:
        raise ValueError(
            f"must be in [{TEMPERATURE_MIN_K}, {TEMPERATURE_MAX_K}) K: liquid water from 0 degC (no ice "
            "model) to the critical point, where the saturation formulas end"
        )
    return value


TemperatureK = Annotated[
    float, AfterValidator(_physical_temperature), Field(description="absolute temperature [K]")
]

DT_MAX_S = 3600.0
"""Largest time step a scene may ask for [s]: an hour. The slowest process modelled (a pool drying) is
followed in steps of seconds; far larger steps only overflow products like dt * velocity to Inf."""


class Section(BaseModel):
    """A scene table: unknown keys, NaN and Inf are errors; values never change after loading. Strict:
    no coercion of booleans or strings to numbers or booleans (an integer is accepted where a float goes,
    exactly as TOML writers mean ``1`` for ``1.0``, but not a float where an integer goes)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)
