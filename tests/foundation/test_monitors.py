"""Physical-bound monitors: a gross breach stops the run with exit 3 and one line naming quantity, step and
time (status failed); a restored state that breaks a bound is refused with exit 2; soft breaches are
counted and logged; a healthy run reports zero everywhere."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import warp as wp
import xarray as xr

from hpcevap import cli
from hpcevap.config import load_scene
from hpcevap.coupled import SolverCoupled
from hpcevap.model import Model
from hpcevap.output.variables import MONITOR_VARIABLES
from hpcevap.simulation import Simulation

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
TANK = [str(SCENES / "hydrostatic.toml"), "--set", "liquid.particle_spacing_m=0.01"]  # ~150 particles
BOX = [str(SCENES / "humid_box.toml"), "--set", "air.cell_size_m=0.05"]  # 10^3 air cells


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    rc = cli.main(["run", *args, "--device", "cpu", "--quiet"])
    return rc, capsys.readouterr().err


def _poison_after(monkeypatch: pytest.MonkeyPatch, step: int, poison) -> None:
    """From the ``step``-th step on, ``poison(model)`` right after each step (the next step's safeguard
    would undo a moved particle, so the breach is re-made until the monitor sees it)."""
    original = SolverCoupled.step
    calls = {"n": 0}

    def step_then_poison(self: SolverCoupled, dt: float) -> None:
        original(self, dt)
        calls["n"] += 1
        if calls["n"] >= step:
            poison(self.model)

    monkeypatch.setattr(SolverCoupled, "step", step_then_poison)


def _set(array: wp.array, index: int, value) -> None:
    host = array.numpy()
    host[index] = value
    array.assign(host)


def _first_active(model: Model) -> int:
    return int(np.flatnonzero(model.liquid.particle_active.numpy())[0])


@pytest.mark.parametrize(
    ("quantity", "poison"),
    [
        (
            "liquid particle outside the domain",
            lambda m: _set(m.liquid.particle_x, _first_active(m), (0.5, 0.0, 0.0)),  # domain ends at 0.106
        ),
        ("negative particle mass", lambda m: _set(m.liquid.particle_mass, _first_active(m), -1.0e-9)),
    ],
)
def test_gross_breach_stops_with_exit_3_naming_quantity_step_time(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, quantity: str, poison
) -> None:
    _poison_after(monkeypatch, 3, poison)
    out = tmp_path / "run"
    rc, err = _cli(
        capsys, *TANK, "--out", str(out), "--steps", "20", "--set", "output.diagnostics_every_steps=5"
    )
    assert rc == 3
    line = err.strip()
    assert "\n" not in line and "Traceback" not in err
    assert quantity in line and "liquid/particle_" in line
    assert "at step 5, t = " in line  # the first check after the 3rd step: the record at step 5
    ds = xr.open_dataset(out / "diagnostics.nc", decode_times=False)
    assert ds.attrs["status"] == "failed"
    variable = "bound_particles_outside_domain" if "outside" in quantity else "bound_negative_water_masses"
    assert ds[variable].values[-1] == 1 and ds[variable].values[0] == 0  # the breach is a diagnostic too


def test_monitor_between_records_catches_it_earlier(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _poison_after(monkeypatch, 2, lambda m: _set(m.liquid.particle_mass, _first_active(m), np.nan))
    args = ["--set", "output.diagnostics_every_steps=10", "--set", "output.monitor_every_steps=1"]
    rc, err = _cli(capsys, *TANK, "--out", str(tmp_path / "run"), "--steps", "20", *args)
    assert rc == 3 and "non-finite particle mass" in err and "at step 2, t = " in err


def test_restored_state_with_negated_vapour_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    rc, err = _cli(capsys, *BOX, "--out", str(out), "--steps", "4")
    assert rc == 0, err
    # a checkpoint whose vapour is negated (as a flipped sign bit would): written by the code itself, so that
    # everything but the physics of the state is valid
    scene = load_scene(SCENES / "humid_box.toml", ["air.cell_size_m=0.05"])
    sim = Simulation(Model.from_scene(scene, "cpu"), out)
    sim.resume()
    air = sim.model.air
    air.cell_vapor.assign(-air.cell_vapor.numpy())
    sim.checkpoint()
    before = (out / "diagnostics.nc").read_bytes()
    rc, err = _cli(capsys, *BOX, "--out", str(out), "--steps", "8", "--resume")
    assert rc == 2
    line = err.strip()
    assert "\n" not in line and "Traceback" not in err
    assert "checkpoint.h5" in line and "systems/air/cell_vapor" in line and "negative vapour mass" in line
    assert (out / "diagnostics.nc").read_bytes() == before  # nothing written


def test_healthy_run_reports_zero_and_soft_breaches_are_logged(tmp_path: Path) -> None:
    scene = load_scene(SCENES / "humid_box.toml", ["air.cell_size_m=0.05"])
    model = Model.from_scene(scene, "cpu")
    log = tmp_path / "log.txt"
    with open(log, "w") as f:
        sim = Simulation(model, tmp_path / "run", stop_step=6, log=f)
        sim.run()
        ds = xr.open_dataset(tmp_path / "run" / "diagnostics.nc", decode_times=False)
        for name, attrs in MONITOR_VARIABLES.items():
            assert np.all(ds[name].values == 0), name
            assert ds[name].attrs["long_name"] == attrs["long_name"]
        # a cold cell below the triple point: outside the formulas' range, a soft breach (logged, counted)
        _set(model.air.cell_temperature, (0, 0, 0), 260.0)
        counts, gross = sim.monitors.watch(6, 0.6)
        assert gross is None and counts["bound_temperatures_out_of_range"] == 1
    text = log.read_text()
    assert "physical bound: air temperature outside the saturation formulas' range" in text
    assert "260 to 260 K" in text


DEVICES = [d.alias for d in wp.get_devices()]


@pytest.mark.parametrize("device", DEVICES)
def test_each_bound_counts_exactly_what_breaks_it(device: str) -> None:
    """The reductions on every device: breaches planted in known elements are counted once each, in the
    right variable, with the right worst value and first index; gross and soft are told apart."""
    from hpcevap.monitors import PhysicalBounds

    box = Model.from_scene(load_scene(SCENES / "humid_box.toml", ["air.cell_size_m=0.05"]), device)
    bounds = PhysicalBounds(box)
    assert bounds.check() == []  # the initial state breaks nothing
    air, fog = box.air, box.extra[0]
    _set(air.cell_vapor, (1, 2, 3), -1.0e-7)
    _set(air.cell_vapor, (4, 4, 4), -2.0e-7)
    _set(air.cell_vapor, (5, 5, 5), 1.0e-3)  # RH ~ 60 in a (5 cm)^3 cell
    _set(fog.cell_fog, (0, 0, 1), np.nan)
    _set(air.cell_temperature, (9, 9, 9), 700.0)  # above the critical point: soft
    _set(air.face_w, (0, 0, 0), np.inf)
    found = {b.slot.what: b for b in bounds.check()}
    neg = found["negative vapour mass"]
    assert (neg.count, neg.low, neg.first) == (2, -2.0e-7, np.ravel_multi_index((1, 2, 3), air.shape))
    assert found["non-finite fog mass"].count == 1 and found["non-finite air velocity"].count == 1
    rh = found["relative humidity above 1 + 1e-3"]
    assert rh.count == 1 and rh.high > 50 and not rh.slot.gross
    hot = found["air temperature outside the saturation formulas' range"]
    assert hot.count == 1 and hot.high == 700.0 and not hot.slot.gross
    assert len(found) == 5
    counts = bounds.counts(list(found.values()))
    assert counts["bound_negative_water_masses"] == 2 and counts["bound_nonfinite_values"] == 2

    tank = Model.from_scene(
        load_scene(SCENES / "hydrostatic.toml", ["liquid.particle_spacing_m=0.01"]), device
    )
    bounds = PhysicalBounds(tank)
    assert bounds.check() == []
    liq = tank.liquid
    active = np.flatnonzero(liq.particle_active.numpy())
    _set(liq.particle_x, active[0], (0.2, 0.02, 0.02))  # 0.094 m beyond the domain's x_max = 0.106
    _set(liq.particle_x, active[1], (0.048, 0.023, -0.001))  # inside the floor slab, 1 mm deep
    _set(liq.particle_temperature, active[2], -5.0)
    _set(liq.particle_mass, active[3], -1.0)
    found = {b.slot.what: b for b in bounds.check()}
    out = found["liquid particle outside the domain"]
    assert out.count == 1 and out.first == active[0] and abs(out.high - 0.094) < 1e-6 and out.slot.gross
    inside = found["liquid particle inside a rigid body"]
    assert inside.count == 1 and abs(inside.high - 0.001) < 1e-6 and not inside.slot.gross
    assert found["liquid temperature <= 0 K"].slot.gross
    assert found["negative particle mass"].first == active[3]
    assert len(found) == 4


def test_liquid_piled_on_the_domain_box_is_gross_a_splash_is_not(tmp_path: Path) -> None:
    """The safeguard puts a particle that left the box back onto its face: a few there are a splash (soft),
    more than ON_BOX_FRACTION of the liquid is an explosion reported as nothing outside (gross)."""
    from hpcevap.monitors import ON_BOX_FRACTION, PhysicalBounds

    scene = load_scene(SCENES / "hydrostatic.toml", ["liquid.particle_spacing_m=0.01"])
    model = Model.from_scene(scene, "cpu")
    bounds = PhysicalBounds(model)
    liq = model.liquid
    active = np.flatnonzero(liq.particle_active.numpy())
    assert bounds.watch(0, 0.0)[1] is None and bounds.active == len(active)
    top = float(liq.domain_hi[2])
    x = liq.particle_x.numpy()
    x[active[0], 2] = top  # where clamp_axis puts a particle that left through the lid
    liq.particle_x.assign(x)
    counts, error = bounds.watch(1, 0.1)
    assert error is None and counts["bound_particles_on_domain_box"] == 1  # 1 of ~150: a splash
    n = int(ON_BOX_FRACTION * len(active)) + 1  # just above the share
    x[active[:n], 2] = top
    liq.particle_x.assign(x)
    counts, error = bounds.watch(2, 0.2)
    assert counts["bound_particles_on_domain_box"] == n
    assert error is not None and "liquid piled on the domain box" in str(error) and "at step 2" in str(error)


def test_fixed_dt_above_the_stable_step_stops_before_complete(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 9 item 5: drop_notex (test resolution) at its 4 ms dt with time.adaptive = false, 8 times the
    liquid's stable step, blows the drop apart; the monitors stop it (safeguard rate or the pile on the
    domain box) within 40 steps instead of a `complete`."""
    drop = [str(SCENES / "drop_notex.toml"), "--set", "air.cell_size_m=0.008"]
    drop += ["--set", "liquid.particle_spacing_m=0.001", "--set", "time.adaptive=false"]
    rc, err = _cli(capsys, *drop, "--out", str(tmp_path / "run"), "--steps", "40")
    line = err.strip().splitlines()[-1]
    assert rc == 3 and ("boundary_corrections" in line or "domain box" in line) and "at step" in line, err
    ds = xr.open_dataset(tmp_path / "run" / "diagnostics.nc", decode_times=False)
    assert ds.attrs["status"] == "failed"
