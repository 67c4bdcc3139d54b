"""Sweep specs (``configs/sweeps/*.toml``): a base scene, axes over scene keys, repeats and stop criteria.

A spec is data, validated like a scene (strict pydantic, unknown keys are errors, one line naming file, key
and what is allowed). Resolving it gives the instances: every combination of the axis values (``product``
or ``zip``) times every repeat seed, each applied to the base scene as ``--set`` overrides and validated by
the scene loader before anything runs, so an axis key the scene does not have or a value it refuses is a
spec error naming the instance.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from hpcevap.config import LoadedScene, load_scene, parse_override
from hpcevap.config.base import Name, NonNegativeInt, PositiveFloat, PositiveInt
from hpcevap.errors import SceneError, UserInputError, read_input_text

Scalar = float | int | bool | str


class _Strict(BaseModel):
    """As a scene table (hpcevap.config.base.Section): unknown keys, NaN, Inf and coerced types are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


class Axis(_Strict):
    """One swept scene key and its values. Values are in the unit the key names (``temperature_K`` in K,
    ``cell_size_m`` in m), as in the scene itself; exactly one of the four value forms is given."""

    key: str
    """A scene key path in the ``--set`` syntax: ``rigid.0.temperature_K``, ``air.relative_humidity``."""
    name: str | None = None
    """Short name of the parameter (the coordinate in sweep.nc); default: the key with dots as ``__``."""
    values: list[Scalar | list[Scalar]] | None = Field(default=None, min_length=1)
    linspace: tuple[float, float, PositiveInt] | None = None
    """[start, stop, num]: num evenly spaced values, both ends included (numpy.linspace)."""
    logspace: tuple[PositiveFloat, PositiveFloat, PositiveInt] | None = None
    """[start, stop, num]: num values evenly spaced in log, both ends included (numpy.geomspace: the
    ends are values, not exponents)."""
    range: tuple[float, float, float] | None = None
    """[start, stop, step]: start, start + step, ... up to stop, stop included when a step lands on it."""

    @model_validator(mode="after")
    def _one_form(self) -> Axis:
        given = [f for f in ("values", "linspace", "logspace", "range") if getattr(self, f) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of values, linspace, logspace or range (got {', '.join(given) or 'none'})"
            )
        if self.range is not None:
            start, stop, step = self.range
            if step == 0.0 or (stop - start) / step < 0.0:
                raise ValueError("range step must be non-zero and lead from start to stop")
            if (stop - start) / step > 100_000:
                raise ValueError("range gives more than 100000 values")
        if self.name is not None and not self.name.replace("_", "").isalnum():
            raise ValueError("name must be letters, digits and underscores")
        return self

    @property
    def label(self) -> str:
        return self.name or self.key.replace(".", "__")

    def resolved(self) -> list[Any]:
        if self.values is not None:
            return list(self.values)
        if self.linspace is not None:
            start, stop, num = self.linspace
            return [float(v) for v in np.linspace(start, stop, num)]
        if self.logspace is not None:
            start, stop, num = self.logspace
            return [float(v) for v in np.geomspace(start, stop, num)]
        start, stop, step = self.range  # type: ignore[misc]
        count = math.floor((stop - start) / step * (1.0 + 1e-12) + 1e-9) + 1
        return [float(start + i * step) for i in range(count)]


class Repeats(_Strict):
    """Repeat every combination once per seed (the scene's ``seed``: rigid sampling, texel seeding)."""

    seeds: list[NonNegativeInt] = Field(min_length=1)

    @model_validator(mode="after")
    def _distinct(self) -> Repeats:
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError("seeds must be distinct")
        return self


class Stop(_Strict):
    """When each instance stops, as ``hpcevap run --steps/--stop-time``: given here, it replaces the
    scene's own criteria."""

    steps: PositiveInt | None = None
    stop_time_s: PositiveFloat | None = None
    wall_time_limit_s: PositiveFloat | None = None
    """Per instance: checkpoint and stop (status interrupted) after this much wall time."""


class SweepSpec(_Strict):
    name: Name
    """A name, not a path: the default --out is runs/sweeps/<name>."""
    description: str = ""
    scene: str
    """The base scene, relative to the spec file."""
    set: list[str] = Field(default_factory=list)
    """Overrides applied to the base scene before the axes (``--set`` syntax): a test resolution."""
    combine: Literal["product", "zip"] = "product"
    axis: list[Axis] = Field(min_length=1)
    repeats: Repeats | None = None
    stop: Stop = Stop()

    @model_validator(mode="after")
    def _consistent(self) -> SweepSpec:
        keys = [a.key for a in self.axis]
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise ValueError(f"two axes sweep the same key {twice[0]!r}; allowed: each key in one axis")
        labels = [a.label for a in self.axis]
        twice = sorted({n for n in labels if labels.count(n) > 1})
        if twice:
            raise ValueError(f"two axes are named {twice[0]!r}; allowed: distinct axis names")
        if self.repeats is not None and "seed" in labels:
            raise ValueError(
                "an axis is named 'seed', which [repeats] names its seeds; allowed: another name"
            )
        if self.repeats is not None and "seed" in keys:
            raise ValueError("sweep the seed through [repeats] or an axis, not both")
        if self.combine == "zip" and len({len(a.resolved()) for a in self.axis}) > 1:
            raise ValueError("combine = 'zip' needs axes of equal length")
        return self


