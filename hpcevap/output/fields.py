"""Field snapshots: one atomic NetCDF file per snapshot under ``fields/``, joined into ``fields.nc``
at the end.

Separate files keep every snapshot safe if the run is killed; the joined file is what notebooks open.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from hpcevap.output.netcdf import global_attributes, write_dataset

AXES = ("x", "y", "z")


class FieldWriter:
    def __init__(self, out_dir: Path, model) -> None:
        self.dir = Path(out_dir) / "fields"
        self.out = Path(out_dir) / "fields.nc"
        self.model = model

    def attributes(self) -> dict[str, str]:
        """The provenance that ``diagnostics.nc`` carries (``global_attributes``), and device and phases."""
        scene = self.model.scene
        attrs = global_attributes(scene, None, what="field snapshots")
        attrs["device"] = str(self.model.device)
        attrs["phases"] = " ".join(self.model.phases)
        return attrs

    def snapshot(self, step: int, sim_time: float) -> Path | None:
        parts = [ds for s in self.model.systems if (ds := s.fields()) is not None]
        if not parts:
            return None
        ds = xr.merge(parts, compat="no_conflicts", combine_attrs="drop_conflicts")
        ds = ds.expand_dims(time=np.array([sim_time], dtype=np.float64))
        ds["time"].attrs.update({"standard_name": "time", "long_name": "simulated time", "axis": "T"})
        ds.attrs = {**ds.attrs, **self.attributes(), "step": step}
        self.dir.mkdir(parents=True, exist_ok=True)
        path = self.dir / f"fields_{step:08d}.nc"
        write_dataset(ds, path)
        return path

    def finish(self) -> Path | None:
        files = sorted(self.dir.glob("fields_*.nc")) if self.dir.exists() else []
        if not files:
            return None
        parts = []
        for f in files:
            with xr.open_dataset(f, decode_times=False) as ds:
                parts.append(ds.load())
        joined = xr.concat(parts, dim="time", combine_attrs="drop_conflicts")
        joined.attrs = {**joined.attrs, **self.attributes()}  # the step differs: dropped by concat
        for name in AXES:  # the cell-centre coordinates keep their CF attributes whatever concat does
            if name in joined.coords:
                joined[name].attrs = {**parts[0][name].attrs, **joined[name].attrs}
        write_dataset(joined, self.out)
        return self.out
