"""Atomic file replacement: write a temporary file beside the target, fsync, rename, fsync the folder.

A reader (or a run killed with SIGKILL at any moment) sees either the old complete file or the new
complete file, never a half-written one.

HDF5 and netCDF build their files in memory and only this module touches the disk: HDF5 that meets a
full disk while it writes its own file leaves handles it can neither flush nor close, and freeing them
later crashes the process (h5py issue 914). Here a failed write is an ordinary ``OSError``; the temporary
file is removed, the target keeps its previous content, and ``OutputWriteError`` names the path.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Callable
from pathlib import Path

from hpcevap.errors import OutputWriteError

TMP_PATTERN = re.compile(r"^\..+\.tmp-(\d+)$")
"""Names of the temporary files: ``.<target name>.tmp-<pid>``."""


def temporary_name(target: Path) -> Path:
    return target.with_name(f".{target.name}.tmp-{os.getpid()}")


def _write_all(fd: int, data: memoryview) -> None:
    while data:
        data = data[os.write(fd, data) :]


def fsync_directory(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes(target: Path, data: bytes | bytearray | memoryview) -> None:
    """Replace ``target`` by ``data`` atomically; raise ``OutputWriteError`` if the filesystem refuses."""
    target = Path(target)
    tmp = temporary_name(target)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o666)
        try:
            _write_all(fd, memoryview(data).cast("B"))
            os.fsync(fd)
        finally:
            os.close(fd)  # NFS reports a full disk at close
        os.replace(tmp, target)
        fsync_directory(target.parent)
    except BaseException as exc:  # also a signal's exception mid-write: no temporary file stays
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass  # a read-only or vanished folder: nothing was created there
        if isinstance(exc, OSError):
            raise OutputWriteError(target, exc) from None
        raise


def write_buffered(target: Path, write: Callable[[io.BytesIO], None]) -> None:
    """Let ``write`` fill an in-memory file (h5py, PIL and imageio all take one), then replace ``target``
    by it with ``write_bytes``: no library but this module writes to the disk."""
    buffer = io.BytesIO()
    write(buffer)
    write_bytes(target, buffer.getbuffer())


def write_text(target: Path, text: str) -> None:
    write_bytes(target, text.encode("utf-8"))
