"""ParaView output: VTKHDF files written with h5py, and ``.series`` files that make them one animation.

Layout (VTK's "VTKHDF format specification", version 2.2; every file is one time step):

- ``/VTKHDF`` group, attributes ``Version = [2, 2]`` (int64) and ``Type`` (fixed-length ASCII string);
- PolyData (particles, texels: one vertex cell per point; the liquid: triangles):
  ``NumberOfPoints (1,)``, ``Points (n, 3)``, and the groups ``Vertices``, ``Lines``, ``Polygons``,
  ``Strips``, each with ``NumberOfCells (1,)``, ``NumberOfConnectivityIds (1,)``, ``Offsets (cells + 1,)``,
  ``Connectivity``; ``PointData/<name>`` (n,) or (n, 3); ``FieldData/time``, ``FieldData/step``;
- ImageData (air fields, cell-centred): attributes ``WholeExtent = [0, nx, 0, ny, 0, nz]`` (point extent),
  ``Origin``, ``Spacing``, ``Direction`` (identity); ``CellData/<name>`` shaped (nz, ny, nx[, 3]) (x fastest).

``<name>.vtkhdf.series`` is ParaView's JSON file series: ``{"file-series-version": "1.0", "files": [{"name":
..., "time": t}, ...]}``; open it in ParaView (File > Open) and the frames play as one time series.
Every file is written atomically, so a reader during a run sees complete frames only.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import h5py
import numpy as np

from hpcevap.output.atomic import write_buffered, write_text

__all__ = ["merge_series", "write_image_data", "write_points", "write_series", "write_triangles"]

VERSION = (2, 2)


def _root(f: h5py.File, kind: str) -> h5py.Group:
    root = f.create_group("VTKHDF")
    root.attrs.create("Version", np.asarray(VERSION, np.int64))
    text = kind.encode("ascii")
    root.attrs.create("Type", text, dtype=h5py.string_dtype("ascii", len(text)))
    return root


def _cells(root: h5py.Group, name: str, offsets: np.ndarray, connectivity: np.ndarray) -> None:
    g = root.create_group(name)
    g.create_dataset("NumberOfCells", data=np.array([len(offsets) - 1], np.int64))
    g.create_dataset("NumberOfConnectivityIds", data=np.array([len(connectivity)], np.int64))
    g.create_dataset("Offsets", data=offsets.astype(np.int64))
    g.create_dataset("Connectivity", data=connectivity.astype(np.int64))


def _field_data(root: h5py.Group, time: float | None, step: int | None) -> None:
    fd = root.create_group("FieldData")
    if time is not None:
        fd.create_dataset("time", data=np.array([time], np.float64))
    if step is not None:
        fd.create_dataset("step", data=np.array([step], np.int64))


def _polydata(
    path: Path,
    points: np.ndarray,
    cells: dict[str, tuple[np.ndarray, np.ndarray]],
    point_data: dict[str, np.ndarray],
    time: float | None,
    step: int | None,
) -> Path:
    points = np.asarray(points, np.float64).reshape(-1, 3)
    empty = (np.zeros(1, np.int64), np.zeros(0, np.int64))

    def write(buf: io.BytesIO) -> None:
        with h5py.File(buf, "w") as f:
            root = _root(f, "PolyData")
            root.create_dataset("NumberOfPoints", data=np.array([len(points)], np.int64))
            root.create_dataset("Points", data=points, compression="gzip", compression_opts=1, shuffle=True)
            for name in ("Vertices", "Lines", "Polygons", "Strips"):
                _cells(root, name, *cells.get(name, empty))
            pd = root.create_group("PointData")
            for key, value in point_data.items():
                arr = np.asarray(value)
                if len(arr) != len(points):
                    raise ValueError(f"point data {key} has {len(arr)} values for {len(points)} points")
                pd.create_dataset(key, data=arr, compression="gzip", compression_opts=1, shuffle=True)
            root.create_group("CellData")
            _field_data(root, time, step)

    path.parent.mkdir(parents=True, exist_ok=True)
    write_buffered(path, write)
    return path


def write_points(
    path: Path,
    points: np.ndarray,
    point_data: dict[str, np.ndarray],
    *,
    time: float | None = None,
    step: int | None = None,
) -> Path:
    """Points as PolyData with one vertex cell each (particles, texels)."""
    n = len(np.asarray(points).reshape(-1, 3))
    verts = (np.arange(n + 1, dtype=np.int64), np.arange(n, dtype=np.int64))
    return _polydata(Path(path), points, {"Vertices": verts}, point_data, time, step)


def write_triangles(
    path: Path,
    vertices: np.ndarray,
    triangles: np.ndarray,
    point_data: dict[str, np.ndarray],
    *,
    time: float | None = None,
    step: int | None = None,
) -> Path:
    """A triangle mesh as PolyData polygons (the liquid surface, with ``Normals`` in point_data)."""
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    polys = (3 * np.arange(len(tri) + 1, dtype=np.int64), tri.reshape(-1))
    return _polydata(Path(path), vertices, {"Polygons": polys}, point_data, time, step)


def write_image_data(
    path: Path,
    origin: np.ndarray,
    spacing: np.ndarray,
    cell_data: dict[str, np.ndarray],
    *,
    time: float | None = None,
    step: int | None = None,
) -> Path:
    """Cell-centred arrays indexed [x, y, z(, component)] on a uniform grid as ImageData."""
    arrays = {k: np.asarray(v) for k, v in cell_data.items()}
    shape = next(iter(arrays.values())).shape[:3]

    def write(buf: io.BytesIO) -> None:
        with h5py.File(buf, "w") as f:
            root = _root(f, "ImageData")
            root.attrs.create("WholeExtent", np.array([0, shape[0], 0, shape[1], 0, shape[2]], np.int64))
            root.attrs.create("Origin", np.asarray(origin, np.float64))
            root.attrs.create("Spacing", np.asarray(spacing, np.float64))
            root.attrs.create("Direction", np.eye(3, dtype=np.float64).reshape(-1))
            cd = root.create_group("CellData")
            for key, value in arrays.items():
                if value.shape[:3] != shape:
                    raise ValueError(f"cell data {key} has shape {value.shape}, expected {shape}")
                # VTK's x-fastest order is C order of the (z, y, x) transpose
                data = np.ascontiguousarray(np.swapaxes(value, 0, 2))
                cd.create_dataset(key, data=data, compression="gzip", compression_opts=1, shuffle=True)
            root.create_group("PointData")
            _field_data(root, time, step)

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_buffered(Path(path), write)
    return Path(path)


def write_series(path: Path, entries: list[tuple[str, float]]) -> Path:
    """ParaView JSON file series; names relative to the series file."""
    doc = {"file-series-version": "1.0", "files": [{"name": n, "time": float(t)} for n, t in entries]}

    write_text(Path(path), json.dumps(doc, indent=1) + "\n")
    return Path(path)


def read_series(path: Path) -> list[tuple[str, float]]:
    """The entries of an existing series file whose files are still beside it; [] for a missing or
    unreadable one (it is rewritten from what is on disk)."""
    path = Path(path)
    if not path.is_file():
        return []
    try:
        files = json.loads(path.read_text(encoding="utf-8"))["files"]
        entries = [(str(e["name"]), float(e["time"])) for e in files]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return [(n, t) for n, t in entries if (path.parent / n).is_file()]


def merge_series(path: Path, entries: list[tuple[str, float]]) -> Path:
    """Writes the series of ``entries`` and of the existing file's entries not named among them (a second
    render of some frames, or a resumed run, keeps the frames drawn before), ordered by time."""
    names = {n for n, _ in entries}
    kept = [e for e in read_series(path) if e[0] not in names]
    return write_series(path, sorted([*kept, *entries], key=lambda e: e[1]))
