"""Atomic file replacement for every writer of the solver (``postprocess.ncfile.replace_file``).

A reader (or a run killed with SIGKILL at any moment) sees either the old complete file or the new complete
file, never a half-written one. HDF5 and netCDF build their files in memory and only ``replace_file``
touches the disk (see ``postprocess.ncfile``): a failed write is an ordinary ``OSError``, the temporary file
is removed, the target keeps its previous content, and ``OutputWriteError`` names the path.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path

from hpcevap.errors import OutputWriteError
from postprocess.ncfile import TMP_PATTERN, fsync_directory, replace_file

__all__ = ["TMP_PATTERN", "fsync_directory", "write_buffered", "write_bytes", "write_text"]


def write_bytes(target: Path, data: bytes | bytearray | memoryview) -> None:
    """Replace ``target`` by ``data`` atomically; raise ``OutputWriteError`` if the filesystem refuses."""
    try:
        replace_file(Path(target), data)
    except OSError as exc:
        raise OutputWriteError(Path(target), exc) from None


def write_buffered(target: Path, write: Callable[[io.BytesIO], None]) -> None:
    """Let ``write`` fill an in-memory file (h5py, PIL and imageio all take one), then replace ``target``
    by it with ``write_bytes``: no library but this module writes to the disk."""
    buffer = io.BytesIO()
    write(buffer)
    write_bytes(target, buffer.getbuffer())


def write_text(target: Path, text: str) -> None:
    write_bytes(target, text.encode("utf-8"))
