"""What the one-line scene and sweep-spec errors say: a misspelt key names the close match and the keys its
table allows, an unknown key is reported before the required key it hides, an override into an array the
scene does not have says so, an unreadable file gives the operating system's reason, and an empty axis
says it needs a value. Each through the console entry point: exit 2, one line, file and key named."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hpcevap.config import load_scene
from hpcevap.config.air import AirConfig
from hpcevap.errors import SceneError, UserInputError
from hpcevap.sweep.spec import load_spec
from tests.foundation.test_config_errors import BASE

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str) -> str:
    """Run ``hpcevap ARGS``; assert exit 2, one line on stderr, no traceback; return that line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "hpcevap.cli", *args], capture_output=True, text=True, env=env, cwd=ROOT
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_unknown_key_suggests_the_close_match_and_lists_the_table(tmp_path: Path) -> None:
    scene = tmp_path / "F.toml"
    scene.write_text(BASE + "relative_humidty = 0.3\n")
    line = _cli("validate", str(scene))
    assert f"{scene}: air.relative_humidty: unknown key (did you mean relative_humidity? allowed: " in line
    allowed = line.split("allowed: ", 1)[1].rstrip(")").split(", ")
    assert allowed == list(AirConfig.model_fields)  # from the schema, not a hand list


def test_unknown_key_in_a_rigid_and_at_the_top_level(tmp_path: Path) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(
        BASE + "[[rigid]]\nshape = 'sphere'\ncenter_m = [0.1, 0.1, 0.1]\nradius_m = 0.02\nradus = 1\n"
    )
    with pytest.raises(SceneError) as exc:
        load_scene(scene)
    msg = str(exc.value)
    assert msg.startswith(f"{scene}: rigid[0].radus: unknown key (did you mean radius_m? allowed: ")
    assert "center_m" in msg and "point_m" not in msg  # the sphere's keys, not another shape's
    scene.write_text("colour = 'red'\n" + BASE)
    with pytest.raises(SceneError) as exc:
        load_scene(scene)
    msg = str(exc.value)
    assert "colour: unknown key (allowed: name, description, seed, domain, time" in msg
    assert "did you mean" not in msg  # nothing is close to colour


def test_misspelt_required_key_is_reported_as_the_unknown_key(tmp_path: Path) -> None:
    scene = tmp_path / "G.toml"
    scene.write_text(BASE.replace("dt_s = 0.01", "dt_sec = 0.01"))
    line = _cli("validate", str(scene))
    assert f"{scene}: time.dt_sec: unknown key (did you mean dt_s? allowed: dt_s, steps," in line
    assert line.endswith("[and 1 more error]")
    assert "required key is missing" not in line


def test_override_into_an_array_the_scene_lacks(tmp_path: Path) -> None:
    scene = "configs/scenes/drop_notex.toml"
    line = _cli("validate", scene, "--set", "air.blob.0.relative_humidity=1.0")
    assert line == (
        f"hpcevap: error: {scene}: --set air.blob.0.relative_humidity: air.blob has no element 0 "
        "(the scene has 0 blobs; --set cannot add one)"
    )
    with pytest.raises(SceneError, match=r"--set rigid\.3\.temperature_K: rigid has no element 3 \(the scene "
                       r"has 1 rigid;"):  # fmt: skip
        load_scene(ROOT / scene, ["rigid.3.temperature_K=300"])
    with pytest.raises(SceneError, match=r"rigid is an array: index it with a number \(0 to 0\), not 'x'"):
        load_scene(ROOT / scene, ["rigid.x.temperature_K=300"])
    assert load_scene(ROOT / scene, ["rigid.0.temperature_K=300"]).config.rigid[0].temperature_K == 300


@pytest.mark.skipif(not Path("/proc/self/mem").is_file(), reason="needs Linux /proc")
def test_unreadable_scene_gives_the_os_reason() -> None:
    line = _cli("validate", "/proc/self/mem")
    assert line == "hpcevap: error: /proc/self/mem: cannot read scene file: Input/output error (EIO)"


def test_unreadable_scene_reason_through_the_loader(tmp_path: Path, monkeypatch) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE)

    def refuse(self: Path, *args, **kwargs) -> str:
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_text", refuse)
    with pytest.raises(SceneError) as exc:
        load_scene(scene)
    assert str(exc.value) == f"{scene}: cannot read scene file: Permission denied (EACCES)"
    monkeypatch.undo()
    scene.write_bytes(b"\xff\xfe")
    with pytest.raises(SceneError, match="cannot read scene file: not UTF-8 text"):
        load_scene(scene)


def test_empty_axis_values(tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'name = "s"\nscene = "{ROOT / "configs/scenes/pool_box.toml"}"\n'
        '[[axis]]\nkey = "air.relative_humidity"\nvalues = []\n'
    )
    line = _cli("sweep", str(spec), "--dry-run")
    assert line == f"hpcevap: error: {spec}: axis.0.values: needs at least one value"
    spec.write_text('name = "s"\nscene = "x.toml"\naxis = []\n')
    with pytest.raises(UserInputError) as exc:
        load_spec(spec)
    assert str(exc.value) == f"{spec}: axis: needs at least one [[axis]] table"
