"""Chart images of texel fields: the paper's steamed mirror shows the logo in the water-mass texture."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from hpcevap.surface.atlas import Atlas


def chart_values(atlas: Atlas, chart_id: int, values: np.ndarray) -> np.ndarray:
    """Scatter per-texel ``values`` of one chart into its image (rows, cols); NaN where no texel is."""
    c = atlas.charts[chart_id]
    img = np.full(c.image_shape, np.nan)
    px = atlas.pixel[c.start : c.stop]
    img[px[:, 0], px[:, 1]] = values[c.start : c.stop]
    return img


def write_grey_png(image: np.ndarray, path: Path) -> Path:
    """Normalise to the image's own maximum (0 stays black) and write 8-bit greyscale; NaN -> black.
    Written atomically, like every output (a killed run leaves the previous picture, not half of one)."""
    import io

    from PIL import Image

    from hpcevap.output.atomic import write_bytes

    finite = np.where(np.isfinite(image), image, 0.0)
    top = float(finite.max()) if finite.size else 0.0
    scaled = finite / top if top > 0.0 else finite
    buffer = io.BytesIO()
    grey = np.round(np.clip(scaled, 0.0, 1.0) * 255.0).astype(np.uint8)
    Image.fromarray(grey, mode="L").save(buffer, format="PNG")
    write_bytes(Path(path), buffer.getbuffer())
    return Path(path)


def chart_file_name(chart_id: int, name: str, prefix: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9_.+-]", "_", name)
    return f"{prefix}{chart_id:03d}_{safe}.png"
