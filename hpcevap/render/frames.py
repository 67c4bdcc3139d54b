"""Frames of a run: the particles and texels written during the run, read back for ``hpcevap render``.

During a run (``output.frames_every_steps`` > 0) ``FrameWriter`` writes, at step 0 and on that schedule,

- ``frames/particles_NNNNNNNN.vtkhdf``: active liquid particles as VTKHDF PolyData vertices with
  ``weight`` (w = m / m_0, paper §6.4), ``mass`` [kg], ``temperature`` [K], ``velocity`` [m s-1];
- ``frames/texels_NNNNNNNN.vtkhdf``: the texels of textured rigids with ``texel_mass`` [kg], ``texel_area``
  [m2], ``water_per_area`` [kg m-2], ``fill`` (m_t / m_max_t), ``temperature`` [K], ``body``;
- ``frames/frames.json``: scene file and overrides, the frames' steps and times (rewritten each frame);
- ``frames/particles.vtkhdf.series``, ``frames/texels.vtkhdf.series``: ParaView time series;

and, with ``output.render_images``, a picture of each frame in ``render/`` (``RenderJob``). A run without
frames can still be rendered from ``checkpoint.h5`` (its final state).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from hpcevap.errors import UserInputError
from hpcevap.output.atomic import write_text
from hpcevap.render.vtkhdf import write_points, write_series

__all__ = ["FrameData", "FrameWriter", "read_frames"]

INDEX = "frames.json"


@dataclass
class FrameData:
    step: int
    time: float
    x: np.ndarray
    weight: np.ndarray
    velocity: np.ndarray
    temperature: np.ndarray
    mass: np.ndarray
    texel_x: np.ndarray | None = None
    texel_water_per_area: np.ndarray | None = None
    texel_body: np.ndarray | None = None
    texel_fill: np.ndarray | None = None
    texel_mass: np.ndarray | None = None
    texel_area: np.ndarray | None = None
    texel_temperature: np.ndarray | None = None


def _particles_of(model) -> tuple[np.ndarray, ...]:
    liq = model.liquid
    if liq is None:
        z = np.zeros((0, 3))
        return z, np.zeros(0), z, np.zeros(0), np.zeros(0)
    active = liq.particle_active.numpy() != 0
    mass = liq.particle_mass.numpy()[active].astype(np.float64)
    return (
        liq.particle_x.numpy()[active].astype(np.float64),
        mass / liq.base_mass,
        liq.particle_v.numpy()[active].astype(np.float64),
        liq.particle_temperature.numpy()[active].astype(np.float64),
        mass,
    )


def frame_from_model(model, step: int, time: float) -> FrameData:
    x, w, v, t, m = _particles_of(model)
    frame = FrameData(step, time, x, w, v, t, m)
    surf = model.surface
    if surf is not None and surf.count:
        mass = surf.texel_mass.numpy()
        area = surf.texel_area.numpy().astype(np.float64)
        m_max = surf.texel_max_mass.numpy()
        frame.texel_x = surf.texel_x.numpy().astype(np.float64)
        frame.texel_water_per_area = mass / np.maximum(area, 1e-30)
        frame.texel_body = surf.texel_body.numpy()
        frame.texel_fill = np.where(m_max > 0, mass / np.where(m_max > 0, m_max, 1.0), 0.0)
        frame.texel_temperature = surf.texel_temperature.numpy()
        frame.texel_mass = mass
        frame.texel_area = area
    return frame


class FrameWriter:
    """Writes ``frames/`` (and pictures, if asked) on the output schedule of a ``Simulation``."""

    def __init__(self, out_dir: Path, model, *, render_images: bool = False) -> None:
        self.out_dir = Path(out_dir)
        self.dir = self.out_dir / "frames"
        self.model = model
        self.render_images = render_images
        self._job = None
        index = self.dir / INDEX
        self.frames: list[dict] = []
        if index.is_file():  # a resumed run appends to its frames
            self.frames = json.loads(index.read_text(encoding="utf-8")).get("frames", [])

    def snapshot(self, step: int, time: float) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        f = frame_from_model(self.model, step, time)
        entry = {"step": step, "time": time, "particles": f"particles_{step:08d}.vtkhdf"}
        meta = {"time": time, "step": step}
        write_points(
            self.dir / entry["particles"],
            f.x,
            {"weight": f.weight, "mass": f.mass, "temperature": f.temperature, "velocity": f.velocity},
            **meta,
        )
        if f.texel_x is not None:
            entry["texels"] = f"texels_{step:08d}.vtkhdf"
            write_points(
                self.dir / entry["texels"],
                f.texel_x,
                {
                    "texel_mass": f.texel_mass,
                    "texel_area": f.texel_area,
                    "water_per_area": f.texel_water_per_area,
                    "fill": f.texel_fill,
                    "temperature": f.texel_temperature,
                    "body": f.texel_body,
                },
                **meta,
            )
        self.frames = [e for e in self.frames if e["step"] < step] + [entry]
        self._write_index()
        if self.render_images:
            from hpcevap.render.pipeline import RenderJob

            if self._job is None:
                self._job = RenderJob(self.model.scene, self.out_dir / "render", device=self.model.device)
            self._job.frame(f)
            self._job.finish_series()

    def _write_index(self) -> None:
        scene = self.model.scene
        doc = {
            "format": "hpcevap-frames-1",
            "scene_path": str(Path(scene.path).resolve()),
            "overrides": list(scene.overrides),
            "scene_name": scene.config.name,
            "frames": self.frames,
        }
        write_text(self.dir / INDEX, json.dumps(doc, indent=1))
        write_series(self.dir / "particles.vtkhdf.series", [(e["particles"], e["time"]) for e in self.frames])
        tex = [(e["texels"], e["time"]) for e in self.frames if "texels" in e]
        if tex:
            write_series(self.dir / "texels.vtkhdf.series", tex)


def _read_points(path: Path, names: tuple[str, ...]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Points and the named point data of a frame file; a missing or damaged one is the user's error."""
    if not path.is_file():
        raise UserInputError(f"is missing: frames/{INDEX} lists it", file=str(path))
    try:
        with h5py.File(path, "r") as f:
            root = f["VTKHDF"]
            x = np.array(root["Points"])
            data = {k: np.array(root["PointData"][k]) for k in names}
    except (OSError, KeyError, ValueError) as e:
        raise UserInputError(f"is not a readable frame file ({e})", file=str(path)) from None
    if x.ndim != 2 or x.shape[1] != 3 or any(len(v) != len(x) for v in data.values()):
        raise UserInputError("is not a readable frame file (its arrays disagree in length)", file=str(path))
    return x, data


