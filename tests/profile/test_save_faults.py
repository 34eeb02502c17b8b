"""Faults injected at every step of a save and of a restore (issue 18, items 3, 4, 5, 9).

Every filesystem step the writing code takes (``os.write``, ``os.fsync``, ``os.replace``,
``os.rename``, ``os.unlink``, ``os.chmod``, ``os.link`` and :func:`spidercal.fileio.exchange`)
is counted; a test runs the sequence once to count them, then once per step with a fault at
that step: an interrupt (Ctrl-C, SIGTERM), a full disk, a kill (the folder as it stands at
that instant, copied, and nothing more run), or a hand edit of the profile. After each, the
profile and its backup are whole versions that existed, and nothing a person saved is gone.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from datetime import datetime, timezone
from pathlib import Path

import pytest

from spidercal import fileio
from spidercal.cli import Stopped
from spidercal.errors import NotWritable, Refused
from spidercal.profile import backup_path, read_profile, save_profile
from spidercal.profile.restore import plan_restore, restore

WHEN = datetime(2026, 12, 13, 22, 15, tzinfo=timezone.utc)  # every run writes the same bytes
OPS = ("write", "fsync", "replace", "rename", "unlink", "chmod", "link")


class Killed(BaseException):
    """The process ends here: nothing after it runs (the folder was copied first)."""


class Faults:
    """Counts the steps; before step ``at`` (1-based) runs, calls ``action(name)``."""

    def __init__(self, monkeypatch, at: int | None = None, action=None):
        self.count, self.at, self.action, self.names = 0, at, action, []
        for name in OPS:
            monkeypatch.setattr(os, name, self._wrap(name, getattr(os, name)))
        if hasattr(fileio, "exchange"):
            monkeypatch.setattr(fileio, "exchange", self._wrap("exchange", fileio.exchange))

    def _wrap(self, name, real):
        def step(*args, **kwargs):
            self.count += 1
            self.names.append(name)
            if self.count == self.at:
                self.action(name)
            return real(*args, **kwargs)

        return step


def no_exchange(monkeypatch):
    """A filesystem without RENAME_EXCHANGE: the fallback sequence."""

    def unsupported(a, b):
        raise OSError(errno.EINVAL, "Invalid argument")

    monkeypatch.setattr(fileio, "exchange", unsupported, raising=False)
    if hasattr(fileio, "_NO_EXCHANGE"):
        monkeypatch.setattr(fileio, "_NO_EXCHANGE", set())


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def snapshot(folder: Path, into: Path) -> Path:
    """What a kill at this instant leaves: the folder's files, copied."""
    into.mkdir()
    for p in folder.iterdir():
        if p.is_file():
            shutil.copy2(p, into / p.name)
    return into


def saved_versions(tmp_path: Path, reference_text: str):
    """A folder with robot.yaml (V1) and its backup (V0), and a profile whose save writes V2."""
    folder = tmp_path / "robot"
    folder.mkdir()
    path = folder / "robot.yaml"
    path.write_text(reference_text, encoding="utf-8")
    p = read_profile(path)
    p.record("legs.RF.joints[1].assembly_offset", 0.05, note="the first save", when=WHEN)
    save_profile(p)
    p = read_profile(path)
    p.record("legs.LB.joints[2].direction", -1, note="the save under test", when=WHEN)
    return path, p


MODES = ["exchange", "no-exchange"]


def fresh(tmp_path, reference_text, name):
    where = tmp_path / name
    where.mkdir()
    return saved_versions(where, reference_text)


def learn_save(tmp_path, reference_text, monkeypatch, mode):
    """(V0, V1, V2, steps) of the save under test, from a run without faults."""
    path, p = fresh(tmp_path, reference_text, "clean")
    v0, v1 = backup_path(path).read_bytes(), path.read_bytes()
    with monkeypatch.context() as m:
        if mode == "no-exchange":
            no_exchange(m)
        faults = Faults(m)
        save_profile(p)
    v2 = path.read_bytes()
    assert backup_path(path).read_bytes() == v1 and len({v0, v1, v2}) == 3
    assert set(files(path.parent)) == {"robot.yaml", "robot.yaml.bak"}
    return v0, v1, v2, faults.count


