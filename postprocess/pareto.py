"""Run time against error for validation cases with an external reference, to pick settings by.

    python -m postprocess.pareto [--cases saturation diffusion liquid_heat hydrostatic dam_break multi_rate]
                                 [--device cpu] [--out DIR] [--splishsplash]

For each case, a sweep of resolution and time step (and of a solver tolerance where the case has one):
the error against the reference and the wall time of the run on ``--device``. Writes DIR/pareto.json,
DIR/pareto.md (the table) and DIR/pareto.png (error against run time, one panel per case, the shipped
setting circled). Cost on the (shared, 2-core) development CPU: about 20 minutes for all cases.

Cases and references:
- ``saturation``: p_sat(T) of the two formulas (Magnus, Eq. 11; Wagner & Pruss 1993, "iapws") against
  IAPWS-IF97 region 4 (the ``iapws`` package), max relative error over 0-100 degC and over 0-200 degC (the
  drop's plate is at 150 degC); run time of 10^6 evaluations in a Warp kernel. Shipped: iapws.
- ``diffusion``: the air's heat diffusion (7-point Laplacian; backward Euler by PCG, or forward Euler where
  ``air.diffusion_scheme = "auto"`` finds dt kappa / h^2 <= 1/12) of a planar Gaussian against the heat
  kernel (tests/air/test_diffusion.py), max error [K] of a 40 K bump after 1.2 s; sweep of cells per metre,
  steps, the diffusion tolerance and the scheme. Shipped: air.diffusion_tolerance = 1e-10, scheme auto.
- ``liquid_heat``: SPH heat conduction (Cleary & Monaghan 1999, paper Eq. 9) between a hot and a cold slab
  against the erfc solution (tests/liquid/test_heat.py), max error [K] of the 60 K step after 3 s.
- ``hydrostatic``: the resting tank (configs/scenes/hydrostatic.toml), relative error of the time-averaged
  pressure slope dp/d(depth) against rho0 g in the columns more than 2.5 spacings from the walls
  (tests/liquid/test_hydrostatic.py). Shipped: 5 mm, 1 ms.
- ``dam_break``: the surge front against Martin & Moyce (1952) (hpcevap/validation/martin_moyce.py), rms
  relative error for T >= 0.8. Shipped: 5 mm, dt_s = 0.5 ms (the adaptive dt's upper bound).

- ``multi_rate``: the drop on the hot plate (drop_notex at test resolution) for 1 s, relative error of the
  evaporated mass against a run at a quarter of the dt with the air every step, for the liquid's dt bound
  and the air's update interval (``air.update_dt_s``). An internal reference (no external one exists for
  the coupled scene): it shows what the multi-rate coupling adds to the run's own time-stepping error.
  Shipped: dt_s = 4 ms (the force bound holds the run at 0.42 ms), the air every step.

``--splishsplash`` adds the liquid's cost per particle-step on the dam break against SPlisHSPlasH's PCISPH
(``pip install pysplishsplash``) in the same call: same column, tank and fixed dt, one thread each.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "configs" / "scenes"
Row = dict[str, Any]


def _row(case: str, setting: dict[str, Any], error: float, unit: str, wall_s: float, shipped: bool) -> Row:
    return {"case": case, "setting": setting, "error": error, "error_unit": unit, "wall_s": wall_s,
            "shipped": shipped}  # fmt: skip


def case_saturation(device: str) -> list[Row]:
    import warp as wp
    from iapws import iapws97

    from hpcevap import thermo

    @wp.kernel
    def evaluate(t: wp.array(dtype=wp.float64), formula: int, p: wp.array(dtype=wp.float64)):
        i = wp.tid()
        p[i] = thermo.wp_saturation_vapor_pressure_bare(t[i], formula)

    n = 1_000_000
    temps = wp.array(np.linspace(273.16, 473.15, n), dtype=wp.float64, device=device)
    out = wp.zeros_like(temps)
    rows = []
    for formula in ("magnus", "iapws"):
        wp.launch(evaluate, n, [temps, thermo.FORMULA_ID[formula], out], device=device)  # compile, warm
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        wp.launch(evaluate, n, [temps, thermo.FORMULA_ID[formula], out], device=device)
        wp.synchronize_device(device)
        wall = time.perf_counter() - t0
        for top_c in (100.0, 200.0):
            grid = np.linspace(273.16, 273.15 + top_c, 201)
            ref = np.array([iapws97._PSat_T(x) * 1e6 for x in grid])
            err = float(np.abs(thermo.saturation_vapor_pressure(grid, formula) / ref - 1.0).max())
            setting = {"formula": formula, "range_degC": f"0-{top_c:g}"}
            rows.append(_row("saturation", setting, err, "relative", wall, formula == "iapws"))
    return rows


def _air_gaussian(nx: int, steps: int, tol: float, device: str, scheme: str) -> tuple[float, float, float]:
    """tests/air/test_diffusion.py's planar Gaussian on nx x 2 x 2 cells: (max error [K], wall [s],
    dt kappa / h^2)."""
    import warp as wp

    from hpcevap.air.system import AirSystem
    from hpcevap.config import load_scene
    from hpcevap.launch import KernelLauncher

    kappa, sigma0, amplitude, end = 1.0e-3, 0.05, 40.0, 1.2
    h = 1.0 / nx
    overrides = [
        f"air.cell_size_m={h!r}",
        f"domain.size_m=[1.0, {2 * h!r}, {2 * h!r}]",
        "air.blob=[]",
        "air.solve_flow=false",
        f"air.thermal_diffusivity_m2_s={kappa}",
        "air.vapor_diffusivity_m2_s=0.0",
        f"air.diffusion_tolerance={tol}",
        "air.diffusion_max_iterations=1000",
        f"air.diffusion_scheme={scheme}",
    ]
    air = AirSystem(load_scene(SCENES / "humid_box.toml", overrides), KernelLauncher(device))
    x = air.geometry.centres(0) - 0.5
    t_amb = air.ambient_temperature
    profile = np.broadcast_to(np.exp(-(x**2) / (2 * sigma0**2))[:, None, None], air.shape)
    start = wp.array((t_amb + amplitude * profile).astype(np.float32), dtype=wp.float32, device=device)
    wp.copy(air.cell_temperature, start)
    dt = end / steps
    air.step(dt)  # compile outside the timing, then restart
    wp.copy(air.cell_temperature, start)
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        air.step(dt)
    wp.synchronize_device(device)
    wall = time.perf_counter() - t0
    s2 = sigma0**2 + 2 * kappa * end
    exact = t_amb + amplitude * np.sqrt(sigma0**2 / s2) * np.exp(-(x**2) / (2 * s2))
    return float(np.abs(air.cell_temperature.numpy()[:, 0, 0] - exact).max()), wall, dt * kappa / h**2


def case_diffusion(device: str) -> list[Row]:
    rows = []
    settings = [(nx, round(12 * (nx / 40) ** 2), 1e-10, "auto") for nx in (20, 40, 80, 160)]  # dt ~ h^2
    settings += [
        (80, 12, 1e-10, "auto"),
        (80, 3, 1e-10, "auto"),
        (80, 48, 1e-4, "auto"),
        (80, 48, 1e-6, "auto"),
    ]
    # dt kappa / h^2 = 0.08 <= 1/12: "auto" diffuses by forward Euler, without a solve
    settings += [(80, 96, 1e-10, "auto"), (80, 96, 1e-10, "implicit")]
    for nx, steps, tol, scheme in settings:
        err, wall, c = _air_gaussian(nx, steps, tol, device, scheme)
        setting = {"cells_per_m": nx, "steps": steps, "tolerance": tol, "scheme": scheme}
        setting["dt_kappa_over_h2"] = round(c, 3)
        rows.append(_row("diffusion", setting, err, "K", wall,
                         tol == 1e-10 and (nx, steps, scheme) == (80, 48, "auto")))  # fmt: skip
    return rows


SLABS = """
name = "heat_slabs"
[domain]
origin_m = [-0.1, -0.05, -0.05]
size_m = [0.2, 0.1, 0.1]
gravity_m_s2 = [0.0, 0.0, 0.0]
[time]
dt_s = {dt}
steps = 10
[liquid]
particle_spacing_m = {s}
conductivity_W_m_K = 59.8
[[liquid.blocks]]
shape = "box"
min_m = [-0.05, -0.0175, -0.0175]
max_m = [0.0, 0.0175, 0.0175]
temperature_K = 353.15
[[liquid.blocks]]
shape = "box"
min_m = [0.0, -0.0175, -0.0175]
max_m = [0.05, 0.0175, 0.0175]
temperature_K = 293.15
"""


def _liquid(path: Path, overrides: list[str], device: str) -> Any:
    from hpcevap.config import load_scene
    from hpcevap.launch import KernelLauncher
    from hpcevap.liquid.system import LiquidSystem

    scene = load_scene(path, overrides)
    launcher = KernelLauncher(device)
    rigids = None
    if scene.config.rigid:
        from hpcevap.geometry.rigids import sample_rigids

        rigids = sample_rigids(scene, launcher)
    return scene, LiquidSystem(scene, launcher, rigids)


def case_liquid_heat(device: str) -> list[Row]:
    import warp as wp

    rows = []
    end = 3.0
    with tempfile.TemporaryDirectory() as tmp:
        # spacings that divide the slabs (5 cm x 3.5 cm), so both lattices meet at x = 0
        for s, dt in ((0.005, 0.1), (0.005, 0.05), (0.005, 0.025), (0.0025, 0.1), (0.0025, 0.05)):
            path = Path(tmp) / "slabs.toml"
            path.write_text(SLABS.format(dt=dt, s=s))
            _, liq = _liquid(path, [], device)
            n = liq.initial_count
            x0 = liq.particle_x.numpy()[:n].copy()
            steps = round(end / dt)
            t0 = time.perf_counter()
            for _ in range(steps):
                liq.step(dt)
            wp.synchronize_device(device)
            wall = time.perf_counter() - t0
            alpha = liq.liquid_conductivity / (liq.liquid_density * liq.liquid_heat_capacity)
            t = liq.particle_temperature.numpy()[:n]
            ay, az = np.abs(x0[:, 1]), np.abs(x0[:, 2])  # the particle row nearest the centre line
            axis = (ay < ay.min() + 0.25 * s) & (az < az.min() + 0.25 * s)
            xs = x0[axis, 0]
            exact = 293.15 + 30.0 * np.array([math.erfc(v / (2.0 * math.sqrt(alpha * end))) for v in xs])
            err = float(np.abs(t[axis] - exact).max())
            rows.append(_row("liquid_heat", {"spacing_mm": 1e3 * s, "dt_s": dt, "particles": n}, err, "K",
                             wall, False))  # fmt: skip
    return rows


def case_hydrostatic(device: str) -> list[Row]:
    import warp as wp

    rows = []
    for s, dt in ((0.005, 0.001), (0.005, 0.002), (0.005, 0.0005), (0.004, 0.001)):
        scene, liq = _liquid(SCENES / "hydrostatic.toml", [f"liquid.particle_spacing_m={s}"], device)
        n = liq.initial_count
        g = abs(scene.config.domain.gravity_m_s2[2])
        steps, settle = round(0.25 / dt), round(0.1 / dt)  # average over 0.1-0.25 s, as the test does
        p_sum, x_sum = np.zeros(n), np.zeros((n, 3))
        x0 = liq.particle_x.numpy()[:n].astype(np.float64)
        lo, hi = x0.min(0) - liq.wall_clearance, x0.max(0) + liq.wall_clearance  # the tank's inner faces
        wall = 0.0
        for k in range(steps):
            t0 = time.perf_counter()
            liq.step(dt)
            wp.synchronize_device(device)
            wall += time.perf_counter() - t0
            if k >= settle:
                p_sum += liq.particle_pressure.numpy()[:n]
                x_sum += liq.particle_x.numpy()[:n]
        p, x = p_sum / (steps - settle), x_sum / (steps - settle)
        z, depth = x[:, 2], x[:, 2].max() - x[:, 2]
        to_wall = np.minimum(x[:, :2] - lo[:2], hi[:2] - x[:, :2]).min(axis=1)
        # the interior columns, out of the walls' reach (h = 2 s), as the test: the first layer at a wall
        # carries ~1.55 rho0 g depth (Akinci's single boundary term, docs/physics.md departure 16)
        sel = (depth > 1.5 * s) & (z > 2.0 * s) & (to_wall > 2.5 * s)
        slope = np.polyfit(depth[sel], p[sel], 1)[0]
        err = float(abs(slope / (liq.liquid_density * g) - 1.0))
        rows.append(_row("hydrostatic", {"spacing_mm": 1e3 * s, "dt_s": dt, "particles": n}, err, "relative",
                         wall, (s, dt) == (0.005, 0.001)))  # fmt: skip
    return rows


def case_dam_break(device: str) -> list[Row]:
    import xarray as xr

    from hpcevap.config import load_scene
    from hpcevap.model import Model
    from hpcevap.simulation import Simulation
    from hpcevap.validation.martin_moyce import SCENE, front_error

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for s, dt in ((0.005, 0.0005), (0.005, 0.00025), (0.0035, 0.0005)):
            over = [f"liquid.particle_spacing_m={s}", f"time.dt_s={dt}", "output.diagnostics_every_steps=5"]
            scene = load_scene(SCENE, over)
            out = Path(tmp) / f"dam_{s}_{dt}"
            sim = Simulation(Model.from_scene(scene, device), out)
            t0 = time.perf_counter()
            sim.run()
            wall = time.perf_counter() - t0
            ds = xr.open_dataset(out / "diagnostics.nc", decode_times=False)
            g = abs(scene.config.domain.gravity_m_s2[2])
            err = front_error(ds["time"].values, ds["front_position"].values, g)["rms_rel_error"]
            n = int(ds["particle_count"].values[0])
            ds.close()
            setting = {"spacing_mm": 1e3 * s, "dt_max_s": dt, "particles": n, "steps": sim.step_count}
            rows.append(_row("dam_break", setting, err, "relative", wall, (s, dt) == (0.005, 0.0005)))
    return rows


SPH_WORKER = """
import json, sys, time
import pysplishsplash as sph
scene, stop, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
base = sph.Exec.SimulatorBase()
base.init(sceneFile=scene, useCache=False, outputDir=out, initialPause=False, useGui=False, stopAt=stop)
base.initSimulation()
tm = sph.TimeManager.getCurrent()
t0 = time.perf_counter()
base.runSimulation()
wall = time.perf_counter() - t0
n = sph.Simulation.getCurrent().getFluidModel(0).numActiveParticles()
steps = round(tm.getTime() / tm.getTimeStepSize())
print("RESULT " + json.dumps({"particles": n, "steps": steps, "wall_s": wall}))
"""


def _splishsplash_run(spacing: float, dt: float, stop: float, tmp: Path) -> dict[str, Any]:
    """SPlisHSPlasH's PCISPH on the dam break (same column and tank, Akinci 2012 boundary particles, fixed
    dt, one OpenMP thread) in a subprocess: its bundled libGLdispatch crashes at import next to the
    system's libGLX unless the system's is preloaded, which must be set before the process starts."""
    import importlib.util
    import os
    import subprocess

    if importlib.util.find_spec("pysplishsplash") is None:
        raise RuntimeError("--splishsplash needs `pip install pysplishsplash`")
    box = Path(sys.prefix) / "bin" / "data" / "models" / "UnitBox.obj"  # the wheel's data files
    scene = {
        "Configuration": {
            "particleRadius": spacing / 2, "simulationMethod": 1, "gravitation": [0.0, 0.0, -9.81],
            "timeStepSize": dt, "cflMethod": 0, "numberOfStepsPerRenderUpdate": 1,
            "boundaryHandlingMethod": 0,
            "enableVTKExport": False, "enablePartioExport": False, "enableStateExport": False,
            "maxError": 1.0, "maxIterations": 50, "minIterations": 3,  # percent: hpcevap's 0.01, 3 to 50
        },
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1, "viscosity": 1.0e-6}],
        "RigidBodies": [{
            "geometryFile": str(box), "translation": [0.15, 0.013, 0.075], "scale": [0.3, 0.026, 0.15],
            "isDynamic": False, "isWall": True, "mapInvert": True, "mapThickness": 0.0,
            "mapResolution": [30, 5, 15],
        }],
        "FluidBlocks": [{"denseMode": 0, "start": [0.0, 0.0, 0.0], "end": [0.05, 0.026, 0.1]}],
    }  # fmt: skip
    path = tmp / "dam_break_splishsplash.json"
    path.write_text(json.dumps(scene))
    env = dict(os.environ, OMP_NUM_THREADS="1")
    glvnd = Path("/lib/x86_64-linux-gnu/libGLdispatch.so.0")
    if glvnd.is_file():
        env["LD_PRELOAD"] = str(glvnd)
    cmd = [sys.executable, "-c", SPH_WORKER, str(path), str(stop), str(tmp / "splishsplash_out")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
    lines = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"SPlisHSPlasH run failed (exit {proc.returncode}): {proc.stderr[-500:]}")
    return json.loads(lines[-1][len("RESULT ") :])


def sph_cost(device: str, spacing: float = 0.005, dt: float = 0.00025) -> list[dict[str, Any]]:
    """Liquid cost per particle-step on the dam break, hpcevap and SPlisHSPlasH PCISPH in one call: the same
    column (684 particles at 5 mm), tank and fixed dt; the difference of a 100- and a 300-step run, so that
    set-up and compilation drop out."""
    import warp as wp

    from hpcevap.config import load_scene
    from hpcevap.coupled import SolverCoupled
    from hpcevap.model import Model
    from hpcevap.validation.martin_moyce import SCENE

    over = [f"liquid.particle_spacing_m={spacing}", f"time.dt_s={dt}", "time.adaptive=false"]
    model = Model.from_scene(load_scene(SCENE, over), device)
    solver = SolverCoupled(model)
    walls = []
    for steps in (100, 200):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        for _ in range(steps):
            solver.step(dt)
        wp.synchronize_device(device)
        walls.append(time.perf_counter() - t0)
    n = int(model.liquid.particle_active.numpy().sum())
    ours = {"code": "hpcevap (Warp CPU, 1 thread)", "particles": n, "steps": 200, "wall_s": walls[1]}
    with tempfile.TemporaryDirectory() as tmp:
        a = _splishsplash_run(spacing, dt, 100 * dt, Path(tmp))
        b = _splishsplash_run(spacing, dt, 300 * dt, Path(tmp))
    theirs = {"code": "SPlisHSPlasH 2.19 PCISPH (1 OpenMP thread)", "particles": b["particles"],
              "steps": b["steps"] - a["steps"], "wall_s": b["wall_s"] - a["wall_s"]}  # fmt: skip
    rows = [ours, theirs]
    for r in rows:
        r["us_per_particle_step"] = 1e6 * r["wall_s"] / (r["particles"] * r["steps"])
        r.update(spacing_m=spacing, dt_s=dt, device=device)
    return rows


MULTI_RATE_REFERENCE = {"dt_s": 0.0001, "update_dt_ms": None}
"""The multi-rate case's reference: the drop every step at a quarter of the shipped run's dt."""


def case_multi_rate(device: str) -> list[Row]:
    """The drop on the hot plate (drop_notex at test resolution, 142 particles, 16^3 cells) for 1 s: the
    evaporated mass against a run at a quarter of the dt with the air every step, for the liquid's dt and
    the air's update interval (``air.update_dt_s``)."""
    import xarray as xr

    from hpcevap.config import load_scene
    from hpcevap.model import Model
    from hpcevap.simulation import Simulation

    settings = [MULTI_RATE_REFERENCE] + [
        {"dt_s": dt, "update_dt_ms": u}
        for dt, u in ((0.004, None), (0.004, 2), (0.004, 4), (0.0002, None), (0.0002, 2))
    ]
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, setting in enumerate(settings):
            over = ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001", "time.stop_time_s=1.0",
                    f"time.dt_s={setting['dt_s']}", "output.diagnostics_every_steps=1000000"]  # fmt: skip
            if setting["update_dt_ms"] is not None:
                over.append(f"air.update_dt_s={1e-3 * setting['update_dt_ms']}")
            out = Path(tmp) / f"run{k}"
            sim = Simulation(Model.from_scene(load_scene(SCENES / "drop_notex.toml", over), device), out)
            t0 = time.perf_counter()
            sim.run()
            wall = time.perf_counter() - t0
            with xr.open_dataset(out / "diagnostics.nc", decode_times=False) as ds:
                m = ds["liquid_mass"].values
                runs.append((setting, float(m[0] - m[-1]), wall, sim.step_count))
    reference = runs[0][1]
    return [
        _row(
            "multi_rate",
            {"dt_max_s": st["dt_s"], "air_update_ms": st["update_dt_ms"] or "every step", "steps": n},
            abs(e / reference - 1.0),
            "relative",
            wall,
            st == {"dt_s": 0.004, "update_dt_ms": None},
        )  # fmt: skip
        for st, e, wall, n in runs[1:]
    ]


