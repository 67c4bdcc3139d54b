"""Stability map (issue 11): a grid of small runs at the edges of the settings, each classified.

    hpcevap stress --out DIR [--size small|full] [--device D] [--steps N]
        [--timeout S] [--only FAMILY ...] [--recheck]

(also ``python -m hpcevap.validation.stress``).

Each case is one ``hpcevap run`` in a subprocess (the user's path: the CLI, its exit status and stderr), with
a wall-clock timeout, into ``DIR/runs/<case>``. Its outputs are then checked against the physics:

- no NaN or Inf in any diagnostic that was finite at the start;
- the water budget closed: |mass_error| <= ``BUDGET_TOL`` of the total water;
- no liquid particle outside the domain, on its box (where the safeguard clamps what left it), deeper than
  half a spacing inside a rigid or behind a plane past its slab (signed distances on the final checkpoint);
  the position safeguard acting in at most ``SAFEGUARD_RATE`` of particle-steps; no negative mass or vapour;
- every temperature (air cells, particles, rigids, texels) within [0 degC - 1 K, the scene's hottest
  temperature + 1 K]: nothing in the model heats above its hottest source, and evaporative cooling stops at
  the triple point;
- relative humidity at most 1 + ``RH_TOL`` (the air can hold no more; supersaturation must condense).

Classes: ``stable`` (exit 0, complete, every check holds), ``clear_abort`` (a non-zero exit with one line on
stderr naming the cause: a refused input, a divergence, a monitor), and the failures ``silent_nan``,
``wrong_complete`` (complete, but a check fails), ``hang`` (the timeout) and ``crash`` (a traceback or
several lines). Writes ``DIR/stress.json`` and ``DIR/stress_map.png``; exit status 1 if any case failed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"

BUDGET_TOL = 1.0e-9
"""Relative water budget closure (float64 bookkeeping closes to ~1e-15 per step; 1e-9 leaves room for
thousands of steps of rounding)."""
RH_TOL = 0.01
"""Relative humidity above 1 allowed by the discretisation (one step of vapour entering a saturated cell)."""
T_SLACK_K = 1.0
"""Slack of the temperature bounds [K]: float32 particle temperatures and one step's exchange."""
PENETRATION = 0.5
"""A particle whose centre lies deeper than this many liquid spacings inside a rigid went through it."""

SAFEGUARD_RATE = 0.01
"""Largest share of particle-steps in which the position safeguard may put a particle back out of a rigid or
into the domain: it is a net under the pressure boundary (0 in every adaptive-dt case of the map, under
0.1 % at a quarter of the default fixed dt); above 1 % the boundary no longer holds the liquid and the run
is garbage however finite it looks."""

FAILURES = ("silent_nan", "wrong_complete", "hang", "crash")
CLASSES = ("stable", "clear_abort", *FAILURES)

# Test resolutions of the scenes (their headers), so that every case is small.
RESOLUTION = {
    "drop_notex": ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001"],
    "drop": ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001", "surface.texel_size_m=0.002"],
    "drop_plate": ["liquid.particle_spacing_m=0.001"],
    "pool_box": ["air.cell_size_m=0.0125"],
    "humid_channel": [],
    "hydrostatic": [],
}
DEFAULT_DT = {"drop_notex": 0.004, "drop": 0.004, "drop_plate": 0.0002, "pool_box": 0.05,
              "humid_channel": 0.02, "hydrostatic": 0.001}  # fmt: skip
"""dt_s of each scene file (the axis is in multiples of it)."""


@dataclass
class Case:
    family: str
    """The axis of the map this case lies on (a row of the plot)."""
    scene: str
    label: str
    """The value on the axis, as the plot writes it."""
    overrides: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        def safe(text: str) -> str:
            return "".join(ch if ch.isalnum() or ch in ".-" else "_" for ch in text)

        return f"{safe(self.family)}__{safe(self.label)}"


