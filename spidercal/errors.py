"""One exception tree for everything a user can cause.

::

    SpidercalError                      exit 1 unless a subclass says otherwise
     ├── BadInput (ValueError)          exit 2  a bad option or argument value
     ├── ProfileError (ValueError)      exit 2  a profile that cannot be read or parsed;
     │                                          carries every problem of the file
     ├── Refused                        exit 1  nothing moved: invalid profile, unreachable
     │    ├── ProfileInvalid                    target, a limit or speed in the way
     │    ├── Unreachable
     │    ├── TooFast
     │    └── Overloaded
     ├── DeviceError (OSError)          exit 3  controller missing, busy, silent or garbled
     │    ├── DeviceTimeout (TimeoutError)      no answer in time (also: late while streaming)
     │    ├── EchoError                         the port sends back what it was sent
     │    ├── Shifted                           a reply a stray byte shifted (backends.serialport)
     │    └── LineFault                         a pulse read back that was never sent (watch)
     ├── NotWritable                    exit 2  a file that cannot be written where it is;
     │                                          nothing changed
     └── Interrupted                    exit 130 Ctrl-C (or SIGTERM/SIGHUP: 143/129) in the
                                                middle of something: says where it stopped

The CLI turns each of these into one line on stderr and its ``exit_code``;
nothing else in the library prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class ExitStatus(IntEnum):
    """Exit codes, the same for every command (the README's "Exit codes")."""

    OK = 0
    REFUSED = 1  # refused or invalid; nothing moved
    BAD_INPUT = 2  # bad input or usage
    DEVICE = 3  # device or communication error
    INTERRUPTED = 130  # Ctrl-C


class SpidercalError(Exception):
    """Root of every error spidercal raises on purpose."""

    exit_code: int = ExitStatus.REFUSED


class BadInput(SpidercalError, ValueError):
    """A command-line value that cannot be used: say which option and why."""

    exit_code = ExitStatus.BAD_INPUT


@dataclass(frozen=True)
class Problem:
    """One problem found in a profile file, with where it is.

    ``line`` is 1-based; ``path`` is the dotted key path (``legs.RF.joints[1].offset``).
    """

    file: str
    line: int | None
    path: str
    message: str

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


class ProfileError(SpidercalError, ValueError):
    """A profile file that cannot be read or parsed; ``problems`` lists all of them."""

    exit_code = ExitStatus.BAD_INPUT

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class Refused(SpidercalError):
    """The request was understood but refused; nothing moved."""

    exit_code = ExitStatus.REFUSED


class ProfileInvalid(Refused):
    """A profile that parses but fails validation; ``problems`` are the failures."""

    def __init__(self, problems: list[Problem], hint: str = ""):
        self.problems = list(problems)
        text = "\n".join(str(p) for p in self.problems)
        super().__init__(text + (f"\n{hint}" if hint else ""))


class Unreachable(Refused):
    """A foot target outside the leg's reach or its joint limits."""


class TooFast(Refused):
    """A joint that would turn faster, accelerate or jerk harder than it may. Besides the
    message: ``servo`` (leg, joint), ``ratio`` of what it would need to what it may, and
    ``order`` — 1 speed, 2 acceleration, 3 jerk (what a longer motion would scale by)."""

    def __init__(self, message: str, servo: tuple[str, int], ratio: float, order: int = 1):
        super().__init__(message)
        self.servo, self.ratio, self.order = servo, float(ratio), int(order)


class Overloaded(Refused):
    """A servo that would be asked for more than ``servo.max_load`` of its stall torque; ``servo``
    (leg, joint) and ``share``, what it would need."""

    def __init__(self, message: str, servo: tuple[str, int], share: float):
        super().__init__(message)
        self.servo, self.share = servo, float(share)


class DeviceError(SpidercalError, OSError):
    """The servo controller is missing, busy, not permitted, silent or garbled."""

    exit_code = ExitStatus.DEVICE


class DeviceTimeout(DeviceError, TimeoutError):
    """The controller did not answer in time."""


class Interrupted(SpidercalError):
    """Ctrl-C (or a stopping signal) during a command that can say where it stopped and what
    state it left (the servos hold, powered; progress kept); the CLI prints the message and
    exits 130 (or 128 + the signal's number)."""

    exit_code = ExitStatus.INTERRUPTED


class NotWritable(SpidercalError):
    """A file cannot be written where it is (a read-only folder, no permission): exit 2,
    nothing changed."""

    exit_code = ExitStatus.BAD_INPUT
