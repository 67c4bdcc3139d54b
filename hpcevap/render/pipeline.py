"""One frame from particles to pictures: implicit surface -> mesh (PLY, VTKHDF) -> ray-cast PNG.

``RenderJob`` holds what does not change between frames (the rigids' triangles and device shapes, the
camera, the wall correction from each rigid's ``[rigid.wetting]``) and writes under one folder:
``liquid_NNNNNNNN.ply`` and ``.vtkhdf``, ``frame_NNNNNNNN.png``, ``liquid.vtkhdf.series``,
``animation.gif`` (more than one frame) and ``timings.json`` (seconds per frame and stage of this job's
frames; the series keeps the frames an earlier job drew).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import warp as wp

from hpcevap.output.atomic import write_buffered, write_text
from hpcevap.render.frames import FrameData
from hpcevap.render.implicit_surface_zhu_bridson2005 import (
    MODE_DYNAMIC,
    MODE_PLAIN,
    SurfaceParticles,
    WallCorrection,
    build_band,
)
from hpcevap.render.marching_cubes import TriangleMesh, extract_mesh, write_ply
from hpcevap.render.raycast import Camera, RenderSettings, SceneGeometry, render, to_srgb8
from hpcevap.render.scene_view import (
    corner_normals,
    default_camera,
    default_lights,
    materials,
    rigid_triangles,
)
from hpcevap.render.vtkhdf import merge_series, write_triangles

__all__ = ["RenderJob", "correction_for"]

CELL_FRACTION = 0.25
"""Surface grid cell / particle spacing: 4 cells per spacing resolve a single particle's sphere (r = 0.62 s)
to ~1 % of its radius."""


def liquid_rest_clearance(scene) -> float:
    """Distance from a rigid surface at which the liquid's first layer rests [m], as the liquid places it
    (``liquid.initial.rest_clearance``: ~1.05 s with the Akinci boundary), 0 without a liquid."""
    cfg = scene.config
    if cfg.liquid is None or not cfg.rigid:
        return 0.0
    s = cfg.liquid.particle_spacing_m
    if cfg.liquid.wall_clearance_factor is not None:
        return cfg.liquid.wall_clearance_factor * s
    from hpcevap.liquid.initial import rest_clearance

    return rest_clearance(s, cfg.liquid.support_radius_m, cfg.rigid_particle_spacing_m or s)


def correction_for(rigids: list, mode: int = MODE_DYNAMIC, contact_offset_m: float = 0.0) -> WallCorrection:
    """Eq. 21-24 with each rigid's ``[rigid.wetting]`` angles (degrees in the scene, radians here)."""
    return WallCorrection(
        mode=mode,
        restrict=True,
        contact_offset_m=contact_offset_m,
        static_angle_rad=[math.radians(r.wetting.static_contact_angle_deg) for r in rigids],
        advancing_coefficient=[math.radians(r.wetting.advancing_coefficient_deg) for r in rigids],
        receding_coefficient=[math.radians(r.wetting.receding_coefficient_deg) for r in rigids],
    )


