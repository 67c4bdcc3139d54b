"""The run directory: one run at a time (a lock), a safe ``--overwrite``, no stale temporary files.

- ``RUN_DIR/.hpcevap.lock`` is locked with ``flock`` from before anything is written until the run ends;
  the kernel releases it when the process dies, however it dies. While held it names the holder
  (host, pid, start time); at rest it is empty.
- ``--overwrite`` moves the earlier run's files into ``RUN_DIR/.hpcevap-old-<pid>/`` and deletes them only
  once the new run has written its first complete record (``diagnostics.nc``). If set-up or the first
  step fails they are moved back; if the process is killed first, the next run into RUN_DIR (which then
  holds the lock, so the killed one is surely gone) moves them back before it looks at anything.
- Temporary files ``.<name>.tmp-<pid>`` left by a killed run are deleted at the start.

The earlier run is kept inside RUN_DIR (not beside it) so that hpcevap writes only under the directory
the user named, and so that the rename needs no permission on the parent.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import signal
import socket
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hpcevap.errors import UserInputError
from hpcevap.output.atomic import TMP_PATTERN, fsync_directory

LOCK_NAME = ".hpcevap.lock"
ASIDE_PREFIX = ".hpcevap-old-"
COMMIT_NAME = "diagnostics.nc"
"""The first file a run writes; once the new one exists, the earlier run is no longer needed."""
RUN_FILES = (
    COMMIT_NAME,
    "checkpoint.h5",
    "fields.nc",
    "run.log",
    "fields",
    "images",
    "budget.png",
    "fields.png",
    "frames",
    "render",
)
"""What a run (and postprocess) writes in RUN_DIR; ``--overwrite`` replaces these and nothing else.
``diagnostics.nc`` comes first: moving it aside first is what lets a restart tell the states apart."""
RUN_OUTPUTS = tuple(name for name in RUN_FILES if name not in ("budget.png", "fields.png"))
"""What ``hpcevap run`` itself may write (the PNGs are postprocess's); its ``outputs:`` line lists those
present."""
EARLIER_RUN = (COMMIT_NAME, "checkpoint.h5")
_NO_LOCKS = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL}


class RunDirectoryBusy(UserInputError):
    """Another process holds the lock of this run directory."""


@contextmanager
def _signals_held() -> Iterator[None]:
    """Moving a run aside or back is not interrupted half-way: a signal waits until it is done."""
    held = {signal.SIGTERM, signal.SIGUSR1, signal.SIGINT}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class FileLock:
    """An exclusive ``flock`` on a file for as long as a process writes what it guards (a run directory,
    a sweep's manifest); the file holds the holder's host, pid and start. On a filesystem without locks
    it warns and holds nothing (``locked`` False)."""

    def __init__(self, path: Path, *, busy: str, file: str) -> None:
        self.path = Path(path)
        self.busy = busy
        """The refusal when another process holds it; ``{holder}`` is replaced by the holder's line."""
        self.file = file
        self.locked = False
        self._fd: int | None = None

    def acquire(self) -> FileLock:
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "one that is starting"
                os.close(fd)
                raise RunDirectoryBusy(self.busy.format(holder=holder), file=self.file) from None
            except OSError as exc:
                if exc.errno not in _NO_LOCKS:
                    os.close(fd)
                    raise
                print(
                    f"hpcevap: warning: {self.file}: this filesystem has no file locks; "
                    "nothing stops a second process from writing here at the same time",
                    file=sys.stderr,
                )
                self._fd = fd
                return self
            try:  # the lock file may have been removed (and made again) between our open and our lock
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            self._fd, self.locked = fd, True
            stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"host {socket.gethostname()}, pid {os.getpid()}, since {stamp}\n".encode(), 0)
            return self
        raise RunDirectoryBusy("the lock file keeps being replaced by another process", file=self.file)

    def release(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.ftruncate(fd, 0)
        except OSError:
            pass  # a full or read-only disk: the stale holder line is harmless
        os.close(fd)


class RunDirectory:
    """A locked run directory. Use ``acquire``; end with ``close``."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.created = False
        self.locked = False
        self.aside: Path | None = None
        self._file_lock: FileLock | None = None

    # -- acquire ------------------------------------------------------------------------------------------
    @classmethod
    def acquire(cls, path: Path) -> RunDirectory:
        """Create (if needed) and lock ``path``; recover what a killed run left; clean stale temporaries."""
        rd = cls(path)
        rd._check_path()
        rd.created = not rd.path.exists()
        rd.path.mkdir(parents=True, exist_ok=True)
        try:
            rd._lock()
            rd._recover()
            rd.clean_temporaries()
        except BaseException:
            rd.close()
            raise
        return rd

    def _check_path(self) -> None:
        if self.path.exists() and not self.path.is_dir():
            raise UserInputError("--out exists and is not a directory", file=str(self.path))
        for parent in self.path.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise UserInputError(
                        f"--out lies below {parent}, which is not a directory", file=str(self.path)
                    )
                break

    def _lock(self) -> None:
        self._file_lock = FileLock(
            self.path / LOCK_NAME,
            busy="another run is writing here ({holder}); wait for it or choose another --out",
            file=str(self.path),
        ).acquire()
        self.locked = self._file_lock.locked

    # -- what killed runs leave ---------------------------------------------------------------------------
    def _recover(self) -> None:
        """An earlier run moved aside by a run that was killed: back if that run wrote nothing, else gone."""
        for aside in sorted(self.path.glob(f"{ASIDE_PREFIX}*")):
            if not self._ours_to_touch(aside.name[len(ASIDE_PREFIX) :]):
                continue
            if (self.path / COMMIT_NAME).exists():
                shutil.rmtree(aside, ignore_errors=True)
            else:
                self._move_back(aside)

    def _ours_to_touch(self, pid_text: str) -> bool:
        """Called before this run writes anything: with the lock held every leftover is stale (also one
        with this pid, which a container may reuse); without locks, only a dead process's."""
        if not pid_text.isdigit():
            return False
        pid = int(pid_text)
        return self.locked or pid == os.getpid() or not _pid_alive(pid)

    def clean_temporaries(self) -> list[Path]:
        removed = []
        for folder in (self.path, self.path / "fields", self.path / "images"):
            if not folder.is_dir():
                continue
            for p in folder.iterdir():
                m = TMP_PATTERN.match(p.name)
                if m and p.is_file() and self._ours_to_touch(m.group(1)):
                    p.unlink(missing_ok=True)
                    removed.append(p)
        return removed

    # -- overwrite ----------------------------------------------------------------------------------------
    def holds_run(self) -> list[str]:
        return [n for n in EARLIER_RUN if (self.path / n).exists()]

    def move_aside(self) -> None:
        """Move the earlier run's files out of the way (kept until ``commit``; ``close`` restores them)."""
        aside = self.path / f"{ASIDE_PREFIX}{os.getpid()}"
        with _signals_held():
            aside.mkdir()
            self.aside = aside
            for name in RUN_FILES:
                if (self.path / name).exists() or (self.path / name).is_symlink():
                    os.rename(self.path / name, aside / name)
            fsync_directory(self.path)

    def commit(self) -> None:
        """The new run has written its first complete record: the earlier run goes."""
        if self.aside is not None:
            shutil.rmtree(self.aside, ignore_errors=True)
            self.aside = None

    def _move_back(self, aside: Path) -> None:
        for entry in list(aside.iterdir()):
            target = self.path / entry.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif target.exists() or target.is_symlink():
                target.unlink()
            os.rename(entry, target)
        aside.rmdir()
        fsync_directory(self.path)

    # -- release ------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Restore an earlier run not yet replaced, unlock, and remove RUN_DIR if this run made it and
        left nothing in it."""
        with _signals_held():
            self._close()

    def _close(self) -> None:
        try:
            if self.aside is not None:
                aside, self.aside = self.aside, None
                if (self.path / COMMIT_NAME).exists():
                    shutil.rmtree(aside, ignore_errors=True)
                else:
                    self._move_back(aside)
            if self.created:
                others = [p for p in self.path.iterdir() if p.name != LOCK_NAME]
                if not others:
                    try:  # unlinked while still locked: a run that opened it meanwhile sees another inode
                        if self._file_lock is not None:
                            (self.path / LOCK_NAME).unlink(missing_ok=True)
                        self.path.rmdir()
                    except OSError:
                        pass  # another run's lock file is here (it made it, or holds it)
        finally:
            if self._file_lock is not None:
                lock, self._file_lock = self._file_lock, None
                lock.release()
