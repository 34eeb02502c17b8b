"""Writing files so that a crash or a kill never leaves half of one.

:func:`atomic_write`: a temporary file beside the target, written and fsync'ed,
given the target's mode (or the usual mode for a new file), renamed over the
target (atomic on POSIX), then the folder fsync'ed. At any moment the target is
either the old file or the new one, whole.

:func:`replace_keeping_backup` (a profile's save) also keeps the version it replaces as
``NAME.bak``, and :func:`swap_with_backup` (a restore) swaps a file and its backup. Neither
removes a version before its successor is whole under its name, whatever stops them (an
interrupt, a full disk, a kill): see each for the steps.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import hashlib
import os
import sys
import tempfile
import warnings
from pathlib import Path


def write_temp(beside: Path, data: bytes, like: Path | None = None) -> str:
    """``data`` in a new temporary file beside ``beside`` (named as :func:`stale_temps` finds
    them), fsync'ed, with ``like``'s mode (a new file's usual mode when there is none); its
    name. Nothing is left behind when it fails."""
    beside = Path(beside)
    folder = beside.parent if str(beside.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{beside.name}.", suffix=".tmp", dir=folder)
    try:
        try:
            view, done = memoryview(data), 0
            while done < len(view):
                done += os.write(fd, view[done:])
            os.fsync(fd)
        finally:
            os.close(fd)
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
    name = glob.escape(target.name)  # a profile named robot[1].yaml is no pattern
    return sorted(folder.glob(f".{name}.*.tmp")) + sorted(folder.glob(f".{name}.bak.*.tmp"))


def remove_stale_temps(target: Path) -> None:
    """Delete what :func:`stale_temps` finds (under the lock, before a save)."""
    for stale in stale_temps(target):
        with contextlib.suppress(OSError):
            stale.unlink()


# --- a file and its backup -------------------------------------------------------------------

# What an interrupted save or restore may leave, beside NAME: ``.NAME.bak.<digest>.pending``,
# the version it replaced, whole, waiting for the rename that makes it NAME.bak; <digest>
# begins the sha256 of the bytes that replaced it, so that it is known for NAME's backup
# only while NAME holds them.
PENDING = ".{name}.bak.{digest}.pending"

# renameat2 errors that mean "this system or filesystem cannot swap two names"
_UNSUPPORTED = {errno.EINVAL, errno.ENOSYS, getattr(errno, "ENOTSUP", errno.EOPNOTSUPP), errno.EOPNOTSUPP}
_NO_EXCHANGE: set[int] = set()  # st_dev of the filesystems where exchange() is not supported
_renameat2 = []  # [the C function, or None], looked up once


class Changed(Exception):
    """A file no longer holds the bytes the caller read from it: someone wrote it meanwhile.
    Nothing was written."""

    def __init__(self, path: Path):
        super().__init__(str(path))
        self.path = Path(path)


def backup_of(target: Path) -> Path:
    target = Path(target)
    return target.with_name(target.name + ".bak")


def _folder(target: Path) -> Path:
    return target.parent if str(target.parent) else Path(".")


def exchange(a: Path, b: Path) -> None:
    """Swap the files the names ``a`` and ``b`` (both existing, in one folder) stand for, in
    one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``). OSError ENOSYS where the system
    has no such call, EINVAL (or ENOTSUP) where the filesystem cannot do it."""
    import ctypes

    if not _renameat2:
        func = None
        if sys.platform.startswith("linux"):
            with contextlib.suppress(OSError, AttributeError):
                func = ctypes.CDLL(None, use_errno=True).renameat2
                func.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
                func.restype = ctypes.c_int
        _renameat2.append(func)
    func = _renameat2[0]
    if func is None:
        raise OSError(errno.ENOSYS, "no renameat2 on this system", str(a))
    at_fdcwd, rename_exchange = -100, 2
    if func(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code), str(a), None, str(b))


def _can_exchange(folder: Path) -> bool:
    try:
        return os.stat(folder).st_dev not in _NO_EXCHANGE
    except OSError:
        return False


def _swap(a: Path, b: Path) -> bool:
    """:func:`exchange`; False (nothing done, and it is not tried there again) where the
    filesystem cannot."""
    try:
        exchange(a, b)
    except OSError as exc:
        if exc.errno not in _UNSUPPORTED:
            raise
        with contextlib.suppress(OSError):
            _NO_EXCHANGE.add(os.stat(_folder(Path(a))).st_dev)
        return False
    return True


def _holds(path: Path, expected: bytes | None) -> bool:
    try:
        return path.read_bytes() == expected
    except FileNotFoundError:
        return expected is None


def _discard(*paths) -> None:
    for path in paths:
        if path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)


def pending_of(target: Path, data: bytes) -> Path:
    """Where the version ``data`` replaces waits until it is ``NAME.bak``."""
    target = Path(target)
    return _folder(target) / PENDING.format(name=target.name, digest=hashlib.sha256(data).hexdigest()[:16])


def finish_interrupted(target: Path) -> None:
    """What a save or a restore of ``target`` that was stopped left, settled (under the lock,
    before the next one): the version it replaced, waiting under its pending name, becomes
    ``NAME.bak`` (the one rename the save did not get to do) — also when ``target`` was edited
    since: the version is never thrown away. A pending file that holds the new data itself (a
    save stopped before its swap: its bytes are the digest in its name), or a copy of what
    ``target`` holds (a save without swapping, stopped before its rename), is removed, as are
    half-written temporary files (:func:`stale_temps`)."""
    target = Path(target)
    folder = _folder(target)
    prefix, suffix = PENDING.format(name=target.name, digest="\0").split("\0")
    pending = sorted(folder.glob(glob.escape(prefix) + "*" + glob.escape(suffix)))
    pending = [p for p in pending if _is_digest(p.name[len(prefix):len(p.name) - len(suffix)])]
    if pending:
        try:
            current = target.read_bytes()
        except FileNotFoundError:
            current = None
        for path in pending:
            try:
                held = path.read_bytes()
            except OSError:
                continue
            named = path.name[len(prefix):len(path.name) - len(suffix)]
            if hashlib.sha256(held).hexdigest()[:16] == named or held == current:
                _discard(path)  # new data never swapped in, or a copy of what the file holds: nothing lost
            else:  # a version the file held before: it is the backup now (even if the file was edited since)
                os.replace(path, backup_of(target))
                fsync_dir(folder)
    remove_stale_temps(target)


def _is_digest(text: str) -> bool:
    return len(text) == 16 and all(c in "0123456789abcdef" for c in text)


def _settle(target: Path) -> None:
    """After an interrupt or an error: the pending backup where it belongs, or gone."""
    with contextlib.suppress(OSError):
        finish_interrupted(target)


def _keep_backup(pending: Path, target: Path) -> None:
    """The last step: the replaced version, waiting under ``pending``, becomes ``NAME.bak``. The
    new version is in place already, so a failure here is a warning, not "nothing was saved"."""
    backup = backup_of(target)
    try:
        os.replace(pending, backup)
    except OSError as exc:
        warnings.warn(f"{target}: written, but {backup.name} could not be replaced ({exc.strerror or exc}); "
                      f"the version it replaced waits in {pending.name} and becomes {backup.name} at the next save or restore")
        return
    fsync_dir(_folder(target))


def replace_keeping_backup(target: Path, data: bytes, old: bytes | None, like: Path | None = None) -> None:
    """``target`` := ``data``, and ``NAME.bak`` := ``old``, the bytes the caller read from
    ``target`` (None: there was no file; an existing backup is then left alone).

    Raises :class:`Changed` when ``target`` does not hold ``old`` at the moment it is replaced
    (an edit made while the caller worked: it stays, nothing is written), OSError when the new
    version could not be written (nothing changed: the file and its backup as they were).

    Steps: the new version is written and fsync'ed under its pending name (a hidden file);
    ``target`` is checked; the two names are swapped in one atomic step (``renameat2``), so
    that the pending name holds the replaced file, which is checked against ``old`` (an edit
    in the instant before the swap is swapped back) and renamed to ``NAME.bak``; the folder is
    fsync'ed. The previous backup is replaced only then, by a whole file. Where the filesystem
    cannot swap names, ``old`` is written to the pending name first and the new version is
    renamed over ``target``. An interrupt at any step either undoes the save or finishes it;
    after a kill, :func:`finish_interrupted` (the next save's first step) does the rest.
    """
    target = Path(target)
    folder = _folder(target)
    if old is None:
        tmp = write_temp(target, data, like)
        try:
            if os.path.lexists(target):
                raise Changed(target)
            os.replace(tmp, target)
        except BaseException:
            _discard(tmp)
            raise
        fsync_dir(folder)
        return
    pending = pending_of(target, data)
    tmp = keep = None
    try:
        if _can_exchange(folder):
            tmp = write_temp(target, data, like)
            os.replace(tmp, pending)
            if not _holds(target, old):
                raise Changed(target)
            if _swap(pending, target):  # target: the new version; pending: the file it replaced
                if not _holds(pending, old):  # written in the instant before the swap: theirs goes back
                    exchange(pending, target)
                    _discard(pending)
                    raise Changed(target)
                _keep_backup(pending, target)
                return
            _discard(pending)
        # no swapping here: the version to keep waits whole under the pending name first
        tmp = write_temp(target, data, like)
        keep = write_temp(backup_of(target), old, like=target)
        os.replace(keep, pending)
        if not _holds(target, old):
            raise Changed(target)
        os.replace(tmp, target)
        _keep_backup(pending, target)
    except BaseException:
        _discard(tmp, keep)
        _settle(target)
        raise


def swap_with_backup(target: Path, data: bytes, current: bytes | None, previous: bytes,
                     like: Path | None = None) -> None:
    """A restore: ``target`` (holding ``current``; None: no file) := ``data`` (the backup's
    version, with its history grown), and ``NAME.bak`` (holding ``previous``) := ``current``.

    Raises :class:`Changed` (nothing written) when either file does not hold what the caller
    read, OSError when it cannot write (the files as they were, or both versions swapped but
    without ``data``: the caller checks).

    Steps: ``data`` is written and fsync'ed to a temporary file; both files are checked; their
    names are swapped in one atomic step (``renameat2``), so that each version is whole under
    a visible name at every instant; ``data`` is renamed over ``target``; the folder is
    fsync'ed. An interrupt after the swap finishes the restore; a kill leaves the swapped pair
    (the backup's version without the restore's history entry). Where the filesystem cannot
    swap names, it is :func:`replace_keeping_backup`: the replaced version waits whole under
    its pending name for one rename.
    """
    target = Path(target)
    folder = _folder(target)
    backup = backup_of(target)
    if current is None or not _can_exchange(folder):
        if not _holds(backup, previous):
            raise Changed(backup)
        replace_keeping_backup(target, data, current, like)
        return
    tmp = write_temp(target, data, like)

    def swapped() -> bool:  # from the files, not a flag: an interrupt may come just after the swap
        return _holds(target, previous) and _holds(backup, current)

    try:
        if not _holds(target, current):
            raise Changed(target)
        if not _holds(backup, previous):
            raise Changed(backup)
        if _swap(target, backup):
            if not swapped():  # one of them was written in the instant before the swap
                exchange(target, backup)
                raise Changed(target)
            os.replace(tmp, target)
            fsync_dir(folder)
            return
    except OSError:
        if os.path.lexists(tmp) and swapped():  # the restore cannot finish: the files as they were
            with contextlib.suppress(OSError):
                exchange(target, backup)
        _discard(tmp)
        raise
    except BaseException:
        if os.path.lexists(tmp) and swapped():  # interrupted after the swap: finish it
            with contextlib.suppress(OSError):
                os.replace(tmp, target)
                fsync_dir(folder)
        _discard(tmp)
        raise
    _discard(tmp)
    if not _holds(backup, previous):
        raise Changed(backup)
    replace_keeping_backup(target, data, current, like)