def cases(size: str = "full") -> list[Case]:
    """The grid. ``small`` is the suite's subset: one case at each end of every axis, cheapest scenes."""
    out: list[Case] = []
    factors = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0]
    dt_scenes = ["drop_notex", "humid_channel", "pool_box", "hydrostatic"]
    for scene in dt_scenes:
        for f in factors:
            out.append(Case(f"dt {scene}", scene, f"{f:g}x", [f"time.dt_s={f * DEFAULT_DT[scene]:.9g}"]))
    for scene in ("hydrostatic", "drop_notex"):  # the explicit SPH bound off: abort clearly or stay sane
        for f in factors:
            fixed = [f"time.dt_s={f * DEFAULT_DT[scene]:.9g}", "time.adaptive=false"]
            out.append(Case(f"dt {scene} fixed", scene, f"{f:g}x", fixed))
    # the resolution itself: from the paper's 0.5 mm to a drop of a few particles (3.3 mm radius), whose
    # support radius exceeds the drop (at 2 mm, PCISPH's unjudged pressures once burst it off its plate)
    for s in (0.0005, 0.001, 0.0015, 0.002, 0.003):
        out.append(
            Case("spacing drop_notex", "drop_notex", f"{1000 * s:g} mm", [f"liquid.particle_spacing_m={s}"])
        )
    for scene in ("drop_plate", "drop_notex"):
        for c in (0, 25, 50, 100, 150, 200):
            out.append(
                Case(f"plate {scene}", scene, f"{c} degC", [f"rigid.0.temperature_K={273.15 + c:.2f}"])
            )
    for c in (20, 50, 90):  # issue 9: a 90 degC pool once reached RH 3.66 (no condensation in the bulk)
        out.append(
            Case("pool pool_box", "pool_box", f"{c} degC", [f"rigid.0.temperature_K={273.15 + c:.2f}"])
        )
    for v in (0.1, 0.3, 1.0, 3.0, 10.0):
        out.append(
            Case("inflow humid_channel", "humid_channel", f"{v:g} m/s", [f"air.inflow.0.speed_m_s={v}"])
        )
    # A particle that evaporated loses ~1e-6 of its weight in tens of steps: thresholds just below 1 make most
    # of the drop light at once (forced merges, removal into the air); 0 switches the path off.
    for w in (0.0, 0.02, 0.5, 0.99, 0.99999, 0.9999999):
        out.append(Case("removal drop_notex", "drop_notex", f"w={w}",
                        [f"exchange.removal_weight={w}", "rigid.0.temperature_K=473.15"]))  # fmt: skip
    # multi-rate coupling: the air once every N steps, up to the air's own Courant bound (air/update_cycle.py)
    for scene, updates in (
        ("drop_notex", (0.001, 0.004, 0.016, 0.064)),
        ("humid_channel", (0.04, 0.16, 0.64)),
    ):
        for u in updates:
            out.append(Case(f"air update {scene}", scene, f"{1000 * u:g} ms", [f"air.update_dt_s={u}"]))
    for t in (0.0005, 0.0015, 0.006, 0.025):
        out.append(Case("texel pool_box", "pool_box", f"{1000 * t:g} mm", [f"surface.texel_size_m={t}"]))
    for t in (0.0005, 0.002, 0.008):
        out.append(Case("texel drop", "drop", f"{1000 * t:g} mm", [f"surface.texel_size_m={t}"]))
    if size == "full":
        return out
    keep = {
        ("dt hydrostatic", "8x"),
        ("dt hydrostatic fixed", "8x"),
        ("dt humid_channel", "8x"),
        ("plate drop_plate", "0 degC"),
        ("plate drop_plate", "200 degC"),
        ("inflow humid_channel", "10 m/s"),
        ("texel pool_box", "25 mm"),
        ("pool pool_box", "90 degC"),
        ("spacing drop_notex", "2 mm"),
        ("air update humid_channel", "160 ms"),
    }
    return [c for c in out if (c.family, c.label) in keep]


# -- checks -------------------------------------------------------------------------------------------------


def _scene_temperatures(cfg) -> list[float]:  # noqa: ANN001
    temps: list[float] = []
    if cfg.air is not None:
        temps.append(cfg.air.temperature_K)
        temps += [b.temperature_K for b in cfg.air.blob] + [n.temperature_K for n in cfg.air.inflow]
    temps += [r.temperature_K for r in cfg.rigid]
    if cfg.liquid is not None:
        temps += [b.temperature_K for b in cfg.liquid.blocks]
    return temps


def _behind_plane(rigid, x: np.ndarray, margin: float) -> int:  # noqa: ANN001
    """Particles over a plane's patch but behind its top face by more than ``margin``, deeper than its slab
    (those inside the slab have a negative signed distance already): water that went through it."""
    from hpcevap.geometry.shapes import plane_frame, plane_thickness

    n, u, v = plane_frame(rigid)
    rel = x - np.asarray(rigid.point_m)
    over = (np.abs(rel @ u) <= rigid.half_size_m[0]) & (np.abs(rel @ v) <= rigid.half_size_m[1])
    return int((over & (rel @ n < -max(margin, plane_thickness(rigid)))).sum())


