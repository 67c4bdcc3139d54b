"""HDF5 checkpoints: the full state of a simulation, written atomically, read back bit for bit.

Layout: attributes ``format``, ``hpcevap_version``, ``scene_sha256`` (``LoadedScene.physics_sha256``),
``step``, ``time``, ``dt``, ``scalars_sha256``;
groups ``systems/<name>/<array>`` (raw device arrays), ``simulation/`` (budget and rate bookkeeping),
``records/<key>`` (the diagnostics written so far, so a resumed run rewrites an identical file).

Every dataset carries ``sha256``, the SHA-256 of its dtype, shape and bytes; ``scalars_sha256`` covers
step, time, dt, the scene hash and the ``simulation`` attributes. ``read_checkpoint`` verifies all of them,
so a flipped bit or a hand-edited array is refused rather than resumed.
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from hpcevap import __version__
from hpcevap.errors import UserInputError
from hpcevap.output.atomic import write_bytes

FORMAT = "hpcevap-checkpoint-2"
OLD_FORMATS = ("hpcevap-checkpoint-1",)
"""Formats without checksums: recognised so that the refusal says why."""
CHECKPOINT_NAME = "checkpoint.h5"
SIMULATION_KEYS = ("initial_total", "last_rate_time", "last_evaporated", "last_condensed")


@dataclass
class CheckpointData:
    step: int
    time: float
    dt: float
    scene_sha256: str
    systems: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    simulation: dict[str, float] = field(default_factory=dict)
    records: list[dict[str, float]] = field(default_factory=list)


def array_sha256(arr: np.ndarray) -> str:
    arr = np.ascontiguousarray(arr)
    h = hashlib.sha256(f"{arr.dtype.str}{arr.shape}".encode())
    h.update(arr.view(np.uint8).reshape(-1) if arr.size else b"")
    return h.hexdigest()


def _scalars_sha256(step: int, time: float, dt: float, scene: str, simulation: dict[str, float]) -> str:
    items = [f"step={int(step)}", f"time={float(time).hex()}", f"dt={float(dt).hex()}", f"scene={scene}"]
    items += [f"{k}={float(v).hex()}" for k, v in sorted(simulation.items())]
    return hashlib.sha256("\n".join(items).encode()).hexdigest()


def _dataset(group: h5py.Group, key: str, arr: np.ndarray) -> None:
    group.create_dataset(key, data=arr).attrs["sha256"] = array_sha256(np.asarray(arr))


def checkpoint_bytes(data: CheckpointData) -> memoryview:
    """The checkpoint file built in memory (HDF5 writes into a BytesIO: nothing reaches the disk here;
    one copy of the state, handed to the atomic writer without another)."""
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["hpcevap_version"] = __version__
        f.attrs["scene_sha256"] = data.scene_sha256
        f.attrs["step"] = np.int64(data.step)
        f.attrs["time"] = np.float64(data.time)
        f.attrs["dt"] = np.float64(data.dt)
        f.attrs["scalars_sha256"] = _scalars_sha256(
            data.step, data.time, data.dt, data.scene_sha256, data.simulation
        )
        g = f.create_group("systems")
        for sname, arrays in data.systems.items():
            sg = g.create_group(sname)
            for key, arr in arrays.items():
                _dataset(sg, key, arr)
        sim = f.create_group("simulation")
        for key, value in data.simulation.items():
            sim.attrs[key] = np.float64(value)
        rec = f.create_group("records")
        keys = sorted({k for r in data.records for k in r})
        for key in keys:
            _dataset(rec, key, np.array([r.get(key, np.nan) for r in data.records], np.float64))
        rec.attrs["count"] = len(data.records)
    return buffer.getbuffer()


def write_checkpoint(path: Path, data: CheckpointData) -> None:
    write_bytes(Path(path), checkpoint_bytes(data))


def _bad(path: Path, what: str) -> UserInputError:
    return UserInputError(
        f"{what}; the checkpoint cannot be resumed (run again without --resume, with --overwrite)",
        file=str(path),
    )


def _check_format(f: h5py.File, path: Path) -> None:
    fmt = f.attrs.get("format")
    if isinstance(fmt, bytes):
        fmt = fmt.decode(errors="replace")
    if fmt in OLD_FORMATS:
        raise _bad(path, f"was written without per-array checksums (format {fmt}) and cannot be verified")
    if fmt != FORMAT:
        raise UserInputError(f"not an hpcevap checkpoint (format must be {FORMAT})", file=str(path))


def _attr(node: h5py.HLObject, key: str, path: Path, where: str = "") -> object:
    if key not in node.attrs:
        raise _bad(path, f"lacks the attribute {where}{key}")
    return node.attrs[key]


def _verified(ds: h5py.Dataset, path: Path) -> np.ndarray:
    arr = np.array(ds)
    stored = ds.attrs.get("sha256")
    if stored is None:
        raise _bad(path, f"array {ds.name} has no sha256 checksum")
    if array_sha256(arr) != (stored.decode() if isinstance(stored, bytes) else str(stored)):
        raise _bad(path, f"array {ds.name} fails its sha256 checksum (the file is damaged or was edited)")
    return arr


def _group(f: h5py.File, key: str, path: Path) -> h5py.Group:
    node = f.get(key)
    if not isinstance(node, h5py.Group):
        raise _bad(path, f"lacks the group {key}")
    return node


def checkpoint_scene_hash(path: Path) -> str:
    """The physics hash a checkpoint was written for, read without loading its arrays."""
    try:
        with h5py.File(path, "r") as f:
            _check_format(f, path)
            return str(_attr(f, "scene_sha256", path))
    except OSError as exc:
        raise UserInputError(f"checkpoint is unreadable ({exc.__class__.__name__})", file=str(path)) from None


def read_checkpoint(path: Path) -> CheckpointData:
    """Read and verify every checksum; a missing key or a failed checksum is one ``UserInputError``."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError("no checkpoint to resume from (run without --resume first)", file=str(path))
    try:
        with h5py.File(path, "r") as f:
            _check_format(f, path)
            data = CheckpointData(
                step=int(_attr(f, "step", path)),
                time=float(_attr(f, "time", path)),
                dt=float(_attr(f, "dt", path)),
                scene_sha256=str(_attr(f, "scene_sha256", path)),
            )
            for sname, sg in _group(f, "systems", path).items():
                if not isinstance(sg, h5py.Group):
                    raise _bad(path, f"systems/{sname} is not a group")
                data.systems[sname] = {k: _verified(v, path) for k, v in sg.items()}
            sim = _group(f, "simulation", path)
            data.simulation = {k: float(_attr(sim, k, path, "simulation/")) for k in SIMULATION_KEYS}
            data.simulation.update({k: float(v) for k, v in sim.attrs.items()})
            stored = _attr(f, "scalars_sha256", path)
            scalars = _scalars_sha256(data.step, data.time, data.dt, data.scene_sha256, data.simulation)
            if scalars != str(stored.decode() if isinstance(stored, bytes) else stored):
                raise _bad(path, "step, time, dt or the budget bookkeeping fail their sha256 checksum")
            rec = _group(f, "records", path)
            n = int(_attr(rec, "count", path, "records/"))
            cols = {k: _verified(v, path) for k, v in rec.items()}
            for k, c in cols.items():
                if c.shape != (n,):
                    raise _bad(path, f"records/{k} has shape {c.shape}, expected ({n},)")
            if n and "step" not in cols:
                raise _bad(path, "lacks the array records/step")
            # NaN stays: it is the value of a variable the scene has no system for (diagnostics.nc keeps it)
            data.records = [{k: float(c[i]) for k, c in cols.items()} for i in range(n)]
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise UserInputError(f"checkpoint is unreadable ({exc.__class__.__name__})", file=str(path)) from None
    return data


def check_layout(
    data: CheckpointData, expected: dict[str, dict[str, tuple[tuple[int, ...], np.dtype]]], path: Path
) -> None:
    """Refuse a checkpoint whose arrays are not exactly those (names, shapes, dtypes) this model restores."""
    for sname, arrays in expected.items():
        have = data.systems.get(sname)
        if have is None:
            raise _bad(path, f"lacks the group systems/{sname}")
        for key, (shape, dtype) in arrays.items():
            if key not in have:
                raise _bad(path, f"lacks the array systems/{sname}/{key}")
            got = have[key]
            if tuple(got.shape) != tuple(shape) or got.dtype != dtype:
                raise _bad(
                    path,
                    f"systems/{sname}/{key} is {got.dtype}{list(got.shape)}, this scene needs "
                    f"{np.dtype(dtype)}{list(shape)}",
                )
        extra = sorted(set(have) - set(arrays))
        if extra:
            raise _bad(path, f"systems/{sname} has arrays this scene does not restore ({', '.join(extra)})")
    extra = sorted(set(data.systems) - set(expected))
    if extra:
        raise _bad(path, f"has systems this scene does not have ({', '.join(extra)})")
