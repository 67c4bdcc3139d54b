"""``hpcevap bench``: time per step of scenes, by the paper's Table 1 columns, beside Table 1.

    hpcevap bench [SCENE ...] [--device D] [--steps N] [--warmup W] [--set KEY=VALUE ...] [--out FILE]
                  [--dt DT] [--profile N]

SCENE is a scene file or the name of a shipped scene (``configs/scenes/NAME.toml``); none = the five paper
scenes. Per scene:

1. W warm-up steps (kernel compilation, graph capture; the adaptive dt is updated before each, as a run
   does), then the dt is held fixed;
2. N steps as a run takes them (one CUDA graph replay each on CUDA), each synchronised: median and fastest
   ms per step, and after each (outside the timed interval) the iterations of the pressure PCG, the
   scalar-advection sub-steps and the PCISPH iterations;
3. the phases: on CUDA the step is captured once more with a timing event recorded on the stream wherever
   the Table 1 column changes (``PhaseClock``), and that graph is replayed min(N, 10) times; a column's time
   is the sum of its event intervals inside one replay (median over replays). An event cannot be recorded
   inside a conditional node (a ``wp.capture_while`` / ``capture_if`` body), so such a loop counts to the
   column that was running when it started. On the CPU (no events) the clock synchronises and reads the
   wall clock at each column change instead; the record says which (``phase_method``);
4. one step without a graph counts the kernel launches (every iteration of every device-side loop counted);
5. with ``--profile N`` (CUDA), N more steps as a run takes them under Warp's CUDA activity timing: GPU time
   and launches per kernel per step.

With ``air.update_dt_s`` (the air advanced once every ``air_steps_per_update`` steps) each of these is over
whole cycles and per step is the cycle's mean.

Columns (paper Table 1): Ptcl = the liquid (SPH, its own neighbour search included), Grid = the air grid,
Neigh = the coupling's neighbour search, Heat = heat transfer and interpolation (exchange and texel
temperatures), Eva = evaporation and condensation (particles and textures). The paper's numbers are for a
GeForce GTX Titan (C++/CUDA 8).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

COLUMNS = ("Ptcl", "Grid", "Neigh", "Heat", "Eva")
PAPER_SCENES = ("drop_notex", "drop", "sca_logo_tex", "sca_logo", "glass")
PAPER_TABLE_1: dict[str, dict[str, Any]] = {
    "drop_notex": {"row": "Drop (no tex)", "Ptcl": 18, "Grid": 65, "Neigh": 2, "Heat": 6, "Eva": 1,
                   "dt_ms": 4},
    "drop": {"row": "Drop", "Ptcl": 18, "Grid": 65, "Neigh": 11, "Heat": 6, "Eva": 26, "dt_ms": 4},
    "sca_logo_tex": {"row": "SCA Logo Tex", "Ptcl": None, "Grid": 60, "Neigh": None, "Heat": 16, "Eva": 15,
                     "dt_ms": 5},
    "sca_logo": {"row": "SCA Logo", "Ptcl": 13, "Grid": 60, "Neigh": 8, "Heat": 17, "Eva": 31, "dt_ms": 5},
    "glass": {"row": "Glass", "Ptcl": 210, "Grid": 31, "Neigh": 32, "Heat": 23, "Eva": 40, "dt_ms": 2},
}  # fmt: skip
"""Hochstetter & Kolb 2017, Table 1: ms per step by phase on a GeForce GTX Titan ('-' = None), and dtau."""

SCENES_DIR = Path(__file__).resolve().parents[1] / "configs" / "scenes"


def paper_step_ms(name: str) -> float | None:
    row = PAPER_TABLE_1.get(name)
    return None if row is None else float(sum(row[c] or 0 for c in COLUMNS))


def column_of(phase: str) -> str:
    """Table 1 column of a launcher phase (``"air.project"`` -> ``"Grid"``)."""
    system = phase.split(".", 1)[0]
    if system == "liquid":
        return "Ptcl"
    if system == "air":
        return "Grid"
    if phase == "exchange.neighbors":
        return "Neigh"
    if phase in ("exchange.heat", "surface.temperature"):
        return "Heat"
    if system in ("exchange", "surface", "fog"):  # fog: bulk condensation/evaporation of the air's vapour
        return "Eva"
    return "other"


class PhaseClock:
    """Marks where the Table 1 column changes inside a step (``KernelLauncher.on_launch``).

    CUDA: a timing event recorded on the device's stream (inside a graph capture an event record node) at
    each change, from a pool made beforehand; changes inside a conditional body are not marked (CUDA allows
    no event node there). CPU: the device is synchronised and the wall clock read at each change."""

    def __init__(self, device: Any, capacity: int = 512) -> None:
        import warp as wp

        self.wp = wp
        self.device = device
        self.cuda = bool(device.is_cuda)
        self.pool = [wp.Event(device, enable_timing=True) for _ in range(capacity)] if self.cuda else []
        self.marks: list[tuple[str, Any]] = []
        self.current: str | None = None
        self.top: int | None = None  # handle of the graph being captured at the top level

    def start(self) -> None:
        self.marks.clear()
        self.current = None
        self.top = None
        if self.cuda and self.device.captures.get(self.device.stream) is not None:
            # Learn the top-level graph's handle by pausing and resuming the capture, as wp.capture_while
            # does around its body (these two are not exported by warp 1.19, the pinned version).
            from warp._src.context import capture_pause, capture_resume

            g = capture_pause(device=self.device)
            self.top = g.graph.value
            capture_resume(g, device=self.device)
        self._mark("start")

    def _top_level(self) -> bool:
        if not self.cuda or self.top is None:
            return True
        cap = self.device.captures.get(self.device.stream)
        return cap is not None and cap.graph is not None and cap.graph.value == self.top

    def _mark(self, column: str) -> None:
        if self.cuda:
            if len(self.marks) >= len(self.pool):
                return  # pool spent: the rest counts to the last column marked
            event = self.pool[len(self.marks)]
            self.device.stream.record_event(event)
            self.marks.append((column, event))
        else:
            self.wp.synchronize_device(self.device)
            self.marks.append((column, time.perf_counter()))

    def __call__(self, phase: str) -> None:
        column = column_of(phase)
        if column != self.current and self._top_level():
            self.current = column
            self._mark(column)

    def stop(self) -> None:
        self._mark("end")

    def columns_ms(self) -> dict[str, float]:
        """Milliseconds per column of the step just run (after synchronising)."""
        self.wp.synchronize_device(self.device)
        out: dict[str, float] = {}
        for i, ((column, a), (_, b)) in enumerate(zip(self.marks[:-1], self.marks[1:], strict=True)):
            if i == 0:  # before the first launch: host work of the first column's system
                column = self.marks[1][0] if self.marks[1][0] != "end" else "other"
            ms = self.wp.get_event_elapsed_time(a, b, False) if self.cuda else 1e3 * (b - a)
            out[column] = out.get(column, 0.0) + ms
        return out

    def total_ms(self) -> float:
        (_, a), (_, b) = self.marks[0], self.marks[-1]
        return self.wp.get_event_elapsed_time(a, b, False) if self.cuda else 1e3 * (b - a)


def resolve_scene(name: str) -> Path:
    path = Path(name)
    if path.suffix == ".toml" or path.exists():
        return path
    return SCENES_DIR / f"{name}.toml"


def commit() -> str:
    try:
        root = Path(__file__).resolve().parents[1]
        run = lambda *a: subprocess.run(  # noqa: E731
            ["git", "-C", str(root), *a], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        rev = run("rev-parse", "--short", "HEAD")
        return rev + ("-dirty" if run("status", "--porcelain", "--untracked-files=no") else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _stable_dt(model: Any) -> float:
    """The dt a run would take now (Simulation._update_dt's rule)."""
    from hpcevap.simulation import quantised_dt

    dt_s = model.scene.config.time.dt_s
    bounds = [b for s in model.systems if (b := s.max_stable_dt()) is not None]
    bound = min([dt_s, *bounds])
    return quantised_dt(dt_s, bound) if bound > 0.0 and math.isfinite(bound) else dt_s


def _iterations(model: Any) -> dict[str, int]:
    """Iterations of the iterative solvers in the last step (host reads, outside timed intervals)."""
    out: dict[str, int] = {}
    air, liquid = model.air, model.liquid
    if air is not None:
        if air.cfg.solve_flow:
            out["pressure_pcg"] = air.pressure_solver.last()[0]
        out["advection_substeps"] = air.advection.last()[0]
        if air.cfg.thermal_diffusivity_m2_s > 0.0:
            out["heat_diffusion_pcg"] = air.advection.diffusion_iterations(air.last_dt)
    if liquid is not None and getattr(liquid, "capacity", 0) > 0:
        from hpcevap.liquid import pcisph

        out["pcisph"] = int(liquid.solver_state.numpy()[pcisph.ITERATIONS])
    return out


def _summary(samples: list[dict[str, int]]) -> dict[str, dict[str, float]]:
    keys = sorted({k for s in samples for k in s})
    return {
        k: {
            "median": float(statistics.median(v)),
            "min": float(min(v)),
            "max": float(max(v)),
        }
        for k in keys
        if (v := [s[k] for s in samples if k in s])
    }


def time_scene(
    scene_path: Path,
    overrides: list[str],
    device: str = "best",
    steps: int = 30,
    warmup: int = 10,
    dt: float | None = None,
    phase_steps: int = 10,
    profile: int = 0,
) -> dict[str, Any]:
    """Bench one scene (module docstring); returns the record written to ``--out``."""
    import warp as wp

    from hpcevap.config import load_scene
    from hpcevap.coupled import SolverCoupled
    from hpcevap.model import Model, resolve_device

    scene = load_scene(scene_path, overrides)
    device = resolve_device(device)
    cfg = scene.config
    t0 = time.perf_counter()
    model = Model.from_scene(scene, device)
    setup_s = time.perf_counter() - t0
    dev = model.launcher.device
    solver = SolverCoupled(model)
    adaptive = dt is None and (cfg.time.adaptive if cfg.time.adaptive is not None else cfg.liquid is not None)
    step_dt = cfg.time.dt_s if dt is None else dt
    t0 = time.perf_counter()
    for _ in range(warmup):
        if adaptive:
            step_dt = _stable_dt(model)
        solver.step(step_dt)
    wp.synchronize_device(dev)
    warmup_s = time.perf_counter() - t0

    # With ``air.update_dt_s`` the air advances once every `cycle` steps: the timing starts where a cycle
    # does and takes whole cycles, a step's time being its cycle's mean (the median of these).
    air = model.air
    cycle = air.cycle.steps_per_update(step_dt) if air is not None else 1
    while air is not None and air.cycle.pending:
        solver.step(step_dt)
    per_step, iterations = [], []
    for _ in range(cycle * math.ceil(steps / cycle)):
        t = time.perf_counter()
        solver.step(step_dt)
        wp.synchronize_device(dev)
        per_step.append(time.perf_counter() - t)
        iterations.append(_iterations(model))
    per_step = [sum(per_step[i : i + cycle]) / cycle for i in range(0, len(per_step), cycle)]
    plans = [solver.plan(step_dt) for _ in range(cycle)]  # one whole cycle, ending where it began

    def step_systems() -> None:  # one cycle of SolverCoupled's steps without its graph
        for advances in plans:
            solver.run_planned(advances)

    clock = PhaseClock(dev)
    model.launcher.on_launch = clock
    columns: dict[str, list[float]] = {}
    phased_totals = []
    method = "cuda events in graph" if clock.cuda else "cpu wall clock, synchronised at each column change"
    graph = None
    if clock.cuda and solver.use_graph:
        try:
            with wp.ScopedCapture(device=dev) as capture:
                clock.start()
                step_systems()
                clock.stop()
            graph = capture.graph
        except Exception as exc:  # noqa: BLE001 - any failure of the timed capture: steps without a graph
            graph = None
            method = f"cuda events, steps without a graph (capture with events failed: {exc})"
    elif clock.cuda:
        method = "cuda events, steps without a graph"
    for _ in range(max(1, min(steps, phase_steps))):
        if graph is not None:
            wp.capture_launch(graph)
        else:
            clock.start()
            step_systems()
            clock.stop()
        for column, ms in clock.columns_ms().items():
            columns.setdefault(column, []).append(ms / cycle)
        phased_totals.append(clock.total_ms() / cycle)
    model.launcher.on_launch = None

    before = sum(model.launcher.counts.values())
    step_systems()  # no graph: every launch of every loop iteration is counted
    wp.synchronize_device(dev)
    launches = sum(model.launcher.counts.values()) - before
    launches = launches / cycle if cycle > 1 else launches

    kernels = _profile(solver, step_dt, profile * cycle) if profile > 0 and clock.cuda else None

    name = cfg.name
    paper = PAPER_TABLE_1.get(name)
    median_ms = 1e3 * statistics.median(per_step)
    return {
        "scene": name,
        "scene_file": str(scene_path),
        "overrides": overrides,
        "device": device,
        "device_name": dev.name,
        "warp": wp.config.version,
        "commit": commit(),
        "graph": solver.use_graph,
        "setup_s": setup_s,
        "warmup_steps": warmup,
        "warmup_s": warmup_s,
        "steps": len(per_step) * cycle,
        "dt_s": step_dt,
        "air_steps_per_update": cycle,
        "step_ms_median": median_ms,
        "step_ms_min": 1e3 * min(per_step),
        "step_ms_max": 1e3 * max(per_step),
        "phase_method": method,
        "phase_steps": len(phased_totals),
        "phase_ms_median": {c: statistics.median(v) for c, v in columns.items()},
        "phased_step_ms_median": statistics.median(phased_totals),
        "iterations": _summary(iterations),
        "launches_per_step": launches,
        "kernel_profile": kernels,
        "air_cells": list(model.air.shape) if model.air is not None else None,
        "liquid_particles": (
            int(model.liquid.particle_active.numpy().sum()) if model.liquid is not None else None
        ),
        "rigid_particles": getattr(model.rigids, "count", None),
        "texels": getattr(model.surface, "count", None),
        "paper": paper,
        "paper_step_ms": paper_step_ms(name),
        "speedup": (paper_step_ms(name) / median_ms) if paper is not None else None,
    }


def _profile(solver: Any, dt: float, steps: int) -> list[dict[str, Any]]:
    """GPU time per kernel per step over ``steps`` steps as a run takes them (Warp's CUDA activity timing),
    largest first."""
    import warp as wp

    # Warp's activity timing records no kernel of a replayed graph (an empty profile on an H200, warp 1.19):
    # the profiled steps launch their kernels one by one. A kernel's GPU time is the same either way; the
    # launch gaps a graph removes are not part of it.
    use_graph = solver.use_graph
    solver.use_graph = False
    try:
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
        for _ in range(steps):
            solver.step(dt)
        results = wp.timing_end()
    except Exception as exc:  # activity timing unavailable here: the rest of the record still stands
        print(f"bench: --profile failed: {exc}", file=sys.stderr)
        return []
    finally:
        solver.use_graph = use_graph
    total: dict[str, list[float]] = {}
    for r in results:
        entry = total.setdefault(r.name, [0.0, 0.0])
        entry[0] += r.elapsed / steps
        entry[1] += 1.0 / steps
    rows = [{"kernel": k, "ms_per_step": v[0], "launches_per_step": v[1]} for k, v in total.items()]
    return sorted(rows, key=lambda row: -row["ms_per_step"])


def _fmt(v: float | None, width: int = 7, digits: int = 2) -> str:
    return f"{'-':>{width}}" if v is None else f"{v:{width}.{digits}f}"


def table_header() -> list[str]:
    """The two heading lines of ``table``."""
    head = f"{'scene':14s} {'dt[ms]':>7s} {'step[ms]':>9s} " + " ".join(f"{c:>15s}" for c in COLUMNS)
    return [
        head + f" {'paper step':>10s} {'paper dt':>8s} {'speed-up':>8s}",
        f"{'':14s} {'':7s} {'median':>9s} " + " ".join(f"{'ours / paper':>15s}" for _ in COLUMNS),
    ]


def table_row(r: dict[str, Any]) -> str:
    """One scene's line of ``table``: ours / paper per column, step, dt and the speed-up."""
    paper = r["paper"] or {}
    cells = []
    for c in COLUMNS:
        ours = r["phase_ms_median"].get(c)
        ref = paper.get(c)
        cells.append(f"{_fmt(ours, 7, 3)} /{_fmt(ref, 6, 0)}")
    return (
        f"{r['scene']:14s} {1e3 * r['dt_s']:7.3f} {r['step_ms_median']:9.3f} "
        + " ".join(cells)
        + f" {_fmt(r['paper_step_ms'], 10, 0)} {_fmt(paper.get('dt_ms'), 8, 0)}"
        + f" {_fmt(r['speedup'], 7, 1)}{'x' if r['speedup'] else ' '}"
    )


def table_footer(records: list[dict[str, Any]]) -> list[str]:
    """The lines under the rows: device and commit, then per scene launches, iterations and counts."""
    r0 = records[0] if records else {}
    lines = [
        f"device {r0.get('device_name')} ({r0.get('device')}), warp {r0.get('warp')}, "
        f"commit {r0.get('commit')}; paper: GeForce GTX Titan. Phases: " + str(r0.get("phase_method"))
    ]
    for r in records:
        its = ", ".join(f"{k} {v['median']:.0f} (max {v['max']:.0f})" for k, v in r["iterations"].items())
        other = r["phase_ms_median"].get("other")
        lines.append(
            f"  {r['scene']}: {r['launches_per_step']} launches/step; iterations per step: {its}; "
            f"fastest step {r['step_ms_min']:.3f} ms; phased step {r['phased_step_ms_median']:.3f} ms"
            + (f"; other {other:.3f} ms" if other is not None else "")
            + f"; cells {r['air_cells']}, particles {r['liquid_particles']}, rigid {r['rigid_particles']},"
            f" texels {r['texels']}"
        )
    return lines


def table(records: list[dict[str, Any]]) -> str:
    """The records beside Table 1: the header, one row per scene, then the footer."""
    return "\n".join([*table_header(), *(table_row(r) for r in records), *table_footer(records)])


def add_parser(sub: Any) -> Callable[[argparse.Namespace], int]:
    """The ``bench`` subcommand on ``hpcevap``'s subparsers; returns its command function."""
    p = sub.add_parser(
        "bench", help="time scenes beside the paper's Table 1", description=__doc__.split("\n")[0]
    )
    p.add_argument(
        "scenes", nargs="*", metavar="SCENE", help="scene file or shipped name (default: the paper scenes)"
    )
    p.add_argument("--device", default="best", help="cpu, cuda, cuda:N or best (default: best present)")
    p.add_argument("--steps", type=int, default=30, help="timed steps per scene (default 30)")
    p.add_argument("--warmup", type=int, default=10, help="untimed steps first (default 10)")
    p.add_argument("--dt", type=float, help="fixed dt [s] (default: the dt a run takes)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument(
        "--out",
        type=Path,
        help="write the records (rewritten after each scene): NetCDF if FILE ends in .nc, else JSON",
    )
    p.add_argument(
        "--profile", type=int, default=0, metavar="N", help="CUDA only: GPU time per kernel over N more steps"
    )
    return command


def command(args: argparse.Namespace) -> int:
    from hpcevap.errors import UserInputError

    if args.steps < 1 or args.warmup < 0:
        raise UserInputError("bench: --steps must be >= 1 and --warmup >= 0")
    names = args.scenes or list(PAPER_SCENES)
    paths = [resolve_scene(n) for n in names]
    for n, path in zip(names, paths, strict=True):
        if not path.is_file():
            shipped = ", ".join(sorted(p.stem for p in SCENES_DIR.glob("*.toml")))
            raise UserInputError(f"bench: scene {n!r} not found; allowed: a scene file or one of {shipped}")
    records = []
    for path in paths:
        a = args
        rec = time_scene(path, a.overrides, a.device, a.steps, a.warmup, a.dt, profile=a.profile)
        if not records:  # once, above the first row (after the first scene was accepted)
            print("\n".join(table_header()), flush=True)
        records.append(rec)
        print(table_row(rec), flush=True)  # each row as its scene finishes
        for row in (rec["kernel_profile"] or [])[:25]:
            print(f"    {row['ms_per_step']:8.3f} ms {row['launches_per_step']:7.1f}x  {row['kernel']}")
        if args.out is not None:  # after each scene: a later scene's failure keeps the finished ones
            write_records(records, args.out)
    print("\n".join(table_footer(records)))
    return 0


def write_records(records: list[dict[str, Any]], out: Path) -> None:
    """The records as NetCDF (``bench_dataset``) if ``out`` ends in ``.nc``, else as JSON; atomically
    (``hpcevap.output.atomic``): a reader or a killed run sees the previous file or the new one."""
    from hpcevap.output.atomic import write_bytes, write_text

    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".nc":
        from postprocess.ncfile import netcdf4_bytes

        ds = bench_dataset(records)
        counts = [v for v in ds.data_vars if ds[v].dtype.kind == "i"]
        encoding = {str(v): {"_FillValue": None} for v in ds.variables if ds[v].dtype.kind == "f"}
        encoding.update({str(v): {"_FillValue": MISSING_COUNT} for v in counts})
        write_bytes(out, netcdf4_bytes(ds, encoding))
    else:
        write_text(out, json.dumps(records, indent=2))


MISSING_COUNT = -1
"""A count the scene does not have (no liquid, no texels) in the NetCDF record: its ``_FillValue``."""


def bench_dataset(records: list[dict[str, Any]]) -> Any:
    """The records as one CF dataset over ``scene`` (and ``column``, ``solver``, ``kernel``): per scene the
    step times, the Table 1 columns ours and the paper's, the iterations of each iterative solver, the
    launches, the GPU time per kernel (with ``--profile``), and what was run (device, commit, counts).
    NaN where a scene has no such value (a column it does not use, a solver it does not run)."""
    import numpy as np
    import xarray as xr

    from hpcevap.output.netcdf import provenance_attributes

    scenes = [r["scene"] for r in records]
    solvers = sorted({k for r in records for k in r["iterations"]})
    kernels = sorted({row["kernel"] for r in records for row in (r["kernel_profile"] or [])})

    def per_scene(key: str, units: str, long_name: str, kind: str = "f") -> xr.DataArray:
        missing = np.nan if kind == "f" else MISSING_COUNT
        values = [missing if r[key] is None else r[key] for r in records]
        dtype = np.float64 if kind == "f" else np.int64
        attrs = {"units": units, "long_name": long_name}
        return xr.DataArray(np.array(values, dtype=dtype), dims=("scene",), attrs=attrs)

    def table(get: Callable[[dict[str, Any], str], Any], names: list[str]) -> np.ndarray:
        return np.array(
            [[np.nan if get(r, n) is None else float(get(r, n)) for n in names] for r in records],
            dtype=np.float64,
        ).reshape(len(records), len(names))

    def paper_cell(r: dict[str, Any], c: str) -> Any:
        return (r["paper"] or {}).get(c)

    def iterations(stat: str) -> Callable[[dict[str, Any], str], Any]:
        return lambda r, n: r["iterations"].get(n, {}).get(stat)

    def kernel_ms(r: dict[str, Any], k: str) -> Any:
        return next((row["ms_per_step"] for row in (r["kernel_profile"] or []) if row["kernel"] == k), None)

    ms = {"units": "ms"}
    data = {
        "step_ms_median": per_scene("step_ms_median", "ms", "median wall time per step"),
        "step_ms_min": per_scene("step_ms_min", "ms", "fastest step"),
        "step_ms_max": per_scene("step_ms_max", "ms", "slowest step"),
        "phased_step_ms_median": per_scene(
            "phased_step_ms_median", "ms", "median step in the timed-by-column replay"
        ),
        "phase_ms_median": xr.DataArray(
            table(lambda r, c: r["phase_ms_median"].get(c), list(COLUMNS)),
            dims=("scene", "column"),
            attrs={**ms, "long_name": "median time per step in each Table 1 column"},
        ),
        "paper_phase_ms": xr.DataArray(
            table(paper_cell, list(COLUMNS)),
            dims=("scene", "column"),
            attrs={**ms, "long_name": "Hochstetter & Kolb 2017 Table 1, GeForce GTX Titan"},
        ),
        "paper_step_ms": per_scene("paper_step_ms", "ms", "Table 1's step (sum of its columns)"),
        "paper_dt_s": xr.DataArray(
            np.array([np.nan if r["paper"] is None else 1e-3 * r["paper"]["dt_ms"] for r in records]),
            dims=("scene",),
            attrs={"units": "s", "long_name": "Table 1's time step"},
        ),
        "speedup": per_scene("speedup", "1", "paper_step_ms / step_ms_median"),
        "dt_s": per_scene("dt_s", "s", "time step of the timed steps"),
        "launches_per_step": per_scene("launches_per_step", "1", "kernel launches per step"),
        "air_steps_per_update": per_scene(
            "air_steps_per_update", "1", "coupled steps per air advance (air.update_dt_s)", "i"
        ),
        "steps": per_scene("steps", "1", "timed steps", "i"),
        "warmup_steps": per_scene("warmup_steps", "1", "untimed steps first", "i"),
        "setup_s": per_scene("setup_s", "s", "model set-up wall time"),
        "warmup_s": per_scene("warmup_s", "s", "warm-up wall time (compilation, capture)"),
        "liquid_particles": per_scene("liquid_particles", "1", "active liquid particles", "i"),
        "rigid_particles": per_scene("rigid_particles", "1", "rigid particles", "i"),
        "texels": per_scene("texels", "1", "water-mass texels", "i"),
    }
    for stat in ("median", "min", "max"):
        data[f"iterations_{stat}"] = xr.DataArray(
            table(iterations(stat), solvers),
            dims=("scene", "solver"),
            attrs={"units": "1", "long_name": f"{stat} iterations per step of each iterative solver"},
        )
    if kernels:
        data["kernel_ms_per_step"] = xr.DataArray(
            table(kernel_ms, kernels),
            dims=("scene", "kernel"),
            attrs={**ms, "long_name": "GPU time per step of each kernel (--profile, launched one by one)"},
        )
    cells = [r["air_cells"] or [MISSING_COUNT] * 3 for r in records]
    data["air_cells"] = xr.DataArray(
        np.array(cells, dtype=np.int64),
        dims=("scene", "axis"),
        attrs={"units": "1", "long_name": "air grid cells along x, y, z"},
    )
    for key in ("scene_file", "device", "device_name", "warp", "commit", "phase_method"):
        data[key] = xr.DataArray(np.array([str(r[key]) for r in records], dtype=object), dims=("scene",))
    data["overrides"] = xr.DataArray(
        np.array(["; ".join(r["overrides"]) for r in records], dtype=object), dims=("scene",)
    )
    coords = {
        "scene": np.array(scenes, dtype=object),
        "column": np.array(COLUMNS, dtype=object),
        "solver": np.array(solvers, dtype=object),
        "axis": np.array(["x", "y", "z"], dtype=object),
    }
    if kernels:
        coords["kernel"] = np.array(kernels, dtype=object)
    attrs = provenance_attributes(
        "hpcevap bench: time per step beside Hochstetter & Kolb 2017, Table 1", "bench"
    )
    attrs["paper_device"] = "GeForce GTX Titan"
    return xr.Dataset(data, coords=coords, attrs=attrs)


def main(argv: list[str] | None = None) -> int:
    from hpcevap.errors import UserInputError

    p = argparse.ArgumentParser(prog="hpcevap")
    sub = p.add_subparsers(dest="command", required=True)
    run = add_parser(sub)
    try:
        return run(p.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)]))
    except UserInputError as exc:
        print(f"hpcevap: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
