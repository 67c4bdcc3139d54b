"""Sweep specs: validation (one line naming file, key and what is allowed; exit 2), value forms,
combinations, repeats, stable ids, --dry-run and shards. Nothing is simulated here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hpcevap.cli import main
from hpcevap.errors import UserInputError
from hpcevap.sweep.spec import parse_shard, resolve
from tests.sweep.helpers import PLATE_HUMIDITY, ROOT, write_spec


def _spec(tmp_path: Path, axes: str, **kw) -> Path:
    return write_spec(tmp_path / "spec.toml", axes=axes, steps=kw.pop("steps", 5), **kw)


def _error(capsys, spec: Path) -> str:
    assert main(["sweep", str(spec), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    return err


def test_shipped_specs_resolve() -> None:
    sizes = {p.stem: len(resolve(p).instances) for p in sorted((ROOT / "configs" / "sweeps").glob("*.toml"))}
    assert sizes == {"drop_plate_humidity": 25, "drop_plate_humidity_test": 4,
                     "drop_plate_humidity_bench": 8, "drop_plate_humidity_gpu": 16, "pool_box": 12,
                     "pool_box_test": 6}  # fmt: skip
    drop = resolve(ROOT / "configs" / "sweeps" / "drop_plate_humidity.toml")
    temps = sorted({i.parameters["plate_temperature_K"] for i in drop.instances})
    np.testing.assert_allclose(np.array(temps) - 273.15, [40, 80, 120, 160, 200], atol=1e-9)
    assert {i.scene.config.rigid[0].temperature_K for i in drop.instances} == set(temps)


def test_unknown_key_names_the_allowed_ones(tmp_path: Path, capsys) -> None:
    spec = _spec(tmp_path, PLATE_HUMIDITY.replace('name = "relative_humidity"', 'nme = "x"'))
    err = _error(capsys, spec)
    assert f"{spec}: axis.1.nme: unknown key (allowed: key, name, values, linspace" in err


def test_axis_key_the_scene_lacks_names_the_instance(tmp_path: Path, capsys) -> None:
    spec = _spec(tmp_path, '[[axis]]\nkey = "air.relative_humidty"\nvalues = [0.2]\n')
    err = _error(capsys, spec)
    assert "instance 0 (air__relative_humidty=0.2)" in err and "air.relative_humidty: unknown key" in err


def test_value_the_scene_refuses_names_the_instance(tmp_path: Path, capsys) -> None:
    spec = _spec(tmp_path, '[[axis]]\nkey = "air.relative_humidity"\nname = "rh"\nvalues = [0.5, 1.5]\n')
    err = _error(capsys, spec)
    assert "instance 1 (rh=1.5)" in err and "air.relative_humidity" in err and "1.5" in err


def test_value_forms_combinations_and_repeats(tmp_path: Path, capsys) -> None:
    axes = (
        '[[axis]]\nkey = "rigid.0.temperature_K"\nname = "T"\nrange = [300.0, 340.0, 20.0]\n'
        '[[axis]]\nkey = "air.relative_humidity"\nname = "rh"\nlogspace = [0.01, 1.0, 3]\n'
    )
    sw = resolve(_spec(tmp_path, axes))
    assert [(i.parameters["T"], round(i.parameters["rh"], 12)) for i in sw.instances][:4] == [
        (300.0, 0.01), (300.0, 0.1), (300.0, 1.0), (320.0, 0.01)]  # fmt: skip
    assert len(sw.instances) == 9
    zipped = resolve(_spec(tmp_path, 'combine = "zip"\n' + axes))
    assert [(i.parameters["T"], round(i.parameters["rh"], 12)) for i in zipped.instances] == [
        (300.0, 0.01), (320.0, 0.1), (340.0, 1.0)]  # fmt: skip
    uneven = _spec(tmp_path, 'combine = "zip"\n' + axes.replace("3]", "2]"))
    assert "combine = 'zip' needs axes of equal length" in _error(capsys, uneven)
    seeded = resolve(_spec(tmp_path, axes.split('[[axis]]\nkey = "air')[0] + "[repeats]\nseeds = [3, 7]\n"))
    assert [i.parameters["seed"] for i in seeded.instances] == [3, 7, 3, 7, 3, 7]
    assert len({i.id for i in seeded.instances}) == 6 and seeded.parameter_names == ["T", "seed"]


def test_ids_come_from_the_resolved_scene(tmp_path: Path) -> None:
    a = resolve(_spec(tmp_path, PLATE_HUMIDITY))
    swapped = PLATE_HUMIDITY.replace("[313.15, 473.15]", "[473.15, 313.15, 353.15]")
    b = resolve(write_spec(tmp_path / "b.toml", axes=swapped, steps=99))
    ids_a = {tuple(i.parameters.values()): i.id for i in a.instances}
    ids_b = {tuple(i.parameters.values()): i.id for i in b.instances}
    assert all(ids_b[k] == v for k, v in ids_a.items())  # order, other values and stop criteria do not matter
    assert a.sha256 != b.sha256
    assert all(i.id == i.scene.physics_sha256[:12] for i in a.instances)


def test_an_axis_the_physics_ignores_is_refused(tmp_path: Path, capsys) -> None:
    spec = _spec(tmp_path, '[[axis]]\nkey = "output.diagnostics_every_steps"\nvalues = [1, 2]\n')
    assert "resolves to the same scene as instance 0" in _error(capsys, spec)


def test_dry_run_lists_ids_and_cost_largest_first(tmp_path: Path, capsys) -> None:
    spec = _spec(tmp_path, '[[axis]]\nkey = "air.cell_size_m"\nname = "dx"\nvalues = [0.016, 0.008]\n')
    assert main(["sweep", str(spec), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    sw = resolve(spec)
    assert "2 of 2 instances" in lines[0]
    assert lines[2].split()[1] == sw.instances[1].id and "dx=0.008" in lines[2]  # 8x the cells: first
    assert sw.instances[1].cost > 4 * sw.instances[0].cost


def test_shards_are_disjoint_and_cover_the_sweep(capsys) -> None:
    spec = ROOT / "configs" / "sweeps" / "pool_box.toml"
    everything = {i.id for i in resolve(spec).instances}
    parts = []
    for k in range(3):
        assert main(["sweep", str(spec), "--dry-run", "--shard", f"{k}/3"]) == 0
        parts.append({line.split()[1] for line in capsys.readouterr().out.splitlines()[2:]})
    assert set().union(*parts) == everything and sum(map(len, parts)) == len(everything)
    assert parse_shard("2/3") == (2, 3)
    for bad in ("3/3", "1", "a/b", "-1/2"):
        with pytest.raises(UserInputError, match="allowed is I/N"):
            parse_shard(bad)


@pytest.mark.parametrize(
    ("change", "says"),
    [
        (("steps = 5", "steps = true"), "stop.steps: must be a valid integer (got True)"),
        (("steps = 5", 'steps = "5"'), "stop.steps: must be a valid integer (got '5')"),
        (
            ("steps = 5", 'steps = 5\nwall_time_limit_s = "60"'),
            "stop.wall_time_limit_s: must be a valid number",
        ),
        (("values = [0.1, 0.9]", 'linspace = ["0.1", 0.9, 2]'), "axis.1.linspace.0: must be a valid number"),
        (
            ("[stop]", "[repeats]\nseeds = [true]\n[stop]"),
            "repeats.seeds.0: must be a valid integer (got True)",
        ),
        (('name = "t"', 'name = "../../evil"'), "name: must be a name, not a path"),
        (
            ('name = "relative_humidity"', 'name = "dt"'),
            "axis.1.name: 'dt' is already a variable or coordinate",
        ),
        (('name = "relative_humidity"', 'name = "time"'), "axis.1.name: 'time' is already a variable"),
        (('name = "relative_humidity"', 'name = "steps"'), "axis.1.name: 'steps' is already a variable"),
        (('name = "relative_humidity"', 'name = "plate_temperature_K"'), "two axes are named 'plate_temper"),
        (
            ('key = "air.relative_humidity"', 'key = "rigid.0.temperature_K"'),
            "the same key 'rigid.0.temperat",
        ),
    ],
)
def test_spec_types_are_strict_and_names_free(tmp_path: Path, capsys, change, says) -> None:
    """As a scene: no coerced types (a bool or a quoted number is not a count), a name that is not a path,
    and an axis name sweep.nc does not already use (else aggregation fails after the whole sweep ran)."""
    spec = _spec(tmp_path, PLATE_HUMIDITY)
    text = spec.read_text()
    assert change[0] in text
    spec.write_text(text.replace(change[0], change[1], 1))
    err = _error(capsys, spec)
    assert f"{spec}: " in err and says in err, err