def check_outputs(run_dir: Path, scene_path: Path, overrides: list[str]) -> dict:
    """Physical checks of a finished run's diagnostics and final checkpoint: {check: message} of failures,
    plus the measured values."""
    import h5py
    import xarray as xr

    from hpcevap.config import load_scene
    from hpcevap.config.base import TEMPERATURE_MIN_K

    scene = load_scene(scene_path, overrides)
    cfg = scene.config
    failed: dict[str, str] = {}
    values: dict[str, float] = {}
    with xr.open_dataset(run_dir / "diagnostics.nc") as ds:
        ds = ds.load()
    for name, var in ds.data_vars.items():
        v = np.asarray(var.values, dtype=np.float64)
        if v.size and np.isfinite(v[0]) and not np.all(np.isfinite(v)):
            failed["nan"] = f"{name} not finite from record {int(np.argmin(np.isfinite(v)))}"
            break
    total = np.abs(ds["total_water_mass"].values).max() if "total_water_mass" in ds else 0.0
    err = np.abs(ds["mass_error"].values).max() if "mass_error" in ds else 0.0
    values["budget_error"] = float(err / total) if total > 0 else float(err)
    if total > 0 and not err <= BUDGET_TOL * total:
        failed["budget"] = f"|mass_error| {err:.3e} kg = {err / total:.2e} of the water"
    if "relative_humidity_max" in ds:
        rh = float(np.nanmax(ds["relative_humidity_max"].values))
        values["relative_humidity_max"] = rh
        if rh > 1.0 + RH_TOL:
            failed["humidity"] = f"relative humidity reached {rh:.4g}"
    if "boundary_corrections" in ds and "particle_count" in ds and cfg.liquid is not None:
        steps = max(float(ds["step"].values.max()), 1.0)
        moved = float(np.nansum(ds["boundary_corrections"].values))
        rate = moved / (max(float(np.nanmax(ds["particle_count"].values)), 1.0) * steps)
        values["safeguard_rate"] = rate
        if rate > SAFEGUARD_RATE:
            failed["safeguard"] = (
                f"the position safeguard moved particles in {100 * rate:.1f} % of particle-steps"
            )
    t_lo = TEMPERATURE_MIN_K - T_SLACK_K
    t_hi = max(_scene_temperatures(cfg)) + T_SLACK_K
    with h5py.File(run_dir / "checkpoint.h5", "r") as f:
        systems = f["systems"]

        def arr(path: str) -> np.ndarray | None:
            return np.asarray(systems[path][()]) if path in systems else None

        active = arr("liquid/particle_active")
        act = active.astype(bool) if active is not None else None
        temps = {
            "air": arr("air/cell_temperature"),
            "liquid": arr("liquid/particle_temperature")[act] if act is not None else None,
            "rigid": arr("rigids/rigid_temperature"),
            "texel": arr("surface/texel_temperature"),
        }
        for what, t in temps.items():
            if t is None or t.size == 0:
                continue
            lo, hi = float(np.min(t)), float(np.max(t))
            values[f"{what}_temperature_min"], values[f"{what}_temperature_max"] = lo, hi
            if not (t_lo <= lo and hi <= t_hi):
                failed["temperature"] = (
                    f"{what} temperature in [{lo:.2f}, {hi:.2f}] K, outside [{t_lo:.2f}, {t_hi:.2f}]"
                )
        for what, path in (("vapour", "air/cell_vapor"), ("particle mass", "liquid/particle_mass"),
                           ("texel water", "surface/texel_mass")):  # fmt: skip
            m = arr(path)
            if m is not None and m.size and float(np.min(m)) < 0.0:
                failed["negative"] = f"{what} down to {float(np.min(m)):.3e} kg"
        if act is not None and act.any():
            x = arr("liquid/particle_x")[act].astype(np.float64)
            s = cfg.liquid.particle_spacing_m
            lo_d = np.asarray(cfg.domain.origin_m)
            hi_d = lo_d + np.asarray(cfg.domain.size_m)
            outside = int((~np.all((x >= lo_d - 0.5 * s) & (x <= hi_d + 0.5 * s), axis=1)).sum())
            # the safeguard puts a particle that left the box back onto its face: there it was clamped
            on_face = int(np.any((np.abs(x - lo_d) < 1e-3 * s) | (np.abs(x - hi_d) < 1e-3 * s), axis=1).sum())
            values["particles_outside_domain"] = outside
            values["particles_on_the_domain_box"] = on_face
            if outside or on_face:
                failed["domain"] = f"{outside + on_face} particles left the domain (clamped onto its box)"
            if cfg.rigid:
                from hpcevap.geometry.shapes import signed_distance

                depth = min(float(np.min(signed_distance(r, x, scene.directory))) for r in cfg.rigid)
                values["deepest_in_rigid_spacings"] = -depth / s
                if depth < -PENETRATION * s:
                    failed["wall"] = f"a particle {-depth / s:.2f} spacings inside a rigid"
                behind = sum(_behind_plane(r, x, PENETRATION * s) for r in cfg.rigid if r.shape == "plane")
                values["particles_behind_a_plane"] = behind
                if behind:
                    failed["wall"] = f"{behind} particles behind a plane, past its slab"
    return {"failed": failed, "values": values}