def pending_versions(folder: Path) -> list[bytes]:
    return [p.read_bytes() for p in folder.glob(".robot.yaml.bak.*.pending")]


# --- item 4: a save that fails keeps the previous backup -------------------------------------


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("fault", ["ctrl-c", "sigterm", "enospc"])
def test_a_save_interrupted_or_failing_at_any_step_keeps_both_versions(tmp_path, reference_text, monkeypatch, mode, fault):
    v0, v1, v2, steps = learn_save(tmp_path, reference_text, monkeypatch, mode)
    assert steps >= 6
    for k in range(1, steps + 1):
        path, p = fresh(tmp_path, reference_text, f"{fault}-{k}")
        raised = None

        def act(name):
            if fault == "enospc":
                raise OSError(errno.ENOSPC, "No space left on device")
            raise KeyboardInterrupt() if fault == "ctrl-c" else Stopped(signal.SIGTERM)

        with monkeypatch.context() as m:
            if mode == "no-exchange":
                no_exchange(m)
            Faults(m, k, act)
            try:
                save_profile(p)
            except (KeyboardInterrupt, NotWritable) as exc:
                raised = exc
        now = files(path.parent)
        where = f"{fault} at step {k} of {steps}"
        if fault == "enospc" and raised is not None:
            assert "nothing was saved, the file is as it was" in str(raised), where
        assert now["robot.yaml"] in (v1, v2), where
        if now["robot.yaml"] == v1:  # not saved: the file and its backup as they were
            assert now["robot.yaml.bak"] == v0, where
        else:
            assert now["robot.yaml.bak"] == v1 or (now["robot.yaml.bak"] == v0 and v1 in pending_versions(path.parent)), where
        if raised is not None and now["robot.yaml"] == v1:
            assert set(now) == {"robot.yaml", "robot.yaml.bak"}, where  # and nothing left behind


@pytest.mark.parametrize("mode", MODES)
def test_a_save_killed_at_any_step_keeps_every_version(tmp_path, reference_text, monkeypatch, mode):
    v0, v1, v2, steps = learn_save(tmp_path, reference_text, monkeypatch, mode)
    for k in range(1, steps + 1):
        path, p = fresh(tmp_path, reference_text, f"kill-{k}")
        left = tmp_path / f"left-{k}"

        def act(name):
            snapshot(path.parent, left)
            raise Killed()

        with monkeypatch.context() as m:
            if mode == "no-exchange":
                no_exchange(m)
            Faults(m, k, act)
            with contextlib.suppress(Killed):
                save_profile(p)
        now, where = files(left), f"killed at step {k} of {steps} ({mode})"
        assert now["robot.yaml"] in (v1, v2) and now["robot.yaml.bak"] in (v0, v1), where
        read_profile(left / "robot.yaml")
        read_profile(left / "robot.yaml.bak")
        if now["robot.yaml"] == v1:
            assert now["robot.yaml.bak"] == v0, where  # the save did not happen: the backup as it was
        elif now["robot.yaml.bak"] == v0:
            assert v1 in pending_versions(left), where  # the version it replaced, one rename from .bak
        # what the next save (or restore) does first, under the lock
        from spidercal.profile.save import finish_interrupted

        finish_interrupted(left / "robot.yaml")
        now = files(left)
        assert (now["robot.yaml"], now["robot.yaml.bak"]) in ((v1, v0), (v2, v1)), where
        assert not pending_versions(left), where
        save_profile(read_profile(left / "robot.yaml"))
        assert set(files(left)) == {"robot.yaml", "robot.yaml.bak"}, where


# --- item 3: a restore interrupted at any step keeps both versions, visible --------------------


