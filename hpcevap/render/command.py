"""``hpcevap render RUN_DIR [--frames ...] [--camera ...]``: meshes, pictures and ParaView files of a run.

Reads ``RUN_DIR/frames/`` (written during the run with ``output.frames_every_steps``) or, without frames,
the final state in ``checkpoint.h5``; writes ``RUN_DIR/render/`` (or ``--out``): per frame the liquid mesh
(PLY and VTKHDF), a PNG and, with ``fields.nc``, the air fields as VTKHDF ImageData (``air_NNNNNNNN``); a GIF
of the frames; ParaView ``.series`` files; ``timings.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hpcevap.errors import UserInputError

__all__ = ["add_parser", "cmd_render", "select_frames"]


def add_parser(sub) -> None:
    r = sub.add_parser(
        "render",
        help="meshes, pictures and ParaView files of a run",
        description="Surface meshes (paper §7), ray-cast pictures and VTKHDF files of RUN_DIR.",
    )
    r.add_argument("run_dir", type=Path, help="a run directory (hpcevap run --out)")
    r.add_argument("--frames", default="all", help="all, last, or frame indices: 0,3,-1 or a slice 2:10:2")
    r.add_argument("--camera", help="ex,ey,ez,tx,ty,tz[,fov_deg] in metres (default: the scene's)")
    r.add_argument("--device", default="best", help="cpu, cuda, cuda:N or best")
    r.add_argument("--size", default="640x480", help="image WIDTHxHEIGHT in pixels")
    r.add_argument("--samples", type=int, default=4, help="rays per pixel")
    r.add_argument(
        "--surface",
        choices=("corrected", "plain"),
        default="corrected",
        help="the paper's wall correction (Eqs. 21-24) or Zhu & Bridson only (Eq. 19)",
    )
    r.add_argument("--cell", type=float, default=0.25, help="surface grid cell / particle spacing")
    r.add_argument("--out", type=Path, help="output folder (default RUN_DIR/render)")


def select_frames(text: str, count: int) -> list[int]:
    """Positions in a list of ``count`` frames named by ``--frames``."""
    if count == 0:
        return []
    text = text.strip()
    if text == "all":
        return list(range(count))
    if text == "last":
        return [count - 1]
    try:
        if ":" in text:
            parts = [int(p) if p else None for p in text.split(":")]
            if len(parts) > 3 or (len(parts) == 3 and parts[2] == 0):
                raise ValueError
            picks = list(range(count))[slice(*parts)]
            if not picks:
                raise UserInputError(f"selects none of the run's {count} frames", key="--frames")
            return picks
        picks = [int(p) for p in text.split(",")]
    except ValueError:
        raise UserInputError(
            "must be all, last, indices like 0,3,-1 or a slice like 2:10:2", key="--frames"
        ) from None
    out = []
    for k in picks:
        if not -count <= k < count:
            raise UserInputError(f"frame {k} does not exist (the run has {count} frames)", key="--frames")
        out.append(k % count)
    return out


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        w = h = 0
    if not (8 <= w <= 16384 and 8 <= h <= 16384):
        raise UserInputError("must be WIDTHxHEIGHT with 8 to 16384 pixels each, e.g. 640x480", key="--size")
    return w, h


def _air_writer(run_dir: Path, out: Path):
    """A function time -> written air file (nearest snapshot in fields.nc), or None without fields.nc."""
    path = run_dir / "fields.nc"
    if not path.is_file():
        return None
    import xarray as xr

    from hpcevap.render.vtkhdf import write_image_data

    ds = xr.open_dataset(path, decode_times=False)
    if not {"x", "y", "z", "time"} <= set(ds.dims):
        return None
    x, y, z = (ds[c].values for c in ("x", "y", "z"))
    spacing = np.array(
        [
            x[1] - x[0] if len(x) > 1 else 1.0,
            y[1] - y[0] if len(y) > 1 else 1.0,
            z[1] - z[0] if len(z) > 1 else 1.0,
        ]
    )
    origin = np.array([x[0], y[0], z[0]]) - 0.5 * spacing
    names = [n for n, v in ds.data_vars.items() if v.dims == ("time", "x", "y", "z")]

    def write(time: float, step: int) -> str:
        k = int(np.argmin(np.abs(ds["time"].values - time)))
        data = {}
        comps = [f"air_velocity_{a}" for a in "xyz"]
        for n in names:
            if n in comps:
                continue
            data[n] = ds[n].values[k].astype(np.float32)
        if all(c in names for c in comps):
            data["air_velocity"] = np.stack([ds[c].values[k] for c in comps], -1).astype(np.float32)
        name = f"air_{step:08d}.vtkhdf"
        write_image_data(out / name, origin, spacing, data, time=float(ds["time"].values[k]), step=step)
        return name

    return write


def cmd_render(args: argparse.Namespace) -> int:
    from hpcevap.config import load_scene
    from hpcevap.render.frames import frame_from_checkpoint, read_frames, read_index

    run_dir: Path = args.run_dir
    if not run_dir.is_dir():
        raise UserInputError("is not a run directory", file=str(run_dir))
    if args.samples < 1:
        raise UserInputError("must be at least 1", key="--samples")
    if not 0.02 <= args.cell <= 2.0:
        raise UserInputError("must be within 0.02 to 2 particle spacings", key="--cell")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise UserInputError("exists and is not a directory", file=str(args.out), key="--out")
    width, height = _size(args.size)
    from hpcevap.render.scene_view import parse_camera

    camera = parse_camera(args.camera) if args.camera else None
    index = read_index(run_dir)
    if index is not None:
        scene_path, overrides = Path(index["scene_path"]), index.get("overrides", [])
    else:
        scene_path, overrides = _scene_from_diagnostics(run_dir)
    if not scene_path.is_file():
        raise UserInputError("the run's scene file is gone (needed for the rigids)", file=str(scene_path))
    scene = load_scene(scene_path, overrides)
    from hpcevap.model import resolve_device

    device = resolve_device(args.device)
    if index is not None:
        frames = read_frames(run_dir, index, select_frames(args.frames, len(index["frames"])))
    else:
        if not (run_dir / "checkpoint.h5").is_file():
            raise UserInputError("holds neither frames/ nor checkpoint.h5", file=str(run_dir))
        frames = [frame_from_checkpoint(run_dir, scene)]
    from hpcevap.render.pipeline import RenderJob
    from hpcevap.render.raycast import RenderSettings

    out = args.out if args.out is not None else run_dir / "render"
    settings = RenderSettings(width=width, height=height, samples=args.samples, ao_distance_m=0.0)
    job = RenderJob(
        scene,
        out,
        device=device,
        camera=camera,
        settings=settings,
        corrected=args.surface == "corrected",
        cell_fraction=args.cell,
    )
    air = _air_writer(run_dir, out)
    air_files = []
    from hpcevap.render.vtkhdf import merge_series

    for f in frames:
        png = job.frame(f)
        t = job.timings[-1]
        print(
            f"frame step {f.step} t = {f.time:.4g} s: {len(f.x)} particles, {t['triangles']:.0f} triangles; "
            f"surface {t['surface_s']:.3f} s, mesh {t['mesh_s']:.3f} s, render {t['render_s']:.3f} s -> {png}"
        )
        if air is not None:
            air_files.append((air(f.time, f.step), f.time))
    if air_files:
        merge_series(out / "air.vtkhdf.series", air_files)
    gif = job.finish()
    if gif is not None:
        print(f"animation: {gif}")
    series = [run_dir / "frames" / f"{k}.vtkhdf.series" for k in ("particles", "texels")]
    series = [p for p in [*series, out / "liquid.vtkhdf.series", out / "air.vtkhdf.series"] if p.is_file()]
    if series:
        print(f"ParaView: {', '.join(map(str, series))}")
    sys.stdout.flush()
    return 0


def _scene_from_diagnostics(run_dir: Path) -> tuple[Path, list[str]]:
    """Scene file and overrides of a run without frames/, from diagnostics.nc's ``scene_path`` and the
    ``# --set`` lines of its ``scene_text``."""
    diag = run_dir / "diagnostics.nc"
    if not diag.is_file():
        raise UserInputError(
            "holds neither frames/ nor diagnostics.nc (which names the scene)", file=str(run_dir)
        )
    import xarray as xr

    try:
        with xr.open_dataset(diag, decode_times=False) as ds:
            path, text = str(ds.attrs.get("scene_path", "")), str(ds.attrs.get("scene_text", ""))
    except (OSError, ValueError) as e:
        raise UserInputError(f"is not a readable NetCDF file ({e})", file=str(diag)) from None
    if not path:
        raise UserInputError("names no scene file (no scene_path attribute)", file=str(diag))
    overrides = [ln[len("# --set ") :] for ln in text.splitlines() if ln.startswith("# --set ")]
    return Path(path), overrides
