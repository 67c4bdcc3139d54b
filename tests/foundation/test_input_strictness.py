"""Issue 9, strict input: no type coercion, bounded nesting, a BOM, temperatures the formulas hold, a sane dt.

Each case failed on 207f2e0 (coerced silently, a RecursionError traceback, "Invalid statement", or "diverged
at step 0" among NumPy warnings) and must now be one line on stderr, exit 2, naming file and key.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hpcevap.cli import main
from hpcevap.config import load_scene
from hpcevap.config.base import DT_MAX_S, TEMPERATURE_MAX_K, TEMPERATURE_MIN_K
from tests.foundation.test_config_errors import BASE  # the same tiny scene

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"


def _one_line_error(capsys, argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# (--set item, key the line must name, the allowed type it must state)
COERCIONS = [
    ("time.dt_s=true", "time.dt_s", "must be a number, not a boolean"),
    ('time.dt_s="0.02"', "time.dt_s", "must be a number, not a string"),
    ('air.solve_flow="off"', "air.solve_flow", "must be true or false, not a string"),
    ("air.solve_flow=off", "air.solve_flow", "must be true or false, not a string"),  # bare word
    ("air.solve_flow=1", "air.solve_flow", "must be true or false, not an integer"),
    ("time.steps=2.0", "time.steps", "must be an integer"),
    ("time.steps=true", "time.steps", "must be an integer"),
    ('domain.size_m=[0.2, "0.2", 0.2]', "domain.size_m[1]", "must be a number, not a string"),
    ("name=7", "name", "must be a quoted string"),
    ("air=3", "air", "must be a table"),
]


@pytest.mark.parametrize("item,key,allowed", COERCIONS, ids=[c[0] for c in COERCIONS])
def test_no_type_coercion(item: str, key: str, allowed: str, tmp_path: Path, capsys) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE)
    line = _one_line_error(capsys, ["validate", str(scene), "--set", item])
    assert str(scene) in line and f" {key}: " in line and allowed in line, line


FILE_COERCIONS = [
    ("dt_s = 0.01", "dt_s = true", "time.dt_s", "must be a number, not a boolean"),
    ("dt_s = 0.01", 'dt_s = "0.02"', "time.dt_s", "must be a number, not a string"),
    ("cell_size_m = 0.05", 'cell_size_m = 0.05\nsolve_flow = "off"', "air.solve_flow", "true or false"),
]


@pytest.mark.parametrize("old,new,key,allowed", FILE_COERCIONS, ids=[c[1] for c in FILE_COERCIONS])
def test_no_type_coercion_in_the_file(old: str, new: str, key: str, allowed: str, tmp_path: Path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE.replace(old, new))
    line = _one_line_error(capsys, ["validate", str(scene)])
    assert str(scene) in line and f" {key}: " in line and allowed in line, line


def test_integers_are_accepted_where_floats_go(tmp_path: Path) -> None:
    """The one conversion kept: TOML ``dt_s = 1`` means 1.0 s (exact for every |n| < 2**53)."""
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE.replace("dt_s = 0.01", "dt_s = 1"))
    cfg = load_scene(scene, ["air.temperature_K=300"]).config
    assert cfg.time.dt_s == 1.0 and isinstance(cfg.time.dt_s, float)
    assert cfg.air.temperature_K == 300.0


@pytest.mark.parametrize("shape", ["array", "inline_table", "dotted_key"])
@pytest.mark.parametrize("depth", [20, 600, 5000])
def test_deep_nesting_is_one_line(shape: str, depth: int, tmp_path: Path, capsys) -> None:
    """Deep TOML is refused with one line, not a RecursionError (600 and 5000 overflowed tomllib or the
    walks after it on 207f2e0; 20 is just past the limit and parses fine)."""
    value = {
        "array": "[" * depth + "]" * depth,
        "inline_table": "{a = " * depth + "1" + "}" * depth,
        "dotted_key": None,
    }[shape]
    scene = tmp_path / "scene.toml"
    if shape == "dotted_key":
        scene.write_text(BASE + ".".join(["deep"] * depth) + " = 1\n")
    else:
        scene.write_text(f"deep = {value}\n" + BASE)
    line = _one_line_error(capsys, ["validate", str(scene)])
    assert str(scene) in line and "nested more than" in line, line
    scene.write_text(BASE)
    item = "deep." * (depth - 1) + "deep=1" if shape == "dotted_key" else f"deep={value}"
    line = _one_line_error(capsys, ["validate", str(scene), "--set", item])
    assert "nested more than" in line or "nests more than" in line, line


def test_a_newline_in_a_set_value_is_refused(tmp_path: Path, capsys) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE)
    line = _one_line_error(capsys, ["validate", str(scene), "--set", 'description="a"\n[liquid]'])
    assert "one line" in line


def test_toml_dates_are_refused(tmp_path: Path, capsys) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE)
    line = _one_line_error(capsys, ["validate", str(scene), "--set", "name=1979-05-27"])
    assert " name: " in line and "date" in line


def test_utf8_bom_is_accepted(tmp_path: Path) -> None:
    """Windows editors write a byte-order mark; tomllib reads it as "Invalid statement (line 1, column 1)"."""
    scene = tmp_path / "scene.toml"
    scene.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    loaded = load_scene(scene)
    assert loaded.config.name == "tiny" and not loaded.text.startswith("\ufeff")


# Every temperature key of the schema, as a --set item with a placeholder for the value.
TEMPERATURE_KEYS = [
    ("humid_box", "air.temperature_K={}"),
    ("humid_box", "air.blob.0.temperature_K={}"),
    ("humid_channel", "air.inflow.0.temperature_K={}"),
    ("drop_plate", "rigid.0.temperature_K={}"),
    ("drop_plate", "liquid.blocks.0.temperature_K={}"),
]


@pytest.mark.parametrize(
    "scene_name,item", TEMPERATURE_KEYS, ids=[k[1].split("=")[0] for k in TEMPERATURE_KEYS]
)
def test_temperatures_within_the_formulas(scene_name: str, item: str, capsys) -> None:
    """[0 degC, T_c): no ice model below, no Wagner-Pruss saturation above the critical point (647.096 K).
    The ends themselves: 0 degC is a scene's (a plate at the freezing point), T_c is not."""
    path = SCENES / f"{scene_name}.toml"
    key = item.split("=")[0].replace(".0.", "[0].")
    for bad in (5.0, 273.0, TEMPERATURE_MAX_K, 700.0, 1999.0):
        line = _one_line_error(capsys, ["validate", str(path), "--set", item.format(bad)])
        assert f" {key}: " in line and "273.15" in line and "647.096" in line, line
    for good in (TEMPERATURE_MIN_K, 373.15, 600.0):
        assert load_scene(path, [item.format(good)]) is not None


