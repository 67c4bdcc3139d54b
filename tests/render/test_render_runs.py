"""``hpcevap render`` on tiny runs of the shipped drop and sca_logo_tex scenes, and their ParaView files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from hpcevap.cli import main
from hpcevap.render.marching_cubes import read_ply

pytestmark = pytest.mark.xdist_group("render_runs")  # its fixture runs once, on one xdist worker

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
DROP = [
    "--set",
    "air.cell_size_m=0.008",
    "--set",
    "liquid.particle_spacing_m=0.001",
    "--set",
    "surface.texel_size_m=0.001",
]
LOGO = [
    "--set",
    "air.cell_size_m=0.01",
    "--set",
    "rigid_particle_spacing_m=0.002",
    "--set",
    "surface.texel_size_m=0.001",
]


@pytest.fixture(scope="module")
def drop_run(tmp_path_factory) -> Path:
    """The drop at 1 mm spacing (142 particles), 10 steps, frames at 0, 5, 10 and air fields."""
    out = tmp_path_factory.mktemp("drop")
    args = [
        "run",
        str(SCENES / "drop.toml"),
        "--device",
        "cpu",
        "--out",
        str(out),
        "--steps",
        "10",
        "--quiet",
        *DROP,
        "--set",
        "output.frames_every_steps=5",
        "--set",
        "output.fields_every_steps=5",
    ]
    assert main(args) == 0
    return out


@pytest.fixture(scope="module")
def logo_run(tmp_path_factory) -> Path:
    """sca_logo_tex with the mirror steamed to m_max (the initial water is capped at each texel's m_max,
    so the texture holds the impregnated logo: 5 % where the mask is dark), 2 steps."""
    out = tmp_path_factory.mktemp("logo")
    args = [
        "run",
        str(SCENES / "sca_logo_tex.toml"),
        "--device",
        "cpu",
        "--out",
        str(out),
        "--steps",
        "2",
        "--quiet",
        *LOGO,
        "--set",
        "output.frames_every_steps=2",
        "--set",
        "rigid.0.texture.initial_water_mass_kg_m2=5e-4",
    ]
    assert main(args) == 0
    return out


def test_render_drop(drop_run: Path) -> None:
    assert main(["render", str(drop_run), "--device", "cpu", "--size", "64x48", "--samples", "1"]) == 0
    out = drop_run / "render"
    pngs = sorted(out.glob("frame_*.png"))
    assert [p.name for p in pngs] == ["frame_00000000.png", "frame_00000005.png", "frame_00000010.png"]
    assert (out / "animation.gif").is_file()
    from PIL import Image

    image = np.asarray(Image.open(pngs[-1]).convert("L"), float)
    assert image.std() > 5.0  # not a blank picture: plate, drop and background differ
    mesh = read_ply(out / "liquid_00000010.ply")
    tri = mesh.triangles
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]).astype(np.int64)
    key = edges[:, 0] * len(mesh.vertices) + edges[:, 1]
    assert len(np.unique(key)) == len(key)  # consistently oriented
    assert np.isin(edges[:, 1] * len(mesh.vertices) + edges[:, 0], key).all()  # closed (clipped at the plate)
    # the drop's liquid volume: 142 particles of w s^3 each, the mesh within 25 % (a drop of ~5 particles
    # across: the surface at r = 0.62 s beyond the outer particles' mean, and the clip at the plate)
    with h5py.File(drop_run / "frames" / "particles_00000010.vtkhdf") as f:
        weight = np.array(f["VTKHDF/PointData/weight"])
    assert mesh.volume() == pytest.approx(weight.sum() * 1e-9, rel=0.25)
    timings = json.loads((out / "timings.json").read_text())
    assert len(timings["frames"]) == 3 and all(t["render_s"] > 0 for t in timings["frames"])


def test_logo_visible_in_the_mirror(logo_run: Path) -> None:
    """The rendered mirror correlates with the logo mask: fog (white) where m_max is full, clear (dark,
    reflecting the dim sky) in the logo."""
    from PIL import Image

    from hpcevap.config import load_scene
    from hpcevap.render.frames import read_frames, read_index
    from hpcevap.render.pipeline import RenderJob
    from hpcevap.render.raycast import RenderSettings

    assert main(["render", str(logo_run), "--device", "cpu", "--size", "64x48", "--samples", "1"]) == 0
    assert (logo_run / "render" / "frame_00000002.png").is_file()
    index = read_index(logo_run)
    scene = load_scene(index["scene_path"], index["overrides"])
    job = RenderJob(
        scene,
        logo_run / "check",
        device="cpu",
        settings=RenderSettings(width=160, height=120, samples=1, ao_distance_m=0.0),
    )
    job.frame(read_frames(logo_run, index, [-1])[0])
    frame = job.last_frame
    hit = frame.rigid_uvw.reshape(-1, 3)
    lum = frame.rgb.reshape(-1, 3) @ np.array([0.2126, 0.7152, 0.0722])
    # pixels that see the mirror's top face: (u, v) on the pane, as the atlas maps the mask (v up)
    on = np.isfinite(hit[:, 0]) & (np.abs(hit[:, 2] - 0.01) < 1e-4)
    u = (hit[on, 0] - 0.03) / 0.1
    v = (hit[on, 1] - 0.03) / 0.1
    inside = (u > 0.01) & (u < 0.99) & (v > 0.01) & (v < 0.99)
    mask = np.asarray(Image.open(SCENES / "assets" / "sca_logo.png").convert("L"), float) / 255.0
    rows = np.clip(((1.0 - v[inside]) * mask.shape[0]).astype(int), 0, mask.shape[0] - 1)
    cols = np.clip((u[inside] * mask.shape[1]).astype(int), 0, mask.shape[1] - 1)
    corr = np.corrcoef(lum[on][inside], mask[rows, cols])[0, 1]
    assert inside.sum() > 3000
    # > 0.8: pixel footprints straddle the logo's edges (a 160 x 120 picture of a 10 cm pane, 1 mm texels)
    assert corr > 0.8, corr
    wet_corr = np.corrcoef(frame.wetness.reshape(-1)[on][inside], mask[rows, cols])[0, 1]
    assert wet_corr > 0.8, wet_corr


def test_vtkhdf_files_open_in_vtk(drop_run: Path) -> None:
    """Particles, texels, liquid mesh and air fields read back by VTK's own reader, values intact."""
    vtk_hdf = pytest.importorskip("vtkmodules.vtkIOHDF")
    from vtkmodules.util.numpy_support import vtk_to_numpy

    if not (drop_run / "render" / "air_00000010.vtkhdf").is_file():
        assert main(["render", str(drop_run), "--device", "cpu", "--size", "32x24", "--samples", "1"]) == 0

    def read(path: Path):
        reader = vtk_hdf.vtkHDFReader()
        reader.SetFileName(str(path))
        reader.Update()
        return reader.GetOutput()

    frames = drop_run / "frames"
    with h5py.File(frames / "particles_00000010.vtkhdf") as f:
        x = np.array(f["VTKHDF/Points"])
        temperature = np.array(f["VTKHDF/PointData/temperature"])
    p = read(frames / "particles_00000010.vtkhdf")
    assert p.GetClassName() == "vtkPolyData" and p.GetNumberOfPoints() == len(x) == p.GetNumberOfVerts()
    np.testing.assert_array_equal(vtk_to_numpy(p.GetPoints().GetData()), x)
    np.testing.assert_array_equal(vtk_to_numpy(p.GetPointData().GetArray("temperature")), temperature)
    assert vtk_to_numpy(p.GetPointData().GetArray("velocity")).shape == (len(x), 3)
    t = read(frames / "texels_00000010.vtkhdf")
    assert t.GetNumberOfPoints() == 36 * 36  # the 36 mm plate at 1 mm texels
    mesh = read_ply(drop_run / "render" / "liquid_00000010.ply")
    m = read(drop_run / "render" / "liquid_00000010.vtkhdf")
    assert m.GetNumberOfPolys() == len(mesh.triangles) and m.GetNumberOfPoints() == len(mesh.vertices)
    np.testing.assert_allclose(vtk_to_numpy(m.GetPoints().GetData()), mesh.vertices, rtol=1e-6)
    air = read(drop_run / "render" / "air_00000010.vtkhdf")
    assert air.GetClassName() == "vtkImageData" and air.GetDimensions() == (17, 17, 17)  # 16^3 cells
    import xarray as xr

    with xr.open_dataset(drop_run / "fields.nc", decode_times=False) as ds:
        temp = ds["air_temperature"].values[-1]
    got = vtk_to_numpy(air.GetCellData().GetArray("air_temperature")).reshape(16, 16, 16)  # x fastest
    np.testing.assert_allclose(got, np.swapaxes(temp, 0, 2).astype(np.float32))
    series = json.loads((frames / "particles.vtkhdf.series").read_text())
    assert [e["name"] for e in series["files"]] == [f"particles_{s:08d}.vtkhdf" for s in (0, 5, 10)]
    assert all((frames / e["name"]).is_file() for e in series["files"])


