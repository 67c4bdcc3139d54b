"""Every kernel compiles for the GPUs the runs are for, on a machine without one: Warp's wheel carries NVRTC,
and ``wp.compile_aot_module`` builds a module's CUDA code for an architecture with no driver present. Code
the CPU suite runs is thus also compiled the way a card would compile it (the tile reductions, the block
lanes, the fused multigrid block), and the registers each kernel takes are read from the cubin: a block of
n threads launches only if n x registers fits an SM's 65,536 (CUDA's "too many resources requested"; the
compiler is free to take up to 255 a thread, since no kernel declares launch bounds; hpcevap builds them
without the grid-stride loop, ``hpcevap/__init__.py``, for about half that).

sm_90: the H100 and H200 the benchmarks run on."""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

import pytest
import warp as wp

import hpcevap
from hpcevap.air import multigrid
from tests.foundation.cubin import registers

ARCH = 90
REGISTERS_PER_SM = 65_536


def kernel_modules() -> list[str]:
    """hpcevap's modules that define Warp kernels (imported: Warp registers a module's kernels on import)."""
    names = []
    for info in pkgutil.walk_packages(hpcevap.__path__, "hpcevap."):
        if info.name.endswith("__main__"):
            continue
        importlib.import_module(info.name)
        if wp.get_module(info.name).kernels:
            names.append(info.name)
    return names


@pytest.mark.xdist_group("cuda_compile")
def test_every_kernel_compiles_for_sm90_and_its_blocks_fit(tmp_path: Path) -> None:
    names = kernel_modules()
    assert "hpcevap.air.multigrid" in names and "hpcevap.liquid.pcisph" in names
    regs: dict[str, int] = {}
    for name in names:
        try:
            cubins = wp.compile_aot_module(name, arch=ARCH, module_dir=tmp_path, use_ptx=False)
        except RuntimeError as e:
            if "NVRTC" in str(e) and "not" in str(e):
                pytest.skip(f"this Warp cannot compile CUDA here: {e}")
            raise
        for path in cubins:
            regs.update(registers(Path(path)))
    assert len(regs) > 100  # every module's kernels, not a stray few
    for kernel, count in regs.items():
        assert 0 < count <= 255, kernel  # what an sm_90 thread can have: the cubin was read right
    # Every other launch has blocks of at most 256 threads (255 x 256 fit); fused_cycle's may be wider.
    fused = [count for kernel, count in regs.items() if kernel.startswith("fused_cycle_")]
    assert fused and fused[0] * multigrid.FUSED_MAX_THREADS <= REGISTERS_PER_SM
