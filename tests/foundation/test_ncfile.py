"""``postprocess.ncfile.netcdf4_bytes``: the files hpcevap writes are netCDF-4 that netCDF-C reads as xarray
wrote them and also opens for writing (an in-memory netCDF-C file alone opens read-only: netCDF-C issue
3334)."""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr

from postprocess.ncfile import netcdf4_bytes


def assert_netcdf_c_appends(path: Path) -> None:
    """netCDF-C opens ``path`` for writing, adds a global attribute and a variable over the file's first
    dimension, and every variable and attribute that was there reads back unchanged."""
    with xr.open_dataset(path, decode_times=False) as before:
        before = before.load()
    with netCDF4.Dataset(path, "a") as nc:
        dim = next(iter(nc.dimensions))
        nc.setncattr("appended_by", "netCDF-C")
        added = nc.createVariable("appended", "f8", (dim,))
        added[:] = np.arange(len(nc.dimensions[dim]), dtype=np.float64)
    with xr.open_dataset(path, decode_times=False) as after:
        after = after.load()
    assert after.attrs.pop("appended_by") == "netCDF-C"
    np.testing.assert_array_equal(after["appended"].values, np.arange(after.sizes[dim], dtype=np.float64))
    xr.testing.assert_identical(after.drop_vars("appended"), before)


def _sample() -> xr.Dataset:
    ds = xr.Dataset(
        {
            "b_mass": ("time", np.array([1.0, np.nan, 3.0]), {"units": "kg", "long_name": "mass"}),
            "a_count": ("time", np.array([1, 2, 3], dtype=np.int64)),
            "field": (("time", "z", "x"), np.arange(24, dtype=np.float32).reshape(3, 2, 4)),
            "label": ("instance", np.array(["first", "second"], dtype=object)),
            "no_coordinate": ("w", np.arange(5.0)),
        },
        coords={"time": ("time", np.array([0.0, 0.5, 1.0]), {"units": "s"}), "z": [0.0, 1.0]},
        attrs={"title": "sample", "step": np.int64(7), "sizes": np.array([1.0, 2.0]), "names": ["a", "bc"]},
    )
    ds["instance"] = ("instance", np.array(["id-a", "id-b"], dtype=object))
    return ds


def test_a_file_round_trips_and_netcdf_c_can_append_to_it(tmp_path: Path) -> None:
    ds = _sample()
    path = tmp_path / "sample.nc"
    path.write_bytes(netcdf4_bytes(ds, {"b_mass": {"_FillValue": None}}))
    with xr.open_dataset(path, decode_times=False) as back:
        back = back.load()
    xr.testing.assert_identical(back, ds)
    assert list(back.attrs) == list(ds.attrs)  # global attributes in the order written
    assert list(back.data_vars) == list(ds.data_vars)  # and the variables too
    with netCDF4.Dataset(path) as nc:
        assert list(nc.dimensions) == ["time", "z", "x", "instance", "w"]
        assert "_FillValue" not in nc["b_mass"].ncattrs()  # the encoding is kept
    assert_netcdf_c_appends(path)
