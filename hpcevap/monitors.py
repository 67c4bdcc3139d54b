"""Physical-bound monitors: device reductions over the whole state, read once per check.

A run can go wrong without a NaN: particles piled on the domain floor, a negative mass restored from a
damaged checkpoint, air holding several times its saturation vapour. Each check launches one kernel per
state array that counts the elements breaking a bound into a small float64 table (``Slot`` rows: count,
lowest and highest offending value, first offending index) with atomics only where a bound is broken, and
the host reads that table once (never inside a step; ``Simulation`` calls ``check`` with each diagnostics
record, every ``output.monitor_every_steps`` steps if set, and after a restore).

Bounds, per array (``SLOTS``):
- every value finite (NaN or Inf anywhere: positions, velocities, masses, temperatures, pressure);
- water masses >= 0: vapour and fog per cell, liquid particles, texels;
- every active liquid particle inside the domain box, and not piled on its faces: the safeguard puts a
  particle that left the box back onto the face (``liquid/boundary_safeguard.py``), so a run whose liquid
  explodes (a fixed dt above the stable step) shows no particle outside, only particles on the box; more
  than ``ON_BOX_FRACTION`` of the liquid there is gross;
- every active liquid particle outside every rigid (signed distance
  ``geometry/shapes_device.rigid_sdf`` >= -``INSIDE_RIGID_TOLERANCE`` spacings: the position safeguard,
  ``liquid/boundary_safeguard.py``, leaves particles 0.05 spacings outside);
- temperatures > 0 K, and within ``thermo.FORMULA_TEMPERATURE_RANGE_K`` (triple to critical point, where
  p_sat and L(T) hold) for air cells, liquid particles, rigid particles and texels;
- relative humidity of air cells <= 1 + ``RELATIVE_HUMIDITY_TOLERANCE`` (with ``air.saturation_adjustment``
  on, no air cell ends a step supersaturated; off, the paper's model lets it, and this says so).

Each bound belongs to one diagnostic variable (``output.variables.MONITOR_VARIABLES``) that counts its
offending elements at the check. A *gross* breach (non-finite value, negative mass, non-positive
temperature, particle outside the domain, liquid piled on the domain box) cannot come from valid physics:
the run stops with ``PhysicalBoundError`` (exit 3), one line naming quantity, step and time. The others are
logged when they first appear and when they clear, and stay visible in the diagnostics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import warp as wp

from hpcevap.air.grid import AIR
from hpcevap.constants import R_WATER_VAPOR
from hpcevap.errors import PhysicalBoundError, UserInputError
from hpcevap.geometry.shapes_device import RigidShape, rigid_sdf
from hpcevap.liquid.system import SAFEGUARD_CLEARANCE
from hpcevap.output.variables import MONITOR_VARIABLES, ON_BOX_FRACTION
from hpcevap.thermo import (
    FORMULA_ID,
    FORMULA_TEMPERATURE_RANGE_K,
    saturation_vapor_density,
    wp_saturation_vapor_pressure_bare,
)

RELATIVE_HUMIDITY_TOLERANCE = 1.0e-3
"""Air cells may exceed saturation by this fraction before the monitor reports it: the saturation
adjustment leaves cells within ~1e-6 of saturation (float32 temperatures), and the Eq. 12 saturation damping
of the exchange within 1e-6."""

INSIDE_RIGID_TOLERANCE = 0.01
"""A particle counts as inside a rigid when its centre is deeper than this many particle spacings."""

ON_BOX_TOLERANCE = SAFEGUARD_CLEARANCE
"""A particle counts as on the domain box when its centre lies within this many spacings of a face (the
safeguard puts it exactly on the face; the clearance it keeps from rigids is the scale of "on")."""

SAFEGUARD_RATE = 0.05
"""Largest share of particle-steps between two records in which the position safeguard may move a particle
(out of a rigid or back into the domain) before the run stops (exit 3). The safeguard is a net under the
pressure boundary: measured at the test resolutions, 0 corrections in 200 steps of hydrostatic and
drop_notex with the adaptive dt; with time.adaptive = false, drop_notex at its default 4 ms (8 times its
stable step) 16 corrections in the first 10 steps of 142 particles (1.1 %), while the drop is blown apart
upwards, then 6-93 % (stability map, which found under 0.1 % at a quarter of a fixed dt that was still
stable); hydrostatic at 4x and 8x dt 10-60 %. A particle resting on the domain floor is put back every step:
the shipped drop_plate's 5 splashed particles of 485 give 1.03 %, so the bound is the same 5 % as
``ON_BOX_FRACTION``."""

NEGATIVE_MASS_TOLERANCE = 1.0e-9
"""A water mass counts as negative below -this times its array's scale (a cell's saturation vapour at 20 degC
or the ambient temperature, the liquid's base particle mass, the largest texel capacity). Algorithm 2 bounds
cells to round-off, about -1e-15 of the total (tests/exchange/test_mass_exchange.py); a damaged or
ill-computed mass is of the order of the scale itself."""


@dataclass(frozen=True)
class Slot:
    variable: str
    """the diagnostic variable (``output.variables.MONITOR_VARIABLES``) it counts into"""
    what: str
    """the quantity, as the one line names it"""
    array: str
    """``system/array`` as in checkpoint.h5's ``systems/`` group"""
    gross: bool
    """stops the run (and refuses a restored state)"""
    units: str
    element: str


