"""Errors a user can fix. The CLI prints them as one line and exits with status 2."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

EXIT_USAGE = 2
"""Bad input: a scene, an override, a path, a checkpoint that cannot be resumed, a run directory in use."""
EXIT_DIVERGED = 3
"""The simulation diverged (NaN or Inf in a monitored quantity)."""
EXIT_WRITE_FAILED = 74
"""The filesystem refused a write (full, read-only, no permission); the last checkpoint is intact."""
EXIT_INCOMPLETE = 75
"""Stopped early: SIGTERM or the wall-time limit with a checkpoint (resume it), or SIGTERM during set-up
with nothing to resume (start it again). A batch script requeues on 75."""


class UserInputError(Exception):
    """Bad input: a scene, an override, a path. ``str()`` is the one line the user sees."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None) -> None:
        self.file = file
        self.key = key
        where = ": ".join(p for p in (file, key) if p)
        super().__init__(f"{where}: {message}" if where else message)


class SceneError(UserInputError):
    """A scene file (or an override of it) is malformed."""


@contextlib.contextmanager
def naming_scene_file(path: object) -> Iterator[None]:
    """Set-up code raises ``SceneError`` with a key but no file (it sees config tables, not files): give
    such an error the scene file, so that its one line names file and key."""
    try:
        yield
    except SceneError as exc:
        if exc.file is not None:
            raise
        message = str(exc).split(": ", 1)[-1] if exc.key else str(exc)
        raise SceneError(message, file=str(path), key=exc.key) from None


class SimulationDiverged(RuntimeError):
    """A NaN or Inf appeared in a monitored quantity. The CLI prints one line and exits with status 3."""

    what = "diverged"
    """The word the CLI's one line starts with."""


class PhysicalBoundError(SimulationDiverged):
    """The state broke a bound no valid physics can (a particle outside the domain, a negative mass, a NaN):
    ``str()`` is the one line naming quantity, step and time (``hpcevap.monitors``)."""

    what = "physical bound broken"


def os_reason(exc: OSError) -> str:
    """The operating system's reason for a refused read or write, as one phrase:
    ``No space left on device (ENOSPC)``."""
    import errno as _errno

    code = _errno.errorcode.get(exc.errno or 0, "")
    reason = exc.strerror or str(exc) or exc.__class__.__name__
    return reason + (f" ({code})" if code else "")


def read_input_text(path: object, *, what: str, error: type[UserInputError], file: str) -> str:
    """The text of a user's input file (scene, sweep spec) as UTF-8, a byte-order mark dropped (some Windows
    editors write one; TOML forbids it); a refusal is ``error`` with one line: ``cannot read WHAT: ...``."""
    from pathlib import Path

    try:
        return Path(str(path)).read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise error(f"cannot read {what}: {os_reason(exc)}", file=file) from None
    except UnicodeDecodeError as exc:
        raise error(
            f"cannot read {what}: not UTF-8 text ({exc.reason} at byte {exc.start})", file=file
        ) from None


class OutputWriteError(Exception):
    """The filesystem refused a write (full, read-only, no permission). The CLI prints one line, exits 74."""

    def __init__(self, path: object, exc: OSError) -> None:
        self.path = str(path)
        self.errno = exc.errno
        super().__init__(f"{self.path}: cannot write: {os_reason(exc)}")