@dataclass
class RenderJob:
    scene: object
    out_dir: Path
    device: str = "cpu"
    camera: Camera | None = None
    settings: RenderSettings = field(default_factory=RenderSettings)
    corrected: bool = True
    cell_fraction: float = CELL_FRACTION
    write_meshes: bool = True

    def __post_init__(self) -> None:
        from hpcevap.geometry.rigids import rigid_spacing
        from hpcevap.geometry.shapes_device import DeviceShapes

        cfg = self.scene.config
        self.out_dir = Path(self.out_dir)
        rigids = list(cfg.rigid)
        self.rigids = rigids
        self.shapes = DeviceShapes(rigids, self.scene.directory, self.device) if rigids else None
        self.correction = correction_for(
            rigids, MODE_DYNAMIC if self.corrected else MODE_PLAIN, liquid_rest_clearance(self.scene)
        )
        self.rigid_v, self.rigid_f, self.rigid_body = rigid_triangles(rigids, self.scene.directory)
        self.rigid_n = corner_normals(self.rigid_v, self.rigid_f) if len(self.rigid_f) else None
        self.materials = materials(rigids)
        self.spacing = cfg.liquid.particle_spacing_m if cfg.liquid is not None else None
        self.texel_size = 0.0
        if cfg.surface is not None:
            self.texel_size = cfg.surface.texel_size_m or 0.5 * rigid_spacing(self.scene)
        self.lights = default_lights(cfg.name)
        self.written: list[tuple[int, float, Path]] = []
        self.meshes: list[tuple[str, float]] = []
        self.timings: list[dict[str, float]] = []

    def _camera(self, frame: FrameData) -> Camera:
        if self.camera is not None:
            return self.camera
        dom = self.scene.config.domain
        lo_d = np.asarray(dom.origin_m, np.float64)
        hi_d = lo_d + np.asarray(dom.size_m, np.float64)
        pts = [p for p in (self.rigid_v, frame.x) if len(p)]
        if pts:
            allp = np.clip(np.concatenate(pts), lo_d, hi_d)
            lo, hi = allp.min(0), allp.max(0)
        else:
            lo, hi = lo_d, hi_d
        self.camera = default_camera(self.scene.config.name, lo, hi)
        return self.camera

    def surface(self, frame: FrameData) -> tuple[TriangleMesh | None, dict[str, float]]:
        """The liquid mesh of a frame (None without particles) and its timings."""
        if self.spacing is None or len(frame.x) == 0:
            return None, {"surface_s": 0.0, "mesh_s": 0.0, "bricks": 0.0, "triangles": 0.0}
        particles = SurfaceParticles(frame.x, frame.weight, self.spacing, velocity=frame.velocity)
        t0 = time.perf_counter()
        band = build_band(
            particles,
            self.cell_fraction * self.spacing,
            shapes=self.shapes,
            correction=self.correction,
            device=self.device,
        )
        wp.synchronize_device(self.device)
        t1 = time.perf_counter()
        mesh = extract_mesh(band).host()
        t2 = time.perf_counter()
        return mesh, {
            "surface_s": t1 - t0,
            "mesh_s": t2 - t1,
            "bricks": float(band.count),
            "triangles": float(len(mesh.triangles)),
        }

    def frame(self, frame: FrameData) -> Path:
        """Mesh, PLY, VTKHDF and PNG of one frame; returns the PNG."""
        from PIL import Image

        self.out_dir.mkdir(parents=True, exist_ok=True)
        mesh, timing = self.surface(frame)
        tag = f"{frame.step:08d}"
        if mesh is not None and self.write_meshes:
            write_ply(self.out_dir / f"liquid_{tag}.ply", mesh)
            write_triangles(
                self.out_dir / f"liquid_{tag}.vtkhdf",
                mesh.vertices,
                mesh.triangles,
                {"Normals": mesh.normals},
                time=frame.time,
                step=frame.step,
            )
            self.meshes = [m for m in self.meshes if m[0] != f"liquid_{tag}.vtkhdf"]
            self.meshes.append((f"liquid_{tag}.vtkhdf", frame.time))  # merged with the file's in finish
        cam = self._camera(frame)
        st = self.settings
        if st.ao_distance_m <= 0.0:
            st.ao_distance_m = 0.15 * float(np.linalg.norm(np.subtract(cam.eye, cam.target)))
        geo = SceneGeometry(
            self.rigid_v,
            self.rigid_f,
            self.rigid_body,
            self.materials,
            mesh.vertices if mesh is not None else None,
            mesh.normals if mesh is not None else None,
            mesh.triangles if mesh is not None else None,
            frame.texel_x,
            frame.texel_water_per_area,
            frame.texel_body,
            self.texel_size,
            self.rigid_n,
        )
        image = render(geo, cam, self.lights, st, device=self.device)
        timing["render_s"] = image.seconds
        timing.update({"step": float(frame.step), "time": frame.time})
        self.timings.append(timing)
        png = self.out_dir / f"frame_{tag}.png"
        rgb8 = to_srgb8(image.rgb)
        write_buffered(png, lambda buf: Image.fromarray(rgb8).save(buf, format="PNG"))
        self.last_frame = image
        self.written.append((frame.step, frame.time, png))
        return png

    def finish_series(self) -> None:
        if self.meshes:
            merge_series(self.out_dir / "liquid.vtkhdf.series", self.meshes)
        doc = json.dumps(
            {"device": self.device, "corrected": self.corrected, "frames": self.timings}, indent=1
        )
        write_text(self.out_dir / "timings.json", doc)

    def finish(self, fps: float = 10.0) -> Path | None:
        """Series, timings and, with more than one frame, ``animation.gif``."""
        self.finish_series()
        if len(self.written) < 2:
            return None
        import imageio.v3 as iio

        frames = [iio.imread(p) for _, _, p in sorted(self.written)]
        gif = self.out_dir / "animation.gif"
        write_buffered(
            gif, lambda buf: iio.imwrite(buf, frames, extension=".gif", duration=1000.0 / fps, loop=0)
        )
        return gif
