"""CF metadata of the diagnostics every run writes (CONTRACT.md). Add freely; rename never."""

from __future__ import annotations

BUDGET_VARIABLES: dict[str, dict[str, str]] = {
    "vapor_mass": {"units": "kg", "long_name": "mass of water vapour in the air cells"},
    "liquid_mass": {"units": "kg", "long_name": "mass of water in liquid particles"},
    "texel_water_mass": {"units": "kg", "long_name": "mass of water held by surface textures"},
    "fog_water_mass": {
        "units": "kg",
        "long_name": "condensate suspended in the air cells (bulk condensation of supersaturated air)",
    },
    "total_water_mass": {"units": "kg", "long_name": "vapour + liquid + texel water + fog"},
    "boundary_water_inflow": {
        "units": "kg",
        "long_name": "cumulative net water mass in through open and inflow boundaries",
    },
    "mass_error": {"units": "kg", "long_name": "total water - initial total water - boundary inflow"},
    "evaporation_rate": {
        "units": "kg s-1",
        "long_name": "mean rate of evaporation into the air since the previous record",
    },
    "condensation_rate": {
        "units": "kg s-1",
        "long_name": "mean rate of condensation out of the air since the previous record",
    },
    "particle_count": {"units": "1", "long_name": "number of active liquid particles"},
    "mean_air_temperature": {
        "units": "K",
        "long_name": "mean temperature of the air cells",
        "standard_name": "air_temperature",
    },
    "mean_liquid_temperature": {
        "units": "K",
        "long_name": "mass-weighted mean temperature of liquid particles",
    },
    "mean_rigid_temperature": {
        "units": "K",
        "long_name": "area-weighted mean temperature of rigid particles",
    },
    "front_position": {
        "units": "m",
        "long_name": "liquid front position from the wall behind it (NaN without liquid.front_axis)",
    },
    "boundary_corrections": {
        "units": "1",
        "long_name": "liquid particles the position safeguard moved out of a rigid or back into the domain "
        "since the previous record",
    },
    "pressure_iterations_mean": {
        "units": "1",
        "long_name": "mean PCISPH iterations per step since the previous record",
    },
    "pressure_iterations_max": {
        "units": "1",
        "long_name": "most PCISPH iterations in one step since the previous record",
    },
    "dt": {"units": "s", "long_name": "time step (the adaptive one where time.adaptive is on)"},
    "step": {"units": "1", "long_name": "step number"},
}
"""Written by every run: zero for a system the scene lacks, NaN for the mean temperature of one."""

NAN_WHEN_ABSENT: tuple[str, ...] = (
    "mean_air_temperature",
    "mean_liquid_temperature",
    "mean_rigid_temperature",
    "front_position",
)
"""Written as NaN where the scene lacks their system (no air, no active particle, no rigid) or, for
``front_position``, does not set ``liquid.front_axis``; the NaN check skips them."""

WATER_RESERVOIRS: tuple[str, ...] = ("vapor_mass", "liquid_mass", "texel_water_mass", "fog_water_mass")
"""The budget variables whose sum is ``total_water_mass``."""

ON_BOX_FRACTION = 0.05
"""Share of the active liquid particles on the domain box above which the run stops (exit 3). Measured at
the test resolutions (docs/run-safety.md, "Physical-bound monitors"): 0 particles on the box at every record
of hydrostatic and drop_notex with the adaptive dt over 200 steps; with time.adaptive = false above the stable
step, 3 % of hydrostatic's liquid at 8x dt and 9 % at 4x dt within the first steps of the explosion, then
50-70 % by step 10. A splash that leaves a plate is not an explosion: the shipped drop_plate (485 particles,
2 s) has 5 particles (1.03 %) that flew off its 16 mm plate lying on the domain floor at 0.96 s. 5 % stops
the exploding runs within ~10 steps and lets such splashes be soft breaches (logged, counted)."""

MONITOR_VARIABLES: dict[str, dict[str, str]] = {
    "bound_nonfinite_values": {
        "units": "1",
        "long_name": "state values that are NaN or Inf at the monitor check (gross: stops the run)",
    },
    "bound_negative_water_masses": {
        "units": "1",
        "long_name": "cells, particles and texels with negative water mass at the monitor check (gross)",
    },
    "bound_particles_outside_domain": {
        "units": "1",
        "long_name": "active liquid particles outside the domain box at the monitor check (gross)",
    },
    "bound_particles_on_domain_box": {
        "units": "1",
        "long_name": "active liquid particles on a face of the domain box, where the position safeguard puts "
        f"what left it, at the monitor check (gross above {100 * ON_BOX_FRACTION:g} % of the liquid)",
    },
    "bound_particles_inside_rigids": {
        "units": "1",
        "long_name": "active liquid particles whose centre lies inside a rigid body at the monitor check",
    },
    "bound_temperatures_out_of_range": {
        "units": "1",
        "long_name": "air cells, particles and texels with T outside the triple-to-critical-point range of "
        "the saturation formulas at the monitor check (T <= 0 K is gross)",
    },
    "bound_supersaturated_cells": {
        "units": "1",
        "long_name": "air cells with relative humidity above 1 + 1e-3 at the monitor check",
    },
}
"""Counts of the physical-bound monitors (hpcevap.monitors): every run writes all, zero while bounds hold."""
