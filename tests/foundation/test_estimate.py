"""Issue 9, memory up front: the estimate against what Warp really allocates, and refusals before allocating.

The estimate (hpcevap/estimate.py) is counted from the scene alone; here it is held against Warp's allocation
tracker (every Warp array and the hash grids' native buffers) while the systems are built. Two checks:

- the total within [0.8, 1.5] of the measured bytes: the estimate leans high on purpose (block volumes over
  s^3 before the wall clearance drops particles; every rigid particle given all boundary layers), and the
  three hash grids of 16 MiB each dominate small liquid scenes, so the total alone would hide a wrong slope;
- the growth between two resolutions of one scene within the same band: that is the per-particle and
  per-cell cost, which decides whether a scene 1000 times larger is refused correctly.
"""

from __future__ import annotations

import gc
from pathlib import Path

import pytest
import warp as wp

import hpcevap.estimate as estimate_mod
from hpcevap.cli import main
from hpcevap.config import load_scene
from hpcevap.estimate import estimate, scene_counts
from hpcevap.model import Model, init_warp

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
init_warp()
DEVICES = [d.alias for d in wp.get_devices()]

BAND = (0.8, 1.5)

# (scene, coarse overrides, fine overrides): small enough to build in seconds on the CPU
CASES = [
    ("humid_box", ["air.cell_size_m=0.03125"], ["air.cell_size_m=0.02"]),
    ("hydrostatic", [], ["liquid.particle_spacing_m=0.0025"]),
    (
        "drop_notex",
        ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001"],
        ["air.cell_size_m=0.006", "liquid.particle_spacing_m=0.0007"],
    ),
]


def _tracked_bytes() -> int:
    from warp._src.context import runtime

    return int(runtime.core.wp_alloc_tracker_get_current_bytes())


def _measure(name: str, overrides: list[str], device: str) -> tuple[int, int, Model]:
    """(estimated, measured) device bytes of building the scene's systems."""
    scene = load_scene(SCENES / f"{name}.toml", overrides)
    gc.collect()  # arrays of an earlier model freed during this build would count against it
    with wp.ScopedMemoryTracker("estimate-calibration", print=False) as tracker:
        tracker.clear()  # only what this build allocates is live
        before = _tracked_bytes()
        model = Model.from_scene(scene, device)
        wp.synchronize_device(device)
        measured = _tracked_bytes() - before
    return estimate(scene).device_total, measured, model


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name,coarse,fine", CASES, ids=[c[0] for c in CASES])
def test_estimate_matches_allocations(name: str, coarse: list[str], fine: list[str], device: str) -> None:
    est_c, got_c, model = _measure(name, coarse, device)
    assert BAND[0] <= est_c / got_c <= BAND[1], (est_c, got_c)
    # the counts are upper bounds of what set-up builds (the cells exactly)
    counts = scene_counts(model.scene)
    if model.air is not None:
        assert counts.cells == model.air.cell_vapor.size
    if model.liquid is not None:
        assert model.liquid.capacity <= counts.liquid_capacity <= 2 * model.liquid.capacity
        assert model.liquid.boundary_count <= counts.boundary_particles
    if model.rigids is not None:
        assert model.rigids.count <= counts.rigid_particles <= 1.2 * model.rigids.count
    del model
    est_f, got_f, model = _measure(name, fine, device)
    assert BAND[0] <= est_f / got_f <= BAND[1], (est_f, got_f)
    assert got_f - got_c > 2**20, "the fine case must grow the state for the slope to mean anything"
    slope = (est_f - est_c) / (got_f - got_c)
    assert BAND[0] <= slope <= BAND[1], (est_f - est_c, got_f - got_c)


def test_validate_prints_the_estimate(capsys) -> None:
    assert main(["validate", str(SCENES / "drop.toml")]) == 0
    out = capsys.readouterr().out
    assert "estimate: device arrays" in out and "output" in out and "texels" in out


def _no_build(*args, **kwargs):
    raise AssertionError("the run allocated the model although the estimate cannot fit")


REFUSED = [
    # issue 9: ~43 M particles (the estimate counts 44 M before the wall clearance drops some)
    ("hydrostatic", ["liquid.particle_spacing_m=0.0002"], "liquid.particle_spacing_m"),
    # issue 9: a 1024^3 grid, 252 GiB of air arrays
    ("humid_box", ["air.cell_size_m=0.00048828125"], "air.cell_size_m"),
]


@pytest.mark.parametrize("name,overrides,knob", REFUSED, ids=[r[0] for r in REFUSED])
def test_run_refuses_what_cannot_fit_before_allocating(
    name: str, overrides: list[str], knob: str, tmp_path: Path, capsys, monkeypatch
) -> None:
    """An 8 GiB host: one line, exit 2, naming the estimate and the knob; the model is never built and the
    run directory never made."""
    monkeypatch.setattr(estimate_mod, "_host_available", lambda: 8 * 1024**3)
    monkeypatch.setattr(Model, "from_scene", _no_build)
    out = tmp_path / "run"
    argv = ["run", str(SCENES / f"{name}.toml"), "--device", "cpu", "--out", str(out), "--quiet"]
    for o in overrides:
        argv += ["--set", o]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "memory estimate" in err[0] and "GiB" in err[0] and knob in err[0], err[0]
    assert not out.exists()