def test_huge_dt_is_refused_by_the_schema(tmp_path: Path, capsys) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE)
    line = _one_line_error(capsys, ["validate", str(scene), "--set", "time.dt_s=1e308"])
    assert " time.dt_s: " in line and "3600" in line
    assert load_scene(scene, [f"time.dt_s={DT_MAX_S}"]).config.time.dt_s == DT_MAX_S


def test_largest_dt_runs_without_numpy_warnings(tmp_path: Path) -> None:
    """At the schema's largest dt a tiny air scene runs through the console entry point with nothing on
    stderr: no NumPy overflow or invalid-value warnings (207f2e0 printed them before "diverged at step 0")."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "hpcevap.cli",
            "run",
            str(SCENES / "humid_box.toml"),
            "--device",
            "cpu",
            "--quiet",
            "--steps",
            "2",
            "--out",
            str(out),
            "--set",
            "air.cell_size_m=0.1",
            "--set",
            f"time.dt_s={DT_MAX_S}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Warning" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    "sets,allowed",
    [
        (['air.boundary.x_min="wall"', 'air.boundary.x_max="wall"'], 'to "open"'),
        (["air.solve_flow=false"], "set solve_flow = true"),
    ],
    ids=["closed_box", "frozen_flow"],
)
def test_an_inflow_with_nowhere_to_go_is_refused(sets: list[str], allowed: str, tmp_path: Path, capsys):
    """Both diverged to NaN at step 10 (the projection of a closed box with a net inflow has no solution; a
    frozen still-air field piles the inflow up at the nozzle): refused before anything is written."""
    out = tmp_path / "run"
    argv = ["run", str(SCENES / "sca_logo_tex.toml"), "--device", "cpu", "--out", str(out)]
    line = _one_line_error(capsys, [*argv, *[a for s in sets for a in ("--set", s)]])
    assert "sca_logo_tex.toml: air: air.inflow" in line and allowed in line, line
    assert not out.exists()
