"""Memory and output volume of a scene, estimated from the validated scene before anything is allocated.

``hpcevap validate`` prints the estimate; ``hpcevap run`` refuses (one line, exit 2) a scene whose arrays
cannot fit the chosen device and warns above ``WARN_FRACTION`` of it. Nothing here allocates the state: the
counts come from the scene's geometry (block volumes inside the domain box over s^3, rigid areas over s^2,
textured areas over the texel area, the grid's round(size / h) cells), the bytes from per-element costs of
each system's arrays.

Calibration (``tests/foundation/test_estimate.py`` re-measures it): the per-element costs below are the
bytes each system allocates per particle, cell or texel, read off Warp's allocation tracker
(``wp.ScopedMemoryTracker``: every Warp array plus the hash grids' native buffers) while the systems of
humid_box, humid_channel, hydrostatic, dam_break, drop_plate, drop_notex, drop, glass, pool_box and
sca_logo_tex were built on the CPU (16 builds, most scenes at two resolutions), fitted per system by least
squares (warp 1.19). Host memory of the set-up (NumPy
temporaries: lattices, stencils, samples) was read with ``tracemalloc`` in the same builds.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from hpcevap.config import LoadedScene
from hpcevap.config.liquid import FluidBox, FluidCylinder, FluidSphere

WARN_FRACTION = 0.8
"""``hpcevap run`` warns when the estimate exceeds this fraction of the device's free memory."""

HASH_GRID_CELL_BYTES = 2 * 4
"""A ``wp.HashGrid``: cell_starts and cell_ends, one int32 per hash cell each (16 MiB at 128^3)."""

# Device bytes per element, by system (see the module docstring for how they were measured).
RIGID_PER_PARTICLE = 52
"""x, normal (vec3f), area, body, temperature, fixed, density, heat capacity, conductivity (4 B each)."""
LIQUID_PER_SLOT = 128
"""Per particle slot (capacity): state, PCISPH and force arrays, and its hash-grid entries."""
LIQUID_PER_BOUNDARY = 40
"""Per layered boundary particle (Akinci 2012): position, psi, hash-grid entries."""
LIQUID_PER_RIGID = 36
LIQUID_HASH_GRIDS = 3
"""The liquid's hash grids: fluid, rigid surface samples, layered boundary."""
AIR_PER_CELL = 294
"""Cell and face arrays, the PCG vectors, the multigrid hierarchy (about 1/7 more), the heat content's
advection scratch (``ADVECTED_PER_CELL``; the vapour's is the air's own), and the solution before the last
pressure (8 B, ``air.pressure_guess = "extrapolated"``)."""
ADVECTED_PER_CELL = 42
"""A further advected scalar's scratch: first stage, donor scales, face fluxes of three axes (float64)."""
FOG_PER_CELL = 8 + ADVECTED_PER_CELL
"""The fog of ``air.saturation_adjustment``: its cell masses and advection scratch."""
SURFACE_PER_TEXEL = 191
EXCHANGE_PER_CELL = 92
"""The exchange's cell arrays: its per-step accumulators, the masking flags, the cells near air."""
EXCHANGE_PER_SLOT = 495
"""Eight particle-cell pairs (cell, weight, conductance, heat, mass) and the adjust buffers."""
EXCHANGE_PER_RIGID = 404
EXCHANGE_PER_TEXEL = 426
SYSTEM_OVERHEAD = 4 * 1024
"""Small fixed arrays of each system (solver state, tallies, scans)."""

# Host bytes of the set-up, transient NumPy arrays (tracemalloc peak).
HOST_PER_SLOT = 170
HOST_PER_BOUNDARY = 100
HOST_PER_TEXEL = 4000
HOST_PER_CELL = 90
HOST_BASELINE = 400 * 1024**2
"""Python, NumPy, Warp, xarray and netCDF loaded (resident set of a tiny run)."""

# Output bytes.
CHECKPOINT_PER_SLOT = 68
CHECKPOINT_PER_TEXEL = 16
CHECKPOINT_PER_CELL = 56
CHECKPOINT_PER_RIGID = 4
FIELDS_PER_CELL = 40
"""Per snapshot: vapour density, air temperature, relative humidity (f8), flag and velocity (f4)."""
FIELDS_PER_CELL_EXCHANGE = 16
"""The exchange's evaporated and condensed mass per cell (f8)."""
DIAGNOSTICS_PER_RECORD = 100 * 8
"""About 100 float64 variables per diagnostics record."""