def restorable(where: Path, reference_text: str) -> Path:
    """robot.yaml saved over once: (current, backup) = (V1, B)."""
    where.mkdir()
    path = where / "robot.yaml"
    path.write_text(reference_text, encoding="utf-8")
    p = read_profile(path)
    p.record("legs.RF.joints[1].direction", -1, note="a record", when=WHEN)
    save_profile(p)
    return path


def learn_restore(tmp_path, reference_text, monkeypatch, mode):
    path = restorable(tmp_path / "clean", reference_text)
    v1, b = path.read_bytes(), backup_path(path).read_bytes()
    plan = plan_restore(path)
    with monkeypatch.context() as m:
        if mode == "no-exchange":
            no_exchange(m)
        faults = Faults(m)
        restore(plan, when=WHEN)
    b2 = path.read_bytes()  # the backup with the restore in its history
    assert backup_path(path).read_bytes() == v1 and b2.startswith(b.partition(b"history:")[0])
    return v1, b, b2, faults.count


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("fault", ["ctrl-c", "sigterm", "enospc", "kill"])
def test_a_restore_stopped_at_any_step_keeps_both_versions(tmp_path, reference_text, monkeypatch, mode, fault):
    v1, b, b2, steps = learn_restore(tmp_path, reference_text, monkeypatch, mode)
    for k in range(1, steps + 1):
        path = restorable(tmp_path / f"{fault}-{k}", reference_text)
        plan = plan_restore(path)
        left = tmp_path / f"left-{fault}-{k}"

        def act(name):
            if fault == "kill":
                snapshot(path.parent, left)
                raise Killed()
            if fault == "enospc":
                raise OSError(errno.ENOSPC, "No space left on device")
            raise KeyboardInterrupt() if fault == "ctrl-c" else Stopped(signal.SIGHUP)

        with monkeypatch.context() as m:
            if mode == "no-exchange":
                no_exchange(m)
            Faults(m, k, act)
            try:
                restore(plan, when=WHEN)
            except (Killed, KeyboardInterrupt):
                pass
            except NotWritable as exc:
                assert "nothing restored, the files are as they were" in str(exc)
                assert (path.read_bytes(), backup_path(path).read_bytes()) == (v1, b)
        folder = left if fault == "kill" else path.parent
        now, where = files(folder), f"{fault} at step {k} of {steps} ({mode})"
        visible = {now.get("robot.yaml"), now.get("robot.yaml.bak")}
        assert now["robot.yaml"] in (v1, b, b2) and now["robot.yaml.bak"] in (v1, b), where
        if mode == "exchange" or fault in ("ctrl-c", "sigterm"):  # both under their own names at every instant
            assert v1 in visible and (b in visible or b2 in visible), where
        else:  # no RENAME_EXCHANGE, killed or the last rename failing: the replaced version waits one rename away
            assert v1 in visible | set(pending_versions(folder)) and (b in visible or b2 in visible), where
            from spidercal.profile.save import finish_interrupted

            finish_interrupted(folder / "robot.yaml")
            now = files(folder)
            assert v1 in {now["robot.yaml"], now["robot.yaml.bak"]}, where


RESTORE_SIGNALLED = textwrap.dedent(
    """
    import os, signal, sys
    from spidercal.cli import main

    path, at = sys.argv[1], int(sys.argv[2])
    real, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == at:
            os.kill(os.getpid(), signal.SIGTERM)  # a real signal, in the middle of the restore
        real(fd)

    os.fsync = fsync
    sys.exit(main(["profile", "restore", path, "--yes"]))
    """
)


def test_a_restore_signalled_at_each_fsync_keeps_both_versions(tmp_path, reference_text):
    for at in (1, 2, 3):
        path = restorable(tmp_path / f"sig-{at}", reference_text)
        v1, b = path.read_bytes(), backup_path(path).read_bytes()
        env = {k: v for k, v in os.environ.items() if k != "SPIDERCAL_DEBUG"}
        done = subprocess.run([sys.executable, "-c", RESTORE_SIGNALLED, str(path), str(at)],
                              capture_output=True, text=True, timeout=120, env=env)
        assert done.returncode in (0, 143), done.stderr
        assert "Traceback" not in done.stderr
        now = files(path.parent)
        visible = {now["robot.yaml"], now["robot.yaml.bak"]}
        assert v1 in visible, (at, done.stderr)
        assert b in visible or read_profile(path).history[-1].what == "restore", (at, done.stderr)


