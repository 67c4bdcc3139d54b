"""CF NetCDF time series of the diagnostics (``diagnostics.nc``) and field snapshots (``fields.nc``)."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from hpcevap import __version__
from hpcevap.output.atomic import write_bytes
from postprocess.ncfile import CF_CONVENTIONS, netcdf4_bytes

if TYPE_CHECKING:
    from hpcevap.config import LoadedScene

TIME_UNITS = "seconds since 2000-01-01 00:00:00"
"""Simulated time as a CF time coordinate; the reference date is arbitrary (the run starts at it)."""


def provenance_attributes(title: str, command: str = "") -> dict[str, str]:
    """The global attributes every NetCDF file hpcevap writes carries: CF conventions, title, version, a
    history line (UTC now, the writing command) and the paper."""
    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return {
        "Conventions": CF_CONVENTIONS,
        "title": title,
        "source": f"hpcevap {__version__}",
        "hpcevap_version": __version__,
        "history": f"{now} hpcevap {__version__}" + (f" {command}" if command else ""),
        "references": "Hochstetter & Kolb (2017), Evaporation and Condensation of SPH-based Fluids, SCA '17",
    }


def global_attributes(scene: LoadedScene, status: str | None, *, what: str = "diagnostics") -> dict[str, str]:
    """The provenance of every NetCDF file a run writes (``diagnostics.nc``, ``fields.nc``, ``fields/``):
    version, scene name, file, text and hash; ``status`` None leaves it out (a field snapshot has none)."""
    attrs = provenance_attributes(f"hpcevap {what} of scene {scene.config.name}")
    attrs.update(
        {
            "scene_name": scene.config.name,
            "scene_path": str(Path(scene.path).resolve()),
            "scene_text": scene.text,
            "scene_sha256": scene.sha256,
        }
    )
    if status is not None:
        attrs["status"] = status
    return attrs


def diagnostics_dataset(
    records: Sequence[Mapping[str, float]],
    metadata: Mapping[str, Mapping[str, str]],
    attrs: Mapping[str, str],
) -> xr.Dataset:
    """One variable per key over a ``time`` dimension; keys missing from a record are NaN there."""
    times = np.array([r["time"] for r in records], dtype=np.float64)
    names = sorted(k for k in {k for r in records for k in r} - {"time"} if not k.startswith("_"))
    data_vars = {}
    for name in names:
        values = np.array([r.get(name, np.nan) for r in records], dtype=np.float64)
        meta = dict(metadata.get(name, {}))
        if name in ("step", "particle_count"):
            values = values.astype(np.int64)
        data_vars[name] = xr.DataArray(values, dims=("time",), attrs=meta)
    time = xr.DataArray(
        times,
        dims=("time",),
        attrs={"standard_name": "time", "long_name": "simulated time", "axis": "T"},
    )
    return xr.Dataset(data_vars, coords={"time": time}, attrs=dict(attrs))


def write_dataset(ds: xr.Dataset, path: Path) -> None:
    """Atomically (re)write ``ds`` as NetCDF-4 with CF time encoding. No float variable gets a
    ``_FillValue``: coordinates may have no missing values (CF 5), and a NaN in a record is a value."""
    ds = ds.copy()
    # Float seconds with CF time attributes (not a datetime encoding): exact, and decodable by CF readers.
    ds["time"].attrs.update({"units": TIME_UNITS, "calendar": "proleptic_gregorian"})
    encoding: dict[str, dict] = {"time": {"dtype": "float64", "_FillValue": None}}
    for name in ds.variables:
        if ds[name].dtype.kind == "f":
            encoding.setdefault(str(name), {})["_FillValue"] = None
    # built in memory, written by write_bytes: netCDF/HDF5 never meet a full disk themselves (see atomic.py)
    write_bytes(Path(path), netcdf4_bytes(ds, encoding))
