"""Mid-plane slices of the air fields of a run (``fields.nc``): temperature, relative humidity, vapour.

    python -m postprocess.plot_fields RUN_DIR [--axis y] [--quiet]

writes RUN_DIR/fields.png (first and last snapshot, one row each) and prints its path. Reads NetCDF only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import xarray as xr  # noqa: E402

PANELS = (
    ("air_temperature", "temperature [K]", "inferno"),
    ("relative_humidity", "relative humidity [1]", "viridis"),
    ("vapor_density", "vapour density [kg m-3]", "Blues"),
)


def plot(run_dir: Path, axis: str = "y") -> Path:
    path = Path(run_dir) / "fields.nc"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no fields.nc (set output.fields_every_steps in the scene)")
    ds = xr.open_dataset(path, decode_times=False).load()
    cut = ds.isel({axis: ds.sizes[axis] // 2})
    times = [0, ds.sizes["time"] - 1] if ds.sizes["time"] > 1 else [0]
    fig, axes = plt.subplots(len(times), len(PANELS), figsize=(4.2 * len(PANELS), 3.6 * len(times)),
                             squeeze=False, constrained_layout=True)  # fmt: skip
    for row, it in enumerate(times):
        snap = cut.isel(time=it)
        for col, (name, label, cmap) in enumerate(PANELS):
            ax = axes[row][col]
            if name not in snap:
                ax.set_visible(False)
                continue
            field = snap[name]
            dims = [d for d in field.dims]
            field.transpose(dims[1], dims[0]).plot(ax=ax, cmap=cmap, cbar_kwargs={"label": label})
            ax.set_title(f"{name}, t = {float(ds['time'][it]):.3g} s")
            ax.set_aspect("equal")
    fig.suptitle(f"{Path(run_dir).name}: slice through the middle of {axis}")
    out = Path(run_dir) / "fields.png"
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m postprocess.plot_fields", description=__doc__.split("\n")[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--axis", default="y", choices=("x", "y", "z"), help="normal of the mid-plane slices")
    p.add_argument("--quiet", action="store_true", help="print only the path of the picture")
    args = p.parse_args(argv)
    try:
        out = plot(args.run_dir, args.axis)
    except (FileNotFoundError, OSError, KeyError) as exc:
        print(f"plot_fields: error: {exc}", file=sys.stderr)
        return 2
    print(f"picture: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
