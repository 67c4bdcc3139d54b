"""[exchange]: heat and mass coupling between air, liquid and surface (paper §5, §6, Algorithm 1 phase 3)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from hpcevap.config.base import Fraction, NonNegativeFloat, PositiveFloat, Section


class ExchangeConfig(Section):
    heat: bool = True
    """Heat transfer particles (liquid and rigid) <-> air cells, Eqs. 13-15 (Algorithm 1 line 13)."""
    evaporation: bool = True
    """Particle evaporation into the air, Eqs. 12 and 16 (Algorithm 1 line 15)."""
    texture_exchange: bool = True
    """Texel evaporation and condensation <-> air cells, Algorithm 2 (Algorithm 1 line 16)."""
    particle_condensation: bool = True
    """Texels emit liquid particles at their seeding positions (paper §6.3, Algorithm 1 line 17); only where
    the rigid's texture has ``emit_particles = true``."""
    latent_heat: bool = True
    """Evaporation takes L m from the evaporating side, condensation gives it back there: particles pay
    it themselves (hpcevap.exchange.evaporation), texels through their closest rigid particle
    (hpcevap.exchange.texture); fixed-temperature rigids act as a reservoir."""
    saturation_limiter: bool = True
    """Damp the Eq. 12 estimate of each air cell by the exact decay factor (1 - exp(-dt/tau)) / (dt/tau) of
    its linearised vapour exchange, so a large dt cannot push a cell far past saturation (phase 1 of
    Algorithm 2 only; the balance factors of phase 2 are unchanged)."""
    heat_length_m: PositiveFloat | None = None
    """Fixed conduction length of the air side of the particle-cell interface. Default: the distance to
    the paired cells' weighted centre (``exchange.heat.air_path_length``)."""

    # Dynamic particle adjustment (§6.4, Winchenbach et al. 2017).
    merge: bool = True
    """Merge mutually nearest light neighbours whose weights sum to <= 1."""
    redistribute: bool = True
    """Move mass from the heavier to the lighter of a mutual pair so that both end at their mean weight."""
    redistribute_min_difference: Fraction = 0.25
    """Only pairs whose weights differ by more than this exchange mass (avoids churning near-uniform
    particles)."""
    removal_weight: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.02
    """A particle whose weight w = m / base_mass falls below this (and did not merge) hands its mass, momentum
    and heat to its heaviest neighbour of at least this weight that stays within the receiver bound
    (``exchange.adjust.receiver_max_weight``, 1.031 by default); with no such neighbour it becomes vapour in
    its air cells once they can supply its latent heat within 1 K (hpcevap.exchange.adjust); 0 = off."""
    adjust_radius_factor: PositiveFloat = 1.0
    """Neighbour radius for merging and redistribution, in units of the SPH support radius."""

    # Particle condensation (§6.3).
    emission_weight: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    """A seed emits when its texels hold at least this weight (mass / base_mass); the particle takes the
    seed's texel water up to one full particle (w <= 1)."""
    wet_exclusion_s: NonNegativeFloat = 0.5
    """A seed whose texels touched liquid less than this long ago does not emit (wetting history, §6.3)."""
    wet_contact_factor: PositiveFloat = 1.5
    """A texel counts as touched by a liquid particle within this many particle spacings. Liquid particles
    rest about one spacing s above a rigid's surface samples (the boundary's rest clearance; 0.9-1.1 s
    measured under a settled drop), and a resting particle stands for the s x s patch of surface beneath it,
    whose corners are sqrt(1.1^2 + 0.5^2 + 0.5^2) s = 1.3 s away: 1.5 s marks that whole footprint for a
    particle up to 1.3 s high, reaches at most about one spacing beyond a drop's contact line, and stays below
    the SPH support radius (2 s). The former 0.75 s lay below the resting height: under a settled drop only
    66 of 1,156 footprint texels were marked wet (issue 8), so §6.3's no-emission rule and the wet-trail
    path force rarely acted."""

    # Particle path force (Algorithm 1 line 19).
    path_force_m_s2: NonNegativeFloat = 0.5
    """Tangential acceleration pulling particles that touch a rigid towards its wet texels; 0 = off."""