# --- item 5: a hand edit while a save runs is never lost -------------------------------------


@pytest.mark.parametrize("style", ["in-place", "renamed-over"])
def test_a_hand_edit_at_any_step_of_a_save_is_kept(tmp_path, reference_text, monkeypatch, style):
    v0, v1, v2, steps = learn_save(tmp_path, reference_text, monkeypatch, "exchange")
    for k in range(1, steps + 1):
        path, p = fresh(tmp_path, reference_text, f"edit-{k}")
        edit = v1.replace(b"d1: 3.22", b"d1: 3.25", 1) + b"# my hand edit\n"

        def act(name):
            if style == "in-place":
                with open(path, "r+b") as fh:
                    fh.write(edit)
                    fh.truncate()
            else:
                (path.parent / "editor.swp").write_bytes(edit)
                real_rename(path.parent / "editor.swp", path)

        real_rename = os.rename
        with monkeypatch.context() as m:
            Faults(m, k, act)
            try:
                save_profile(p)
                saved = True
            except Refused as exc:
                assert "changed on disk" in str(exc)
                saved = False
        where = f"edited at step {k} of {steps} ({style})"
        assert path.read_bytes() == edit, where  # the edit is the file: never overwritten
        if not saved:
            assert backup_path(path).read_bytes() == v0, where


def test_a_record_during_which_the_file_is_edited_refuses_and_keeps_the_edit(tmp_path, reference_text, monkeypatch, cli):
    path, _ = fresh(tmp_path, reference_text, "record")
    edit = path.read_bytes() + b"# my hand edit\n"
    real_fsync, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == 1:  # the first step of the save: the file was read and checked already
            path.write_bytes(edit)
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    r = cli("record", "RF.2", "zero", "--at", "0.01", "--profile", str(path))
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "changed on disk since it was read" in r.stderr and "Traceback" not in r.stderr
    assert path.read_bytes() == edit


# --- item 9: a symlinked profile is locked where it is -------------------------------------


