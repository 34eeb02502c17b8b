"""The guided calibration pass behind `spidercal calibrate`: the steps and their bookkeeping.

For each servo, in order: **channel** (wiggle it: did the right joint move?),
**direction** (nudge it positive: which way did it turn?), **zero** (jog it to
the joint's zero, record), **limits** (jog to each end, record). Every answer
goes into a :class:`CalibrationSession`, which is saved after each servo to a
progress file beside the profile (``NAME.yaml.calibrate.json``) so an
interrupted pass resumes where it stopped. At the end the changes are shown
against the profile and written in **one** atomic save, each with its history
entry.

This module holds no terminal code: the CLI asks the questions and feeds the
answers in (so a script can answer them too).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .fileio import atomic_write
from .kinematics import JOINTS, LEGS
from .profile.model import Profile

STEPS = ("channel", "direction", "zero", "negative_limit", "positive_limit")

#: what "positive" looks like on each joint (SPEC §1.1, eq. 2.1)
POSITIVE_MEANS = {
    1: "the leg swings clockwise seen from above (from forward toward the right)",
    2: "the thigh (femur) tips down",
    3: "the knee folds further: the foot moves down and in",
}
ZERO_MEANS = {
    1: "the leg points straight out along its quadrant's diagonal (45° between forward/back and the side)",
    2: "the thigh sits at its design zero (offset -0.16pi: tipped up about 29°)",
    3: "the shin is at right angles to the thigh (offset 0.5pi)",
}


def progress_path(profile_path: Path) -> Path:
    return profile_path.with_name(profile_path.name + ".calibrate.json")


@dataclass
class PendingChange:
    what: str  # key path
    value: Any
    note: str


@dataclass
class CalibrationSession:
    """What the pass has found so far; survives interruptions in the progress file."""

    profile_digest: str | None
    done: list[str] = field(default_factory=list)  # servo names fully calibrated
    changes: list[PendingChange] = field(default_factory=list)

    @classmethod
    def load(cls, path: Path) -> "CalibrationSession | None":
        if not path.exists():
            return None
        doc = json.loads(path.read_text(encoding="utf-8"))
        return cls(doc.get("profile_digest"), list(doc.get("done", [])), [PendingChange(**c) for c in doc.get("changes", [])])

    def save(self, path: Path) -> None:
        doc = {"spidercal_calibrate": 1, **asdict(self)}
        atomic_write(path, (json.dumps(doc, indent=1) + "\n").encode("utf-8"), like=path)

    def add(self, what: str, value: Any, note: str) -> None:
        # a later answer for the same key replaces the earlier one
        self.changes = [c for c in self.changes if c.what != what]
        self.changes.append(PendingChange(what, value, note))

    def apply(self, profile: Profile) -> None:
        """Put the pending values into ``profile`` (no history: :meth:`record_into` does that)."""
        for c in self.changes:
            profile.set(c.what, c.value)

    def record_into(self, profile: Profile) -> list:
        """Record every change with its history entry; returns the entries of real changes."""
        entries = []
        for c in self.changes:
            if profile.get(c.what) != c.value:
                entries.append(profile.record(c.what, c.value, note=c.note))
        return entries


def servo_order(only: list[tuple[str, int]] | None = None) -> list[tuple[str, int]]:
    every = [(leg, j) for leg in LEGS for j in JOINTS]
    return [s for s in every if only is None or s in only]
