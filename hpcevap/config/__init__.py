"""Scene loading: TOML in, a validated frozen ``SceneConfig`` out, or a one-line ``SceneError``.

Scenes are data: TOML parsed by ``tomllib``; ``--set`` values are parsed as TOML values, never evaluated.
"""

from __future__ import annotations

import datetime
import difflib
import hashlib
import json
import math
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from hpcevap.config.scene import SceneConfig
from hpcevap.errors import SceneError, read_input_text

__all__ = ["LoadedScene", "SceneConfig", "load_scene", "parse_override"]

_SHAPE_TAGS = {"plane", "box", "sphere", "glass", "mesh", "cylinder"}
"""Discriminator values of the rigid and liquid-block unions (pydantic puts them in error paths)."""


@dataclass(frozen=True)
class LoadedScene:
    """A validated scene with what it came from (kept in outputs and checkpoints)."""

    config: SceneConfig
    path: Path
    text: str
    """Scene file text followed by the overrides, as ``# --set`` lines."""
    sha256: str
    overrides: tuple[str, ...]

    @property
    def directory(self) -> Path:
        return self.path.parent

    @property
    def physics_sha256(self) -> str:
        """Hash of everything that changes the computed state: the validated scene less the output
        schedules and stop criteria, which a resumed run may change (more checkpoints, a later stop)."""
        data = self.config.model_dump(mode="json", exclude={"output": True, "description": True})
        for key in ("steps", "stop_time_s", "wall_time_limit_s"):
            data["time"].pop(key, None)
        for rigid in data.get("rigid", []):
            rigid.pop("wetting", None)  # contact angles of the rendered surface only (paper §7)
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


MAX_DEPTH = 16
"""Deepest nesting of tables and arrays a scene may have (the schema's deepest key,
``air.inflow[0].center_m[0]``, is 4 levels down); deeper input is refused before anything recursive
touches it."""
_TOO_DEEP = f"nested more than {MAX_DEPTH} tables or arrays deep (a scene needs at most 4)"


def parse_override(item: str, *, file: str) -> tuple[list[str], Any]:
    """``a.b.c=value`` -> (["a", "b", "c"], value), value parsed as a TOML value (bare words are strings)."""
    if "=" not in item:
        raise SceneError(f"override {item!r} must look like dotted.key=value", file=file, key="--set")
    key, raw = item.split("=", 1)
    parts = key.strip().split(".")
    if not all(p and (p.replace("_", "").isalnum() or p.isdigit()) for p in parts):
        raise SceneError(f"override key {key!r} is not a dotted name", file=file, key="--set")
    if "\n" in raw or "\r" in raw:
        raise SceneError(
            f"override of {key.strip()!r}: the value must be on one line", file=file, key="--set"
        )
    if len(parts) > MAX_DEPTH:
        raise SceneError(f"override key nests more than {MAX_DEPTH} levels deep", file=file, key="--set")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string (--set air.pcg_preconditioner=jacobi)
    except RecursionError:
        raise SceneError(_TOO_DEEP, file=file, key=f"--set {key.strip()}") from None
    return parts, value


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The scene tables an annotation holds: ``X``, ``X | None``, ``list[X]``, a discriminated union."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        out.extend(_models_in(arg))
    return out


def _is_array(annotation: Any) -> bool:
    """Whether a field takes a TOML array of tables (``list[X]``, ``list[X] | None``)."""
    origin = typing.get_origin(annotation)
    if origin is list:
        return True
    if origin in (typing.Union, types.UnionType, typing.Annotated):
        return any(_is_array(a) for a in typing.get_args(annotation))
    return False


def _tag_of(model: type[BaseModel]) -> tuple[str, ...]:
    field = model.model_fields.get("shape")
    return typing.get_args(field.annotation) if field is not None else ()