# -- running ------------------------------------------------------------------------------------------------


def run_case(case: Case, out_root: Path, *, device: str, steps: int, timeout: float) -> dict:
    scene_path = SCENES / f"{case.scene}.toml"
    overrides = [*RESOLUTION.get(case.scene, []), *case.overrides]
    run_dir = out_root / "runs" / case.name
    cmd = [sys.executable, "-m", "hpcevap.cli", "run", str(scene_path), "--device", device, "--quiet",
           "--steps", str(steps), "--out", str(run_dir), "--overwrite"]  # fmt: skip
    for o in overrides:
        cmd += ["--set", o]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SCENES.parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.monotonic()
    row: dict = {**asdict(case), "name": case.name, "overrides": overrides, "steps": steps}
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        row.update(cls="hang", cause=f"no exit within {timeout:g} s", wall_s=time.monotonic() - t0)
        return row
    row["wall_s"] = time.monotonic() - t0
    row["exit"] = proc.returncode
    err = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    row["stderr"] = [ln for ln in err if not ln.startswith("hpcevap: warning")][:5]
    row["stderr_lines"] = len(err)
    row["traceback"] = "Traceback" in proc.stderr
    return classify(row, run_dir, scene_path)


def classify(row: dict, run_dir: Path, scene_path: Path) -> dict:
    """Set ``cls`` and ``cause`` of a finished case from its exit status, stderr and outputs."""
    errors = row["stderr"]
    status = None
    if (run_dir / "diagnostics.nc").is_file():
        import xarray as xr

        with xr.open_dataset(run_dir / "diagnostics.nc") as ds:
            status = ds.attrs.get("status")
    row["status"] = status
    if row["exit"] == 0:
        if errors:
            row.update(cls="crash", cause=f"exit 0 with stderr: {errors[0][:200]}")
            return row
        checks = check_outputs(run_dir, scene_path, row["overrides"])
        row["values"] = checks["values"]
        failed = checks["failed"]
        if status != "complete":
            row.update(cls="wrong_complete", cause=f"exit 0 but status {status!r}")
        elif "nan" in failed:
            row.update(cls="silent_nan", cause=failed["nan"])
        elif failed:
            row.update(cls="wrong_complete", cause="; ".join(failed.values()))
        else:
            row.update(cls="stable", cause="")
        return row
    one_line = len(errors) == 1 and errors[0].startswith("hpcevap: ") and not row["traceback"]
    if one_line and row["exit"] in (2, 3):
        row.update(cls="clear_abort", cause=errors[0][len("hpcevap: ") :][:300])
        if status == "complete":
            row.update(cls="wrong_complete", cause=f"exit {row['exit']} but status complete")
    else:
        tail = errors[-1][:200] if errors else f"nothing on stderr ({row['stderr_lines']} warning lines)"
        row.update(cls="crash", cause=f"exit {row['exit']}: {tail}")
    return row


def recheck(out: Path) -> list[dict]:
    """Classify the runs of an earlier ``stress`` under ``out`` again (after a change of the checks), without
    running them; rewrites ``stress.json`` and the map."""
    data = json.loads((out / "stress.json").read_text())
    rows = [r if r["cls"] == "hang" else classify(r, out / "runs" / r["name"], SCENES / f"{r['scene']}.toml")
            for r in data["cases"]]  # fmt: skip
    data["cases"] = rows
    (out / "stress.json").write_text(json.dumps(data, indent=1))
    plot(rows, out / "stress_map.png", _title(data["device"], data["steps"]))
    return rows


def _title(device: str, steps: int) -> str:
    return f"hpcevap stability map: {device}, {steps} steps per case, test resolutions"


