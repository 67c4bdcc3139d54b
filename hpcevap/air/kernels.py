"""All kernels of the air phase in one namespace (``K.<kernel>`` in system.py)."""

from hpcevap.air.forces import apply_face_force, cell_center_velocity, cell_forces, vorticity
from hpcevap.air.grid import mark_liquid, mark_particles_solid, reset_flags
from hpcevap.air.transport import heat_to_temperature, temperature_to_heat
from hpcevap.air.velocity import (
    advect_velocity,
    divergence_times_dt,
    enforce_velocity_bc,
    pressure_rhs,
    project_faces,
)

__all__ = [
    "advect_velocity",
    "apply_face_force",
    "cell_center_velocity",
    "cell_forces",
    "divergence_times_dt",
    "enforce_velocity_bc",
    "heat_to_temperature",
    "mark_liquid",
    "mark_particles_solid",
    "pressure_rhs",
    "project_faces",
    "reset_flags",
    "temperature_to_heat",
    "vorticity",
]
