"""What every shipped scene with liquid shows at test resolution, over >= 2 s of simulated time, with its own
settings (issue 8).

``hpcevap.validation.scene_outcome`` runs a scene through ``Simulation`` (adaptive dt, on by default with
liquid) and, every few hundred steps, counts on the host the liquid particle centres inside a rigid (signed
distance < 0) or outside the domain box. Each scene runs once per module (fixtures) and its assertions share
that run. Asserted for every scene: zero such particles at every check and at the end; the position
safeguard's count (``boundary_corrections``) is reported in the test output. Then what each scene is for:
the drop stays on its plate, warms without passing the boiling point and evaporates at a rate comparable with
a diffusion-limited sessile drop; the glass keeps its liquid and water condenses on its outside, not inside;
the mirror of ``sca_logo`` emits particles that stay on it; the mirror of ``sca_logo_tex`` shows the logo.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hpcevap import thermo
from hpcevap.constants import VAPOR_DIFFUSIVITY_AIR
from hpcevap.thermo import boiling_temperature

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
TEST_RESOLUTION = {
    "drop_notex": ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001"],
    "drop": ["air.cell_size_m=0.008", "liquid.particle_spacing_m=0.001", "surface.texel_size_m=0.002"],
    "glass": [
        "air.cell_size_m=0.014",
        "liquid.particle_spacing_m=0.004",
        "rigid_particle_spacing_m=0.004",
        "surface.texel_size_m=0.003",
    ],
    # the paper's 0.6 mm particles and rigid spacing: a 2 mm particle (8e-6 kg) is more than this stream
    # condenses on the whole mirror in 8 s, so at 2 mm no seed could ever emit
    "sca_logo": ["air.cell_size_m=0.01", "surface.texel_size_m=0.001"],
    "sca_logo_tex": ["air.cell_size_m=0.01", "rigid_particle_spacing_m=0.002", "surface.texel_size_m=0.001"],
    # liquid-only scenes: their shipped resolution, run to 2 s (their own runs stop earlier)
    "hydrostatic": ["time.stop_time_s=2.0"],
    "dam_break": ["time.stop_time_s=2.0", "liquid.stop_when_front_reaches_m=1.0"],
    # drop_plate at its shipped 0.5 mm: its gamma = 5 and beta = 40 are set for it (at 1 mm the drop burst)
    "drop_plate": ["time.stop_time_s=2.0"],
}
DURATION_S = 2.0


def _run(name: str, every: int = 250, duration: float = DURATION_S):
    from hpcevap.validation.scene_outcome import run

    d = run(str(SCENES / f"{name}.toml"), TEST_RESOLUTION[name], stop_time=duration, every=every,
            keep_model=True)  # fmt: skip
    d["duration"] = duration
    print(f"{name}: {d['steps']} steps, {d['time_s']:.2f} s simulated, {d['wall_s']:.0f} s wall, "
          f"safeguard corrections {d.get('boundary_corrections')}, PCISPH iterations mean "
          f"{d.get('pressure_iterations_mean')} max {d.get('pressure_iterations_max')}")  # fmt: skip
    return d


def _assert_placement(d: dict) -> None:
    assert d["status"] == "complete" and d["time_s"] >= d["duration"] - 1e-9, (d["status"], d["time_s"])
    checks = d["checks"]
    assert len(checks) >= 2
    bad = [c for c in checks if c["inside_rigid"] != 0 or c["outside_domain"] != 0]
    assert not bad, bad
    fin = d["final_placement"]
    assert fin["inside_rigid"] == 0 and fin["outside_domain"] == 0, fin
    assert np.isfinite(d["boundary_corrections"])
    # over every record of the run: temperatures where the formulas hold, no supersaturated air (the fog
    # adjustment holds RH <= 1), no NaN, no negative water (the monitors' counts, hpcevap/monitors.py)
    bounds = d["bounds"]
    for name in ("bound_temperatures_out_of_range", "bound_supersaturated_cells", "bound_nonfinite_values",
                 "bound_negative_water_masses", "bound_particles_inside_rigids",
                 "bound_particles_outside_domain"):  # fmt: skip
        assert bounds.get(name, 0.0) == 0.0, (name, bounds)


@pytest.fixture(scope="module")
def drop_notex():
    return _run("drop_notex")


@pytest.fixture(scope="module")
def glass():
    return _run("glass")


@pytest.fixture(scope="module")
def sca_logo():
    # 8 s of the 20 s: the first seeds emit ~1.8 s into the stream and every seed has emitted by ~5 s; over
    # the whole 20 s (docs/scenes.md, 661 s here) the 26 drops then rest on their seeds. Before the seeds
    # kept their distance from the mirror's rim, drops fell off its edge at 3.7 s.
    return _run("sca_logo", every=500, duration=8.0)


# -- the drop ----------------------------------------------------------------------------------------------


@pytest.mark.xdist_group("drop_notex")
def test_drop_no_particle_inside_the_plate_or_outside_the_domain(drop_notex):
    _assert_placement(drop_notex)


@pytest.mark.xdist_group("drop_notex")
def test_the_drop_stays_on_the_plate(drop_notex):
    for c in drop_notex["checks"]:
        assert c["on_plane"] == c["particles"], c  # every particle over the plate's face, none off its edge
        assert c["z_min"] > 0.0 and c["z_max"] < 0.01, c  # a puddle, not a splash
    assert drop_notex["final"]["particle_count"] == drop_notex["initial"]["particle_count"]


@pytest.mark.xdist_group("drop_notex")
def test_pressure_converges_and_dt_is_bounded(drop_notex):
    assert drop_notex["pressure_iterations_mean"] < 10
    assert drop_notex["final"]["dt"] < 0.004  # the cohesion bound (0.48 ms at gamma = 1) is below dt_s


@pytest.mark.xdist_group("drop_notex")
def test_the_drop_warms_and_evaporates_within_bounds(drop_notex):
    fin, ini = drop_notex["final"], drop_notex["initial"]
    assert ini["mean_liquid_temperature"] < fin["mean_liquid_temperature"] <= boiling_temperature("iapws")
    assert fin["evaporation_rate"] > 0.0 and fin["liquid_mass"] < ini["liquid_mass"]
    # float64 round-off of sums over 4096 cells, ~4000 steps, open faces
    assert abs(fin["mass_error"]) < 1e-12 * fin["total_water_mass"]
    assert np.isfinite(fin["mean_air_temperature"]) and 273.0 < fin["mean_air_temperature"] < 424.0


def sessile_drop_rate(radius: float, theta: float, t_surface: float, t_air: float, rh: float) -> float:
    """Diffusion-limited evaporation of a sessile drop [kg s-1], Hu & Larson 2002 (their Eq. 19):
    dm/dt = pi R D (c_s - c_inf) (0.27 theta^2 + 1.30), c the vapour densities at the drop's surface
    temperature (saturated) and in the far air; theta the contact angle [rad], R the contact radius."""
    c_s = float(thermo.saturation_vapor_density(np.array([t_surface]), "iapws")[0])
    c_inf = rh * float(thermo.saturation_vapor_density(np.array([t_air]), "iapws")[0])
    return math.pi * radius * VAPOR_DIFFUSIVITY_AIR * (c_s - c_inf) * (0.27 * theta**2 + 1.30)


@pytest.mark.xdist_group("drop_notex")
def test_the_drop_evaporates_at_a_sessile_drop_rate(drop_notex):
    # Eq. 12 (an empirical pool correlation, Smith et al. 1994) on the puddle's free surface against the
    # diffusion-limited rate of a sessile drop of the same footprint and temperature in still air (Hu &
    # Larson 2002). They are different models: the hot plate's convection and the 8 mm cells' coarse vapour
    # gradient make them agree only to a factor, asserted within 3x either way (docs/scenes.md gives numbers).
    m = drop_notex["model"]
    liq = m.liquid
    act = liq.particle_active.numpy().astype(bool)
    x = liq.particle_x.numpy()[act].astype(np.float64)
    centre = x[:, :2].mean(0)
    radius = float(np.max(np.linalg.norm(x[:, :2] - centre, axis=1))) + 0.5 * liq.spacing
    height = float(x[:, 2].max() - x[:, 2].min()) + liq.spacing
    theta = 2.0 * math.atan2(height, radius)  # spherical cap of this height and contact radius
    fin = drop_notex["final"]
    air = m.scene.config.air
    t_drop = fin["mean_liquid_temperature"]
    ref = sessile_drop_rate(radius, theta, t_drop, air.temperature_K, air.relative_humidity)
    rate = fin["evaporation_rate"]
    print(f"drop: R {radius * 1e3:.2f} mm, theta {math.degrees(theta):.0f} deg, T {t_drop:.1f} K, "
          f"Eq. 12 {rate:.3e} kg/s, Hu & Larson {ref:.3e} kg/s")  # fmt: skip
    assert ref / 3.0 < rate < 3.0 * ref


# -- the glass ---------------------------------------------------------------------------------------------


@pytest.mark.xdist_group("glass")
def test_glass_no_particle_inside_the_glass_or_outside_the_domain(glass):
    _assert_placement(glass)


@pytest.mark.xdist_group("glass")
def test_glass_keeps_its_liquid_at_rest(glass):
    # filled to 75.5 mm (bottom 13 mm + 62.5 mm), the rim at 90 mm: the liquid stays below its fill line
    for c in glass["checks"]:
        assert c["z_max"] < 0.0755 + 0.004, c
    fin, ini = glass["final"], glass["initial"]
    assert fin["particle_count"] == ini["particle_count"]
    # a cold liquid (5 degC, p_sat 870 Pa under the air's ~3400 Pa) does not evaporate (§8)
    assert abs(fin["liquid_mass"] - ini["liquid_mass"]) <= 1e-9 * ini["liquid_mass"]
    # residual motion: rms speed well below the 0.4 m/s a column at water's viscosity reached (physics.md)
    v_rms = math.sqrt(2.0 * fin["liquid_kinetic_energy"] / fin["liquid_mass"])
    assert v_rms < 0.2, v_rms
    assert abs(fin["mass_error"]) < 1e-12 * fin["total_water_mass"]


@pytest.mark.xdist_group("glass")
def test_glass_condenses_on_the_outside_not_the_inside(glass):
    s = glass["model"].surface
    x, n, mass, area = s.texel_x.numpy(), s.texel_normal.numpy(), s.texel_mass.numpy(), s.texel_area.numpy()
    radial = x[:, :2] - np.array([0.112, 0.112])
    r = np.linalg.norm(radial, axis=1)
    outward = np.einsum("ij,ij->i", n[:, :2], radial) > 0.0
    outer = outward & (r > 0.029)
    inner = (~outward) & (r < 0.028) & (x[:, 2] > 0.013) & (x[:, 2] < 0.0755)  # the wall under the liquid
    per_area_outer = mass[outer].sum() / area[outer].sum()
    per_area_inner = mass[inner].sum() / area[inner].sum()
    print(f"glass: outer wall {per_area_outer:.3e} kg/m2, inner wall below the liquid {per_area_inner:.3e}")
    assert per_area_outer > 0.0
    # At the 14 mm test cells the air cells above the liquid reach the top of the inner wall's stencils, so
    # it is not exactly dry: measured 1.65e-4 against 9.4e-6 kg/m2 over 2 s (17.6x; 1.9x while texels still
    # paired with the stream through the 3 mm wall). 3x leaves room for the coarse grid, not for that leak.
    assert per_area_outer > 3.0 * per_area_inner


# -- sca_logo: texels emit particles that stay on the mirror ----------------------------------------------


@pytest.mark.xdist_group("sca_logo")
def test_sca_logo_no_particle_inside_the_mirror_or_outside_the_domain(sca_logo):
    _assert_placement(sca_logo)


@pytest.mark.xdist_group("sca_logo")
def test_sca_logo_emits_particles_that_stay_on_the_mirror(sca_logo):
    fin, ini = sca_logo["final"], sca_logo["initial"]
    m = sca_logo["model"]
    assert fin["particles_emitted_total"] >= m.surface.seed_count > 0  # as many emissions as seeds at least
    assert fin["particle_count"] > ini["particle_count"]
    assert ini["particle_count"] == 0  # the mirror starts dry, with no liquid, as in the paper
    for c in sca_logo["checks"]:
        assert c["on_plane"] == c["particles"], c  # over the mirror's face, none off its edge
        if c["particles"]:
            assert c["z_max"] < 0.01 + 0.003, c  # on the mirror (top at 10 mm), not splashed off it
    q = m.liquid
    assert np.all(q.particle_mass.numpy() <= q.base_mass * (1 + 1e-12))
    assert abs(fin["mass_error"]) < 1e-13 * fin["total_water_mass"], fin["mass_error"]


# -- sca_logo_tex: the logo in the texture (textures only) ------------------------------------------------


@pytest.mark.xdist_group("sca_logo_tex")
def test_sca_logo_tex_shows_the_logo_with_its_shipped_settings():
    # 5 s of the 20 s scene at test resolution (16^3 cells, 100^2 texels): the logo's texels (5 % of m_max)
    # fill within ~1 s, the rest keeps gathering, so the water texture is the m_max image. Measured: mean
    # fill 0.38, correlation 0.94 at 5 s (the correlation the issue asks for is > 0.8 at the end).
    from hpcevap.validation.scene_outcome import run

    d = run(str(SCENES / "sca_logo_tex.toml"), TEST_RESOLUTION["sca_logo_tex"], stop_time=5.0, every=1000,
            keep_model=True)  # fmt: skip
    m = d["model"]
    assert m.liquid is None and m.launcher.count("liquid") == 0
    tex = d["texture"]
    assert tex["corr_with_m_max"] > 0.8 and tex["fill_mean"] > 0.2, tex
    mass, cap = m.surface.texel_mass.numpy(), m.surface.texel_max_mass.numpy()
    assert np.all(mass >= 0.0) and np.all(mass <= cap)
    fin = d["final"]
    assert fin["relative_humidity_max"] <= 1.0 + 1e-3 and 270.0 < fin["mean_air_temperature"] < 300.0
    # round-off only: the cumulative boundary inflow is a compensated sum (air/transport.fold_step_inflow)
    assert abs(fin["mass_error"]) < 1e-13 * fin["total_water_mass"], fin["mass_error"]


# -- the other scenes with liquid: placement over 2 s ------------------------------------------------------


# 2 s each: 3600-14200 steps; measured on the 2-core machine (-p no:xdist): drop 78 s, hydrostatic 50 s,
# dam_break 15 s, drop_plate 28 s
@pytest.mark.slow
@pytest.mark.parametrize("name", ["drop", "hydrostatic", "dam_break", "drop_plate"])
def test_liquid_never_inside_a_rigid_or_outside_the_domain(name):
    d = _run(name, every=500)
    _assert_placement(d)
    if name == "drop":
        assert all(c["on_plane"] == c["particles"] for c in d["checks"]), d["checks"]