_NF, _NEG = "bound_nonfinite_values", "bound_negative_water_masses"
_OUT, _IN = "bound_particles_outside_domain", "bound_particles_inside_rigids"
_BOX = "bound_particles_on_domain_box"
_TR, _RH = "bound_temperatures_out_of_range", "bound_supersaturated_cells"
_RANGE = "outside the saturation formulas' range"
_LT, _RT, _TT = "liquid/particle_temperature", "rigids/rigid_temperature", "surface/texel_temperature"

SLOT = {
    "vapor_nonfinite": Slot(_NF, "non-finite vapour mass", "air/cell_vapor", True, "kg", "cell"),
    "vapor_negative": Slot(_NEG, "negative vapour mass", "air/cell_vapor", True, "kg", "cell"),
    "fog_nonfinite": Slot(_NF, "non-finite fog mass", "fog/cell_fog", True, "kg", "cell"),
    "fog_negative": Slot(_NEG, "negative fog mass", "fog/cell_fog", True, "kg", "cell"),
    "air_t_nonfinite": Slot(_NF, "non-finite air temperature", "air/cell_temperature", True, "K", "cell"),
    "air_t_zero": Slot(_TR, "air temperature <= 0 K", "air/cell_temperature", True, "K", "cell"),
    "air_t_range": Slot(_TR, f"air temperature {_RANGE}", "air/cell_temperature", False, "K", "cell"),
    "humidity": Slot(_RH, "relative humidity above 1 + 1e-3", "air/cell_vapor", False, "1", "air cell"),
    "face_nonfinite": Slot(
        _NF, "non-finite air velocity", "air/face_u, face_v, face_w", True, "m s-1", "face"
    ),
    "pressure_nonfinite": Slot(_NF, "non-finite air pressure", "air/pressure", True, "Pa", "cell"),
    "x_nonfinite": Slot(_NF, "non-finite particle position", "liquid/particle_x", True, "m", "particle"),
    "outside": Slot(
        _OUT, "liquid particle outside the domain", "liquid/particle_x", True, "m out", "particle"
    ),
    "on_box": Slot(
        _BOX, "liquid particle on the domain box", "liquid/particle_x", False, "m from the box", "particle"
    ),
    "box_pile": Slot(
        _BOX,
        f"liquid piled on the domain box (more than {100 * ON_BOX_FRACTION:g} % of the particles, put back "
        "there by the position safeguard: the pressure boundary no longer holds the liquid; time.adaptive "
        "off with a time.dt_s above the stable step, or liquid.particle_spacing_m too coarse for the "
        "liquid?)",
        "liquid/particle_x",
        True,
        "m from the box",
        "particle",
    ),
    "inside": Slot(
        _IN, "liquid particle inside a rigid body", "liquid/particle_x", False, "m deep", "particle"
    ),
    "v_nonfinite": Slot(_NF, "non-finite particle velocity", "liquid/particle_v", True, "m s-1", "particle"),
    "m_nonfinite": Slot(_NF, "non-finite particle mass", "liquid/particle_mass", True, "kg", "particle"),
    "m_negative": Slot(_NEG, "negative particle mass", "liquid/particle_mass", True, "kg", "particle"),
    "t_nonfinite": Slot(_NF, "non-finite liquid temperature", _LT, True, "K", "particle"),
    "t_zero": Slot(_TR, "liquid temperature <= 0 K", _LT, True, "K", "particle"),
    "t_range": Slot(_TR, f"liquid temperature {_RANGE}", _LT, False, "K", "particle"),
    "rt_nonfinite": Slot(_NF, "non-finite rigid temperature", _RT, True, "K", "rigid particle"),
    "rt_zero": Slot(_TR, "rigid temperature <= 0 K", _RT, True, "K", "rigid particle"),
    "rt_range": Slot(_TR, f"rigid temperature {_RANGE}", _RT, False, "K", "rigid particle"),
    "tm_nonfinite": Slot(_NF, "non-finite texel water mass", "surface/texel_mass", True, "kg", "texel"),
    "tm_negative": Slot(_NEG, "negative texel water mass", "surface/texel_mass", True, "kg", "texel"),
    "tt_nonfinite": Slot(_NF, "non-finite texel temperature", _TT, True, "K", "texel"),
    "tt_zero": Slot(_TR, "texel temperature <= 0 K", _TT, True, "K", "texel"),
    "tt_range": Slot(_TR, f"texel temperature {_RANGE}", _TT, False, "K", "texel"),
}
"""Every monitored bound of every array, by a stable key; a row of the device table each."""
SLOTS: list[Slot] = list(SLOT.values())
INDEX: dict[str, int] = {key: n for n, key in enumerate(SLOT)}
ACTIVE_ROW = len(SLOTS)
"""An extra row of the device table: its COUNT column counts the active liquid particles (the share of
``box_pile``)."""