CASES: dict[str, Callable[[str], list[Row]]] = {
    "saturation": case_saturation,
    "diffusion": case_diffusion,
    "liquid_heat": case_liquid_heat,
    "hydrostatic": case_hydrostatic,
    "dam_break": case_dam_break,
    "multi_rate": case_multi_rate,
}


def markdown(rows: list[Row]) -> str:
    lines = ["| case | setting | error | run time [s] | shipped |", "|---|---|---|---|---|"]
    for r in rows:
        setting = ", ".join(f"{k} {v}" for k, v in r["setting"].items())
        unit = "" if r["error_unit"] == "relative" else f" {r['error_unit']}"
        lines.append(f"| {r['case']} | {setting} | {r['error']:.3g}{unit} | {r['wall_s']:.3g} | "
                     f"{'yes' if r['shipped'] else ''} |")  # fmt: skip
    return "\n".join(lines)


def plot(rows: list[Row], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r["case"] for r in rows))
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.8), constrained_layout=True)
    for ax, case in zip(np.atleast_1d(axes), cases, strict=True):
        sel = [r for r in rows if r["case"] == case]
        for r in sel:
            ax.loglog(r["wall_s"], r["error"], "o", color="C0")
            label = ", ".join(str(v) for k, v in r["setting"].items() if k not in ("particles", "steps"))
            ax.annotate(
                label, (r["wall_s"], r["error"]), fontsize=6, xytext=(3, 3), textcoords="offset points"
            )
            if r["shipped"]:
                ax.loglog(r["wall_s"], r["error"], "o", ms=12, mfc="none", color="C3")
        unit = sel[0]["error_unit"]
        ax.set(title=case, xlabel="run time [s]", ylabel=f"error ({unit})")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m postprocess.pareto", description=__doc__.split("\n")[0])
    p.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    p.add_argument(
        "--splishsplash", action="store_true", help="also the dam-break cost per particle-step against it"
    )
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", type=Path, default=Path("docs/pareto"))
    args = p.parse_args(argv)
    from hpcevap.model import resolve_device

    device = resolve_device(args.device)
    args.out.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []
    for case in args.cases:
        t0 = time.perf_counter()
        new = CASES[case](device)
        rows += new
        print(f"{case}: {len(new)} runs in {time.perf_counter() - t0:.0f} s", flush=True)
    for r in rows:
        r["device"] = device
    (args.out / "pareto.json").write_text(json.dumps(rows, indent=2))
    (args.out / "pareto.md").write_text(markdown(rows) + "\n")
    plot(rows, args.out / "pareto.png")
    text = markdown(rows)
    if args.splishsplash:
        cost = sph_cost(device)
        (args.out / "splishsplash.json").write_text(json.dumps(cost, indent=2))
        text += "\n\n| code | particles | steps | wall [s] | us per particle-step |\n|---|---|---|---|---|\n"
        text += "\n".join(f"| {r['code']} | {r['particles']} | {r['steps']} | {r['wall_s']:.3g} | "
                          f"{r['us_per_particle_step']:.3g} |" for r in cost)  # fmt: skip
        (args.out / "pareto.md").write_text(text + "\n")
    print(text)
    print(f"wrote {args.out / 'pareto.json'}, pareto.md, pareto.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
