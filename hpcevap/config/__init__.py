"""Scene loading: TOML in, a validated frozen ``SceneConfig`` out, or a one-line ``SceneError``.

Scenes are data: TOML parsed by ``tomllib``; ``--set`` values are parsed as TOML values, never evaluated.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from hpcevap.config.scene import SceneConfig
from hpcevap.errors import SceneError

__all__ = ["LoadedScene", "SceneConfig", "load_scene", "parse_override"]

_SHAPE_TAGS = {"plane", "box", "sphere", "glass", "mesh"}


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


def _apply_override(data: dict, parts: list[str], value: Any, *, file: str) -> None:
    node: Any = data
    for i, p in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise SceneError(f"no list element {p!r} (have {len(node)})", file=file, key=where)
            node = node[int(p)]
        elif isinstance(node, dict):
            node = node.setdefault(p, {})
        else:
            raise SceneError("is not a table, cannot set a key below it", file=file, key=where)
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise SceneError(f"no list element {last!r}", file=file, key=".".join(parts))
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


def _one_line(err: ValidationError) -> tuple[str, str]:
    first = err.errors()[0]
    loc = tuple(first["loc"])
    msg = first["msg"]
    if first["type"] == "missing" and loc and isinstance(loc[-1], int):
        loc, msg = loc[:-1], f"too few values (element {loc[-1]} is missing)"
        return _format_loc(loc), msg
    if first["type"] == "too_long":
        msg = "too many values"
    key = _format_loc(loc)
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
    elif first["type"] == "missing":
        msg = "required key is missing"
    elif first["type"] in ("finite_number",):
        msg = "must be a finite number (NaN and Inf are not allowed)"
    elif first["type"] in _ALLOWED_TYPE:
        return key, f"must be {_ALLOWED_TYPE[first['type']]}, not {_toml_kind(first.get('input'))}" + (
            f" [and {len(err.errors()) - 1} more]" if len(err.errors()) > 1 else ""
        )
    elif first["type"] == "union_tag_invalid":
        ctx = first.get("ctx", {})
        return key, f"shape must be one of {ctx.get('expected_tags', '')} (got {ctx.get('tag', '')!r})"
    elif first["type"] == "union_tag_not_found":
        return key, "shape is required (plane, box, sphere, glass or mesh)"
    msg = msg.replace("Value error, ", "").replace("Input should be", "must be")
    got = first.get("input")
    if first["type"] not in ("missing", "extra_forbidden") and not isinstance(got, dict | list):
        msg += f" (got {got!r})"
    more = len(err.errors()) - 1
    if more:
        msg += f" [and {more} more error{'s' if more > 1 else ''}]"
    return key, msg.replace("\n", " ")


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
    try:
        # utf-8-sig: a byte-order mark, which some Windows editors write, is dropped (TOML forbids it)
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read scene file ({exc.__class__.__name__})", file=file) from None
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
