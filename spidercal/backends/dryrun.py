"""The dry-run backend: simulated servos, with the same checks as hardware.

Each channel's pulse moves toward its target at the channel's speed (or, with
no speed set, at a hobby servo's own pace: 0.16 s per 60°, about 4170 µs/s) —
so a `jog` followed by `record` finds the servo where a real one would be.
Every frame sent is kept in :attr:`DryRunBackend.frames`.

**State file.** Between invocations the servo state lives in a JSON file,
``$SPIDERCAL_STATE`` or ``--state``, else ``$XDG_STATE_HOME/spidercal/dry-run.json``
(``~/.local/state/spidercal/dry-run.json``)::

    {
      "spidercal_dry_run": 1,             format version
      "saved_at": 1765665000.25,          time.time() when written
      "channels": {                       only channels that were ever driven
        "2": {"target": 1500.0,           µs; 0 = pulses off
              "position": 1480.0,         µs at saved_at; null while off
              "speed": 250.0}             µs/s; 0 = the servo's own pace
      }
    }

When it is read again the simulation carries on from ``saved_at``. Delete the
file to start from "all servos off".
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from .. import clock as clocks
from ..errors import DeviceError
from ..fileio import atomic_write, locked
from ..untrusted import read_regular
from .base import Backend, construct, refuse_options

#: a servo's own pace when no speed is set: 60° in 0.16 s at 1000 µs per 90°
FREE_SPEED_US = (1000.0 / 90.0) * 60.0 / 0.16
MAX_STATE = 1_000_000  # bytes of a state file (32 channels hold ~3 kB)


def default_state_path() -> Path:
    if os.environ.get("SPIDERCAL_STATE"):
        return Path(os.environ["SPIDERCAL_STATE"])
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(base) / "spidercal" / "dry-run.json"


@dataclass
class SimulatedServo:
    target: float = 0.0  # µs, 0 = off
    position: float | None = None  # µs, None while off
    speed: float = 0.0  # µs/s, 0 = free


@dataclass
class Frame:
    t: float  # clock time, s
    targets: dict[int, float]  # µs per channel


class DryRunBackend(Backend):
    name = "dry-run"
    takes = ("state",)
    simulated = True  # no servos of metal: --fast may skip real-time pacing
    state_elsewhere = True  # its state is a file other commands write

    @property
    def where(self) -> str:
        return str(self.state_path)

    def __init__(self, channels: int = 32, state: str | Path | None = None, clock=None, persist: bool = True):
        super().__init__(channels)
        self.state_path = Path(state) if state is not None else default_state_path()
        # time.time() unless given: the same clock as the rig that drives it (spidercal.clock)
        self.clock = clock if clock is not None else clocks.default().wall
        self.persist = persist
        self.servos: dict[int, SimulatedServo] = {}
        self.frames: list[Frame] = []
        self.touched: set[int] = set()  # channels this command drove (its own in a merged save)
        self._loaded_digest: str | None = None
        self._now = self.clock()

    @classmethod
    def from_options(cls, profile, port=None, baud=None, device_number=None, state=None) -> "DryRunBackend":
        """As many simulated channels as the profile's controller has; ``--state`` the state file."""
        refuse_options(cls, cls.name, dict(port=port, baud=baud, device_number=device_number, state=state))
        return construct(cls, cls.name, channels=profile.controller.channel_count, state=state)

    # --- lifecycle -------------------------------------------------------
    def connect(self) -> str:
        self._now = self.clock()
        if self.persist and self.state_path.exists():
            self._loaded_digest = self._read_digest()
            self._load()
        self.connected = True
        where = str(self.state_path) if self.persist else "memory only"
        return f"dry-run: {self.channels} simulated channels, state in {where}"

    def close(self) -> None:
        if self.connected and self.persist:
            self._advance()
            try:
                self._save()
            except OSError as exc:  # the servos moved all the same: a warning, not a failure
                import warnings

                warnings.warn(f"{self.state_path}: the dry-run state could not be written ({exc.strerror or exc}); "
                              "the next command starts from what it last saved", stacklevel=2)
        super().close()

    def _load(self) -> None:
        try:
            doc = json.loads(read_regular(self.state_path, MAX_STATE).decode("utf-8"))  # a FIFO or a device: refused
            if doc.get("spidercal_dry_run") != 1:
                raise ValueError("not a format-1 dry-run state file")
            saved_at = float(doc["saved_at"])
            for key, ch in doc["channels"].items():
                pos = ch.get("position")
                servo = SimulatedServo(float(ch["target"]), None if pos is None else float(pos), float(ch.get("speed", 0.0)))
                values = [servo.target, servo.speed] + ([] if servo.position is None else [servo.position])
                if not all(math.isfinite(v) and v >= 0 for v in values) or not 0 <= int(key) < self.channels:
                    raise ValueError(f"channel {key} holds impossible values")
                self.servos[int(key)] = servo
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError) as exc:
            if isinstance(exc, RecursionError):
                exc = ValueError("nested far too deeply")
            raise DeviceError(
                f"{self.state_path}: unreadable dry-run state ({exc}); delete it to start with all servos off"
            ) from None
        self._now = saved_at
        self._advance()

    def _save(self) -> None:
        """Write the state; under the folder's lock, merged with what another command saved
        meanwhile: the channels this one drove are this one's, the others stay as saved."""
        self.state_path.parent.mkdir(parents=True, exist_ok=True)
        with locked(self.state_path):
            servos = dict(self.servos)
            if self.state_path.exists() and self._read_digest() != self._loaded_digest:
                other = DryRunBackend(self.channels, self.state_path, clock=lambda: self._now)
                try:
                    other._load()
                    servos = {**other.servos, **{ch: s for ch, s in self.servos.items() if ch in self.touched}}
                except DeviceError:
                    pass  # what is there cannot be read: ours replaces it
            doc = {
                "spidercal_dry_run": 1,
                "saved_at": self._now,
                "channels": {
                    str(ch): {"target": s.target, "position": s.position, "speed": s.speed}
                    for ch, s in sorted(servos.items())
                },
            }
            atomic_write(self.state_path, (json.dumps(doc, indent=1) + "\n").encode("utf-8"), like=self.state_path)

    def _read_digest(self) -> str | None:
        try:
            return hashlib.sha256(read_regular(self.state_path, MAX_STATE)).hexdigest()
        except OSError:
            return None

    # --- the simulation --------------------------------------------------
    def _advance(self) -> None:
        now = self.clock()
        dt = max(0.0, now - self._now)
        self._now = max(now, self._now)
        for s in self.servos.values():
            if s.target == 0.0 or s.position is None:
                continue
            step = (s.speed or FREE_SPEED_US) * dt
            delta = s.target - s.position
            s.position = s.target if abs(delta) <= step else s.position + step * (1 if delta > 0 else -1)

    def _servo(self, ch: int) -> SimulatedServo:
        if not 0 <= ch < self.channels:
            raise DeviceError(f"channel {ch} does not exist on the {self.channels}-channel dry-run controller")
        return self.servos.setdefault(ch, SimulatedServo())

    # --- commands --------------------------------------------------------
    def set_targets(self, targets: dict[int, float], duration: float | None = None) -> None:
        self._advance()
        for ch, us in targets.items():  # all or nothing: check the whole frame first
            self._servo(ch)
            if not (us == 0 or 0 < us <= 4095.75):
                raise DeviceError(f"channel {ch}: {us} µs is not a pulse the dry-run controller can give")
        self.frames.append(Frame(self._now, dict(targets)))
        self.touched.update(targets)
        for ch, us in targets.items():
            s = self._servo(ch)
            if us == 0:
                s.target, s.position = 0.0, None
                continue
            if s.position is None:
                # a servo that was off jumps to its first target: nobody knows where it was
                s.position = float(us)
            s.target = float(us)

    def set_speed(self, channel: int, us_per_s: float) -> None:
        self._advance()
        self.touched.add(channel)
        self._servo(channel).speed = max(0.0, float(us_per_s))

    def positions(self, channels: Iterable[int]) -> dict[int, float | None]:
        self._advance()
        return {ch: self._servo(ch).position for ch in channels}

    def moving(self) -> bool:
        self._advance()
        return any(s.position is not None and s.position != s.target for s in self.servos.values())
