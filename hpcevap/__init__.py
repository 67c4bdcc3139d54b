"""hpcevap: evaporation and condensation of SPH water coupled to an Eulerian air grid.

Implements Hochstetter & Kolb, "Evaporation and Condensation of SPH-based Fluids", SCA 2017, on NVIDIA Warp.
"""

import warp as _wp

__version__ = "0.1.0"

# No hpcevap kernel is differentiated, and Warp generates an adjoint for every kernel unless told not to.
# Warp reads this when a kernel module is created (at its import), so it is set here, before any
# hpcevap.* kernel module exists. Measured: a cold-cache drop_notex set-up and 2 steps on the CPU took
# 349 s with adjoints and 41 s without; on an H200 21 modules took 293 s of CUDA compilation with them.
_wp.config.enable_backward = False