def plot(rows: list[dict], path: Path, title: str = "hpcevap stability map") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    colours = {"stable": "#4daf4a", "clear_abort": "#377eb8", "silent_nan": "#e41a1c",
               "wrong_complete": "#ff7f00", "hang": "#984ea3", "crash": "#a65628"}  # fmt: skip
    families = list(dict.fromkeys(r["family"] for r in rows))
    columns = {}  # each value at its place on its axis of the full grid, so a partial map lines up
    for c in cases("full"):
        columns.setdefault(c.family, []).append(c.label)
    place = {(r["family"], r["label"]): columns.get(r["family"], []).index(r["label"])
             if r["label"] in columns.get(r["family"], []) else i for i, r in enumerate(rows)}  # fmt: skip
    width = max(place.values()) + 1
    fig, ax = plt.subplots(figsize=(1.1 * width + 3.0, 0.5 * len(families) + 1.8))
    for y, fam in enumerate(families):
        for r in (r for r in rows if r["family"] == fam):
            x = place[(fam, r["label"])]
            ax.add_patch(plt.Rectangle((x, y), 0.95, 0.9, color=colours[r["cls"]]))
            ax.text(x + 0.47, y + 0.45, r["label"], ha="center", va="center", fontsize=7, color="white")
    ax.set_xlim(0, width)
    ax.set_ylim(len(families), 0)
    ax.set_yticks([i + 0.45 for i in range(len(families))], families, fontsize=8)
    ax.set_xticks([])
    ax.set_title(title, fontsize=10)
    ax.legend(handles=[Patch(color=colours[c], label=c) for c in CLASSES], loc="upper center",
              bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=7, frameon=False)  # fmt: skip
    for side in ("top", "right", "bottom", "left"):
        ax.spines[side].set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def stress(out: Path, *, size: str = "full", device: str = "cpu", steps: int | None = None,
           timeout: float = 600.0, only: list[str] | None = None, log=None) -> list[dict]:  # fmt: skip  # noqa: ANN001
    """Run the grid, write ``stress.json`` and ``stress_map.png`` under ``out``, return the rows run. With
    ``only``, the rows of other cases already in ``out/stress.json`` (same device and steps) are kept, so a
    map can be run in parts."""
    out.mkdir(parents=True, exist_ok=True)
    steps = steps if steps is not None else (12 if size == "small" else 200)
    grid = cases(size)
    todo = [c for c in grid if not only or any(o in c.family for o in only)]
    earlier: dict[str, dict] = {}
    if only and (out / "stress.json").is_file():
        data = json.loads((out / "stress.json").read_text())
        if data.get("device") == device and data.get("steps") == steps:
            earlier = {r["name"]: r for r in data["cases"]}
    order = {c.name: i for i, c in enumerate(grid)}
    done: dict[str, dict] = {}
    every: list[dict] = []
    for case in todo:
        row = run_case(case, out, device=device, steps=steps, timeout=timeout)
        done[case.name] = row
        if log is not None:
            line = (
                f"{row['cls']:>14}  {case.family:<22} {case.label:<10} {row['wall_s']:6.1f} s  {row['cause']}"
            )
            print(line, file=log, flush=True)
        every = sorted({**earlier, **done}.values(), key=lambda r: order.get(r["name"], len(order)))
        (out / "stress.json").write_text(
            json.dumps({"device": device, "steps": steps, "cases": every}, indent=1)
        )
    if every:
        plot(every, out / "stress_map.png", _title(device, steps))
    return list(done.values())


def main(argv: list[str] | None = None) -> int:
    from hpcevap.cli import OneLineParser

    ap = OneLineParser(prog="hpcevap stress", description=__doc__.split("\n")[0])
    ap.add_argument(
        "--out", type=Path, required=True, help="directory for runs/, stress.json, stress_map.png"
    )
    ap.add_argument("--size", choices=("small", "full"), default="full")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--steps", type=int, help="steps per case (default 200, small 12)")
    ap.add_argument(
        "--timeout", type=float, default=600.0, help="seconds per case before it counts as a hang"
    )
    ap.add_argument("--only", nargs="*", help="families whose name contains one of these words")
    ap.add_argument("--recheck", action="store_true", help="classify the runs under --out again, run nothing")
    a = ap.parse_args(argv)
    if a.recheck:
        rows = recheck(a.out)
    else:
        rows = stress(a.out, size=a.size, device=a.device, steps=a.steps, timeout=a.timeout, only=a.only,
                      log=sys.stdout)  # fmt: skip
    counts = {c: sum(r["cls"] == c for r in rows) for c in CLASSES}
    print(", ".join(f"{v} {k}" for k, v in counts.items() if v) + f"; map in {a.out / 'stress_map.png'}")
    return 1 if any(r["cls"] in FAILURES for r in rows) else 0


if __name__ == "__main__":
    from hpcevap.cli import main as hpcevap_main  # its one-line errors and exit codes

    raise SystemExit(hpcevap_main(["stress", *sys.argv[1:]]))