HOLD_AND_RECORD = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from spidercal.fileio import locked
    from spidercal.profile import read_profile, save_profile

    path = Path(sys.argv[1])
    with locked(path):  # another `record` on the real path, in the middle of its read-modify-write
        print("held", flush=True)
        time.sleep(1.0)
        p = read_profile(path)
        p.record("legs.LB.joints[2].direction", -p.joint("LB", 3).direction, note="the other record")
        save_profile(p)
    """
)


def test_a_record_through_a_symlink_queues_behind_one_on_the_real_path(tmp_path, reference_text, cli):
    real = tmp_path / "configs" / "robot.yaml"
    real.parent.mkdir()
    real.write_text(reference_text, encoding="utf-8")
    link = tmp_path / "robot.yaml"
    link.symlink_to(real)
    before = read_profile(real)
    env = {k: v for k, v in os.environ.items() if k != "SPIDERCAL_DEBUG"}
    other = subprocess.Popen([sys.executable, "-c", HOLD_AND_RECORD, str(real)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert other.stdout.readline().strip() == "held", other.stderr.read()
        r = cli("record", "RF.2", "direction", "--profile", str(link))
    finally:
        out, err = other.communicate(timeout=60)
    assert other.returncode == 0, err
    assert r.returncode == 0, r.stderr  # it waited for the other, then read what that one saved
    after = read_profile(real)
    assert after.joint("RF", 2).direction == -before.joint("RF", 2).direction
    assert after.joint("LB", 3).direction == -before.joint("LB", 3).direction
    assert link.is_symlink()


def test_the_lock_of_a_link_is_the_lock_of_its_target(tmp_path):
    real = tmp_path / "configs" / "robot.yaml"
    real.parent.mkdir()
    real.write_text("x", encoding="utf-8")
    link = tmp_path / "robot.yaml"
    link.symlink_to(real)
    env = {k: v for k, v in os.environ.items() if k != "SPIDERCAL_DEBUG"}
    hold = "import sys, time\nfrom spidercal.fileio import locked\nwith locked(sys.argv[1]):\n    print('held', flush=True)\n    time.sleep(2)\n"
    other = subprocess.Popen([sys.executable, "-c", hold, str(real)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert other.stdout.readline().strip() == "held"
        with pytest.raises(fileio.LockTimeout):
            with fileio.locked(link, wait=0.2):
                pass
    finally:
        other.communicate(timeout=30)


# --- what a review found ---------------------------------------------------------------------


def test_a_replaced_version_waiting_to_be_the_backup_survives_a_hand_edit(tmp_path):
    """A save killed after its swap leaves the version it replaced under its pending name. If the
    file is then edited by hand, the next save or restore used to delete that version; now it
    becomes the backup."""
    from spidercal.fileio import backup_of, finish_interrupted, pending_of

    target = tmp_path / "robot.yaml"
    v0, v1, v2, v3 = b"v0\n", b"v1\n", b"v2\n", b"v3 (a hand edit)\n"
    backup_of(target).write_bytes(v0)
    target.write_bytes(v2)  # the swap happened: the file holds the new version …
    pending_of(target, v2).write_bytes(v1)  # … and the one it replaced waits
    target.write_bytes(v3)  # edited by hand before anything else ran
    finish_interrupted(target)
    assert backup_of(target).read_bytes() == v1
    assert target.read_bytes() == v3
    assert not list(tmp_path.glob(".*.pending"))


def test_a_pending_file_of_new_data_or_of_a_copy_is_removed(tmp_path):
    from spidercal.fileio import backup_of, finish_interrupted, pending_of

    target = tmp_path / "robot.yaml"
    backup_of(target).write_bytes(b"v0\n")
    target.write_bytes(b"v1\n")
    pending_of(target, b"v2\n").write_bytes(b"v2\n")  # a save stopped before its swap
    finish_interrupted(target)
    assert backup_of(target).read_bytes() == b"v0\n" and target.read_bytes() == b"v1\n"
    pending_of(target, b"v2\n").write_bytes(b"v1\n")  # without swapping: the old copy, before its rename
    finish_interrupted(target)
    assert backup_of(target).read_bytes() == b"v0\n"
    assert not list(tmp_path.glob(".*.pending"))


def test_a_profile_whose_name_is_a_glob_pattern_touches_no_other_profiles_files(tmp_path):
    """robot[1].yaml's save swept robot1.yaml's pending backup (the only copy of a version)."""
    from spidercal.fileio import backup_of, finish_interrupted, pending_of

    other = tmp_path / "robot1.yaml"
    other.write_bytes(b"o2\n")
    waiting = pending_of(other, b"o2\n")
    waiting.write_bytes(b"o1\n")
    (tmp_path / ".robot1.yaml.x.tmp").write_bytes(b"half")
    mine = tmp_path / "robot[1].yaml"
    mine.write_bytes(b"m1\n")
    finish_interrupted(mine)
    assert waiting.read_bytes() == b"o1\n" and (tmp_path / ".robot1.yaml.x.tmp").exists()
    finish_interrupted(other)
    assert backup_of(other).read_bytes() == b"o1\n"


def test_a_save_over_a_fifo_is_refused_not_waited_on(tmp_path):
    import time

    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    started = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "spidercal", "profile", "new", str(fifo), "--force"],
                       capture_output=True, text=True, timeout=20, cwd=tmp_path)
    assert time.monotonic() - started < 10
    assert r.returncode == 2, r.stdout + r.stderr
    assert "named pipe" in r.stderr and "Traceback" not in r.stderr
