"""Marching cubes (Lorensen & Cline 1987) on the narrow band of ``implicit_surface_zhu_bridson2005``.

``wp.MarchingCubes`` needs a dense grid; the band is sparse (bricks), so this is a brick-aware version with
the case tables of Warp's own implementation (warp 1.19, ``warp._src.geometry.marching_cubes``). Every
vertex lives on the grid edge it interpolates, owned by the brick that owns the edge's lower node, so
neighbouring cells and bricks share vertices: the mesh is welded (closed where the surface is closed) and
its vertex normals are the area-weighted means of the faces around each vertex. Inside is phi <= 0;
triangles wind counter-clockwise seen from outside (outward right-hand normals).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import warp as wp
from warp._src.geometry.marching_cubes import _MC_EDGE_OFFSETS, MC_CASE_TO_TRI_RANGE, MC_TRI_LOCAL_INDICES

from hpcevap.render.implicit_surface_zhu_bridson2005 import BRICK, BRICK3_C, BRICK_C, Band, BandGrid

__all__ = ["TriangleMesh", "extract_mesh", "read_ply", "write_ply"]

CORNERS = ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1))


@dataclass
class TriangleMesh:
    """Host triangle mesh: vertices (n, 3) [m], unit vertex normals (n, 3), triangles (m, 3) int32."""

    vertices: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray

    def volume(self) -> float:
        """Enclosed volume by the divergence theorem [m3] (positive for outward winding)."""
        t = self.vertices[self.triangles].astype(np.float64)
        return float(np.sum(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))) / 6.0)

    def area(self) -> float:
        t = self.vertices[self.triangles].astype(np.float64)
        return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


@wp.func
def node_slot(
    band: BandGrid, brick_map: wp.array(dtype=wp.int32), brick_coords: wp.array(dtype=wp.vec3i),
    b: int, i: int, j: int, k: int,
) -> int:  # fmt: skip
    """Flat index of node (i, j, k) of brick b (0 <= i, j, k <= BRICK) in its owner brick, or -1."""
    if i < BRICK_C and j < BRICK_C and k < BRICK_C:
        return b * BRICK3_C + (i * BRICK_C + j) * BRICK_C + k
    bc = brick_coords[b]
    gx = bc[0] + i // BRICK_C
    gy = bc[1] + j // BRICK_C
    gz = bc[2] + k // BRICK_C
    if gx >= band.dims[0] or gy >= band.dims[1] or gz >= band.dims[2]:
        return -1
    nb = brick_map[(gx * band.dims[1] + gy) * band.dims[2] + gz]
    if nb < 0:
        return -1
    li = i % BRICK_C
    lj = j % BRICK_C
    lk = k % BRICK_C
    return nb * BRICK3_C + (li * BRICK_C + lj) * BRICK_C + lk


@wp.func
def node_value(phi: wp.array(dtype=float), slot: int, outside: float) -> float:
    if slot < 0:
        return outside
    return phi[slot]


@wp.func
def unpack(tid: int) -> wp.vec4i:
    b = tid // BRICK3_C
    r = tid - b * BRICK3_C
    return wp.vec4i(b, r // (BRICK_C * BRICK_C), (r // BRICK_C) % BRICK_C, r % BRICK_C)


@wp.kernel
def count_vertices_kernel(
    phi: wp.array(dtype=float), band: BandGrid, brick_map: wp.array(dtype=wp.int32),
    brick_coords: wp.array(dtype=wp.vec3i), outside: float, edge_flag: wp.array(dtype=wp.int32),
):  # fmt: skip
    tid = wp.tid()
    c = unpack(tid)
    v0 = phi[tid]
    for a in range(3):
        i = c[1]
        j = c[2]
        k = c[3]
        if a == 0:
            i += 1
        elif a == 1:
            j += 1
        else:
            k += 1
        v1 = node_value(phi, node_slot(band, brick_map, brick_coords, c[0], i, j, k), outside)
        crossing = 0
        if (v0 <= 0.0) != (v1 <= 0.0):
            crossing = 1
        edge_flag[3 * tid + a] = crossing


@wp.kernel
def emit_vertices_kernel(
    phi: wp.array(dtype=float), band: BandGrid, brick_map: wp.array(dtype=wp.int32),
    brick_coords: wp.array(dtype=wp.vec3i), outside: float, edge_flag: wp.array(dtype=wp.int32),
    edge_index: wp.array(dtype=wp.int32), vertices: wp.array(dtype=wp.vec3),
):  # fmt: skip
    tid = wp.tid()
    c = unpack(tid)
    v0 = phi[tid]
    bc = brick_coords[c[0]]
    x0 = band.origin + band.cell * wp.vec3(
        float(bc[0] * BRICK_C + c[1]), float(bc[1] * BRICK_C + c[2]), float(bc[2] * BRICK_C + c[3])
    )
    for a in range(3):
        e = 3 * tid + a
        if edge_flag[e] != 0:
            i = c[1]
            j = c[2]
            k = c[3]
            step = wp.vec3(0.0, 0.0, 0.0)
            if a == 0:
                i += 1
                step = wp.vec3(band.cell, 0.0, 0.0)
            elif a == 1:
                j += 1
                step = wp.vec3(0.0, band.cell, 0.0)
            else:
                k += 1
                step = wp.vec3(0.0, 0.0, band.cell)
            v1 = node_value(phi, node_slot(band, brick_map, brick_coords, c[0], i, j, k), outside)
            t = wp.clamp(v0 / (v0 - v1), 0.0, 1.0)
            vertices[edge_index[e]] = x0 + t * step


@wp.kernel
def count_triangles_kernel(
    phi: wp.array(dtype=float), band: BandGrid, brick_map: wp.array(dtype=wp.int32),
    brick_coords: wp.array(dtype=wp.vec3i), outside: float, case_range: wp.array(dtype=wp.int32),
    tri_count: wp.array(dtype=wp.int32), cell_case: wp.array(dtype=wp.int32),
):  # fmt: skip
    tid = wp.tid()
    c = unpack(tid)
    code = int(0)  # noqa: UP018 (Warp: a variable changed inside a dynamic loop must not be a literal)
    for corner in range(8):
        i = c[1]
        j = c[2]
        k = c[3]
        if corner == 1 or corner == 2 or corner == 5 or corner == 6:
            i += 1
        if corner == 2 or corner == 3 or corner == 6 or corner == 7:
            j += 1
        if corner >= 4:
            k += 1
        v = node_value(phi, node_slot(band, brick_map, brick_coords, c[0], i, j, k), outside)
        if v <= 0.0:
            code += 1 << corner
    cell_case[tid] = code
    tri_count[tid] = (case_range[code + 1] - case_range[code]) // 3


@wp.kernel
def emit_triangles_kernel(
    band: BandGrid, brick_map: wp.array(dtype=wp.int32), brick_coords: wp.array(dtype=wp.vec3i),
    cell_case: wp.array(dtype=wp.int32), tri_offset: wp.array(dtype=wp.int32),
    case_range: wp.array(dtype=wp.int32), tri_edges: wp.array(dtype=wp.int32),
    edge_offsets: wp.array2d(dtype=wp.int32), edge_index: wp.array(dtype=wp.int32),
    triangles: wp.array(dtype=wp.int32),
):  # fmt: skip
    tid = wp.tid()
    code = cell_case[tid]
    start = case_range[code]
    n = (case_range[code + 1] - start) // 3
    if n == 0:
        return
    c = unpack(tid)
    out = tri_offset[tid]
    for t in range(n):
        for s in range(3):
            e = tri_edges[start + 3 * t + s]
            slot = node_slot(
                band, brick_map, brick_coords, c[0],
                c[1] + edge_offsets[e, 0], c[2] + edge_offsets[e, 1], c[3] + edge_offsets[e, 2],
            )  # fmt: skip
            # Warp's table winds for "inside = value >= threshold"; with inside = phi <= 0, reverse
            triangles[3 * (out + t) + 2 - s] = edge_index[3 * slot + edge_offsets[e, 3]]


@wp.kernel
def accumulate_normals_kernel(
    vertices: wp.array(dtype=wp.vec3), triangles: wp.array(dtype=wp.int32), normals: wp.array(dtype=wp.vec3)
):
    t = wp.tid()
    a = triangles[3 * t]
    b = triangles[3 * t + 1]
    c = triangles[3 * t + 2]
    n = wp.cross(vertices[b] - vertices[a], vertices[c] - vertices[a])  # |n| = 2 area: area weighting
    wp.atomic_add(normals, a, n)
    wp.atomic_add(normals, b, n)
    wp.atomic_add(normals, c, n)


@wp.kernel
def normalize_kernel(normals: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    n = wp.length(normals[i])
    if n > 0.0:
        normals[i] = normals[i] / n


_TABLES: dict[str, tuple[wp.array, wp.array, wp.array]] = {}


def _tables(device: str) -> tuple[wp.array, wp.array, wp.array]:
    if device not in _TABLES:
        _TABLES[device] = (
            wp.array(np.asarray(MC_CASE_TO_TRI_RANGE, np.int32), dtype=wp.int32, device=device),
            wp.array(np.asarray(MC_TRI_LOCAL_INDICES, np.int32), dtype=wp.int32, device=device),
            wp.array(np.asarray(_MC_EDGE_OFFSETS, np.int32), dtype=wp.int32, device=device),
        )
    return _TABLES[device]


@dataclass
class DeviceMesh:
    """The mesh on the device (for ``wp.Mesh`` and the ray caster) with its host copy on demand."""

    vertices: wp.array
    normals: wp.array
    triangles: wp.array
    """flat int32 (3 m,)"""

    def host(self) -> TriangleMesh:
        return TriangleMesh(
            self.vertices.numpy().astype(np.float64),
            self.normals.numpy().astype(np.float64),
            self.triangles.numpy().reshape(-1, 3).astype(np.int32),
        )


def _scan_total(flags: wp.array, offsets: wp.array) -> int:
    wp.utils.array_scan(flags, offsets, inclusive=False)
    if len(flags) == 0:
        return 0
    return int(offsets[-1:].numpy()[0] + flags[-1:].numpy()[0])


def extract_mesh(band: Band) -> DeviceMesh:
    """Triangle mesh of phi = 0 on the band (device arrays)."""
    dev = band.device
    nodes = band.count * BRICK**3
    if nodes == 0:
        return DeviceMesh(wp.empty(0, dtype=wp.vec3, device=dev), wp.empty(0, dtype=wp.vec3, device=dev),
                          wp.empty(0, dtype=wp.int32, device=dev))  # fmt: skip
    case_range, tri_edges, edge_offsets = _tables(dev)
    common = [band.phi, band.grid, band.brick_map, band.brick_coords, band.outside]
    edge_flag = wp.empty(3 * nodes, dtype=wp.int32, device=dev)
    wp.launch(count_vertices_kernel, nodes, inputs=[*common, edge_flag], device=dev)
    edge_index = wp.empty(3 * nodes, dtype=wp.int32, device=dev)
    nv = _scan_total(edge_flag, edge_index)
    vertices = wp.empty(max(nv, 1), dtype=wp.vec3, device=dev)
    wp.launch(emit_vertices_kernel, nodes, inputs=[*common, edge_flag, edge_index, vertices], device=dev)
    tri_count = wp.empty(nodes, dtype=wp.int32, device=dev)
    cell_case = wp.empty(nodes, dtype=wp.int32, device=dev)
    wp.launch(count_triangles_kernel, nodes, inputs=[*common, case_range, tri_count, cell_case], device=dev)
    tri_offset = wp.empty(nodes, dtype=wp.int32, device=dev)
    nt = _scan_total(tri_count, tri_offset)
    triangles = wp.empty(max(3 * nt, 1), dtype=wp.int32, device=dev)
    wp.launch(
        emit_triangles_kernel,
        nodes,
        inputs=[
            band.grid,
            band.brick_map,
            band.brick_coords,
            cell_case,
            tri_offset,
            case_range,
            tri_edges,
            edge_offsets,
            edge_index,
            triangles,
        ],  # fmt: skip
        device=dev,
    )
    normals = wp.zeros(max(nv, 1), dtype=wp.vec3, device=dev)
    if nt:
        wp.launch(accumulate_normals_kernel, nt, inputs=[vertices, triangles, normals], device=dev)
        wp.launch(normalize_kernel, nv, inputs=[normals], device=dev)
    return DeviceMesh(vertices[:nv], normals[:nv], triangles[: 3 * nt])


def write_ply(path: Path, mesh: TriangleMesh) -> Path:
    """Binary little-endian PLY with vertex normals (float32) and int32 triangle lists."""
    from hpcevap.output.atomic import write_bytes

    v = np.ascontiguousarray(np.hstack([mesh.vertices, mesh.normals]).astype("<f4"))
    f = np.empty(len(mesh.triangles), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    f["n"] = 3
    f["idx"] = mesh.triangles
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment hpcevap liquid surface (Hochstetter and Kolb 2017)\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )

    write_bytes(Path(path), header.encode("ascii") + v.tobytes() + f.tobytes())
    return Path(path)


def read_ply(path: Path) -> TriangleMesh:
    """Read back what ``write_ply`` writes (tests)."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").split("\n")
    nv = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    nf = int(next(h for h in header if h.startswith("element face")).split()[-1])
    v = np.frombuffer(data, "<f4", count=6 * nv, offset=end).reshape(nv, 6)
    f = np.frombuffer(data, dtype=[("n", "u1"), ("idx", "<i4", (3,))], count=nf, offset=end + 24 * nv)
    return TriangleMesh(v[:, :3].astype(np.float64), v[:, 3:].astype(np.float64), f["idx"].astype(np.int32))
