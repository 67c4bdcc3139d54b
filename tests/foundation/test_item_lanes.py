"""``launch.item_lanes``: threads per particle for the kernels that split a particle's neighbour loop."""

from __future__ import annotations

from types import SimpleNamespace

from hpcevap.launch import FILL_THREADS, WARP_LANES, item_lanes


def test_one_lane_on_the_cpu_and_enough_on_a_gpu_to_fill_it() -> None:
    cpu, gpu = SimpleNamespace(is_cpu=True), SimpleNamespace(is_cpu=False)
    assert item_lanes(cpu, 1213) == 1  # Warp's CPU blocks are one lane wide
    assert item_lanes(gpu, 1213) == WARP_LANES  # the drop: 1,213 x 32 threads, still under FILL_THREADS
    assert item_lanes(gpu, 259_644) == 1  # the glass fills the card with a thread per particle
    for n in (1, 100, 5000, 20_000, 70_000, 140_000, 10**7):
        lanes = item_lanes(gpu, n)
        assert lanes & (lanes - 1) == 0 and 1 <= lanes <= WARP_LANES  # a power of two, at most a warp
        # the most lanes that keep n * lanes within FILL_THREADS, unless a warp is reached or one is too many
        assert n * lanes <= FILL_THREADS or lanes == 1
        assert lanes == WARP_LANES or n * lanes * 2 > FILL_THREADS
