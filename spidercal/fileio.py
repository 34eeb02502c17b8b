"""Writing files so that a crash or a kill never leaves half of one.

:func:`atomic_write`: a temporary file beside the target, written and fsync'ed,
given the target's mode (or the usual mode for a new file), renamed over the
target (atomic on POSIX), then the folder fsync'ed. At any moment the target is
either the old file or the new one, whole.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


def write_temp(beside: Path, data: bytes, like: Path | None = None) -> str:
    """``data`` in a new temporary file beside ``beside`` (named as :func:`stale_temps` finds
    them), fsync'ed, with ``like``'s mode (a new file's usual mode when there is none); its
    name. Nothing is left behind when it fails."""
    beside = Path(beside)
    folder = beside.parent if str(beside.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{beside.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if like is not None and like.exists():
            os.chmod(tmp, like.stat().st_mode & 0o7777)
        else:  # a new file: the mode any other program would give it, not mkstemp's 0600
            os.chmod(tmp, 0o666 & ~_umask())
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return tmp


def atomic_write(target: Path, data: bytes, like: Path | None = None) -> None:
    """Replace ``target`` with ``data`` atomically; keep ``like``'s mode if it exists."""
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    tmp = write_temp(target, data, like)
    try:
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    fsync_dir(folder)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. not permitted on some filesystems
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


# --- one writer at a time ------------------------------------------------------------------

import time  # noqa: E402

LOCK_WAIT = 10.0  # s a save waits for another to finish before it refuses
_held: dict[str, int] = {}  # folder → how many times this process holds its lock (re-entrant)


class LockTimeout(OSError):
    """Another process holds the lock for longer than :data:`LOCK_WAIT`."""


@contextlib.contextmanager
def locked(target: Path, wait: float = LOCK_WAIT):
    """Hold the save lock of ``target``'s folder (an ``flock`` on the folder itself: no lock
    file to leave behind, and it works where nothing can be written) around a
    read-modify-write, so that two commands saving there run one after the other;
    re-entrant within a process. Raises :class:`LockTimeout` after ``wait`` seconds.

    A symbolic link is locked where it points: a command given the link and one given the
    file itself take the same lock (and saves write the file the link points to)."""
    target = Path(target)
    real = Path(os.path.realpath(target))
    folder = real.parent
    key = str(folder.resolve())
    if _held.get(key):
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no flock; saves are still atomic
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        deadline = time.monotonic() + wait
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise LockTimeout(f"{target}: another spidercal has been saving in {folder} for {wait:g} s") from None
                time.sleep(0.02)
        _held[key] = 1
        try:
            yield
        finally:
            _held.pop(key, None)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def stale_temps(target: Path) -> list[Path]:
    """Temporary files an interrupted :func:`atomic_write` of ``target`` (or of its backup)
    left behind; under the lock, any there are stale."""
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    return sorted(folder.glob(f".{target.name}.*.tmp")) + sorted(folder.glob(f".{target.name}.bak.*.tmp"))


def remove_stale_temps(target: Path) -> None:
    """Delete what :func:`stale_temps` finds (under the lock, before a save)."""
    for stale in stale_temps(target):
        with contextlib.suppress(OSError):
            stale.unlink()
