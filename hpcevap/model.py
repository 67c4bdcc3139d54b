"""The model: the systems a scene has, built once on one device. A system the scene lacks is ``None``.

Build order follows the dependencies: rigid particles (used by liquid boundaries, air solid cells and
texel temperatures), liquid, surface, air (classifies cells from rigid and liquid particles), exchange.
Each system's module is imported only when the scene has it, so an absent system compiles no kernels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import warp as wp

from hpcevap.config import LoadedScene
from hpcevap.launch import KernelLauncher
from hpcevap.system import System


def init_warp() -> None:
    """Initialise Warp with its CPU-only notice silenced.

    On a machine without a GPU Warp's native code prints a CUDA-driver warning straight to file
    descriptor 2; the run log says which device is used instead, and error messages stay one line.
    """
    import os

    wp.config.log_level = wp.LOG_WARNING
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def resolve_device(name: str) -> str:
    """``best`` -> ``cuda:0`` when a CUDA device exists, else ``cpu``; ``cuda`` -> ``cuda:0``."""
    from hpcevap.errors import UserInputError

    init_warp()
    if name == "best":
        return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"
    if name == "cuda":
        name = "cuda:0"
    if name == "cpu":
        return name
    if name.startswith("cuda:") and name[5:].isdigit():
        n = wp.get_cuda_device_count()
        if int(name[5:]) >= n:
            raise UserInputError(
                f"--device {name}: this machine has {n} CUDA device(s); allowed: cpu, best"
                + "".join(f", cuda:{i}" for i in range(n))
            )
        return name
    raise UserInputError(f"--device {name!r}: allowed are cpu, cuda, cuda:N, best")


@dataclass
class Model:
    scene: LoadedScene
    device: str
    launcher: KernelLauncher
    rigids: Any | None = None
    """``hpcevap.geometry.rigids.RigidParticles`` or None when the scene has no rigid."""
    liquid: System | None = None
    surface: System | None = None
    air: System | None = None
    exchange: System | None = None
    extra: list[System] = field(default_factory=list)

    @classmethod
    def from_scene(cls, scene: LoadedScene, device: str = "cpu") -> Model:
        """Build the systems; a set-up check that fails (a nozzle off the grid, a rigid outside the domain)
        raises ``SceneError`` naming the scene file."""
        from hpcevap.errors import naming_scene_file

        with naming_scene_file(scene.path):
            return cls._build(scene, device)

    @classmethod
    def _build(cls, scene: LoadedScene, device: str) -> Model:
        launcher = KernelLauncher(device)
        model = cls(scene=scene, device=str(launcher.device), launcher=launcher)
        cfg = scene.config
        if cfg.rigid:
            from hpcevap.geometry.rigids import sample_rigids

            model.rigids = sample_rigids(scene, launcher)
        if cfg.liquid is not None:
            from hpcevap.liquid.system import LiquidSystem

            model.liquid = LiquidSystem(scene, launcher, rigids=model.rigids)
        if cfg.surface is not None:
            from hpcevap.surface.system import SurfaceSystem

            model.surface = SurfaceSystem(scene, launcher, rigids=model.rigids)
        if cfg.air is not None:
            from hpcevap.air.system import AirSystem

            model.air = AirSystem(scene, launcher, rigids=model.rigids, liquid=model.liquid)
        if cfg.exchange is not None:
            from hpcevap.exchange.system import ExchangeSystem

            model.exchange = ExchangeSystem(
                scene,
                launcher,
                rigids=model.rigids,
                air=model.air,
                liquid=model.liquid,
                surface=model.surface,
            )
        if cfg.air is not None and cfg.air.saturation_adjustment:
            from hpcevap.air.saturation_adjustment import SaturationAdjustment

            model.extra.append(SaturationAdjustment(scene, launcher, model.air))  # last: after the exchange
        return model

    @property
    def systems(self) -> list[System]:
        """Present systems in Algorithm 1 order: phase 1 liquid, phase 2 air, phase 3 exchange."""
        order = [self.liquid, self.surface, self.air, self.exchange, *self.extra]
        return [s for s in order if s is not None]

    @property
    def phases(self) -> list[str]:
        return [p for s in self.systems for p in s.phases]