COUNT, LOW, HIGH, FIRST = 0, 1, 2, 3
"""Columns of the device table: offending elements, lowest and highest offending value, first index."""


@wp.func
def report(table: wp.array2d(dtype=wp.float64), slot: int, value: wp.float64, index: int):
    wp.atomic_add(table, slot, COUNT, wp.float64(1.0))
    if wp.isfinite(value):
        wp.atomic_min(table, slot, LOW, value)
        wp.atomic_max(table, slot, HIGH, value)
    wp.atomic_min(table, slot, FIRST, wp.float64(index))


@wp.kernel
def reset_table(table: wp.array2d(dtype=wp.float64)):
    s = wp.tid()
    table[s, COUNT] = wp.float64(0.0)
    table[s, LOW] = wp.float64(1.0e300)
    table[s, HIGH] = wp.float64(-1.0e300)
    table[s, FIRST] = wp.float64(1.0e300)


@wp.func
def counted(mask: wp.array(dtype=wp.int32), use_mask: int, mask_value: int, i: int) -> bool:
    if use_mask == 0:
        return True
    return mask[i] == mask_value


@wp.kernel
def check_mass(
    values: wp.array(dtype=wp.float64),
    mask: wp.array(dtype=wp.int32),
    use_mask: int,
    mask_value: int,
    floor: wp.float64,
    slot_nonfinite: int,
    slot_negative: int,
    table: wp.array2d(dtype=wp.float64),
):
    """A water mass is finite and not below ``floor`` (-``NEGATIVE_MASS_TOLERANCE`` times its scale)."""
    i = wp.tid()
    if not counted(mask, use_mask, mask_value, i):
        return
    m = values[i]
    if not wp.isfinite(m):
        report(table, slot_nonfinite, m, i)
    elif m < floor:
        report(table, slot_negative, m, i)


