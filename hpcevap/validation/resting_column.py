"""Is a liquid meant to rest at rest? Kinetic energy and pressure of a column over its first steps.

    python -m hpcevap.validation.resting_column SCENE [--steps N] [--every K] [--device D]
        [--set key=value ...]

Runs the scene through ``Simulation`` (its adaptive dt) and every K steps (and at each of the first 6) prints
one line: time, dt, rms and largest particle speed, the liquid's top and bottom, the mean pressure
of the particles within 2.5 spacings of the first bottom, the mean pressure and the pressure iterations.
A column at rest keeps its speeds near zero and its pressure near rho0 g depth; a solver or boundary that
feeds energy into it shows a growing rms speed (docs/physics.md, "PCISPH in deep columns"; the box tank:
``configs/scenes/hydrostatic.toml --set liquid.viscosity_m2_s=1e-6 --set liquid.boundary_viscosity_m2_s=1e-6
--set liquid.pressure_tolerance=0.01``, with and without ``--set liquid.pressure_solver=dfsph``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scene")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--every", type=int, default=5)
    p.add_argument("--device", default="cpu")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    from hpcevap.config import load_scene
    from hpcevap.errors import SimulationDiverged, UserInputError
    from hpcevap.model import Model, init_warp
    from hpcevap.simulation import Simulation

    init_warp()
    try:
        scene = load_scene(args.scene, args.overrides)
    except UserInputError as exc:
        print(exc, file=sys.stderr)
        return 2
    model = Model.from_scene(scene, args.device)
    liq = model.liquid
    if liq is None:
        print(f"{args.scene}: the scene has no liquid", file=sys.stderr)
        return 2
    s = liq.cfg.particle_spacing_m
    with tempfile.TemporaryDirectory() as tmp:
        sim = Simulation(model, Path(tmp), stop_step=args.steps)
        original = sim.solver.step
        bottom0: list[float] = []

        def step_and_print(dt: float) -> None:
            original(dt)
            n = sim.step_count + 1
            if n % args.every and n > 6:
                return
            active = liq.particle_active.numpy() != 0
            x, v = liq.particle_x.numpy()[active], liq.particle_v.numpy()[active]
            pressure = liq.particle_pressure.numpy()[active]
            if not bottom0:
                bottom0.append(float(x[:, 2].min()))
            low = x[:, 2] < bottom0[0] + 2.5 * s
            speed = np.linalg.norm(v, axis=1)
            print(
                f"{n:5d} t={sim.time + dt:.4f} s dt={dt:.2e} vrms={np.sqrt(np.mean(speed**2)):.3f} "
                f"vmax={speed.max():.3f} m/s top={x[:, 2].max():.4f} bottom={x[:, 2].min():.4f} m "
                f"p_bottom={pressure[low].mean():.0f} p_mean={pressure.mean():.0f} Pa "
                f"iterations={int(liq.solver_state.numpy()[0])}",
                flush=True,
            )

        sim.solver.step = step_and_print
        try:
            result = sim.run()
        except SimulationDiverged as exc:  # a monitor stopped it: that is the finding, in one line
            print(f"stopped: {exc}")
            return 3
    print(f"{result.status} at step {result.step}, t = {result.time:.4f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
