"""Plots of a run's diagnostics: the water budget, the mass error and the temperatures.

    python -m postprocess.plot_budget RUN_DIR [--quiet]

writes RUN_DIR/budget.png and prints its path. Reads diagnostics.nc only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from postprocess.budget import open_diagnostics  # noqa: E402


def plot(run_dir: Path) -> Path:
    ds = open_diagnostics(run_dir)
    t = ds["time"].values
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    ax = axes[0]
    for name, label in (
        ("vapor_mass", "vapour"),
        ("liquid_mass", "liquid"),
        ("texel_water_mass", "texels"),
        ("fog_water_mass", "fog"),
        ("total_water_mass", "total"),
    ):
        if name not in ds:  # fog_water_mass: not in files written before bulk condensation existed
            continue
        v = ds[name].values
        if np.any(v != 0):
            ax.plot(t, v, label=label)
    ax.set(xlabel="time [s]", ylabel="water mass [kg]", title="water budget")
    ax.legend()
    ax = axes[1]
    total = np.maximum(np.abs(ds["total_water_mass"].values), np.finfo(float).tiny)
    ax.semilogy(t, np.abs(ds["mass_error"].values) / total + 1e-20)
    ax.set(xlabel="time [s]", ylabel="|mass_error| / total", title="budget closure")
    ax = axes[2]
    for name, label in (
        ("mean_air_temperature", "air"),
        ("mean_liquid_temperature", "liquid"),
        ("mean_rigid_temperature", "rigid"),
    ):
        v = ds[name].values
        if np.any(np.isfinite(v)):
            ax.plot(t, v, label=label)
    ax.set(xlabel="time [s]", ylabel="mean temperature [K]", title="temperatures")
    ax.legend()
    fig.suptitle(f"{ds.attrs.get('scene_name', run_dir)}  ({ds.attrs.get('status', '?')})")
    out = Path(run_dir) / "budget.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m postprocess.plot_budget", description=__doc__.split("\n")[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--quiet", action="store_true", help="print only the path of the picture")
    args = p.parse_args(argv)
    try:
        out = plot(args.run_dir)
    except (FileNotFoundError, OSError, KeyError) as exc:
        print(f"plot_budget: error: {exc}", file=sys.stderr)
        return 2
    print(f"picture: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
