"""Start-up state of the liquid: lattice particles in the scene's fluid blocks, kept clear of rigid walls.

Particles placed flush against a wall (half a spacing from it) see the wall's boundary particles on top of a
full lattice and start at ~1.55 rho0 (1.5-1.8x in SPlisHSPlasH, ARCHITECTURE.md): the first step then blows
up. ``rest_clearance`` finds, on the host, the distance d above a plane of boundary particles (Akinci psi,
sampled at the rigid spacing, as many layers deep as the liquid sees it) at which a lattice half-space has
rest density in its first layer (about 1.05 s for s_rigid = s and h = 2 s); particles nearer than d to
any rigid surface are dropped. The first kept layer then lies d to d + s from a wall: rest density or below,
never compressed, so the fluid settles instead of exploding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hpcevap.config import LoadedScene
from hpcevap.config.liquid import FluidBox, FluidCylinder, FluidSphere, LiquidConfig
from hpcevap.errors import SceneError
from hpcevap.geometry.shapes import in_domain_box
from hpcevap.liquid.kernels import cubic_w_np


def lattice_sum(spacing: float, h: float) -> float:
    """sum_j W(x_i - x_j) over a full cubic lattice: base_mass = rho0 / this gives rest density inside."""
    n = int(np.ceil(h / spacing)) + 1
    r = np.arange(-n, n + 1) * spacing
    x = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    return float(cubic_w_np(np.linalg.norm(x, axis=1), h).sum())


def rest_clearance(spacing: float, h: float, rigid_spacing: float) -> float:
    """Distance above a sampled boundary plane at which the first lattice layer has rest density [m].

    The plane is sampled as the liquid sees it (``boundary_akinci2012.layered_boundary``): the surface
    layer and the inner layers at the rigid spacing, with Akinci psi over the layered lattice.
    """
    from hpcevap.liquid.boundary_akinci2012 import layer_count

    n = int(np.ceil(h / spacing)) + 1
    nb = int(np.ceil(h / rigid_spacing)) + 1
    r = np.arange(-n, n + 1) * spacing
    rb = np.arange(-nb, nb + 1) * rigid_spacing
    depth = -np.arange(layer_count(h, rigid_spacing)) * rigid_spacing
    fluid = np.stack(np.meshgrid(r, r, np.arange(0, n + 1) * spacing, indexing="ij"), -1).reshape(-1, 3)
    plane = np.stack(np.meshgrid(rb, rb, depth, indexing="ij"), -1).reshape(-1, 3)
    wide = np.arange(-2 * nb, 2 * nb + 1) * rigid_spacing
    lattice = np.stack(np.meshgrid(wide, wide, depth, indexing="ij"), -1).reshape(-1, 3)
    # Akinci 2012 boundary volume of each layer, its neighbourhood in a laterally unbounded layered plane
    v_layer = {
        z: 1.0 / cubic_w_np(np.linalg.norm(lattice - np.array([0.0, 0.0, z]), axis=1), h).sum() for z in depth
    }
    v_b = np.array([v_layer[z] for z in plane[:, 2]])
    mass = 1.0 / lattice_sum(spacing, h)  # rho0 = 1

    def density(d: float) -> float:
        p = np.array([0.0, 0.0, d])
        rho_f = mass * cubic_w_np(np.linalg.norm(fluid, axis=1), h).sum()
        rho_b = float(np.sum(v_b * cubic_w_np(np.linalg.norm(plane - p, axis=1), h)))
        return float(rho_f + rho_b)

    lo, hi = 0.05 * spacing, h  # density falls with distance: bisection on density(d) = 1
    if density(hi) > 1.0:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if density(mid) > 1.0 else (lo, mid)
    return 0.5 * (lo + hi)


def block_points(
    block: FluidBox | FluidSphere | FluidCylinder,
    spacing: float,
    inset_lo: np.ndarray | None = None,
    inset_hi: np.ndarray | None = None,
    clearance: float = 0.0,
) -> np.ndarray:
    """Lattice points filling a block, each standing for a cube s^3 (so count * s^3 ~ block volume).

    A box face that lies on a wall is moved in by ``inset`` so that the first layer sits at the clearance
    from the wall instead of s / 2 (flush, 1.55 rho0) or the next layer out (0.87 rho0: the column falls).
    """
    if isinstance(block, FluidBox):
        lo = np.asarray(block.min_m, np.float64)
        hi = np.asarray(block.max_m, np.float64)
        ins_lo = np.zeros(3) if inset_lo is None else inset_lo
        ins_hi = np.zeros(3) if inset_hi is None else inset_hi
        axes = []
        for a in range(3):
            start, end = lo[a] + 0.5 * spacing + ins_lo[a], hi[a] - 0.5 * spacing - ins_hi[a]
            n = max(int(np.floor((end - start) / spacing + 0.5)) + 1, 1)
            if ins_hi[a] > 0.0 and ins_lo[a] == 0.0:  # walled on the high side only: anchor there
                axes.append(end - np.arange(n)[::-1] * spacing)
            elif ins_lo[a] > 0.0 and ins_hi[a] > 0.0:  # walled on both sides: both clear, the rest shared
                n = max(int(np.floor((end - start) / spacing + 1.0e-6)) + 1, 1)
                axes.append(0.5 * (start + end) + (np.arange(n) - 0.5 * (n - 1)) * spacing)
            else:
                axes.append(start + np.arange(n) * spacing)
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    if isinstance(block, FluidCylinder):
        # Lattice columns inside the radius, layers from the bottom up: each stands for s^3. In a container
        # (clearance > 0) the first layer sits at the clearance above the bottom and the outermost columns
        # within the radius less (clearance - s/2), as box faces on walls are inset: dropping the layers that
        # are too close instead left a gap the column fell into.
        b = np.asarray(block.bottom_center_m, np.float64)
        inset = max(clearance - 0.5 * spacing, 0.0)
        k = int(np.ceil(block.radius_m / spacing)) + 1
        r = (np.arange(-k, k) + 0.5) * spacing
        xx, yy = (g.ravel() for g in np.meshgrid(r, r, indexing="ij"))
        keep = np.hypot(xx, yy) <= block.radius_m - inset + 1e-9 * spacing
        nz = max(int(np.floor((block.height_m - inset) / spacing + 1e-9)), 1)
        zs = (np.arange(nz) + 0.5) * spacing + inset
        cols = np.stack([xx[keep], yy[keep]], -1)
        x = np.concatenate([np.column_stack([cols, np.full(len(cols), z)]) for z in zs])
        return b + x
    c = np.asarray(block.center_m, np.float64)
    k = int(np.ceil(block.radius_m / spacing)) + 1
    r = np.arange(-k, k + 1) * spacing
    x = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    return c + x[np.linalg.norm(x, axis=1) < block.radius_m]


def _face_insets(scene: LoadedScene, block: FluidBox, spacing: float, clearance: float) -> tuple:
    """Per axis: (c - s/2) where the box face's centre lies on a rigid surface (within s/2), else 0."""
    from hpcevap.geometry.shapes import signed_distance

    lo, hi = np.asarray(block.min_m, np.float64), np.asarray(block.max_m, np.float64)
    mid = 0.5 * (lo + hi)
    inset = max(clearance - 0.5 * spacing, 0.0)
    out = [np.zeros(3), np.zeros(3)]
    for a in range(3):
        for side, face in ((0, lo[a]), (1, hi[a])):
            p = mid.copy()
            p[a] = face
            d = min(
                float(np.abs(signed_distance(r, p[None], scene.directory))[0]) for r in scene.config.rigid
            )
            if d < 0.5 * spacing:
                out[side][a] = inset
    return out[0], out[1]