def _walk(path: list[str | int]) -> tuple[list[type[BaseModel]], Any]:
    """Follow a key path (data path or pydantic error location) through the schema: the tables its last key
    holds and that key's annotation (no tables and None when the path leaves the schema)."""
    models: list[type[BaseModel]] = [SceneConfig]
    annotation: Any = SceneConfig
    for part in path:
        if isinstance(part, int) or (isinstance(part, str) and part.isdigit()):
            continue  # an array index: the element is one of the same tables
        tagged = [m for m in models if part in _tag_of(m)]
        if len(models) > 1 and tagged:
            models = tagged  # a discriminator value in an error location
            continue
        field = next((m.model_fields[part] for m in models if part in m.model_fields), None)
        if field is None:
            return [], None
        annotation = field.annotation
        models = _models_in(annotation)
    return models, annotation


def _plural(name: str, count: int) -> str:
    return name if count == 1 or name.endswith("s") else f"{name}s"


def _no_element(parts: list[str], i: int, have: int, *, file: str) -> SceneError:
    """``parts[i]`` indexes the array ``parts[:i]``, which has ``have`` elements: --set changes an element,
    it cannot add one."""
    array = ".".join(parts[:i])
    index = parts[i]
    noun = _plural(parts[i - 1], have)
    if not index.isdigit():
        what = (
            f"{array} is an array: index it with a number (0 to {have - 1}), not {index!r}"
            if have
            else f"{array} is an empty array (the scene has 0 {noun})"
        )
    else:
        what = f"{array} has no element {index} (the scene has {have} {noun}; --set cannot add one)"
    return SceneError(what, file=file, key=f"--set {'.'.join(parts)}")


def _apply_override(data: dict, parts: list[str], value: Any, *, file: str) -> None:
    node: Any = data
    for i, p in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise _no_element(parts, i, len(node), file=file)
            node = node[int(p)]
        elif isinstance(node, dict):
            if p not in node and parts[i + 1].isdigit() and _is_array(_walk(parts[: i + 1])[1]):
                raise _no_element(parts, i + 1, 0, file=file)  # an array of tables the scene does not have
            node = node.setdefault(p, {})
        else:
            raise SceneError("is not a table, cannot set a key below it", file=file, key=where)
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise _no_element(parts, len(parts) - 1, len(node), file=file)
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise SceneError("is not a table", file=file, key=".".join(parts[:-1]))


def _format_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in _SHAPE_TAGS and out.endswith("]"):
            continue  # pydantic puts the discriminator value in the path; the user never wrote it
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


_ALLOWED_TYPE = {
    "float_type": "a number",
    "int_type": "an integer (no decimal point)",
    "bool_type": "true or false",
    "string_type": "a quoted string",
    "tuple_type": "an array",
    "list_type": "an array",
    "model_type": "a table",
    "dict_type": "a table",
}
"""Strict-mode type errors -> what the key takes (nothing is converted: ``"0.02"`` is not a number)."""


def _toml_kind(value: Any) -> str:
    """What the user wrote, in TOML words."""
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a float ({value!r})"
    if isinstance(value, str):
        return f"a string ({json.dumps(value)[:40]})"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


def _unknown_key(loc: tuple, missing: list[str]) -> str:
    """``unknown key (did you mean X? allowed: ...)``: the keys of the table the unknown key is in, from the
    schema; the suggestion prefers a required key that is missing from the same table (a typo of it)."""
    models, _ = _walk(list(loc[:-1]))
    if len(models) != 1:
        return "unknown key"
    allowed = list(models[0].model_fields)
    key = str(loc[-1])
    close = difflib.get_close_matches(key, allowed, n=3, cutoff=0.6)
    guess = next((k for k in close if k in missing), close[0] if close else None)
    hint = f"did you mean {guess}? " if guess else ""
    return f"unknown key ({hint}allowed: {', '.join(allowed)})"


