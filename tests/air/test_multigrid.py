"""MGPCG (multigrid.py): the transfers are transposes, the V-cycle is symmetric positive definite, the solve
agrees with Jacobi-PCG, and its iteration count does not grow with the grid while Jacobi's does."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hpcevap.air import multigrid as mg
from hpcevap.air.pcg import SevenPointOperator, pcg_matvec, red_from_zero, set_operator
from hpcevap.launch import BLOCK, KernelLauncher, padded
from tests.air.helpers import make_air

DEV = "cpu"
RNG = np.random.default_rng(7)


def _flags(shape: tuple[int, int, int], solid_fraction: float) -> np.ndarray:
    return (RNG.random(shape) < solid_fraction).astype(np.int32)  # 1 = solid


def _face_types(shape: tuple[int, int, int], open_x_max: bool) -> list[np.ndarray]:
    types = []
    for axis in range(3):
        s = list(shape)
        s[axis] += 1
        t = np.zeros(s, dtype=np.int32)
        sl = [slice(None)] * 3
        for side in (0, shape[axis]):
            sl[axis] = side
            t[tuple(sl)] = 1  # wall
        types.append(t)
    if open_x_max:
        types[0][-1] = 2
    return types


def _prolong(coarse: np.ndarray, fine_diag: wp.array) -> np.ndarray:
    """P e on the fine unknowns through the prolong kernel (both colors) from z = 0."""
    state = wp.zeros(2, dtype=wp.int32, device=DEV)
    e = wp.array(coarse, dtype=wp.float64, device=DEV)
    z = wp.zeros(fine_diag.shape, dtype=wp.float64, device=DEV)
    for color in (0, 1):
        wp.launch(mg.prolong, fine_diag.shape, [color, e, fine_diag, z, state], device=DEV)
    return z.numpy()


def _restrict(f: np.ndarray, coarse_diag: wp.array) -> np.ndarray:
    """R f through restrict_residual (its coarse half sweep goes to a scratch z), both colors summed."""
    state = wp.zeros(2, dtype=wp.int32, device=DEV)
    out = np.zeros(coarse_diag.shape)
    zc = wp.zeros(coarse_diag.shape, dtype=wp.float64, device=DEV)
    for color in (0, 1):
        rc = wp.zeros(coarse_diag.shape, dtype=wp.float64, device=DEV)
        inputs = [color, wp.array(f, dtype=wp.float64, device=DEV), coarse_diag, rc, zc, state]
        wp.launch(mg.restrict_residual, coarse_diag.shape, inputs, device=DEV)
        out += rc.numpy()
    return out


def test_restriction_is_the_transpose_of_prolongation() -> None:
    shape = (9, 6, 5)  # odd sizes: the last coarse cell has a single child along x and z
    fine_flag = wp.array(_flags(shape, 0.3), dtype=wp.int32, device=DEV)
    cshape = mg.coarse_shape(shape)
    coarse_flag = wp.zeros(cshape, dtype=wp.int32, device=DEV)
    wp.launch(mg.coarsen_flags, cshape, [fine_flag, coarse_flag], device=DEV)
    cair = coarse_flag.numpy() == 0
    fair = fine_flag.numpy() == 0
    fine_diag = wp.array(fair.astype(np.float64), dtype=wp.float64, device=DEV)
    coarse_diag = wp.array(cair.astype(np.float64), dtype=wp.float64, device=DEV)
    c = np.where(cair, RNG.standard_normal(cshape), 0.0)
    f = np.where(fair, RNG.standard_normal(shape), 0.0)
    pc = _prolong(c, fine_diag)
    rf = _restrict(f, coarse_diag)
    lhs = float(np.sum(pc * f))
    rhs = 8.0 * float(np.sum(c * rf))
    # <P c, f> = 8 <c, R f> holds exactly in real arithmetic; ~300 float64 products: 1e-13 relative.
    assert abs(lhs - rhs) <= 1e-13 * (abs(lhs) + 1.0)
    # P reproduces constants on fine air cells (the weights of each fine cell sum to 1) ...
    ones = _prolong(np.ones(cshape), fine_diag)
    assert np.allclose(ones[fair], 1.0, rtol=0, atol=1e-15)
    # ... and nothing reaches non-air fine cells.
    assert np.all(pc[~fair] == 0.0)
    assert np.all(rf[~cair] == 0.0)


def test_residual_restriction_and_correction_equal_the_separate_passes() -> None:
    # residual: r - A z on the red unknowns, A as the PCG applies it; restrict_residual's coarse half sweep
    # equals smooth's first half sweep; prolong adds P e on its color only.
    shape = (9, 6, 5)
    static = _flags(shape, 0.2)
    grid = mg.Multigrid(KernelLauncher(DEV), "test", _face_types(shape, True), static)
    flag = wp.array(static, dtype=wp.int32, device=DEV)
    open_count = np.zeros(shape, dtype=np.int32)
    open_count[-1] = 1
    open_count = wp.array(open_count, dtype=wp.int32, device=DEV)
    c1 = 1.0 / 0.01**2
    grid.prepare(flag, open_count, 0.0, c1, True)
    unknown = grid.diag[0].numpy() > 0.0
    red_cells = np.indices(shape).sum(axis=0) % 2 == 0
    red = red_cells & unknown
    z0 = np.where(unknown, RNG.standard_normal(shape), 0.0)
    r0 = np.where(unknown, RNG.standard_normal(shape), 0.0)
    z, r = (wp.array(a, dtype=wp.float64, device=DEV) for a in (z0, r0))
    state = wp.zeros(2, dtype=wp.int32, device=DEV)
    w = grid.weights[0]
    res = wp.full(shape, 7.0, dtype=wp.float64, device=DEV)
    wp.launch(mg.residual, shape, [0, r, z, grid.diag[0], *w, 0, c1, res, state], device=DEV)
    weighted = wp.full(shape, 7.0, dtype=wp.float64, device=DEV)  # the same with level 0's face weights read
    wp.launch(mg.residual, shape, [0, r, z, grid.diag[0], *w, 1, c1, weighted, state], device=DEV)
    op = set_operator(SevenPointOperator(), flag, open_count, 0.0, c1, True)
    az = wp.zeros(shape, dtype=wp.float64, device=DEV)
    scalars = wp.zeros(8, dtype=wp.float64, device=DEV)  # beta = 0: the direction is z, and q = A z
    directions = wp.zeros((2, *shape), dtype=wp.float64, device=DEV)
    inputs = [z, directions, op, az, scalars, state]
    wp.launch(pcg_matvec, padded(z0.size), inputs, block_dim=BLOCK, device=DEV)
    ref = r0 - az.numpy()
    # The same sums in a different order: round-off only (terms ~c1 = 1e4, 8 of them).
    assert np.abs(res.numpy()[red] - ref[red]).max() <= 1e-10
    assert np.all(res.numpy()[red_cells & ~unknown] == 0.0)
    assert np.all(res.numpy()[~red_cells] == 7.0)  # the black cells are left alone
    # Level 0's weights are 1 between unknowns and z is 0 elsewhere: the weighted sum is the same number.
    assert np.array_equal(weighted.numpy(), res.numpy())
    cshape = grid.shapes[1]
    rc = wp.zeros(cshape, dtype=wp.float64, device=DEV)
    zc = wp.full(cshape, 7.0, dtype=wp.float64, device=DEV)
    wp.launch(mg.restrict_residual, cshape, [0, res, grid.diag[1], rc, zc, state], device=DEV)
    # Only the red cells are gathered (the black ones hold 7 here).
    assert np.array_equal(rc.numpy(), _restrict(np.where(red_cells, res.numpy(), 0.0), grid.diag[1]))
    ref_zc = wp.full(cshape, 7.0, dtype=wp.float64, device=DEV)
    wp.launch(mg.smooth, cshape, [0, 1, rc, grid.diag[1], *grid.weights[1], 1, grid.c1[1], ref_zc, state],
              device=DEV)  # fmt: skip
    assert np.array_equal(zc.numpy(), ref_zc.numpy())
    e = np.where(grid.diag[1].numpy() > 0.0, RNG.standard_normal(cshape), 0.0)
    corrected = wp.array(z0, dtype=wp.float64, device=DEV)
    wp.launch(mg.prolong, shape, [0, wp.array(e, dtype=wp.float64, device=DEV), grid.diag[0], corrected,
              state], device=DEV)  # fmt: skip
    assert np.array_equal(corrected.numpy()[red], (z0 + _prolong(e, grid.diag[0]))[red])
    assert np.array_equal(corrected.numpy()[~red], z0[~red])  # the other cells are not touched


def _vcycle(shape, solid_fraction: float, open_x_max: bool):
    static = _flags(shape, solid_fraction)
    static[4:7, 4:7, 3:6] = 1  # an air cell walled in on all six sides: a zero row of A
    static[5, 5, 4] = 0
    grid = mg.Multigrid(KernelLauncher(DEV), "test", _face_types(shape, open_x_max), static)
    flag = wp.array(static, dtype=wp.int32, device=DEV)
    open_count = np.zeros(shape, dtype=np.int32)
    if open_x_max:
        open_count[-1] = 1
    open_count = wp.array(open_count, dtype=wp.int32, device=DEV)
    state = wp.zeros(2, dtype=wp.int32, device=DEV)
    c1 = 1.0 / 0.01**2
    grid.prepare(flag, open_count, 0.0, c1, open_x_max)
    scalars = wp.zeros(8, dtype=wp.float64, device=DEV)

    def apply(r: np.ndarray) -> np.ndarray:
        z = wp.zeros(shape, dtype=wp.float64, device=DEV)
        grid.apply(wp.array(r, dtype=wp.float64, device=DEV), z, state, scalars, 0)
        return z.numpy().copy()

    return grid, static == 0, apply


def test_vcycle_is_symmetric_positive_definite() -> None:
    # Three draws of random solids (15 %), closed and with an open face, each with one walled-in air cell
    # (a zero row of A: smoothing it with a stand-in diagonal once broke the symmetry by 1e-4).
    for open_x_max in (False, True, False, True, False, True):
        grid, air, apply = _vcycle((12, 10, 8), 0.15, open_x_max)
        assert grid.levels == 3  # 12x10x8 -> 6x5x4 -> 3x3x2
        r1, r2 = (np.where(air, RNG.standard_normal(air.shape), 0.0) for _ in range(2))
        m1, m2 = apply(r1), apply(r2)
        a, b = float(np.sum(m1 * r2)), float(np.sum(r1 * m2))
        # CG needs M symmetric: the same linear operator evaluated two ways, differing by round-off only.
        assert abs(a - b) <= 1e-12 * (abs(a) + abs(b))
        assert float(np.sum(m1 * r1)) > 0.0 and float(np.sum(m2 * r2)) > 0.0
        assert np.all(m1[~air] == 0.0) and m1[5, 5, 4] == 0.0


def _solve_both(scene: str, overrides: list[str], steps: int, tol: float) -> dict[str, object]:
    """Advance with multigrid, then solve the last projection's right-hand side from p = 0 with each
    preconditioner; returns pressures (mean removed in a closed box), iterations, and the system."""
    air = make_air(scene, [*overrides, f"air.pcg_tolerance={tol}"])
    for _ in range(steps):
        air.step(0.02)
    jac = make_air(scene, [*overrides, "air.pcg_preconditioner=jacobi"]).pressure_solver
    out: dict[str, object] = {"air": air}
    closed = int(air.open_count.numpy().sum()) == 0
    mask = air.cell_flag.numpy() == 0
    for name, solver in (("multigrid", air.pressure_solver), ("jacobi", jac)):
        x = wp.zeros_like(air.pressure)
        c1 = 1.0 / air.cell_size**2
        solver.solve(x, air.rhs, air.cell_flag, air.open_count, c0=0.0, c1=c1, dirichlet=True, tol=tol,
                     max_iterations=2000)  # fmt: skip
        p = x.numpy().copy()
        if closed:
            p[mask] -= p[mask].mean()
        out[name] = p
        out[name + "_iterations"] = solver.last()[0]
        assert solver.last()[1] <= tol
    return out


def test_agrees_with_jacobi_around_solids_and_open_faces() -> None:
    box = (
        'rigid=[{shape="box", center_m=[0.25, 0.25, 0.0625], half_extents_m=[0.1, 0.1, 0.0625]}]',
        "rigid_particle_spacing_m=0.01",
    )
    cases = [
        ("humid_box", ["air.cell_size_m=0.041666666666666664", *box]),  # 12^3, solid box on the floor
        ("humid_channel", ["air.cell_size_m=0.03125"]),  # 32 x 8 x 8, open x_max face and a nozzle
    ]
    for scene, overrides in cases:
        r = _solve_both(scene, overrides, 5, 1e-10)
        p_mg, p_j = r["multigrid"], r["jacobi"]
        scale = float(np.abs(p_j).max())
        # Both residuals are <= 1e-10 ||b||; the error is at most cond(A) (~ (2 n / pi)^2 ~ 400 here) times
        # that, so 1e-7 of max |p| is a loose bound that a wrong operator at any level would still miss.
        assert np.abs(p_mg - p_j).max() <= 1e-7 * scale, scene
        assert r["multigrid_iterations"] * 4 <= r["jacobi_iterations"], scene


def test_iterations_do_not_grow_with_the_grid() -> None:
    its = {}
    for n in (12, 24):
        r = _solve_both("humid_box", [f"air.cell_size_m={0.5 / n!r}"], 3, 1e-6)
        its[n] = (r["jacobi_iterations"], r["multigrid_iterations"])
    print(f"PCG iterations (jacobi, multigrid) at tol 1e-6: {its}")
    # Jacobi-PCG needs O(n) iterations (condition number ~ n^2), multigrid a constant: measured (44, 8) at
    # 12^3 and (90, 8) at 24^3. Allow one extra multigrid iteration for the different flow at 24^3.
    assert its[24][0] >= 1.6 * its[12][0]
    assert its[24][1] <= its[12][1] + 1 and its[24][1] <= 10


@pytest.mark.parametrize("device", [d.alias for d in wp.get_devices()])
def test_fused_coarse_levels_give_the_launched_vcycle_to_the_bit(device: str) -> None:
    """``fused_cycle`` runs the levels of at most ``fused_cells`` cells in one block: the same passes in the
    same order as their separate launches, each cell's arithmetic unchanged, and red-black half sweeps
    whose cells depend only on the other color, so the V-cycle is the same to the bit on every device
    (on a GPU with 256 threads striding the cells, on the CPU with one). Grids with 1, 2, 3 and (16^3
    fused too, ``air.multigrid_fused_cells = 4096``) 4 fused levels, a long channel's flat coarsest level
    (k = 7 coarsest sweeps), one and two sweeps, random solids and an open face."""
    cases = (
        ((12, 10, 8), mg.FUSED_CELLS, 2),
        ((32, 32, 32), mg.FUSED_CELLS, 3),
        ((32, 32, 32), 4096, 4),
        ((64, 8, 8), mg.FUSED_CELLS, 2),
        ((24, 24, 8), mg.FUSED_CELLS, 1),
    )
    for shape, fused_cells, fused in cases:
        for sweeps in (1, 2):
            static = _flags(shape, 0.15)
            launcher = KernelLauncher(device)
            grids = [
                mg.Multigrid(
                    launcher, "test", _face_types(shape, True), static, sweeps=sweeps, fused_cells=cells
                )
                for cells in (fused_cells, 0)
            ]
            assert grids[0].levels - grids[0].fused_from == fused and grids[1].fused_from is None
            flag = wp.array(static, dtype=wp.int32, device=device)
            open_count = np.zeros(shape, dtype=np.int32)
            open_count[-1] = 1
            open_count = wp.array(open_count, dtype=wp.int32, device=device)
            r = wp.array(
                np.where(static == 0, RNG.standard_normal(shape), 0.0), dtype=wp.float64, device=device
            )
            out = []
            for grid in grids:
                grid.prepare(flag, open_count, 0.0, 1.0e4, True)
                z = wp.zeros(shape, dtype=wp.float64, device=device)
                scalars = wp.zeros(8, dtype=wp.float64, device=device)
                grid.apply(r, z, wp.zeros(2, dtype=wp.int32, device=device), scalars, 0)
                out.append((z.numpy(), scalars.numpy()[0], [a.numpy() for a in grid.z[1:]]))
            assert np.any(out[0][0] != 0.0)
            assert np.array_equal(out[0][0], out[1][0]), (shape, sweeps)
            assert out[0][1] == out[1][1]  # r.z
            for a, b in zip(out[0][2], out[1][2], strict=True):
                assert np.array_equal(a, b)  # every level's z


@wp.kernel
def _red_from_zero_all(
    r: wp.array3d(dtype=wp.float64), diag: wp.array3d(dtype=wp.float64), z: wp.array3d(dtype=wp.float64)
):
    i, j, k = wp.tid()
    z[i, j, k] = red_from_zero(r[i, j, k], diag[i, j, k], i, j, k)


@pytest.mark.parametrize("device", [d.alias for d in wp.get_devices()])
def test_a_vcycle_entered_after_its_first_half_sweep_is_the_whole_vcycle(device: str) -> None:
    """The PCG kernels that write r also write z = the V-cycle's first pass (``pcg.red_from_zero``, the red
    half sweep of level 0 from z = 0), and the V-cycle then starts at its second (``first_done``): z and r.z
    to the bit against the V-cycle from z = 0, for several levels and a single one, one and two
    sweeps, random solids and an open face."""
    for shape in ((12, 10, 8), (3, 3, 3), (24, 24, 8)):
        for sweeps in (1, 2):
            static = _flags(shape, 0.15)
            grid = mg.Multigrid(
                KernelLauncher(device), "test", _face_types(shape, True), static, sweeps=sweeps
            )
            flag = wp.array(static, dtype=wp.int32, device=device)
            open_count = np.zeros(shape, dtype=np.int32)
            open_count[-1] = 1
            grid.prepare(flag, wp.array(open_count, dtype=wp.int32, device=device), 0.0, 1.0e4, True)
            r = wp.array(
                np.where(static == 0, RNG.standard_normal(shape), 0.0), dtype=wp.float64, device=device
            )
            out = []
            for first_done in (False, True):
                z = wp.full(shape, 7.0, dtype=wp.float64, device=device)
                if first_done:
                    wp.launch(_red_from_zero_all, shape, [r, grid.diag[0], z], device=device)
                scalars = wp.zeros(8, dtype=wp.float64, device=device)
                state = wp.zeros(2, dtype=wp.int32, device=device)
                grid.apply(r, z, state, scalars, 0, first_done=first_done)
                out.append((z.numpy(), scalars.numpy()[0]))
            assert np.any(out[0][0] != 0.0)
            assert np.array_equal(out[0][0], out[1][0]), (shape, sweeps)
            assert out[0][1] == out[1][1]
