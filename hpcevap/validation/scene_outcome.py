"""What a scene shows over its run: liquid placement, solver effort and the water's whereabouts.

    python -m hpcevap.validation.scene_outcome SCENE [--device D] [--steps N | --stop-time S]
        [--every K] [--set key=value ...]

Runs the scene through ``Simulation`` (adaptive dt, the shipped settings) and every K steps counts the liquid
particles whose centre is inside a rigid (host signed distance < 0) or outside the domain box, then prints
one JSON line per check and a summary: PCISPH iterations (mean, max), the safeguard's corrections, the water
reservoirs, the liquid's temperature and how much of it still lies over a plane rigid's face. Used by the
scene tests (test resolution, CPU) and for the paper-resolution runs on the GPU (docs/scenes.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def placement(model) -> dict[str, float]:  # noqa: ANN001
    """Counts of active liquid particles inside a rigid / outside the domain, their height range and (scenes
    with plane rigids) how many lie over a plane's face: on the plate or mirror, not off its edge."""
    from hpcevap.config.geometry import Plane
    from hpcevap.geometry.shapes import plane_frame, signed_distance

    liq = model.liquid
    act = liq.particle_active.numpy().astype(bool)
    x = liq.particle_x.numpy()[act].astype(np.float64)
    dom = model.scene.config.domain
    lo = np.asarray(dom.origin_m)
    hi = lo + np.asarray(dom.size_m)
    eps = 1e-6 * float(np.max(hi - lo))  # float32 positions against float64 faces
    outside = ~np.all((x >= lo - eps) & (x <= hi + eps), axis=1)
    inside = np.zeros(len(x), bool)
    on_plane = np.zeros(len(x), bool)
    planes = False
    for rigid in model.scene.config.rigid:
        inside |= signed_distance(rigid, x, model.scene.directory) < -eps
        if isinstance(rigid, Plane):
            planes = True
            n, u, v = plane_frame(rigid)
            rel = x - np.asarray(rigid.point_m)
            hu, hv = rigid.half_size_m
            height = rel @ n
            on_plane |= (np.abs(rel @ u) <= hu) & (np.abs(rel @ v) <= hv) & (height >= -eps)
    out = {
        "particles": int(act.sum()),
        "inside_rigid": int(inside.sum()),
        "outside_domain": int(outside.sum()),
        "z_min": float(x[:, 2].min()) if len(x) else float("nan"),
        "z_max": float(x[:, 2].max()) if len(x) else float("nan"),
    }
    if planes:
        out["on_plane"] = int(on_plane.sum())
    return out


def run(scene_path: str, overrides: list[str], *, device: str = "cpu", steps: int | None = None,
        stop_time: float | None = None, every: int = 100, out: Path | None = None,
        log=None, keep_model: bool = False) -> dict:  # fmt: skip  # noqa: ANN001
    """Run the scene and return the checks and the final record (and the ``model``, if asked)."""
    from hpcevap.config import load_scene
    from hpcevap.model import Model, init_warp
    from hpcevap.simulation import Simulation

    init_warp()
    scene = load_scene(scene_path, overrides)
    model = Model.from_scene(scene, device)
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory()
        out = Path(tmp.name)
    sim = Simulation(model, out, stop_step=steps, stop_time=stop_time)
    checks: list[dict] = []
    liquid = model.liquid
    original = sim.solver.step
    start = time.monotonic()

    def step_and_check(dt: float) -> None:
        original(dt)
        n = sim.step_count + 1
        if liquid is not None and n % every == 0:
            c = {"step": n, "time": sim.time + dt, **placement(model)}
            checks.append(c)
            if log is not None:
                print(json.dumps(c), file=log, flush=True)

    sim.solver.step = step_and_check
    result = sim.run()
    wall = time.monotonic() - start
    recs = sim.records
    final = recs[-1]
    summary = {
        "scene": scene.config.name,
        "device": model.device,
        "status": result.status,
        "steps": result.step,
        "time_s": result.time,
        "wall_s": wall,
        "checks": checks,
        "final": {k: v for k, v in final.items() if not k.startswith("_")},
        "initial": {k: v for k, v in recs[0].items() if not k.startswith("_")},
    }
    scheduled = [r for r in recs[1:] if r.get("_scheduled", 1.0) == 1.0]
    if liquid is not None and scheduled:
        w = np.array([r["step"] for r in scheduled])
        w = np.diff(np.concatenate([[0.0], w]))
        it_mean = np.array([r["pressure_iterations_mean"] for r in scheduled])
        summary["pressure_iterations_mean"] = float(np.sum(w * it_mean) / np.sum(w))
        summary["pressure_iterations_max"] = float(max(r["pressure_iterations_max"] for r in scheduled))
        summary["boundary_corrections"] = float(sum(r["boundary_corrections"] for r in scheduled))
        summary["final_placement"] = placement(model)
    if scheduled:  # the physical-bound monitors' counts (hpcevap/monitors.py) summed over the whole run
        names = sorted({k for r in scheduled for k in r if k.startswith("bound_")})
        summary["bounds"] = {k: float(np.nansum([r.get(k, 0.0) for r in scheduled])) for k in names}
    if model.surface is not None:
        summary["texture"] = texture_outcome(model)
    if keep_model:
        summary["model"] = model
    if tmp is not None:
        tmp.cleanup()
    return summary


def texture_outcome(model) -> dict[str, float]:  # noqa: ANN001
    """How the texels' water relates to their caps: fill, and the correlation with m_max (the logo)."""
    s = model.surface
    mass, cap = s.texel_mass.numpy().astype(np.float64), s.texel_max_mass.numpy().astype(np.float64)
    out = {
        "texel_water_kg": float(mass.sum()),
        "fill_mean": float(mass.sum() / cap.sum()) if cap.sum() > 0 else 0.0,
        "fill_max": float(np.max(mass / np.maximum(cap, 1e-300))),
    }
    out["corr_with_m_max"] = (
        float(np.corrcoef(mass, cap)[0, 1]) if mass.std() > 0 and cap.std() > 0 else float("nan")
    )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", help="scene TOML file")
    ap.add_argument("--device", default="cpu", help="cpu (default), cuda, cuda:N or best")
    ap.add_argument("--steps", type=int, help="stop at this step")
    ap.add_argument("--stop-time", type=float, help="stop at this simulated time [s]")
    ap.add_argument("--every", type=int, default=100, help="check positions every N steps (default 100)")
    ap.add_argument("--set", action="append", default=[], dest="overrides", help="key.path=value override")
    ap.add_argument("--out", type=Path, help="keep the run here (default: a temporary folder)")
    a = ap.parse_args(argv)
    summary = run(a.scene, a.overrides, device=a.device, steps=a.steps, stop_time=a.stop_time, every=a.every,
                  out=a.out, log=sys.stdout)  # fmt: skip
    summary.pop("checks")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
