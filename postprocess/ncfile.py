"""Writing files safely, shared by the solver's writers (``hpcevap.output``) and this package's aggregate.

It lives on this side because postprocess imports nothing of hpcevap (whose package import loads Warp),
while hpcevap may import from here.

- ``replace_file``: a temporary file beside the target, fsync, rename, fsync the folder. A reader (or a run
  killed with SIGKILL at any moment) sees either the old complete file or the new complete one.
- ``netcdf4_bytes``: a dataset as netCDF-4 bytes built in memory, so that HDF5 never meets a full disk while
  it writes its own file (it then leaves handles it can neither flush nor close, and freeing them later
  crashes the process: h5py issue 914); only ``replace_file`` touches the disk, and a failure there is an
  ordinary ``OSError``.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import xarray as xr

CF_CONVENTIONS = "CF-1.10"
"""The CF version every NetCDF file of hpcevap and of its aggregate declares."""

TMP_PATTERN = re.compile(r"^\..+\.tmp-(\d+)$")
"""Names of the temporary files: ``.<target name>.tmp-<pid>``."""


def temporary_name(target: Path) -> Path:
    return target.with_name(f".{target.name}.tmp-{os.getpid()}")


def fsync_directory(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_all(fd: int, data: memoryview) -> None:
    while data:
        data = data[os.write(fd, data) :]


def replace_file(target: Path, data: bytes | bytearray | memoryview) -> None:
    """Replace ``target`` by ``data`` atomically. On any failure (``OSError`` from the filesystem, or a
    signal's exception mid-write) no temporary file stays, ``target`` keeps its previous content, and the
    exception propagates."""
    target = Path(target)
    tmp = temporary_name(target)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o666)
        try:
            _write_all(fd, memoryview(data).cast("B"))
            os.fsync(fd)
        finally:
            os.close(fd)  # NFS reports a full disk at close
        os.replace(tmp, target)
        fsync_directory(target.parent)
    except BaseException:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass  # a read-only or vanished folder: nothing was created there
        raise


def netcdf4_bytes(ds: xr.Dataset, encoding: Mapping[str, Mapping[str, Any]] | None = None) -> bytes:
    """``ds`` as netCDF-4 file bytes that netCDF-C can open for writing too.

    netCDF-C builds an in-memory file with a root group that does not track link creation order
    (Unidata/netcdf-c issue 3334, open; seen with netCDF-C 4.10.1 and HDF5 2.2.0), and it opens such a file
    read-only only: ``netCDF4.Dataset(path, "a")``, ``xarray.to_netcdf(mode="a")`` and NCO's in-place
    edits fail with "NetCDF: Can't write file". Where that happens the file is rebuilt here with h5py,
    in memory, with the root tracking creation order: dimensions first in their ``_Netcdf4Dimid`` order,
    then the variables and the global attributes in ``ds``'s order, each dataset copied whole (data,
    chunking, filters, fill value, attributes with their exact HDF5 types) and its dimension scales
    attached again; a root with groups or named types is left as netCDF-C built it. The rebuilt file is
    also smaller: netCDF-C pads in-memory files to a multiple of 64 KiB (netcdf4-python issue 971).
    """
    data = bytes(ds.to_netcdf(engine="netcdf4", encoding=dict(encoding or {})))
    with h5py.File(io.BytesIO(data), "r") as src:
        if h5py.h5g.open(src.id, b"/").get_create_plist().get_link_creation_order():
            return data  # a netCDF-C without the bug
        if not all(isinstance(obj, h5py.Dataset) for obj in src.values()):
            # a root holding groups or named (enum) types, which an xarray Dataset without encoded enums
            # never writes: kept as netCDF-C built it (every reader opens it; netCDF-C only read-only)
            return data
        return _creation_ordered(src, list(ds.variables), list(ds.attrs))


def _creation_ordered(src: h5py.File, variables: list[str], attributes: list[str]) -> bytes:
    sources = {name: src[name] for name in src}  # each object opened once (h5py lookups dominate otherwise)
    dims = [
        n
        for n, obj in sources.items()
        if obj.attrs.get("CLASS") == b"DIMENSION_SCALE" and "_Netcdf4Dimid" in obj.attrs
    ]
    dims.sort(key=lambda n: int(sources[n].attrs["_Netcdf4Dimid"]))
    rest = [n for n in variables if n in sources and n not in dims]
    rest += sorted(set(sources) - set(dims) - set(rest))
    out = io.BytesIO()
    with h5py.File(out, "w", track_order=True, libver=("earliest", "v110")) as dst:
        made = {name: _copy_dataset(sources[name], dst, name) for name in dims + rest}
        by_path = {obj.name: made[name] for name, obj in sources.items()}
        for name in rest + dims:
            for axis, refs in enumerate(sources[name].attrs.get("DIMENSION_LIST", ())):
                for ref in refs:
                    made[name].dims[axis].attach_scale(by_path[src[ref].name])
        present: list[bytes] = []
        h5py.h5a.iterate(src.id, lambda attr, *_: present.append(attr))
        wanted = [b"_NCProperties", *(a.encode() for a in attributes)]
        for attr in [a for a in wanted if a in present] + sorted(set(present) - set(wanted)):
            _copy_attribute(src.id, dst.id, attr)
    return out.getvalue()


DIMENSION_SCALE_ATTRIBUTES = (b"DIMENSION_LIST", b"REFERENCE_LIST")
"""Object references into the source file: made again by ``attach_scale`` in the new one."""


def _copy_dataset(source: h5py.Dataset, dst: h5py.File, name: str) -> h5py.Dataset:
    """A dataset made anew with the source's type, shape, maximum shape and creation properties (chunks,
    filters, fill value), its data and its attributes in their order. Not ``H5Ocopy``: between files it
    leaves a variable-length fill value pointing into the source's global heap (netCDF's string
    variables; HDF5 2.2 then cannot read the copy's creation properties)."""
    dcpl = source.id.get_create_plist()
    space = source.id.get_space()
    made = h5py.Dataset(h5py.h5d.create(dst.id, name.encode(), source.id.get_type(), space, dcpl=dcpl))
    if source.size:
        made[...] = source[...]
    order: list[bytes] = []
    tracked = dcpl.get_attr_creation_order() & h5py.h5p.CRT_ORDER_TRACKED
    index = h5py.h5.INDEX_CRT_ORDER if tracked else h5py.h5.INDEX_NAME
    h5py.h5a.iterate(source.id, lambda attr, *_: order.append(attr), index_type=index)
    for attr in order:
        if attr not in DIMENSION_SCALE_ATTRIBUTES:
            _copy_attribute(source.id, made.id, attr)
    return made


def _copy_attribute(src_id: h5py.h5o.ObjectID, dst_id: h5py.h5o.ObjectID, name: bytes) -> None:
    """One attribute with its exact HDF5 type and shape (netCDF-C reads string kinds differently)."""
    attr = h5py.h5a.open(src_id, name)
    tid, space = attr.get_type(), attr.get_space()
    value = np.empty(attr.shape, dtype=attr.dtype)
    attr.read(value, mtype=tid)
    h5py.h5a.create(dst_id, name, tid, space).write(value, mtype=tid)
