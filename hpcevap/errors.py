"""Errors a user can fix. The CLI prints them as one line and exits with status 2."""

from __future__ import annotations


class UserInputError(Exception):
    """Bad input: a scene, an override, a path. ``str()`` is the one line the user sees."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None) -> None:
        self.file = file
        self.key = key
        where = ": ".join(p for p in (file, key) if p)
        super().__init__(f"{where}: {message}" if where else message)


class SceneError(UserInputError):
    """A scene file (or an override of it) is malformed."""


class SimulationDiverged(RuntimeError):
    """A NaN or Inf appeared in a monitored quantity. The CLI prints one line and exits with status 3."""

    what = "diverged"
    """The word the CLI's one line starts with."""


class PhysicalBoundError(SimulationDiverged):
    """The state broke a bound no valid physics can (a particle outside the domain, a negative mass, a NaN):
    ``str()`` is the one line naming quantity, step and time (``hpcevap.monitors``)."""

    what = "physical bound broken"