def test_vtkhdf_layout(drop_run: Path) -> None:
    """Against the published VTKHDF 2.x layout with h5py alone (no hpcevap reader)."""
    with h5py.File(drop_run / "frames" / "particles_00000005.vtkhdf") as f:
        root = f["VTKHDF"]
        assert list(root.attrs["Version"]) == [2, 2]
        kind = root.attrs["Type"]
        assert (kind.decode() if isinstance(kind, bytes) else kind) == "PolyData"
        assert root.attrs.get_id("Type").get_type().get_cset() == h5py.h5t.CSET_ASCII
        n = int(root["NumberOfPoints"][0])
        assert root["Points"].shape == (n, 3)
        for cells in ("Vertices", "Lines", "Polygons", "Strips"):
            g = root[cells]
            assert g["Offsets"].shape == (int(g["NumberOfCells"][0]) + 1,)
            assert g["Connectivity"].shape == (int(g["NumberOfConnectivityIds"][0]),)
        assert int(root["Vertices/NumberOfCells"][0]) == n
        for name in ("weight", "temperature", "mass"):
            assert root["PointData"][name].shape == (n,)
        assert root["PointData/velocity"].shape == (n, 3)
        assert float(root["FieldData/time"][0]) > 0.0


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_render_bad_input(drop_run: Path, tmp_path: Path, capsys) -> None:
    assert main(["render", str(tmp_path / "nothing")]) == 2
    assert main(["render", str(drop_run), "--frames", "7"]) == 2
    assert main(["render", str(drop_run), "--frames", "5:2"]) == 2  # selects nothing
    assert main(["render", str(drop_run), "--camera", "1,2,3"]) == 2
    assert main(["render", str(drop_run), "--size", "4x4"]) == 2
    (tmp_path / "a_file").write_text("kept")
    assert main(["render", str(drop_run), "--out", str(tmp_path / "a_file")]) == 2
    assert (tmp_path / "a_file").read_text() == "kept"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 6 and all(line.startswith("hpcevap: error:") for line in err)
    assert "selects none of the run's 3 frames" in err[2]
    # a frame file missing or damaged, an index without frames: the file named, exit 2, nothing written
    run = tmp_path / "run"
    frames = run / "frames"
    damaged = [
        (lambda: (frames / "particles_00000005.vtkhdf").unlink(), "particles_00000005.vtkhdf: is missing"),
        (lambda: (frames / "particles_00000010.vtkhdf").write_bytes(b"\x89HDF"), "not a readable frame file"),
        (
            lambda: (frames / "frames.json").write_text('{"scene_path": "x.toml"}'),
            "not a readable frames index",
        ),
    ]
    for damage, says in damaged:
        shutil.rmtree(run, ignore_errors=True)
        shutil.copytree(drop_run, run, ignore=shutil.ignore_patterns("render"))
        damage()
        before = _tree(run)
        assert main(["render", str(run), "--device", "cpu", "--size", "16x12", "--samples", "1"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err
        assert _tree(run) == before


def test_render_again_keeps_the_series(drop_run: Path, tmp_path: Path, capsys) -> None:
    """A second render of some frames keeps the other frames in the ParaView series; the ParaView line
    names the series files that exist."""
    out = tmp_path / "render"
    args = [
        "render",
        str(drop_run),
        "--device",
        "cpu",
        "--size",
        "16x12",
        "--samples",
        "1",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    assert main([*args, "--frames", "last"]) == 0
    names = [f"{k:08d}.vtkhdf" for k in (0, 5, 10)]
    for kind in ("liquid", "air"):
        series = json.loads((out / f"{kind}.vtkhdf.series").read_text())
        assert [e["name"] for e in series["files"]] == [f"{kind}_{n}" for n in names]
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("ParaView:")][-1]
    listed = line.removeprefix("ParaView: ").split(", ")
    assert listed == [
        str(drop_run / "frames" / "particles.vtkhdf.series"),
        str(drop_run / "frames" / "texels.vtkhdf.series"),
        str(out / "liquid.vtkhdf.series"),
        str(out / "air.vtkhdf.series"),
    ]
    assert all(Path(p).is_file() for p in listed)


def test_a_run_without_frames_renders_from_any_directory(tmp_path: Path, monkeypatch) -> None:
    """Without frames/ the scene comes from diagnostics.nc's scene_path (absolute), not the path typed."""
    repo = SCENES.parents[1]
    monkeypatch.chdir(repo)
    out = tmp_path / "run"
    run = ["run", "configs/scenes/drop.toml", "--device", "cpu", "--out", str(out), "--steps", "2", "--quiet"]
    assert main([*run, *DROP]) == 0
    monkeypatch.chdir(tmp_path)
    assert main(["render", str(out), "--device", "cpu", "--size", "16x12", "--samples", "1"]) == 0
    assert (out / "render" / "frame_00000002.png").is_file()


def test_pictures_during_a_run(tmp_path: Path) -> None:
    """output.render_images draws each frame while the run goes on, resumed runs append to frames.json."""
    out = tmp_path / "run"
    base = [
        "run",
        str(SCENES / "drop.toml"),
        "--device",
        "cpu",
        "--out",
        str(out),
        "--quiet",
        *DROP,
        "--set",
        "output.frames_every_steps=2",
        "--set",
        "output.render_images=true",
    ]
    assert main([*base, "--steps", "2"]) == 0
    assert main([*base, "--steps", "4", "--resume"]) == 0
    assert sorted(p.name for p in (out / "render").glob("frame_*.png")) == [
        "frame_00000000.png",
        "frame_00000002.png",
        "frame_00000004.png",
    ]
    index = json.loads((out / "frames" / "frames.json").read_text())
    assert [e["step"] for e in index["frames"]] == [0, 2, 4]
    # pictures are drawn of the frames: without them the scene is refused before anything is written
    bad = [
        "run",
        str(SCENES / "drop.toml"),
        "--out",
        str(tmp_path / "bad"),
        "--set",
        "output.render_images=true",
    ]
    assert main(bad) == 2 and not (tmp_path / "bad").exists()
    series = json.loads((out / "render" / "liquid.vtkhdf.series").read_text())
    assert [e["name"] for e in series["files"]] == [f"liquid_{k:08d}.vtkhdf" for k in (0, 2, 4)]
