"""Cost of a rendered frame of the paper's scenes: ``python -m hpcevap.render.bench [--device cuda]``.

For each scene: build it at the shipped (paper) resolution, run ``--steps`` steps so the liquid settles on
its rigids, then time, on the same frame, the surface with the wall correction (Eqs. 19-24) and without it
(Eq. 19), marching cubes, and the picture; each ``--repeat`` times after one warm-up (kernel compilation).
Prints one markdown row per scene: the paper reports 9.3 s (SCA Logo) and 31.7 s (Glass) per frame on its
CPU without the correction and 60-70 % more with it.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"


def bench_scene(name: str, device: str, steps: int, repeat: int, size: tuple[int, int], samples: int,
                out: Path) -> dict[str, float]:  # fmt: skip
    from hpcevap.config import load_scene
    from hpcevap.model import Model
    from hpcevap.render.frames import frame_from_model
    from hpcevap.render.pipeline import RenderJob
    from hpcevap.render.raycast import RenderSettings
    from hpcevap.simulation import Simulation

    scene = load_scene(SCENES / f"{name}.toml")
    model = Model.from_scene(scene, device)
    sim = Simulation(model, out / name / "run", stop_step=steps)  # the run's own adaptive dt
    sim.run()
    frame = frame_from_model(model, sim.step_count, sim.time)
    settings = RenderSettings(width=size[0], height=size[1], samples=samples, ao_distance_m=0.0)
    row: dict[str, float] = {"particles": float(len(frame.x))}
    for corrected in (False, True):
        job = RenderJob(scene, out / name / ("corrected" if corrected else "plain"), device=device,
                        settings=settings, corrected=corrected, write_meshes=False)  # fmt: skip
        job.frame(frame)  # warm-up: compiles kernels, builds the BVHs once
        surface, mesh, picture = [], [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            job.frame(frame)
            total = time.perf_counter() - t0
            t = job.timings[-1]
            surface.append(t["surface_s"])
            mesh.append(t["mesh_s"])
            picture.append(t["render_s"])
            row[f"frame_{'corr' if corrected else 'plain'}_s"] = total
        key = "corr" if corrected else "plain"
        row[f"surface_{key}_s"] = statistics.median(surface)
        row[f"mesh_{key}_s"] = statistics.median(mesh)
        row[f"render_{key}_s"] = statistics.median(picture)
        row["triangles"] = float(job.timings[-1]["triangles"])
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="best", help="cpu, cuda, cuda:N or best (default)")
    p.add_argument("--scenes", default="drop,sca_logo_tex,sca_logo,glass", help="comma-separated scene names")
    p.add_argument("--steps", type=int, default=50, help="steps each scene runs before its frame is taken")
    p.add_argument("--repeat", type=int, default=3, help="timed renders per frame; the median is reported")
    p.add_argument("--size", default="1280x720", help="picture size WIDTHxHEIGHT")
    p.add_argument("--samples", type=int, default=16, help="rays per pixel")
    p.add_argument("--out", type=Path, default=Path("runs/render_bench"), help="runs and pictures go here")
    args = p.parse_args(argv)
    from hpcevap.model import resolve_device

    device = resolve_device(args.device)
    w, h = (int(v) for v in args.size.split("x"))
    print(f"device {device}, {w}x{h}, {args.samples} rays/pixel, {args.steps} steps, median of {args.repeat}")
    print(
        "| scene | particles | triangles | surface plain / corrected [s] | overhead | mesh [s] | picture [s] "
        "| frame plain / corrected [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in args.scenes.split(","):
        r = bench_scene(name, device, args.steps, args.repeat, (w, h), args.samples, args.out)
        sp, sc = r["surface_plain_s"], r["surface_corr_s"]
        over = f"{100.0 * (sc - sp) / sp:+.0f} %" if sp > 0 else "-"
        print(
            f"| {name} | {r['particles']:.0f} | {r['triangles']:.0f} | {sp:.4f} / {sc:.4f} | {over} | "
            f"{r['mesh_corr_s']:.4f} | {r['render_corr_s']:.4f} | {r['frame_plain_s']:.3f} / "
            f"{r['frame_corr_s']:.3f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
