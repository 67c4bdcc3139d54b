"""``DIR/sweep.json``: the state of every instance, rewritten atomically by rank 0 on every change."""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Any

from hpcevap import __version__
from hpcevap.errors import UserInputError
from hpcevap.output.atomic import write_text

FORMAT = "hpcevap-sweep-1"
STATUSES = ("pending", "running", "complete", "failed", "interrupted")


def now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def manifest_name(shard: tuple[int, int] | None) -> str:
    """One manifest per shard of a job array, so that array tasks never write the same file."""
    return "sweep.json" if shard is None else f"sweep.shard-{shard[0]}-of-{shard[1]}.json"


def read_manifest(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserInputError(
            f"unreadable manifest ({exc.__class__.__name__}); allowed: delete it to start the sweep afresh",
            file=str(path),
        ) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UserInputError(f"not an {FORMAT} manifest", file=str(path), key="format")
    return data


def write_manifest(path: Path, data: dict[str, Any]) -> None:
    data["updated"] = now()
    data["hpcevap_version"] = __version__
    text = json.dumps(data, indent=1, sort_keys=False, default=float) + "\n"
    write_text(path, text)
