"""Put back the backup the last save kept: ``NAME.yaml.bak`` becomes ``NAME.yaml`` again.

:func:`plan_restore` reads both files and says what the restore would change
(the backup must read as a profile, or nothing is restored); :func:`restore`
does it, under the folder's save lock, only if neither file changed since the
plan was made:

1. the backup's text, with a history entry for the restore appended in place
   (comments and layout kept; the canonical layout if that cannot be done), is written to a
   temporary file and fsync'ed;
2. both files are checked again, and their names swapped in one atomic step
   (``renameat2``): the backup is the profile, the file it replaced the backup;
3. the temporary file (the same version, with the history entry) is renamed over the
   profile, and the folder fsync'ed.

So the file that was replaced is the new backup and a second restore undoes the first. At
every instant both versions are whole, each under its own name: an interrupt after (2)
finishes the restore, a kill there leaves the backup's version restored without its history
entry. (Where the filesystem cannot swap two names, the replaced version waits whole in a
hidden file for one rename, which the next save or restore does if a kill came first.) See
:func:`~spidercal.fileio.swap_with_backup`.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ..errors import BadInput, NotWritable, ProfileError, Refused
from ..fileio import Changed, LockTimeout, finish_interrupted, locked, swap_with_backup
from .diff import Difference, diff_profiles
from .load import parse_profile
from .yamltree import read_existing
from .model import HistoryEntry, Profile
from .save import backup_path, dump_profile, in_place_text


@dataclass
class RestorePlan:
    """What a restore of ``path`` from ``backup`` would do.

    ``current`` is None when the profile file is missing or does not read as a
    profile (``current_problems`` then says why); ``differences`` are current →
    backup (empty when both hold the same profile, or there is no current to compare).
    """

    path: Path
    backup: Path
    restored: Profile
    current: Profile | None
    current_problems: list[str]
    differences: list[Difference]
    current_digest: str | None  # sha256 of the file's bytes (None: no file)
    backup_digest: str

    @property
    def identical(self) -> bool:
        """Both files hold exactly the same bytes: there is nothing to restore."""
        return self.current_digest == self.backup_digest


def _digest(raw: bytes) -> str:
    return hashlib.sha256(raw).hexdigest()


def plan_restore(path: str | Path) -> RestorePlan:
    """Read ``path`` and its backup; what restoring the backup would change.

    Raises :class:`Refused` (exit 1) when there is no backup and :class:`BadInput`
    (exit 2) when the backup cannot be read or does not read as a profile (it is
    then never restored), both naming the file.
    """
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    bak = backup_path(path)
    if not bak.exists():
        raise Refused(f"{path}: no backup to restore ({bak.name} does not exist: a save keeps one, "
                      "so this profile has not been saved over yet); nothing changed")
    from ..untrusted import NotRead, read_regular
    from .yamltree import MAX_BYTES

    try:
        bak_raw = read_regular(bak, MAX_BYTES)  # a FIFO or a device is refused, never waited on
    except NotRead as exc:
        raise BadInput(f"{bak}: cannot read the backup ({exc.reason}); nothing restored") from None
    try:
        restored = parse_profile(bak_raw.decode("utf-8"), str(bak))
    except UnicodeDecodeError:
        raise BadInput(f"{bak}: the backup is not UTF-8 text, so it is not a profile: not restored; nothing changed") from None
    except ProfileError as exc:
        lines = [str(p) for p in exc.problems]
        raise BadInput(f"{bak}: the backup does not read as a profile ({len(lines)} problem(s)), so it is not restored; "
                       "nothing changed\n" + "\n".join(lines)) from None
    restored.source, restored.digest = path, _digest(bak_raw)

    current, problems, digest = None, [], None
    if path.exists():
        try:
            raw = read_regular(path, MAX_BYTES)
        except NotRead as exc:
            if exc.kind in ("special", "too-big", "folder"):
                raise BadInput(f"{path}: {exc.reason}; nothing restored") from None
            raise NotWritable(f"{path}: cannot read it ({exc.reason}); nothing restored") from None
        digest = _digest(raw)
        try:
            current = parse_profile(raw.decode("utf-8"), str(path))
        except UnicodeDecodeError:
            problems = [f"{path}: not UTF-8 text"]
        except ProfileError as exc:
            problems = [str(p) for p in exc.problems]
    differences = diff_profiles(current, restored) if current is not None else []
    return RestorePlan(path, bak, restored, current, problems, differences, digest, _digest(bak_raw))


def restore(plan: RestorePlan, note: str = "spidercal profile restore", when: datetime | None = None) -> Path:
    """Restore ``plan.backup`` over ``plan.path`` (see the module's steps); returns the path.

    Raises :class:`Refused` when either file changed since :func:`plan_restore`
    read it (nothing is written then) or another save holds the folder too long,
    :class:`NotWritable` (exit 2) when the folder cannot be written.
    """
    path, bak = plan.path, plan.backup
    stamp = (when or datetime.now(timezone.utc)).astimezone(timezone.utc)
    entry = HistoryEntry(
        when=stamp.replace(microsecond=0).isoformat().replace("+00:00", "Z"),
        what="restore",
        old=None,
        new=bak.name,
        note=f"{note}: put back the backup of {path.name}" + (f" (the file it replaced is now {bak.name})" if plan.current_digest else ""),
    )
    raw = bak_raw = None
    try:
        with locked(path):
            finish_interrupted(path)  # what a save or a restore that was stopped left
            bak_raw = read_existing(bak, "nothing restored") or b""
            if _digest(bak_raw) != plan.backup_digest:
                raise Refused(f"{bak}: changed since it was read; nothing restored (run the restore again)")
            raw = read_existing(path, "nothing restored")
            if (None if raw is None else _digest(raw)) != plan.current_digest:
                raise Refused(f"{path}: changed since it was read; nothing restored (run the restore again)")
            new = parse_profile(bak_raw.decode("utf-8"), str(path))
            new.history.append(entry)
            # the backup's own text, its history grown in place; else the canonical layout
            text = in_place_text(bak_raw, str(path), new)
            if text is None:
                text = dump_profile(new)
                if parse_profile(text, str(path)) != new:  # pragma: no cover - a writer bug, never the user's
                    raise RuntimeError("internal error: the restored profile does not read back the same")
            swap_with_backup(path, text.encode("utf-8"), raw, bak_raw, like=path if path.exists() else bak)
    except Changed as exc:
        raise Refused(f"{exc.path}: changed since it was read; nothing restored (run the restore again)") from None
    except LockTimeout as exc:
        raise Refused(f"{exc}; nothing restored: try again when it is done") from None
    except OSError as exc:
        reason = exc.strerror or exc
        if raw is not None and _holds(path, bak_raw) and _holds(bak, raw):  # swapped, the history entry not written
            raise NotWritable(f"{path}: cannot write here ({reason}); it holds the backup's version, without the "
                              f"restore's history entry, and {bak.name} the file it replaced") from None
        raise NotWritable(f"{path}: cannot write here ({reason}); nothing restored, the files are as they were") from None
    return path


def _holds(path: Path, expected: bytes) -> bool:
    try:
        return path.read_bytes() == expected
    except OSError:
        return False