@dataclass(frozen=True)
class Counts:
    """What the scene asks for, counted from its geometry (upper bounds where set-up drops some)."""

    cells: int = 0
    grid_shape: tuple[int, int, int] = (0, 0, 0)
    liquid_initial: int = 0
    liquid_capacity: int = 0
    rigid_particles: int = 0
    boundary_particles: int = 0
    texels: int = 0
    steps: int = 0
    """Steps to the stop criterion at dt_s (an adaptive dt may take more)."""
    diagnostics_records: int = 0
    field_snapshots: int = 0
    block_particles: tuple[int, ...] = ()
    """Initial particles per ``liquid.blocks`` entry, inside the domain box."""
    block_lattice: tuple[int, ...] = ()
    """Lattice points per block that liquid/initial.py builds (in full, also outside the domain)."""


@dataclass(frozen=True)
class Estimate:
    counts: Counts
    device: dict[str, int] = field(default_factory=dict)
    """Bytes of device arrays per system."""
    host_setup: int = 0
    """Peak host bytes of the set-up besides the device arrays (NumPy temporaries)."""
    output: dict[str, int] = field(default_factory=dict)
    """Bytes written: checkpoint.h5, field snapshots (fields/ and the joined fields.nc), diagnostics.nc."""

    @property
    def device_total(self) -> int:
        return sum(self.device.values())

    @property
    def output_total(self) -> int:
        return sum(self.output.values())

    def host_total(self, device: str) -> int:
        """Host bytes: on the CPU the arrays themselves live there too."""
        arrays = self.device_total if device.startswith("cpu") else 0
        return arrays + self.host_setup + HOST_BASELINE

    def largest(self) -> str:
        return max(self.device, key=self.device.get) if self.device else ""

    def knob(self, memory: str = "device") -> str:
        """What to change to shrink the largest part of the estimate (of the ``device`` arrays or of the
        ``host`` set-up): a larger spacing or cell size, and the liquid block that holds most of it."""
        c = self.counts
        big = self.largest()
        if memory == "host" and 32 * sum(c.block_lattice) > self.host_setup / 2:
            big = "lattice"
        hint = {
            "liquid": "turn up liquid.particle_spacing_m (x2 = 1/8 of the particles)",
            "lattice": "turn up liquid.particle_spacing_m (x2 = 1/8 of the lattice points)",
            "exchange": "turn up liquid.particle_spacing_m or air.cell_size_m",
            "air": "turn up air.cell_size_m (x2 = 1/8 of the cells)",
            "surface": "turn up surface.texel_size_m (x2 = 1/4 of the texels)",
            "rigids": "turn up rigid_particle_spacing_m (x2 = 1/4 of the rigid particles)",
        }.get(big, "turn down the scene's resolution")
        per_block = c.block_lattice if big == "lattice" else c.block_particles
        if big in ("liquid", "lattice", "exchange") and len(per_block) and sum(per_block) > 0:
            i = max(range(len(per_block)), key=per_block.__getitem__)
            share = per_block[i] / sum(per_block)
            if share >= 0.5:  # one block's size is the cause
                hint += f", or make liquid.blocks[{i}] smaller (it holds {100 * share:.0f} % of them)"
        return hint

    def lines(self) -> list[str]:
        c = self.counts
        parts = [
            f"{c.cells:,} cells {c.grid_shape[0]}x{c.grid_shape[1]}x{c.grid_shape[2]}" if c.cells else "",
            f"{c.liquid_capacity:,} particle slots ({c.liquid_initial:,} initial)"
            if c.liquid_capacity
            else "",
            f"{c.rigid_particles:,} rigid particles" if c.rigid_particles else "",
            f"{c.texels:,} texels" if c.texels else "",
        ]
        by_system = ", ".join(f"{k} {fmt_bytes(v)}" for k, v in self.device.items())
        out = [
            "estimate: " + ", ".join(p for p in parts if p),
            f"estimate: device arrays {fmt_bytes(self.device_total)} ({by_system})",
            f"estimate: host {fmt_bytes(self.host_total('cpu'))} on --device cpu, "
            f"{fmt_bytes(self.host_total('cuda'))} with a CUDA device",
            f"estimate: output {fmt_bytes(self.output_total)} over {c.steps:,} steps ("
            + ", ".join(f"{k} {fmt_bytes(v)}" for k, v in self.output.items())
            + ")",
        ]
        return out


