"""Water budget of one or many runs from their ``diagnostics.nc`` (no solver import).

    python -m postprocess.budget runs/humid_box [runs/other ...]

prints, per run: initial and final total water, cumulative boundary inflow, the largest |mass_error| and
its ratio to the total, and the final split between vapour, liquid, texel water and fog.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr


def open_diagnostics(run_dir: Path) -> xr.Dataset:
    path = Path(run_dir) / "diagnostics.nc"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no diagnostics.nc (is this a run directory?)")
    return xr.open_dataset(path, decode_times=False).load()


def budget(ds: xr.Dataset) -> dict[str, float]:
    total = ds["total_water_mass"].values
    err = np.abs(ds["mass_error"].values)
    scale = np.maximum(np.abs(total), np.finfo(float).tiny)
    return {
        "initial_total_kg": float(total[0]),
        "final_total_kg": float(total[-1]),
        "boundary_inflow_kg": float(ds["boundary_water_inflow"].values[-1]),
        "max_abs_mass_error_kg": float(err.max()),
        "max_relative_mass_error": float((err / scale).max()),
        "final_vapor_kg": float(ds["vapor_mass"].values[-1]),
        "final_liquid_kg": float(ds["liquid_mass"].values[-1]),
        "final_texel_kg": float(ds["texel_water_mass"].values[-1]),
        # fog (bulk condensate) is a fourth reservoir; files written before it existed have none
        "final_fog_kg": float(ds["fog_water_mass"].values[-1]) if "fog_water_mass" in ds else 0.0,
        "simulated_time_s": float(ds["time"].values[-1]),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m postprocess.budget", description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path)
    args = p.parse_args(argv)
    for run in args.runs:
        try:
            ds = open_diagnostics(run)
        except (FileNotFoundError, OSError, ValueError) as exc:
            print(f"budget: error: {exc}", file=sys.stderr)
            return 2
        b = budget(ds)
        print(f"{run} [{ds.attrs.get('status', '?')}] t = {b['simulated_time_s']:.4g} s")
        for k, v in b.items():
            print(f"  {k:24s} {v: .6e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
