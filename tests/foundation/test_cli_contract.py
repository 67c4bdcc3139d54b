"""What a user meets at the command line: CF coordinates and provenance of the NetCDF files, the ``outputs:``
line, ``bench``'s table, ``--resume --overwrite``, a damaged checkpoint's one line before anything else,
``python -m hpcevap``, ``validate`` refusing what ``run``'s set-up refuses (nozzles, rigids and liquid blocks
outside the domain, liquid lost to the wall clearance, unreadable mask images, the memory estimate) with
nothing already written damaged, the memory hint, and the sweep spec's read errors."""

from __future__ import annotations

import errno
import subprocess
import sys
from pathlib import Path

import h5py
import netCDF4
import numpy as np
import pytest

import hpcevap.estimate as estimate_mod
from hpcevap.cli import main
from hpcevap.config import load_scene
from hpcevap.errors import UserInputError
from hpcevap.model import Model

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "configs" / "scenes"
SCENE = SCENES / "humid_box.toml"
SMALL = ["--set", "air.cell_size_m=0.05"]


def _run(out: Path, *extra: str) -> int:
    return main(["run", str(SCENE), "--device", "cpu", *SMALL, "--out", str(out), *extra])


def _files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def _error_lines(err: str) -> list[str]:
    return [ln for ln in err.strip().splitlines() if not ln.startswith("hpcevap: warning:")]


# -- 1-3: fields.nc and diagnostics.nc, the outputs line ---------------------------------------------------
def test_netcdf_coordinates_provenance_and_the_outputs_line(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "2", "--set", "output.fields_every_steps=1") == 0
    stdout = capsys.readouterr().out
    snapshots = sorted((out / "fields").glob("fields_*.nc"))
    assert len(snapshots) == 3
    with netCDF4.Dataset(out / "diagnostics.nc") as diag:
        assert "_FillValue" not in diag["time"].ncattrs()
        provenance = {k: diag.getncattr(k) for k in ("hpcevap_version", "scene_name", "scene_text")}
        provenance["scene_sha256"] = diag.getncattr("scene_sha256")
    for path in [out / "fields.nc", *snapshots]:
        with netCDF4.Dataset(path) as ds:
            for name in ("time", "x", "y", "z"):
                assert "_FillValue" not in ds[name].ncattrs(), (path.name, name)
            for name in ("x", "y", "z"):
                attrs = set(ds[name].ncattrs())
                assert {"axis", "units", "long_name"} <= attrs, (path.name, name, attrs)
                assert ds[name].getncattr("axis") == name.upper() and ds[name].getncattr("units") == "m"
            assert {k: ds.getncattr(k) for k in provenance} == provenance, path.name
            assert ds.getncattr("Conventions").startswith("CF-")
    line = next(ln for ln in stdout.splitlines() if ln.startswith("outputs:"))
    for name in ("diagnostics.nc", "checkpoint.h5", "fields.nc", "fields"):
        assert str(out / name) in line, line
    assert "images" not in line and "frames" not in line  # not written by this run