@wp.kernel
def check_temperature(
    values: wp.array(dtype=wp.float32),
    mask: wp.array(dtype=wp.int32),
    use_mask: int,
    mask_value: int,
    t_min: float,
    t_max: float,
    slot_nonfinite: int,
    slot_zero: int,
    slot_range: int,
    table: wp.array2d(dtype=wp.float64),
):
    i = wp.tid()
    if not counted(mask, use_mask, mask_value, i):
        return
    t = values[i]
    if not wp.isfinite(t):
        report(table, slot_nonfinite, wp.float64(t), i)
    elif t <= 0.0:
        report(table, slot_zero, wp.float64(t), i)
    elif t < t_min or t > t_max:
        report(table, slot_range, wp.float64(t), i)


@wp.kernel
def check_finite_f32(values: wp.array(dtype=wp.float32), slot: int, table: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    if not wp.isfinite(values[i]):
        report(table, slot, wp.float64(values[i]), i)


@wp.kernel
def check_finite_f64(values: wp.array(dtype=wp.float64), slot: int, table: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    if not wp.isfinite(values[i]):
        report(table, slot, values[i], i)


@wp.kernel
def check_humidity(
    cell_flag: wp.array(dtype=wp.int32),
    cell_vapor: wp.array(dtype=wp.float64),
    cell_temperature: wp.array(dtype=wp.float32),
    volume: wp.float64,
    formula_id: int,
    t_min: float,
    t_max: float,
    limit: wp.float64,
    slot: int,
    table: wp.array2d(dtype=wp.float64),
):
    """RH = p_c / p_sat(T) (Eq. 10 in kelvin over the bare formula, as the diagnostics compute it) of air
    cells where the formula holds."""
    i = wp.tid()
    t = cell_temperature[i]
    if cell_flag[i] != AIR or not (t >= t_min and t <= t_max):
        return
    m = cell_vapor[i]
    if not wp.isfinite(m):
        return
    tk = wp.float64(t)
    p_c = m * wp.float64(R_WATER_VAPOR) * tk / volume
    rh = p_c / wp_saturation_vapor_pressure_bare(tk, formula_id)
    if rh > limit:
        report(table, slot, rh, i)


@wp.func
def finite3(x: wp.vec3) -> bool:
    return wp.isfinite(x[0]) and wp.isfinite(x[1]) and wp.isfinite(x[2])


@wp.kernel
def check_particles(
    particle_active: wp.array(dtype=wp.int32),
    particle_x: wp.array(dtype=wp.vec3),
    particle_v: wp.array(dtype=wp.vec3),
    shapes: wp.array(dtype=RigidShape),
    shape_count: int,
    domain_lo: wp.vec3,
    domain_hi: wp.vec3,
    depth_tolerance: float,
    max_dist: float,
    box_tolerance: float,
    slots: wp.vec4i,
    slot_on_box: int,
    table: wp.array2d(dtype=wp.float64),
):
    """Active particles: finite position and velocity, inside the domain box, off its faces, outside every
    rigid; each active particle is counted in ``ACTIVE_ROW``."""
    i = wp.tid()
    if particle_active[i] == 0:
        return
    wp.atomic_add(table, ACTIVE_ROW, COUNT, wp.float64(1.0))
    x = particle_x[i]
    if not finite3(particle_v[i]):
        report(table, slots[0], wp.float64(0.0), i)
    if not finite3(x):
        report(table, slots[1], wp.float64(0.0), i)
        return
    below = wp.max(domain_lo - x, wp.vec3(0.0))
    above = wp.max(x - domain_hi, wp.vec3(0.0))
    outside = wp.max(wp.max(below[0], below[1]), below[2])
    outside = wp.max(outside, wp.max(wp.max(above[0], above[1]), above[2]))
    if outside > 0.0:
        report(table, slots[2], wp.float64(outside), i)
        return
    near_lo = x - domain_lo
    near_hi = domain_hi - x
    gap = wp.min(
        wp.min(wp.min(near_lo[0], near_lo[1]), near_lo[2]), wp.min(wp.min(near_hi[0], near_hi[1]), near_hi[2])
    )
    if gap < box_tolerance:
        report(table, slot_on_box, wp.float64(gap), i)
    deepest = float(0.0)  # noqa: UP018 - a dynamic variable, mutated in the loop below
    for k in range(shape_count):
        deepest = wp.max(deepest, -rigid_sdf(shapes[k], x, max_dist))
    if deepest > depth_tolerance:
        report(table, slots[3], wp.float64(deepest), i)


PARTICLE_SLOTS = ("v_nonfinite", "x_nonfinite", "outside", "inside")
"""The slots ``check_particles`` reports into, in the order of its ``slots`` argument."""


@dataclass
class Breach:
    slot: Slot
    count: int
    low: float
    high: float
    first: int

    def describe(self) -> str:
        """``<quantity>: N <element>(s), first <element> i (<values>)``: what the one line says."""
        if not self.low <= self.high:
            value = "NaN or Inf"
        elif self.slot.units == "K":
            lo, hi = FORMULA_TEMPERATURE_RANGE_K
            value = f"{self.low:.6g} to {self.high:.6g} K; the formulas hold from {lo:g} to {hi:g} K"
        elif self.slot.variable == _NEG:
            value = f"lowest {self.low:.6g} {self.slot.units}"
        else:
            units = "" if self.slot.units == "1" else f" {self.slot.units}"
            value = f"largest {self.high:.6g}{units}"
        e = self.slot.element
        where = f"{self.slot.what} ({self.slot.array})"
        return f"{where}: {self.count} {e}(s), first {e} {self.first} ({value})"


class PhysicalBounds:
    """The monitors of one model: the table and ``check`` (flattened views of the model's arrays)."""

    def __init__(self, model: Any, log: Callable[[str], None] | None = None) -> None:
        self.model = model
        self.log = log if log is not None else (lambda message: None)
        self.soft: set[str] = set()
        """The soft bounds broken at the last ``watch`` (logged when they appear and when they clear)."""
        self.soft_dt: set[str] = set()
        self.active = 0.0
        """Active liquid particles at the last ``check``."""
        dev = model.device
        self.table = wp.zeros((len(SLOTS) + 1, 4), dtype=wp.float64, device=dev)
        self.everything = wp.zeros(1, dtype=wp.int32, device=dev)
        """The mask argument of arrays checked in full (``use_mask = 0``)."""
        self.t_min, self.t_max = (float(t) for t in FORMULA_TEMPERATURE_RANGE_K)
        air, surf = model.air, model.surface
        self.cell_scale = 0.0
        if air is not None:  # saturation vapour of one cell, the scale of its vapour and fog
            t = max(air.ambient_temperature, 293.15)
            self.cell_scale = float(saturation_vapor_density(t, air.formula)) * air.cell_volume
        self.texel_scale = (
            float(surf.texel_max_mass.numpy().max()) if surf is not None and surf.count else 0.0
        )

    def _launch(self, kernel: Any, n: int, inputs: list) -> None:
        if n > 0:
            self.model.launcher.launch("monitors", kernel, n, [*inputs, self.table])

    def _mass(
        self, values: wp.array, prefix: str, scale: float, mask: wp.array | None = None, value: int = 0
    ) -> None:
        use = 0 if mask is None else 1
        mask = self.everything if mask is None else mask
        floor = wp.float64(-NEGATIVE_MASS_TOLERANCE * scale)
        slots = [INDEX[f"{prefix}_nonfinite"], INDEX[f"{prefix}_negative"]]
        self._launch(check_mass, values.shape[0], [values, mask, use, value, floor, *slots])

    def _temperature(
        self, values: wp.array, prefix: str, mask: wp.array | None = None, value: int = 0
    ) -> None:
        use = 0 if mask is None else 1
        mask = self.everything if mask is None else mask
        slots = [INDEX[f"{prefix}_nonfinite"], INDEX[f"{prefix}_zero"], INDEX[f"{prefix}_range"]]
        self._launch(
            check_temperature, values.shape[0], [values, mask, use, value, self.t_min, self.t_max, *slots]
        )

    def check(self) -> list[Breach]:
        """Run every bound's kernel and read the table (one host read); the breaches, gross ones first."""
        m = self.model
        if m.air is None and m.liquid is None and m.rigids is None and m.surface is None:
            return []  # nothing monitored: no kernel, no read
        m.launcher.launch("monitors", reset_table, len(SLOTS) + 1, [self.table])
        air = m.air
        if air is not None:
            flag = air.cell_flag.flatten()
            vapor = air.cell_vapor.flatten()
            temperature = air.cell_temperature.flatten()
            self._mass(vapor, "vapor", self.cell_scale)
            fog = next((s for s in m.extra if s.name == "fog"), None)
            if fog is not None:
                self._mass(fog.cell_fog.flatten(), "fog", self.cell_scale)
            self._temperature(temperature, "air_t", flag, int(AIR))
            limit = wp.float64(1.0 + RELATIVE_HUMIDITY_TOLERANCE)
            volume = wp.float64(air.cell_volume)
            args = [flag, vapor, temperature, volume, FORMULA_ID[air.formula], self.t_min, self.t_max, limit]
            self._launch(check_humidity, flag.shape[0], [*args, INDEX["humidity"]])
            for face in air.faces:
                self._launch(check_finite_f32, face.size, [face.flatten(), INDEX["face_nonfinite"]])
            self._launch(
                check_finite_f64, flag.shape[0], [air.pressure.flatten(), INDEX["pressure_nonfinite"]]
            )
        liq = m.liquid
        if liq is not None and liq.capacity > 0:
            act = liq.particle_active
            geometry = [liq.shapes.shapes, liq.shapes.count, liq.domain_lo, liq.domain_hi]
            tolerance = [
                INSIDE_RIGID_TOLERANCE * liq.spacing,
                liq.support_radius,
                ON_BOX_TOLERANCE * liq.spacing,
            ]
            slots = wp.vec4i(*(INDEX[k] for k in PARTICLE_SLOTS))
            args = [act, liq.particle_x, liq.particle_v, *geometry, *tolerance, slots, INDEX["on_box"]]
            self._launch(check_particles, liq.capacity, args)
            self._mass(liq.particle_mass, "m", liq.base_mass, act, 1)
            self._temperature(liq.particle_temperature, "t", act, 1)
        if m.rigids is not None and m.rigids.count > 0:
            self._temperature(m.rigids.rigid_temperature, "rt")
        surf = m.surface
        if surf is not None and surf.count > 0:
            self._mass(surf.texel_mass, "tm", self.texel_scale)
            self._temperature(surf.texel_temperature, "tt")
        table = self.table.numpy()
        on_box, active = table[INDEX["on_box"]], table[ACTIVE_ROW, COUNT]
        self.active = float(active)
        if on_box[COUNT] > ON_BOX_FRACTION * active:  # a pile, not a splash: gross
            table[INDEX["box_pile"]] = on_box
            table[INDEX["on_box"], COUNT] = 0.0
        out = [
            Breach(slot, int(row[COUNT]), float(row[LOW]), float(row[HIGH]), int(row[FIRST]))
            for slot, row in zip(SLOTS, table[: len(SLOTS)], strict=True)
            if row[COUNT] > 0
        ]
        out.sort(key=lambda b: not b.slot.gross)
        return out

    @staticmethod
    def counts(breaches: list[Breach]) -> dict[str, float]:
        """The diagnostic variables: offending elements per bound."""
        out = dict.fromkeys(MONITOR_VARIABLES, 0.0)
        for b in breaches:
            out[b.slot.variable] += b.count
        return out

    def _fixed_dt_above_liquid_bound(self, at: str, fixed_dt: float | None) -> None:
        """With ``time.adaptive = false`` nothing keeps dt below the explicit SPH bounds: say so once."""
        liquid = self.model.liquid
        bound = liquid.max_stable_dt() if fixed_dt is not None and liquid is not None else None
        key = "the fixed time step"
        if bound is not None and fixed_dt > bound:
            if key not in self.soft_dt:
                self.log(
                    f"{at}: physical bound: {key} {fixed_dt:.6g} s is {fixed_dt / bound:.3g} times the "
                    f"liquid's stability bound {bound:.3g} s (CFL, forces, viscosity, conduction): the "
                    "particles are not a solution; turn time.adaptive on or lower time.dt_s"
                )
                self.soft_dt.add(key)
        elif key in self.soft_dt:
            self.log(f"{at}: physical bound holds again: {key} is within the liquid's stability bound")
            self.soft_dt.discard(key)

    def _safeguard_rate(self, at: str, steps: int) -> PhysicalBoundError | None:
        """The position safeguard's corrections since the last record (``boundary_corrections``) per
        particle-step; above ``SAFEGUARD_RATE`` the liquid is no longer held by its boundary."""
        liquid = self.model.liquid
        if liquid is None or steps <= 0 or self.active <= 0:
            return None
        moved = float(liquid.corrections.numpy()[0])
        rate = moved / (self.active * steps)
        if rate <= SAFEGUARD_RATE:
            return None
        return PhysicalBoundError(
            f"liquid held by the position safeguard, not the pressure boundary (boundary_corrections): "
            f"{moved:.0f} corrections in {steps} step(s) of {self.active:.0f} particles, {100 * rate:.3g} % "
            f"of particle-steps (allowed: {100 * SAFEGUARD_RATE:g} %; time.adaptive off with a time.dt_s "
            f"above the stable step, or liquid.particle_spacing_m too coarse for the liquid?) at {at}"
        )

    def watch(
        self, step: int, time: float, fixed_dt: float | None = None, steps: int = 0
    ) -> tuple[dict[str, float], PhysicalBoundError | None]:
        """``check``, then: the diagnostic counts, a run-log line for each soft bound that broke or holds
        again since the last watch, and the error to raise for a gross breach (None if there is none).
        ``fixed_dt``: the dt of a run without adaptive time steps, checked against the liquid's bound;
        ``steps``: the steps since the last scheduled record, over which the safeguard's corrections are
        counted (0: not checked)."""
        breaches = self.check()
        at = f"step {step}, t = {time:.6g} s"
        self._fixed_dt_above_liquid_bound(at, fixed_dt)
        soft = {b.slot.what: b for b in breaches if not b.slot.gross}
        for what, b in soft.items():
            if what not in self.soft:
                hint = ""
                air = self.model.air
                if b.slot.variable == "bound_supersaturated_cells" and not air.cfg.saturation_adjustment:
                    hint = " (air.saturation_adjustment is off: nothing condenses in the bulk)"
                self.log(f"{at}: physical bound: {b.describe()}{hint}")
        for what in sorted(self.soft - soft.keys()):
            self.log(f"{at}: physical bound holds again: {what}")
        self.soft = set(soft)
        gross = [b for b in breaches if b.slot.gross]
        error = None
        if gross:
            more = f" (and {len(gross) - 1} more bound(s))" if len(gross) > 1 else ""
            error = PhysicalBoundError(f"{gross[0].describe()}{more} at {at}")
        elif steps > 0:
            error = self._safeguard_rate(at, steps)
        return self.counts(breaches), error

    def stop_on_gross(self, step: int, time: float) -> None:
        """A check between records: log as ``watch`` does, raise ``PhysicalBoundError`` on a gross breach."""
        _, error = self.watch(step, time)
        if error is not None:
            raise error

    def refuse_restored(self, path: Path) -> None:
        """A state restored from ``path`` that breaks a gross bound is bad input (exit 2, one line)."""
        gross = [b for b in self.check() if b.slot.gross]
        if gross:
            raise UserInputError(
                f"the restored state breaks a physical bound: {gross[0].describe()}; allowed: finite "
                "values, non-negative masses, particles inside the domain (damaged or edited checkpoint)",
                file=str(path),
                key=f"systems/{gross[0].slot.array}",
            )