def read_index(run_dir: Path) -> dict | None:
    """``frames/frames.json``, checked for what ``read_frames`` reads; None when the run has no frames."""
    index = Path(run_dir) / "frames" / INDEX
    if not index.is_file():
        return None
    try:
        doc = json.loads(index.read_text(encoding="utf-8"))
        ok = isinstance(doc, dict) and isinstance(doc["scene_path"], str) and isinstance(doc["frames"], list)
        ok = ok and isinstance(doc.get("overrides", []), list)
        for e in doc["frames"] if ok else []:
            ok = ok and isinstance(e, dict) and isinstance(e["particles"], str)
            e["step"], e["time"] = int(e["step"]), float(e["time"])
    except (OSError, ValueError, KeyError, TypeError):
        ok = False
    if not ok:
        raise UserInputError(
            "is not a readable frames index (a JSON object with scene_path and a list of frames, each with "
            "step, time and particles; the run writes it)",
            file=str(index),
        )
    return doc


def read_frames(run_dir: Path, index: dict, selection: list[int]) -> list[FrameData]:
    """The frames at the given positions of the index."""
    out = []
    base = Path(run_dir) / "frames"
    for k in selection:
        e = index["frames"][k]
        x, pd = _read_points(base / e["particles"], ("weight", "velocity", "temperature", "mass"))
        f = FrameData(e["step"], e["time"], x, pd["weight"], pd["velocity"], pd["temperature"], pd["mass"])
        if "texels" in e:
            tx, td = _read_points(base / str(e["texels"]), ("water_per_area", "body", "fill"))
            f.texel_x, f.texel_water_per_area = tx, td["water_per_area"]
            f.texel_body, f.texel_fill = td["body"], td["fill"]
        out.append(f)
    return out


def frame_from_checkpoint(run_dir: Path, scene) -> FrameData:
    """The final state of a run without frames, from ``checkpoint.h5`` and the scene's atlas."""
    from hpcevap.output.checkpoint import CHECKPOINT_NAME, read_checkpoint

    data = read_checkpoint(Path(run_dir) / CHECKPOINT_NAME)
    cfg = scene.config
    liq = data.systems.get("liquid")
    if liq is not None and cfg.liquid is not None:
        from hpcevap.liquid.initial import lattice_sum

        s = cfg.liquid.particle_spacing_m
        base = cfg.liquid.rest_density_kg_m3 / lattice_sum(s, cfg.liquid.support_radius_m)
        active = liq["particle_active"] != 0
        mass = liq["particle_mass"][active].astype(np.float64)
        frame = FrameData(
            data.step,
            data.time,
            liq["particle_x"][active].astype(np.float64),
            mass / base,
            liq["particle_v"][active].astype(np.float64),
            liq["particle_temperature"][active].astype(np.float64),
            mass,
        )
    else:
        z = np.zeros((0, 3))
        frame = FrameData(data.step, data.time, z, np.zeros(0), z, np.zeros(0), np.zeros(0))
    surf = data.systems.get("surface")
    if surf is not None and cfg.surface is not None:
        from hpcevap.geometry.rigids import rigid_spacing
        from hpcevap.surface.atlas import build_atlas

        texel = cfg.surface.texel_size_m or 0.5 * rigid_spacing(scene)
        atlas = build_atlas(list(cfg.rigid), scene.directory, texel)
        mass = surf["texel_mass"].astype(np.float64)
        frame.texel_x = atlas.x.astype(np.float64)
        frame.texel_water_per_area = mass / np.maximum(atlas.area, 1e-30)
        frame.texel_body = atlas.body
    return frame