def _one_line(err: ValidationError) -> tuple[str, str]:
    errors = err.errors()
    # an unknown key first: a misspelt required key is also reported missing, and the typo is the cause
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    more = len(errors) - 1
    tail = f" [and {more} more error{'s' if more > 1 else ''}]" if more else ""
    loc = tuple(first["loc"])
    msg = first["msg"]
    if first["type"] == "missing" and loc and isinstance(loc[-1], int):
        loc, msg = loc[:-1], f"too few values (element {loc[-1]} is missing)"
        return _format_loc(loc), msg + tail
    if first["type"] == "too_long":
        msg = "too many values"
    key = _format_loc(loc)
    if first["type"] == "extra_forbidden":
        missing = [
            str(e["loc"][-1]) for e in errors if e["type"] == "missing" and tuple(e["loc"][:-1]) == loc[:-1]
        ]
        msg = _unknown_key(loc, missing)
    elif first["type"] == "missing":
        msg = "required key is missing"
    elif first["type"] in ("finite_number",):
        msg = "must be a finite number (NaN and Inf are not allowed)"
    elif first["type"] in _ALLOWED_TYPE:
        return key, f"must be {_ALLOWED_TYPE[first['type']]}, not {_toml_kind(first.get('input'))}" + tail
    elif first["type"] == "union_tag_invalid":
        ctx = first.get("ctx", {})
        return key, f"shape must be one of {ctx.get('expected_tags', '')} (got {ctx.get('tag', '')!r})"
    elif first["type"] == "union_tag_not_found":
        return key, "shape is required (plane, box, sphere, glass or mesh)"
    msg = msg.replace("Value error, ", "").replace("Input should be", "must be")
    got = first.get("input")
    if first["type"] not in ("missing", "extra_forbidden") and not isinstance(got, dict | list):
        msg += f" (got {got!r})"
    return key, (msg + tail).replace("\n", " ")


def _check_values(data: Any, file: str) -> None:
    """Walk the parsed scene without recursion: its depth, no NaN or Inf (pydantic's allow_inf_nan covers
    float fields; this also catches NaN written where a string or int goes) and no TOML dates or times,
    which no key takes."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise SceneError(_TOO_DEEP, file=file, key=path.split(".")[0].split("[")[0] or None)
        if isinstance(node, float) and not math.isfinite(node):
            raise SceneError("must be a finite number (NaN and Inf are not allowed)", file=file, key=path)
        if isinstance(node, datetime.date | datetime.time):
            raise SceneError(
                f"must not be a TOML date or time (got {node.isoformat()}; quote it to make it a string)",
                file=file,
                key=path,
            )
        if isinstance(node, dict):
            stack.extend((v, f"{path}.{k}" if path else str(k), depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(node))


def _parse_toml(text: str, *, file: str, what: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"not valid TOML: {exc}", file=file, key=what) from None
    except RecursionError:
        raise SceneError(_TOO_DEEP, file=file, key=what) from None


def _one_comment_line(text: str) -> str:
    """Non-printable characters (newlines included) as escapes, backslashes doubled: reversible."""
    return "".join(
        c if c.isprintable() and c != "\\" else c.encode("unicode_escape").decode("ascii") for c in text
    )


def load_scene(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> LoadedScene:
    """Read, override and validate a scene. Raises ``SceneError`` (one line: file, key, what is allowed)."""
    path = Path(path)
    file = str(path)
    if not path.exists():
        raise SceneError("scene file does not exist", file=file)
    if not path.is_file():
        raise SceneError("scene path is not a file", file=file)
    text = read_input_text(path, what="scene file", error=SceneError, file=file)
    data = _parse_toml(text, file=file, what="")
    for item in overrides:
        parts, value = parse_override(item, file=file)
        _apply_override(data, parts, value, file=file)
    _check_values(data, file)
    try:
        # JSON mode: strict validation takes TOML arrays as tuples (Python-mode strict wants tuple objects)
        cfg = SceneConfig.model_validate_json(json.dumps(data), strict=True)
    except ValidationError as exc:
        key, msg = _one_line(exc)
        raise SceneError(msg, file=file, key=key) from None
    from hpcevap.config.checks import check_files

    check_files(cfg, path.parent, file)
    # each override stays one comment line: a newline in a value must not add uncommented TOML
    full_text = text + "".join(f"\n# --set {_one_comment_line(o)}" for o in overrides)
    digest = hashlib.sha256(full_text.encode()).hexdigest()
    return LoadedScene(cfg, path, full_text, digest, tuple(overrides))