def test_warning_above_the_fraction(monkeypatch) -> None:
    """Between WARN_FRACTION and all of the memory: a warning line, not a refusal."""
    scene = load_scene(SCENES / "humid_box.toml", ["air.cell_size_m=0.0078125"])
    est = estimate(scene)
    need = est.host_total("cpu") - estimate_mod.HOST_BASELINE
    monkeypatch.setattr(estimate_mod, "_host_available", lambda: int(need / 0.9))
    warnings = estimate_mod.check_fits(est, "cpu", file="scene.toml")
    assert len(warnings) == 1 and "90 %" in warnings[0]
    monkeypatch.setattr(estimate_mod, "_host_available", lambda: int(need / 0.5))
    assert estimate_mod.check_fits(est, "cpu", file="scene.toml") == []


def test_output_volume_counts_the_schedule(tmp_path: Path) -> None:
    """Field snapshots scale the output with the schedule; one more snapshot adds its bytes twice (the
    snapshot file and its copy in the joined fields.nc)."""
    base = ["air.cell_size_m=0.03125", "time.steps=300"]
    a = estimate(load_scene(SCENES / "humid_box.toml", [*base, "output.fields_every_steps=100"]))
    b = estimate(load_scene(SCENES / "humid_box.toml", [*base, "output.fields_every_steps=50"]))
    assert a.counts.field_snapshots == 4 and b.counts.field_snapshots == 7
    per_snapshot = 2 * estimate_mod.FIELDS_PER_CELL * a.counts.cells
    assert b.output["fields"] - a.output["fields"] == 3 * per_snapshot
    warnings = estimate_mod.check_fits(b, "cpu", file="scene.toml", out=tmp_path)
    assert not any("outputs may reach" in w for w in warnings)


def test_fixed_dt_above_the_stable_step_is_warned() -> None:
    """The stability map's fixed-dt hydrostatic explodes from 4x the default dt (2.4x the start-up bound);
    above the bound the run warns before it starts, at or below it, or with the adaptive dt, it does not."""
    from hpcevap.estimate import fixed_dt_warning

    path = SCENES / "hydrostatic.toml"
    model = Model.from_scene(load_scene(path, ["time.dt_s=0.008", "time.adaptive=false"]), "cpu")
    bound = model.liquid.max_stable_dt()
    warning = fixed_dt_warning(model)
    assert (
        warning is not None
        and f"{0.008 / bound:.1f} x the liquid's" in warning
        and "time.adaptive" in warning
    )
    model = Model.from_scene(load_scene(path, [f"time.dt_s={0.9 * bound}", "time.adaptive=false"]), "cpu")
    assert fixed_dt_warning(model) is None
    model = Model.from_scene(load_scene(path, ["time.dt_s=0.008"]), "cpu")
    assert fixed_dt_warning(model) is None


def test_a_liquid_of_a_few_particles_is_warned(tmp_path: Path, capsys) -> None:
    """drop_notex at 2.5 mm starts with 6 particles (thrown apart at step 39: docs/physics.md, "Coarse
    liquid"): run warns once, on stderr and in run.log, and validate warns too; at 1 mm (142) neither does."""
    from hpcevap.estimate import SPARSE_LIQUID_PARTICLES, sparse_liquid_warning

    path = SCENES / "drop_notex.toml"
    coarse = ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.0025"]
    model = Model.from_scene(load_scene(path, coarse), "cpu")
    assert model.liquid.initial_count == 6 < SPARSE_LIQUID_PARTICLES
    assert "starts with 6 particles" in sparse_liquid_warning(
        model.liquid.initial_count, model.liquid.spacing
    )
    fine = Model.from_scene(
        load_scene(path, ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001"]), "cpu"
    )
    assert sparse_liquid_warning(fine.liquid.initial_count, fine.liquid.spacing) is None
    out = tmp_path / "run"
    args = ["run", str(path), "--device", "cpu", "--steps", "1", "--out", str(out)]
    assert main([*args, *(a for o in coarse for a in ("--set", o))]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "starts with 6 particles" in ln]
    assert len(err) == 1 and err[0].startswith("hpcevap: warning: the liquid")
    log = [ln for ln in (out / "run.log").read_text().splitlines() if "starts with 6 particles" in ln]
    assert len(log) == 1 and log[0].startswith("warning: the liquid")  # one "warning:", not two
    assert main(["validate", str(path), *(a for o in coarse for a in ("--set", o))]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "starts with 6 particles" in ln]
    assert len(err) == 1 and err[0].startswith("hpcevap: warning: the liquid")