def fmt_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024.0 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024.0
    return f"{n:.1f} TiB"  # pragma: no cover


# -- counts -------------------------------------------------------------------------------------------------


def _block_count(
    block: FluidBox | FluidSphere | FluidCylinder,
    s: float,
    domain: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
) -> tuple[int, int]:
    """(lattice points inside ``domain`` (lo, hi), host elements of the lattice that liquid/initial.py builds
    to cut them from: the whole block's, also what lies outside the domain)."""
    if isinstance(block, FluidBox):
        lo, hi = list(block.min_m), list(block.max_m)
        full = 1
        for a, b in zip(lo, hi, strict=True):
            full *= max(int(math.floor((b - a - s) / s + 0.5)) + 1, 1)
        if domain is not None:
            lo = [max(a, d) for a, d in zip(lo, domain[0], strict=True)]
            hi = [min(b, d) for b, d in zip(hi, domain[1], strict=True)]
        n = 1
        for a, b in zip(lo, hi, strict=True):
            n *= max(int(math.floor((b - a - s) / s + 0.5)) + 1, 1) if b > a else 0
        return n, full
    fraction = 1.0 if domain is None else _inside_fraction(block, domain)
    if isinstance(block, FluidSphere):
        k = int(math.ceil(block.radius_m / s)) + 1
        n = 4.0 / 3.0 * math.pi * (block.radius_m / s) ** 3
        return (int(n * fraction) + 1 if fraction > 0.0 else 0), (2 * k + 1) ** 3
    k = int(math.ceil(block.radius_m / s)) + 1
    nz = max(int(math.floor(block.height_m / s + 1e-9)), 1)
    cols = int(math.pi * (block.radius_m / s) ** 2) + 1
    return int(cols * nz * fraction), (2 * k) ** 2 + cols * nz


INSIDE_SAMPLES = 64
"""Sample points per axis of the part of a sphere's or cylinder's bounding box inside the domain."""


def _inside_fraction(
    block: FluidSphere | FluidCylinder, domain: tuple[tuple[float, ...], tuple[float, ...]]
) -> float:
    """Fraction of the block's volume inside the domain box: 1 when its bounding box is inside, else sampled
    on a midpoint grid over the bounding box clipped to the domain."""
    import numpy as np

    if isinstance(block, FluidSphere):
        c = np.asarray(block.center_m, np.float64)
        b_lo, b_hi = c - block.radius_m, c + block.radius_m
        volume = 4.0 / 3.0 * math.pi * block.radius_m**3
    else:
        c = np.asarray(block.bottom_center_m, np.float64)
        b_lo = c - [block.radius_m, block.radius_m, 0.0]
        b_hi = c + [block.radius_m, block.radius_m, block.height_m]
        volume = math.pi * block.radius_m**2 * block.height_m
    d_lo, d_hi = np.asarray(domain[0], np.float64), np.asarray(domain[1], np.float64)
    if np.all(b_lo >= d_lo) and np.all(b_hi <= d_hi):
        return 1.0
    lo, hi = np.maximum(b_lo, d_lo), np.minimum(b_hi, d_hi)
    if np.any(hi <= lo) or volume <= 0.0:
        return 0.0
    n = INSIDE_SAMPLES
    x, y, z = (lo[a] + (np.arange(n) + 0.5) * (hi[a] - lo[a]) / n - c[a] for a in range(3))
    x, y, z = x[:, None, None], y[None, :, None], z[None, None, :]
    if isinstance(block, FluidSphere):
        inside = x**2 + y**2 + z**2 < block.radius_m**2
    else:
        inside = (x**2 + y**2 <= block.radius_m**2) & (z >= 0.0) & (z <= block.height_m)
    return min(float(inside.mean()) * float(np.prod(hi - lo)) / volume, 1.0)