@dataclass
class InitialState:
    x: np.ndarray
    """(n, 3) positions [m]"""
    v: np.ndarray
    """(n, 3) velocities [m s-1]"""
    temperature: np.ndarray
    """(n,) [K]"""
    pressure: np.ndarray
    """(n,) PCISPH warm start [Pa]: hydrostatic in boxes that rest on a wall, else 0"""
    clearance: float
    """distance kept from rigid surfaces [m]"""


def _hydrostatic(x: np.ndarray, spacing: float, rho0: float, gravity: np.ndarray) -> np.ndarray:
    """p = rho0 |g| depth below the block's top layer + s/2. A block resting on a floor starts in the
    equilibrium it would reach anyway; from p = 0 the column first falls until compression builds the
    pressure up, and then bounces for many steps (PCISPH is only as stiff as its tolerance)."""
    g = float(np.linalg.norm(gravity))
    if g == 0.0 or len(x) == 0:
        return np.zeros(len(x))
    height = x @ (-gravity / g)
    return rho0 * g * (height.max() + 0.5 * spacing - height)


def initial_particles(scene: LoadedScene, cfg: LiquidConfig, h: float) -> InitialState:
    """Positions, velocities, temperatures and warm-start pressures of the initial particles."""
    s = cfg.particle_spacing_m
    gravity = np.asarray(scene.config.domain.gravity_m_s2, np.float64)
    xs, vs, ts, ps = [], [], [], []
    rigids = scene.config.rigid
    clearance = 0.0
    if rigids:
        rigid_spacing = scene.config.rigid_particle_spacing_m or s
        if cfg.wall_clearance_factor is not None:
            clearance = cfg.wall_clearance_factor * s
        else:
            clearance = rest_clearance(s, h, rigid_spacing)
    dom = scene.config.domain
    starts = []
    for b, block in enumerate(cfg.blocks):
        insets = (None, None)
        if rigids and isinstance(block, FluidBox):
            insets = _face_insets(scene, block, s, clearance)
        x = block_points(block, s, *insets, clearance=clearance)
        outside = int(np.count_nonzero(~in_domain_box(dom.origin_m, dom.size_m, x)))
        if outside:
            # a particle outside the box would be the run's first physical-bound breach, at step 0
            raise SceneError(
                f"{outside} of its {len(x)} particles lie outside the domain box (origin_m "
                f"{list(dom.origin_m)}, size_m {list(dom.size_m)}): a liquid block must lie inside it",
                file=str(scene.path),
                key=f"liquid.blocks[{b}]",
            )
        starts.append(sum(len(a) for a in xs))
        xs.append(x)
        vs.append(np.broadcast_to(np.asarray(block.velocity_m_s, np.float64), x.shape))
        ts.append(np.full(len(x), block.temperature_K))
        # resting = the face that gravity points at lies on a wall
        down = int(np.argmax(np.abs(gravity))) if np.any(gravity) else -1
        resting = down >= 0 and insets[0] is not None and (insets[0 if gravity[down] < 0 else 1][down] > 0.0)
        resting = resting or isinstance(block, FluidCylinder)
        ps.append(_hydrostatic(x, s, cfg.rest_density_kg_m3, gravity) if resting else np.zeros(len(x)))
    if not xs:
        z = np.zeros((0, 3))
        return InitialState(z, z, np.zeros(0), np.zeros(0), 0.0)
    x, v, t, p = np.concatenate(xs), np.concatenate(vs), np.concatenate(ts), np.concatenate(ps)
    if rigids:
        from hpcevap.geometry.shapes import signed_distance

        keep = np.ones(len(x), bool)
        for rigid in rigids:  # 1e-6 s: a first layer placed exactly at the clearance stays
            keep &= signed_distance(rigid, x, scene.directory) >= clearance - 1.0e-6 * s
        for b, (lo, hi) in enumerate(zip(starts, [*starts[1:], len(x)], strict=True)):
            if hi > lo and not keep[lo:hi].any():
                raise SceneError(
                    f"all {hi - lo} of its particles lie inside a rigid or within the rest clearance "
                    f"({clearance:.3g} m at particle_spacing_m = {s:g}) of one: no liquid would start",
                    file=str(scene.path),
                    key=f"liquid.blocks[{b}]",
                )
        x, v, t, p = x[keep], v[keep], t[keep], p[keep]
    return InitialState(x, np.ascontiguousarray(v), t, p, clearance)
