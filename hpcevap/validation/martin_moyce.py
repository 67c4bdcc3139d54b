"""Dam break against Martin & Moyce (1952): surge-front error against run time over resolutions.

    python -m hpcevap.validation.martin_moyce [--device cuda] [--spacings 0.005 0.0035 0.0025]
                                              [--out DIR] [--json FILE]

Runs configs/scenes/dam_break.toml (column a = 5 cm, height 2a) at each particle spacing until the front
reaches the far wall, and reports wall time, steps, particles and the RMS and maximum relative error of the
non-dimensional front Z = x / a against the experiment at T = t sqrt(2 g / a) >= 0.8. Cost: at 5 mm about
800 particles and ~1500 steps (a minute on a CPU); each halving of the spacing is ~8x the particles and
~2x the steps.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

COLUMN_WIDTH_M = 0.05
MARTIN_MOYCE_N2_2 = np.array(
    [
        [0.41, 1.11], [0.84, 1.22], [1.19, 1.44], [1.43, 1.67], [1.63, 1.89], [1.83, 2.11], [1.98, 2.33],
        [2.20, 2.56], [2.32, 2.78], [2.51, 3.00], [2.65, 3.22], [2.83, 3.44], [2.98, 3.67], [3.11, 3.89],
    ]
)  # fmt: skip
"""Martin & Moyce (1952), column height 2a: (T = t sqrt(2g/a), Z = x/a), as tabulated in the SPH/MPS
validation literature (e.g. Koshizuka & Oka 1996, Fig. 8)."""

SCENE = Path(__file__).resolve().parents[2] / "configs" / "scenes" / "dam_break.toml"


def front_error(time_s: np.ndarray, front_m: np.ndarray, g: float) -> dict[str, float]:
    """Relative error of Z against the experiment for T >= 0.8, within the simulated range."""
    T = time_s * np.sqrt(2.0 * g / COLUMN_WIDTH_M)
    Z = front_m / COLUMN_WIDTH_M
    ref = MARTIN_MOYCE_N2_2[(MARTIN_MOYCE_N2_2[:, 0] >= 0.8) & (MARTIN_MOYCE_N2_2[:, 0] <= T.max())]
    rel = (np.interp(ref[:, 0], T, Z) - ref[:, 1]) / ref[:, 1]
    return {"rms_rel_error": float(np.sqrt(np.mean(rel**2))), "max_rel_error": float(np.abs(rel).max())}


def run_once(spacing: float, device: str, out: Path) -> dict[str, float]:
    from hpcevap.config import load_scene
    from hpcevap.model import Model, resolve_device
    from hpcevap.simulation import Simulation

    scene = load_scene(SCENE, [f"liquid.particle_spacing_m={spacing}", "output.diagnostics_every_steps=5"])
    model = Model.from_scene(scene, resolve_device(device))
    sim = Simulation(model, out)
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    ds = xr.open_dataset(out / "diagnostics.nc", decode_times=False)
    g = abs(scene.config.domain.gravity_m_s2[2])
    err = front_error(ds["time"].values, ds["front_position"].values, g)
    return {
        "spacing_m": spacing,
        "particles": int(ds["particle_count"].values[0]),
        "steps": sim.step_count,
        "wall_s": wall,
        "device": model.device,
        **err,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m hpcevap.validation.martin_moyce", description=__doc__.split("\n")[0]
    )
    p.add_argument("--device", default="best", help="cpu, cuda, cuda:N or best (default)")
    p.add_argument(
        "--spacings", type=float, nargs="+", default=[0.005, 0.0035, 0.0025], help="particle spacings [m]"
    )
    p.add_argument("--out", type=Path, help="keep the runs here (default: a temporary folder)")
    p.add_argument("--json", type=Path, help="also write the table as JSON here")
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = args.out or Path(tmp)
        for s in args.spacings:
            row = run_once(s, args.device, base / f"dam_break_{s:g}")
            rows.append(row)
            rms, worst = 100 * row["rms_rel_error"], 100 * row["max_rel_error"]
            print(f"spacing {s * 1e3:.2f} mm: {row['particles']} particles, {row['steps']} steps, "
                  f"{row['wall_s']:.1f} s on {row['device']}; front error rms {rms:.1f} %, max {worst:.1f} %",
                  flush=True)  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