def _rigid_area(rigid, scene: LoadedScene) -> float:
    """Sampled area of one rigid, a plane clipped to the domain when it is axis-aligned."""
    from hpcevap.geometry.sampling import analytic_area

    if rigid.shape == "plane":
        axis = [i for i, c in enumerate(rigid.normal) if c != 0.0]
        if len(axis) == 1:
            from hpcevap.geometry.shapes import plane_frame

            _, u, v = plane_frame(rigid)
            lo = scene.config.domain.origin_m
            size = scene.config.domain.size_m
            extent = []
            for half, d in zip(rigid.half_size_m, (u, v), strict=True):
                ax = max(range(3), key=lambda i: abs(d[i]))
                c = rigid.point_m[ax]
                a, b = max(c - half, lo[ax]), min(c + half, lo[ax] + size[ax])
                extent.append(max(b - a, 0.0))
            return extent[0] * extent[1]
    return analytic_area(rigid, scene.directory)


def scene_counts(scene: LoadedScene, stop_step: int | None = None, stop_time: float | None = None) -> Counts:
    """Count cells, particles and texels from the scene's geometry, allocating nothing large."""
    cfg = scene.config
    cells, shape = 0, (0, 0, 0)
    if cfg.air is not None:
        h = cfg.air.cell_size_m
        shape = tuple(max(1, int(round(s / h))) for s in cfg.domain.size_m)
        cells = shape[0] * shape[1] * shape[2]
    n0 = cap = 0
    block_particles: tuple[int, ...] = ()
    block_lattice: tuple[int, ...] = ()
    if cfg.liquid is not None:
        lq = cfg.liquid
        lo = tuple(cfg.domain.origin_m)
        box = (lo, tuple(o + sz for o, sz in zip(lo, cfg.domain.size_m, strict=True)))
        per_block = [_block_count(b, lq.particle_spacing_m, box) for b in lq.blocks]
        block_particles = tuple(n for n, _ in per_block)
        block_lattice = tuple(m for _, m in per_block)
        n0 = sum(block_particles)
        cap = max(int(math.ceil(n0 * lq.capacity_factor)), lq.min_capacity, 1)
    n_rigid = boundary = 0
    if cfg.rigid:
        from hpcevap.geometry.rigids import rigid_spacing
        from hpcevap.liquid.boundary_akinci2012 import layer_count

        sr = rigid_spacing(scene)
        n_rigid = int(sum(_rigid_area(r, scene) for r in cfg.rigid) / sr**2) + len(cfg.rigid)
        if cfg.liquid is not None:
            h = cfg.liquid.support_radius_m
            boundary = n_rigid * layer_count(h, sr)
    texels = 0
    if cfg.surface is not None:
        from hpcevap.geometry.rigids import rigid_spacing

        default = cfg.surface.texel_size_m or 0.5 * rigid_spacing(scene)
        for r in cfg.rigid:
            if r.texture is not None:
                t = r.texture.texel_size_m or default
                texels += int(_rigid_area(r, scene) / t**2) + 1
    t = cfg.time
    steps = stop_step or t.steps or 0
    end = stop_time or t.stop_time_s
    if end is not None:
        by_time = int(math.ceil(end / t.dt_s))
        steps = min(steps, by_time) if steps else by_time
    out = cfg.output
    return Counts(
        cells=cells,
        grid_shape=shape,  # type: ignore[arg-type]
        liquid_initial=n0,
        liquid_capacity=cap,
        rigid_particles=n_rigid,
        boundary_particles=boundary,
        texels=texels,
        steps=steps,
        diagnostics_records=steps // out.diagnostics_every_steps + 2,
        field_snapshots=(steps // out.fields_every_steps + 1) if out.fields_every_steps else 0,
        block_particles=block_particles,
        block_lattice=block_lattice,
    )


def estimate(scene: LoadedScene, stop_step: int | None = None, stop_time: float | None = None) -> Estimate:
    """Device, host and output bytes of a scene (see the module docstring)."""
    from hpcevap.liquid.system import GRID_DIM  # the exchange's texel grid has the same size

    hash_grid = HASH_GRID_CELL_BYTES * GRID_DIM**3
    cfg = scene.config
    c = scene_counts(scene, stop_step, stop_time)
    dev: dict[str, int] = {}
    if cfg.rigid:
        dev["rigids"] = RIGID_PER_PARTICLE * c.rigid_particles
    if cfg.liquid is not None:
        from hpcevap.geometry.rigids import rigid_spacing
        from hpcevap.liquid.neighbor_list import boundary_cells_bytes, grid_dims, list_bytes_per_slot

        lq = cfg.liquid
        h = lq.support_radius_m
        s_r = rigid_spacing(scene) if cfg.rigid else None
        lists = list_bytes_per_slot(lq.particle_spacing_m, s_r, h)
        liquid_grid = HASH_GRID_CELL_BYTES * math.prod(grid_dims(cfg.domain.size_m, h, GRID_DIM))
        cells = boundary_cells_bytes(c.rigid_particles, c.boundary_particles, s_r, h) if s_r else 8
        dev["liquid"] = (
            (lists + LIQUID_PER_SLOT) * c.liquid_capacity
            + cells
            + LIQUID_HASH_GRIDS * liquid_grid
            + LIQUID_PER_BOUNDARY * c.boundary_particles
            + LIQUID_PER_RIGID * c.rigid_particles
            + SYSTEM_OVERHEAD
        )
    if cfg.surface is not None:
        dev["surface"] = SURFACE_PER_TEXEL * c.texels + SYSTEM_OVERHEAD
    if cfg.air is not None:
        fog = FOG_PER_CELL if cfg.air.saturation_adjustment else 0
        dev["air"] = (AIR_PER_CELL + fog) * c.cells + SYSTEM_OVERHEAD
    if cfg.exchange is not None:
        liquid_and_surface = cfg.liquid is not None and cfg.surface is not None
        dev["exchange"] = (
            EXCHANGE_PER_CELL * c.cells
            + EXCHANGE_PER_SLOT * c.liquid_capacity
            + EXCHANGE_PER_RIGID * c.rigid_particles
            + EXCHANGE_PER_TEXEL * c.texels
            + (hash_grid if liquid_and_surface else 0)
            + SYSTEM_OVERHEAD
        )
    lattice = sum(c.block_lattice)
    host = (
        32 * lattice
        + HOST_PER_SLOT * c.liquid_capacity
        + HOST_PER_BOUNDARY * c.boundary_particles
        + HOST_PER_TEXEL * c.texels
        + HOST_PER_CELL * c.cells
    )
    checkpoint = (
        CHECKPOINT_PER_SLOT * c.liquid_capacity
        + CHECKPOINT_PER_TEXEL * c.texels
        + CHECKPOINT_PER_CELL * c.cells
        + CHECKPOINT_PER_RIGID * c.rigid_particles
        + 64 * 1024
    )
    per_cell = FIELDS_PER_CELL + (FIELDS_PER_CELL_EXCHANGE if cfg.exchange is not None else 0)
    fields = 2 * per_cell * c.cells * c.field_snapshots  # each snapshot file, then the joined fields.nc
    output = {
        "checkpoint": 2 * checkpoint,  # the new one is written beside the old, then renamed
        "fields": fields,
        "diagnostics": DIAGNOSTICS_PER_RECORD * c.diagnostics_records + 64 * 1024,
    }
    return Estimate(c, dev, host, output)


# -- what the device has -------------------------------------------------------------------------------


def _host_available() -> int:
    """Bytes a new allocation can take on the host: MemAvailable, capped by a cgroup memory limit."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            avail = 0
    for limit_file, usage_file in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        try:
            limit = Path(limit_file).read_text().strip()
            if limit != "max" and int(limit) < 1 << 60:
                used = int(Path(usage_file).read_text().strip())
                avail = min(avail, max(int(limit) - used, 0))
        except (OSError, ValueError):
            continue
    return avail


def available_memory(device: str) -> tuple[int, int, str]:
    """(free bytes, total bytes, what) of the memory the device's arrays live in."""
    if device.startswith("cpu"):
        free = _host_available()
        try:
            total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            total = free
        return free, total, "available host memory"
    import warp as wp

    d = wp.get_device(device)
    return int(d.free_memory), int(d.total_memory), f"free memory of {d.alias} ({d.name})"


def disk_free(path: Path) -> int:
    """Free bytes on the file system that holds ``path`` (or its nearest existing parent)."""
    import shutil

    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return 1 << 62


def check_fits(est: Estimate, device: str, *, file: str, out: Path | None = None) -> list[str]:
    """Raise ``UserInputError`` (one line) when the arrays cannot fit the device; return warning lines when
    they take more than ``WARN_FRACTION`` of it, or the outputs more than the free disk space under ``out``
    (a warning only: the run may stop earlier, and it ends cleanly when the disk fills)."""
    from hpcevap.errors import UserInputError

    free, _, what = available_memory(device)
    need = est.device_total
    host_free = free if device.startswith("cpu") else _host_available()
    host_need = est.host_total(device) - HOST_BASELINE  # the baseline is resident already
    if need > free:
        raise UserInputError(
            f"needs about {fmt_bytes(need)} of device arrays ({est.largest()} the most), more than the "
            f"{fmt_bytes(free)} {what} (--device {device}); {est.knob()}",
            file=file,
            key="memory estimate",
        )
    if not device.startswith("cpu") and host_need > host_free:
        raise UserInputError(
            f"needs about {fmt_bytes(host_need)} of host memory to set up, more than the "
            f"{fmt_bytes(host_free)} available; {est.knob('host')}",
            file=file,
            key="memory estimate",
        )
    if device.startswith("cpu") and host_need > free:
        raise UserInputError(
            f"needs about {fmt_bytes(host_need)} of host memory (arrays and set-up), more than the "
            f"{fmt_bytes(free)} {what}; {est.knob('host')}",
            file=file,
            key="memory estimate",
        )
    warnings = []
    frac = max(need, host_need if device.startswith("cpu") else 0) / max(free, 1)
    if frac > WARN_FRACTION:
        warnings.append(
            f"warning: the scene needs about {fmt_bytes(max(need, host_need))}, {100 * frac:.0f} % of the "
            f"{fmt_bytes(free)} {what}"
        )
    if out is not None and est.output_total > (space := disk_free(out)):
        warnings.append(
            f"warning: the outputs may reach {fmt_bytes(est.output_total)}, more than the "
            f"{fmt_bytes(space)} free under {out}; see output.fields_every_steps"
        )
    return warnings


SPARSE_LIQUID_PARTICLES = 30
"""Below this many initial particles a liquid block is a handful of particles whose support radius is as
large as the block: measured on the CPU (docs/physics.md, "Coarse liquid"), drops of 6, 7 and 19 particles
were thrown apart whatever the dt, drops of 14 and 32 held; 30 warns about all the failures seen."""


def setup_warnings(model) -> list[str]:  # noqa: ANN001
    """The warnings ``run`` prints before the first step (``warning: ...`` lines)."""
    liq = model.liquid
    sparse = None if liq is None else sparse_liquid_warning(liq.initial_count, liq.spacing)
    return [w for w in (fixed_dt_warning(model), sparse) if w is not None]


def sparse_liquid_warning(count: int, s: float) -> str | None:
    """A warning line when the scene's liquid blocks start with ``count`` < ``SPARSE_LIQUID_PARTICLES``
    particles at spacing ``s`` [m] (``run`` from the model, ``validate`` from the initial particles)."""
    if not 0 < count < SPARSE_LIQUID_PARTICLES:
        return None
    return (
        f"warning: the liquid starts with {count} particles (liquid.particle_spacing_m = {s:g}): "
        f"below {SPARSE_LIQUID_PARTICLES} a drop is smaller than the SPH support and may be thrown apart "
        "whatever the dt (docs/physics.md, 'Coarse liquid'); refine liquid.particle_spacing_m"
    )


def fixed_dt_warning(model) -> str | None:  # noqa: ANN001
    """A warning line when ``time.adaptive = false`` and ``dt_s`` exceeds a system's stable step at the
    start (the stability map: the liquid then explodes onto the domain box within tens of steps)."""
    cfg = model.scene.config
    if cfg.time.adaptive is not False:
        return None
    bounds = {s.name: b for s in model.systems if (b := s.max_stable_dt()) is not None}
    if not bounds:
        return None
    name, bound = min(bounds.items(), key=lambda kv: kv[1])
    dt = cfg.time.dt_s
    if dt <= bound:
        return None
    return (
        f"warning: time.dt_s = {dt:g} s is {dt / bound:.1f} x the {name}'s stable step {bound:.3g} s at the "
        f"start and time.adaptive = false; above it the explicit scheme is unstable (set time.adaptive = "
        f"true or time.dt_s <= {bound:.3g})"
    )
