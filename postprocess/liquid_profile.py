"""CPU time of the liquid's kernels per step on the dam break (Warp's CPU back end, one thread).

    python -m postprocess.liquid_profile [--steps 200] [--warmup 100] [--dt 0.00025] [--spacing 0.005]

The setting of ``postprocess.pareto --splishsplash`` (684 particles at 5 mm, fixed dt): after the warm-up,
every kernel launch (``wp.launch`` and the launcher's recorded ``wp.Launch`` replays; the step is not
captured as a graph here, which ``hpcevap run`` does on the CPU too) and every hash-grid build is timed
with this thread's CPU clock (a CPU kernel runs synchronously on the calling thread, so that is its cost;
the thread clock leaves out time the machine's other work takes the core), and the totals are printed per
kernel in ms per step beside the whole step's CPU time per particle-step.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from typing import Any


def profile(steps: int, warmup: int, dt: float, spacing: float) -> tuple[dict[str, float], float, int, float]:
    """(seconds per kernel over the timed steps, total CPU seconds, active particles, mean iterations)."""
    import warp as wp

    from hpcevap.config import load_scene
    from hpcevap.coupled import SolverCoupled
    from hpcevap.model import Model
    from hpcevap.validation.martin_moyce import SCENE

    over = [f"liquid.particle_spacing_m={spacing}", f"time.dt_s={dt}", "time.adaptive=false"]
    model = Model.from_scene(load_scene(SCENE, over), "cpu")
    # launch by launch: a captured step (Warp captures graphs on the CPU too) replays without wp.launch,
    # and this profile would book every kernel as "Python between launches"
    solver = SolverCoupled(model, use_graph=False)
    for _ in range(warmup):
        solver.step(dt)
    acc: dict[str, float] = defaultdict(float)
    launch, replay, build = wp.launch, wp.Launch.launch, wp.HashGrid.build

    def timed_launch(kernel: Any, *a: Any, **k: Any) -> Any:
        t0 = time.thread_time()
        out = launch(kernel, *a, **k)
        acc[kernel.key] += time.thread_time() - t0
        return out

    def timed_replay(self: Any, *a: Any, **k: Any) -> None:
        t0 = time.thread_time()
        replay(self, *a, **k)
        acc[self.kernel.key] += time.thread_time() - t0

    def timed_build(self: Any, *a: Any, **k: Any) -> None:
        t0 = time.thread_time()
        build(self, *a, **k)
        acc["HashGrid.build"] += time.thread_time() - t0

    wp.launch, wp.Launch.launch, wp.HashGrid.build = timed_launch, timed_replay, timed_build
    try:
        iterations = 0
        t0 = time.thread_time()
        for _ in range(steps):
            solver.step(dt)
            iterations += int(model.liquid.solver_state.numpy()[0])
        total = time.thread_time() - t0
    finally:
        wp.launch, wp.Launch.launch, wp.HashGrid.build = launch, replay, build
    n = int(model.liquid.particle_active.numpy().sum())
    return dict(acc), total, n, iterations / steps


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m postprocess.liquid_profile", description=__doc__.split("\n")[0]
    )
    p.add_argument("--steps", type=int, default=200, help="profiled steps")
    p.add_argument("--warmup", type=int, default=100, help="steps before the profiled ones")
    p.add_argument("--dt", type=float, default=0.00025, help="fixed time step [s]")
    p.add_argument("--spacing", type=float, default=0.005, help="particle spacing [m]")
    args = p.parse_args(argv)
    acc, total, n, iterations = profile(args.steps, args.warmup, args.dt, args.spacing)
    print(f"{n} particles, {args.steps} steps, {iterations:.2f} PCISPH iterations per step")
    per_step = total / args.steps
    print(f"CPU time {1e3 * per_step:.3f} ms per step, {1e6 * per_step / n:.2f} us per particle-step")
    print("| kernel | ms per step | share of the step |\n|---|---|---|")
    for key, sec in sorted(acc.items(), key=lambda kv: -kv[1]):
        print(f"| {key} | {1e3 * sec / args.steps:.3f} | {100 * sec / total:.0f} % |")
    rest = total - sum(acc.values())
    print(f"| (Python between launches) | {1e3 * rest / args.steps:.3f} | {100 * rest / total:.0f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
