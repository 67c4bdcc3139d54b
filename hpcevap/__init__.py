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

# Every hpcevap launch covers its items with one thread each (``wp.launch`` sizes the grid to the launch), so
# no kernel needs Warp's grid-stride loop, which keeps the launch bounds and the loop state live in
# registers through the whole body. Without it (Warp's "lean" launch, read when a module is built) the
# sm_90 kernels take about half the registers, and twice as many threads fit an SM: the multigrid's half
# sweep 58 -> 32, its restriction 110 -> 62, the PCG matvec 88 -> 46, the particle-cell pairing 150 -> 64,
# the fused coarse cycle 248 -> 166 (tests/foundation/test_cuda_compile.py reads them from the cubins).
# CPU kernels are unaffected.
_wp.config.default_grid_stride = False