@dataclass(frozen=True)
class Instance:
    id: str
    index: int
    """Position in the spec's order (product: last axis fastest, then the seed)."""
    parameters: dict[str, Any]
    """Axis name -> value (and ``seed`` with repeats)."""
    overrides: tuple[str, ...]
    scene: LoadedScene
    cost: float

    @property
    def physics_sha256(self) -> str:
        return self.scene.physics_sha256


@dataclass(frozen=True)
class Sweep:
    spec: SweepSpec
    path: Path
    instances: list[Instance]

    @property
    def sha256(self) -> str:
        """What a resumed sweep must agree on: the instances' scenes and the stop criteria."""
        payload = {
            "instances": [[i.id, i.scene.physics_sha256, i.parameters] for i in self.instances],
            "stop": self.spec.stop.model_dump(),
            "output": self.instances[0].scene.config.output.model_dump() if self.instances else {},
        }
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()

    @property
    def parameter_names(self) -> list[str]:
        names = [a.label for a in self.spec.axis]
        return [*names, "seed"] if self.spec.repeats is not None else names


def toml_value(value: Any) -> str:
    """A value written as TOML for ``--set`` (the scene loader parses it back as TOML, never evaluates it)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else "inf")
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _one_line(err: ValidationError) -> tuple[str, str]:
    first = err.errors()[0]
    key = ".".join(str(p) for p in first["loc"]) or "(top level)"
    kind, msg = first["type"], first["msg"].replace("Value error, ", "").replace("Input should be", "must be")
    if kind == "extra_forbidden":
        msg = "unknown key (allowed: see docs/sweeps.md)"
        owner = _owner(first["loc"])
        if owner is not None:
            msg = f"unknown key (allowed: {', '.join(owner.model_fields)})"
    elif kind == "missing":
        msg = "required key is missing"
    elif kind == "too_short":
        need = first.get("ctx", {}).get("min_length", 1)
        what = "[[axis]] table" if first["loc"] == ("axis",) else "value"
        msg = f"needs at least one {what}" if need == 1 else f"needs at least {need} {what}s"
        if isinstance(first.get("input"), list | tuple) and first["input"]:
            msg += f" (got {len(first['input'])})"
    elif "input" in first and not isinstance(first["input"], dict | list):
        msg += f" (got {first['input']!r})"
    return key, msg.replace("\n", " ")


def _owner(loc: tuple) -> type[BaseModel] | None:
    model: type[BaseModel] = SweepSpec
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        sub = {"axis": Axis, "repeats": Repeats, "stop": Stop}.get(str(part))
        if sub is None:
            return None
        model = sub
    return model


def estimated_cost(scene: LoadedScene, stop: Stop) -> float:
    """Work units: (air cells + liquid particles x 10 + rigid particles + texels) x steps.

    Only an ordering for the scheduler (largest first) and a rough size for --dry-run: a liquid particle
    with its ~30 neighbours costs about ten air cells; the step count is steps or stop time / dt_s (the
    adaptive dt of a liquid scene is smaller, by a similar factor in every instance of a sweep).
    """
    cfg = scene.config
    size = 0.0
    if cfg.air is not None:
        size += float(np.prod([math.ceil(s / cfg.air.cell_size_m) for s in cfg.domain.size_m]))
    if cfg.liquid is not None:
        h = cfg.liquid.particle_spacing_m
        volume = 0.0
        for b in cfg.liquid.blocks:
            if b.shape == "box":
                volume += float(np.prod(np.subtract(b.max_m, b.min_m)))
            elif b.shape == "sphere":
                volume += 4.0 / 3.0 * math.pi * b.radius_m**3
            elif b.shape == "cylinder":
                volume += math.pi * b.radius_m**2 * b.height_m
        size += 10.0 * volume / h**3
    spacing = cfg.rigid_particle_spacing_m or (cfg.liquid.particle_spacing_m if cfg.liquid else None)
    for r in cfg.rigid:
        half = getattr(r, "half_size_m", None)
        area = 4.0 * half[0] * half[1] if half is not None and len(half) == 2 else 0.0
        if spacing:
            size += area / spacing**2
        texel = getattr(r.texture, "texel_size_m", None) if r.texture is not None else None
        texel = texel or (cfg.surface.texel_size_m if cfg.surface is not None else None)
        if texel:
            size += area / texel**2
    steps = stop.steps
    stop_time = stop.stop_time_s
    if steps is None and stop_time is None:
        steps, stop_time = cfg.time.steps, cfg.time.stop_time_s
    if steps is None:
        steps = math.ceil(stop_time / cfg.time.dt_s)  # type: ignore[operator]
    return float(max(size, 1.0) * steps)


def load_spec(path: str | Path) -> SweepSpec:
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise UserInputError("sweep spec does not exist or is not a file", file=file)
    text = read_input_text(path, what="sweep spec", error=UserInputError, file=file)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"not valid TOML: {exc}", file=file) from None
    try:
        # JSON mode, as load_scene: strict validation takes TOML arrays as tuples; a TOML date is a string
        spec = SweepSpec.model_validate_json(json.dumps(data, default=str), strict=True)
    except ValidationError as exc:
        key, msg = _one_line(exc)
        raise UserInputError(msg, file=file, key=key) from None
    for i, a in enumerate(spec.axis):
        parse_override(f"{a.key}=0", file=f"{file}: axis[{i}].key")  # the --set key syntax
    for item in spec.set:
        parse_override(item, file=f"{file}: set")
    return spec


def reserved_names() -> frozenset[str]:
    """The names sweep.nc gives its dimensions, coordinates and variables (every diagnostics variable any
    system writes, the per-instance summaries): an axis named so could not be a coordinate beside them."""
    import hpcevap.air.saturation_adjustment
    import hpcevap.air.system
    import hpcevap.exchange.system
    import hpcevap.liquid.system
    import hpcevap.surface.system  # noqa: F401  (the System classes, for their variables)
    from hpcevap.output.variables import BUDGET_VARIABLES, MONITOR_VARIABLES
    from hpcevap.system import System
    from postprocess.aggregate import COORDINATES, SUMMARIES

    names = {"time", *COORDINATES, *BUDGET_VARIABLES, *MONITOR_VARIABLES, *SUMMARIES}
    classes = [System]
    while classes:
        cls = classes.pop()
        classes += cls.__subclasses__()
        names |= set(cls.variables)
    return frozenset(names)


def resolve(path: str | Path) -> Sweep:
    """Load a spec and every instance's scene; the first instance the scene refuses is a one-line error."""
    path = Path(path)
    spec = load_spec(path)
    taken = reserved_names()
    for i, a in enumerate(spec.axis):
        if a.label in taken:
            raise UserInputError(
                f"{a.label!r} is already a variable or coordinate of sweep.nc; allowed: another name "
                "(letters, digits and underscores)",
                file=str(path),
                key=f"axis.{i}.name",
            )
    scene_path = (path.parent / spec.scene).resolve()
    if not scene_path.is_file():
        raise UserInputError(f"base scene {spec.scene!r} does not exist", file=str(path), key="scene")
    try:
        load_scene(scene_path, spec.set)
    except SceneError as exc:
        raise UserInputError(f"the base scene with set = [...] is refused: {exc}", file=str(path)) from None
    columns = [a.resolved() for a in spec.axis]
    combos = (
        list(itertools.product(*columns)) if spec.combine == "product" else list(zip(*columns, strict=True))
    )
    seeds: list[int | None] = list(spec.repeats.seeds) if spec.repeats is not None else [None]
    instances: list[Instance] = []
    seen: dict[str, int] = {}
    for combo in combos:
        for seed in seeds:
            params = {a.label: v for a, v in zip(spec.axis, combo, strict=True)}
            overrides = [
                *spec.set,
                *(f"{a.key}={toml_value(v)}" for a, v in zip(spec.axis, combo, strict=True)),
            ]
            if seed is not None:
                params["seed"] = seed
                overrides.append(f"seed={seed}")
            index = len(instances)
            where = f"instance {index} ({', '.join(f'{k}={v}' for k, v in params.items())})"
            try:
                scene = load_scene(scene_path, overrides)
            except SceneError as exc:
                raise UserInputError(f"{where}: {exc}", file=str(path)) from None
            iid = scene.physics_sha256[:12]
            if iid in seen:
                raise UserInputError(
                    f"{where} resolves to the same scene as instance {seen[iid]}; an axis changes nothing "
                    "the physics sees (allowed: keys outside [output] and the stop criteria)",
                    file=str(path),
                )
            seen[iid] = index
            instances.append(
                Instance(iid, index, params, tuple(overrides), scene, estimated_cost(scene, spec.stop))
            )
    return Sweep(spec, path, instances)


def parse_shard(text: str) -> tuple[int, int]:
    """``I/N`` (0 <= I < N): array task I takes instances I, I + N, I + 2N, ... of the cost-sorted list."""
    try:
        i, n = (int(p) for p in text.split("/"))
    except ValueError:
        raise UserInputError(f"--shard {text!r}: allowed is I/N with integers 0 <= I < N") from None
    if not (n > 0 and 0 <= i < n):
        raise UserInputError(f"--shard {text!r}: allowed is I/N with integers 0 <= I < N")
    return i, n