# -- 4: bench -------------------------------------------------------------------------------------------
def test_bench_prints_the_header_once_then_the_rows(capsys) -> None:
    argv = ["bench", "humid_box", "--device", "cpu", "--steps", "1", "--warmup", "0"]
    assert main([*argv, "--set", "air.cell_size_m=0.0625"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [i for i, ln in enumerate(lines) if ln.startswith("humid_box ")]
    heads = [i for i, ln in enumerate(lines) if ln.startswith("scene ")]
    assert len(rows) == 1 and heads == [0] and rows[0] == 2, lines


# -- 5, 6: --resume ---------------------------------------------------------------------------------------
def test_resume_with_overwrite_is_a_usage_error(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "2", "--quiet") == 0
    before = _files(out)
    capsys.readouterr()
    assert _run(out, "--steps", "4", "--resume", "--overwrite") == 2
    captured = capsys.readouterr()
    err = _error_lines(captured.err)
    assert len(err) == 1 and "--overwrite" in err[0] and "--resume" in err[0], err
    assert captured.out == ""
    assert _files(out) == before


def test_a_checkpoint_failing_its_checksum_is_the_only_output(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _run(out, "--steps", "2", "--quiet") == 0
    with h5py.File(out / "checkpoint.h5", "r+") as f:
        group = f["systems/air"]
        key = max(sorted(group), key=lambda k: group[k].size)
        data = np.array(group[key])
        data.view(np.uint8).reshape(-1)[data.nbytes // 2] ^= 0x10
        group[key][...] = data
    before = _files(out)
    capsys.readouterr()
    assert _run(out, "--steps", "4", "--resume") == 2  # not --quiet: the header would go to stdout
    captured = capsys.readouterr()
    assert captured.out == "", captured.out
    err = _error_lines(captured.err)
    assert len(err) == 1 and "sha256 checksum" in err[0], err
    assert _files(out) == before


# -- 7: python -m hpcevap ---------------------------------------------------------------------------------
@pytest.mark.parametrize("args", [["--help"], ["info"]])
def test_python_m_hpcevap(args: list[str]) -> None:
    proc = subprocess.run([sys.executable, "-m", "hpcevap", *args], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert ("usage: hpcevap" if args == ["--help"] else "hpcevap ") in proc.stdout


# -- 8, 9: validate refuses what run refuses; the memory hint; blocks clipped to the domain ---------------
REFUSED_AT_SETUP = [
    ("humid_channel", ["air.inflow.0.center_m=[5.0,5.0]"], "air.inflow[0]"),
    ("drop_notex", ["air.cell_size_m=0.008", "rigid.0.point_m=[1.0,1.0,1.0]"], "rigid[0]"),
    ("drop_notex", ["air.cell_size_m=0.008", "liquid.blocks.0.radius_m=3.3"], "memory estimate"),
    ("drop_notex", ["air.cell_size_m=0.008", "liquid.blocks.0.center_m=[1.0,1.0,1.0]"], "liquid.blocks[0]"),
    (
        "drop_notex",
        ["air.cell_size_m=0.008", "liquid.blocks.0.center_m=[0.063,0.0,0.02]"],
        "liquid.blocks[0]",
    ),
    ("drop_notex", ["air.cell_size_m=0.008", "liquid.particle_spacing_m=2.0"], "liquid.blocks[0]"),
]


@pytest.mark.parametrize("name,overrides,key", REFUSED_AT_SETUP, ids=[r[2] for r in REFUSED_AT_SETUP])
def test_validate_refuses_what_run_refuses_at_setup(
    name: str, overrides: list[str], key: str, tmp_path: Path, capsys, monkeypatch
) -> None:
    monkeypatch.setattr(estimate_mod, "_host_available", lambda: 8 * 1024**3)
    sets = [a for o in overrides for a in ("--set", o)]
    scene = str(SCENES / f"{name}.toml")
    assert main(["run", scene, "--device", "cpu", "--quiet", "--out", str(tmp_path / "run"), *sets]) == 2
    run_err = _error_lines(capsys.readouterr().err)

    def no_build(*args, **kwargs):
        raise AssertionError("validate built the model")

    monkeypatch.setattr(Model, "from_scene", no_build)
    assert main(["validate", scene, "--device", "cpu", *sets]) == 2
    captured = capsys.readouterr()
    err = _error_lines(captured.err)
    assert len(err) == 1 and f"{name}.toml: {key}" in err[0], err
    assert err == run_err
    assert "valid scene" not in captured.out


def test_memory_hint_points_up_and_names_the_block(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(estimate_mod, "_host_available", lambda: 8 * 1024**3)
    scene = load_scene(SCENES / "drop_notex.toml", ["air.cell_size_m=0.008", "liquid.blocks.0.radius_m=3.3"])
    est = estimate_mod.estimate(scene)
    with pytest.raises(UserInputError) as exc:
        estimate_mod.check_fits(est, "cpu", file="drop_notex.toml")
    msg = str(exc.value)
    assert "turn up liquid.particle_spacing_m" in msg and "turn down" not in msg, msg
    assert "liquid.blocks[0] smaller" in msg, msg
    huge = load_scene(SCENES / "humid_box.toml", ["air.cell_size_m=0.00048828125"])
    with pytest.raises(UserInputError, match="turn up air.cell_size_m"):
        estimate_mod.check_fits(estimate_mod.estimate(huge), "cpu", file="humid_box.toml")


def test_liquid_blocks_are_counted_inside_the_domain_only() -> None:
    s = 0.001
    base = ["air.cell_size_m=0.008", f"liquid.particle_spacing_m={s}"]
    inside = estimate_mod.scene_counts(load_scene(SCENES / "drop_notex.toml", base))
    r = 0.0033
    assert inside.liquid_initial == int(4.0 / 3.0 * np.pi * (r / s) ** 3) + 1  # inside: as before
    # a sphere that covers the whole 0.128 m domain: the domain's volume, not the sphere's (1.5e11)
    big = estimate_mod.scene_counts(
        load_scene(SCENES / "drop_notex.toml", [*base, "liquid.blocks.0.radius_m=3.3"])
    )
    assert 0.97 <= big.liquid_initial / (0.128 / s) ** 3 <= 1.03, big.liquid_initial
    assert big.block_lattice[0] == (2 * (int(np.ceil(3.3 / s)) + 1) + 1) ** 3  # the lattice is built in full
    # half of the drop below the domain's floor (z from -0.012): about half the particles
    low = ["liquid.blocks.0.center_m=[0.0,0.0,-0.012]"]
    half = estimate_mod.scene_counts(load_scene(SCENES / "drop_notex.toml", [*base, *low]))
    assert 0.45 <= half.liquid_initial / inside.liquid_initial <= 0.55, half.liquid_initial
    # entirely outside: none
    away = ["liquid.blocks.0.center_m=[0.0,0.0,-0.5]"]
    assert (
        estimate_mod.scene_counts(load_scene(SCENES / "drop_notex.toml", [*base, *away])).liquid_initial == 0
    )


# -- 10: sweep spec ---------------------------------------------------------------------------------------
def test_sweep_spec_read_error_names_the_reason(tmp_path: Path, monkeypatch) -> None:
    from hpcevap.sweep.spec import load_spec

    spec = tmp_path / "sweep.toml"
    spec.write_text("")

    def refuse(self, *args, **kwargs):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(Path, "read_text", refuse)
    with pytest.raises(UserInputError) as exc:
        load_spec(spec)
    assert "Input/output error (EIO)" in str(exc.value), str(exc.value)


def test_a_refused_scene_leaves_the_earlier_run_whole(tmp_path: Path, capsys) -> None:
    """``--overwrite`` with a liquid block outside the domain: exit 2 at set-up, the earlier run untouched
    (it used to run, break the outside-domain bound at step 0 with exit 3 and replace the run)."""
    out = tmp_path / "run"
    assert _run(out, "--steps", "2") == 0
    before = _files(out)
    scene = str(SCENES / "drop_notex.toml")
    sets = ["--set", "air.cell_size_m=0.008", "--set", "liquid.blocks.0.center_m=[1.0,1.0,1.0]"]
    assert main(["run", scene, "--device", "cpu", "--quiet", "--overwrite", "--out", str(out), *sets]) == 2
    err = _error_lines(capsys.readouterr().err)
    assert len(err) == 1 and "liquid.blocks[0]" in err[0] and "outside the domain box" in err[0], err
    assert _files(out) == before


def test_an_unreadable_mask_image_is_a_scene_error(tmp_path: Path, capsys) -> None:
    scene = tmp_path / "logo.toml"
    text = (SCENES / "sca_logo_tex.toml").read_text()
    lines = [ln if not ln.startswith("mask_image") else 'mask_image = "junk.png"' for ln in text.splitlines()]
    scene.write_text("\n".join(lines) + "\n")
    (tmp_path / "junk.png").write_bytes(
        np.random.default_rng(0).integers(0, 256, 500, dtype=np.uint8).tobytes()
    )
    for cmd in (
        ["validate", str(scene), "--device", "cpu"],
        ["run", str(scene), "--device", "cpu", "--quiet", "--out", str(tmp_path / "run")],
    ):
        assert main(cmd) == 2
        err = _error_lines(capsys.readouterr().err)
        assert len(err) == 1 and "rigid[0].texture.mask_image" in err[0] and "junk.png" in err[0], err
    assert not (tmp_path / "run").exists()


def test_stress_without_out_is_one_line(capsys) -> None:
    assert main(["stress"]) == 2
    err = _error_lines(capsys.readouterr().err)
    assert len(err) == 1 and "--out" in err[0] and "hpcevap stress" in err[0], err
