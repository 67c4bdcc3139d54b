"""Checks that need more than one table or the file system (paths are relative to the scene file)."""

from __future__ import annotations

from pathlib import Path

from hpcevap.config.scene import SceneConfig
from hpcevap.errors import SceneError

MESH_SUFFIXES = (".obj", ".ply", ".stl")


def _check_image(path: Path, *, file: str, key: str) -> None:
    """The image's header decodes (PIL's verify: no pixel data read), so a damaged or non-image file is a
    scene error at load time, not an I/O failure at set-up."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            img.verify()
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        reason = " ".join(str(exc).split()) or exc.__class__.__name__
        raise SceneError(
            f"mask image {str(path)!r} is not an image PIL can read ({reason}): use a PNG, JPEG or other "
            "greyscale or colour image",
            file=file,
            key=key,
        ) from None


def check_files(cfg: SceneConfig, scene_dir: Path, file: str) -> None:
    for i, rigid in enumerate(cfg.rigid):
        if rigid.shape == "mesh":
            p = scene_dir / rigid.path
            if p.suffix.lower() not in MESH_SUFFIXES:
                raise SceneError(
                    f"mesh must be one of {MESH_SUFFIXES} (got {p.suffix!r})",
                    file=file,
                    key=f"rigid[{i}].path",
                )
            if not p.is_file():
                raise SceneError(f"mesh file {str(p)!r} does not exist", file=file, key=f"rigid[{i}].path")
        tex = rigid.texture
        if tex is not None and tex.mask_image is not None:
            p = scene_dir / tex.mask_image
            if not p.is_file():
                raise SceneError(
                    f"mask image {str(p)!r} does not exist", file=file, key=f"rigid[{i}].texture.mask_image"
                )
            _check_image(p, file=file, key=f"rigid[{i}].texture.mask_image")
    if cfg.air is not None:
        n = [s / cfg.air.cell_size_m for s in cfg.domain.size_m]
        if min(n) < 2.0:
            raise SceneError(
                f"gives fewer than 2 cells along an axis (domain {cfg.domain.size_m} m)",
                file=file,
                key="air.cell_size_m",
            )
        if max(n) > 1024:
            raise SceneError("gives more than 1024 cells along an axis", file=file, key="air.cell_size_m")
