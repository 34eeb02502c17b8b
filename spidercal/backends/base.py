"""The one small interface every servo controller backend implements.

A backend speaks pulses (µs) on controller channels and nothing else: joint
angles, limits and speeds are the safety gate's business (:mod:`spidercal.safety`),
which every command goes through before a backend sees a number.

Lifecycle::

    backend = open_backend("maestro", port="/dev/ttyACM0", channels=12)
    ident = backend.connect()        # identifies the controller or raises DeviceError
    backend.set_speed(2, 250.0)      # µs per second, 0 = unlimited
    backend.set_targets({2: 1500.0}) # one frame: µs per channel; 0 = pulses off
    backend.positions([2])           # {2: 1500.0}, None where pulses are off
    backend.close()
"""

from __future__ import annotations

import abc
from typing import Iterable


class Backend(abc.ABC):
    """A servo controller. Channels are 0-based; pulses in µs; 0 means "pulses off"."""

    #: registry name ("dry-run", "maestro", "ssc32")
    name: str = ""
    #: how far (µs) a read-back pulse may be from the target it reached: the controller's
    #: resolution (a Maestro's quarter-µs, an SSC-32's 10 µs ``QP``)
    readback_tolerance_us: float = 1.0
    #: why a pulse may stop short of its target, and what to do, for messages
    range_hint: str = "the controller clamps pulses to its own range; controller.min_us/max_us in the profile must lie within it"

    def __init__(self, channels: int):
        self.channels = channels
        self.connected = False

    # --- lifecycle -------------------------------------------------------
    @abc.abstractmethod
    def connect(self) -> str:
        """Open and identify the controller; return a one-line description.

        Raises :class:`~spidercal.errors.DeviceError` (exit 3) when the port is
        missing, busy or not permitted, or nothing answers.
        """

    def close(self) -> None:
        self.connected = False

    def __enter__(self) -> "Backend":
        if not self.connected:
            self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- commands --------------------------------------------------------
    @abc.abstractmethod
    def set_targets(self, targets: dict[int, float], duration: float | None = None) -> None:
        """Send one frame: pulse width (µs) per channel; 0 turns a channel's pulses off.

        ``duration`` (s), where the controller can time a group move (SSC-32
        ``T``), asks all servos of the frame to arrive together after it.
        """

    @abc.abstractmethod
    def set_speed(self, channel: int, us_per_s: float) -> None:
        """Limit how fast the controller moves a channel's pulse, µs per second (0 = no limit)."""

    def set_acceleration(self, channel: int, us_per_s2: float) -> None:
        """Limit acceleration where the controller can (0 = no limit); ignored elsewhere."""

    @abc.abstractmethod
    def positions(self, channels: Iterable[int]) -> dict[int, float | None]:
        """The pulse width each channel is outputting now (µs), None where off."""

    @abc.abstractmethod
    def moving(self) -> bool:
        """True while any servo is still on its way to its target."""

    def errors(self) -> int:
        """Error bits the controller reports (and clears); 0 when it has none."""
        return 0

    def check(self) -> None:
        """Liveness: ask the controller how it is, and check the answer.

        Raises :class:`~spidercal.errors.DeviceError` (exit 3) when it does not answer in
        time, answers nonsense (an echo is not an answer), or reports an error. Called at
        least twice a second while frames stream.
        """

    def relax(self, channels: Iterable[int]) -> None:
        """Pulses off: the servos go limp."""
        self.set_targets({ch: 0.0 for ch in channels})

    def home(self) -> None:
        """The controller's own "go home" where it has one; else pulses off on every channel."""
        self.relax(range(self.channels))
