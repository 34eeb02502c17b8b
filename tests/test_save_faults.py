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
