"""The one small interface every servo controller backend implements.

A backend speaks pulses (µs) on controller channels and nothing else: joint
angles, limits and speeds are the safety gate's business (:mod:`spidercal.safety`),
which every command goes through before a backend sees a number.

Lifecycle::

    backend = MaestroBackend.from_options(profile, port="/dev/ttyACM0")  # the command's options
    ident = backend.connect()        # identifies the controller or raises DeviceError
    backend.set_speed(2, 250.0)      # µs per second, 0 = unlimited
    backend.set_targets({2: 1500.0}) # one frame: µs per channel; 0 = pulses off
    backend.positions([2])           # {2: 1500.0}, None where pulses are off
    backend.close()

The lifecycle is kept here, once, for every backend (a third party's too): the methods
named in :attr:`Backend.guarded` raise :class:`~spidercal.errors.DeviceError` before
:meth:`~Backend.connect` and after :meth:`~Backend.close` ("maestro: not connected
(connect() first)"), whatever the subclass's own code does; within ``connect()`` they
work (a Maestro asks Get Errors to identify itself). A closed backend may connect again.

**Options.** :meth:`Backend.from_options` builds a backend from a command's options
(``--port``, ``--baud``, ``--device-number``, ``--state``; None = not given) and the
profile's controller section. A backend lists the options it takes in :attr:`Backend.takes`;
one it does not take, given, is :class:`~spidercal.errors.BadInput` (exit 2) saying so.
"""

from __future__ import annotations

import abc
import functools
import inspect
from typing import Any, Iterable

from ..errors import BadInput, DeviceError

#: the options a command may hand a backend: keyword → the command-line option
OPTION_FLAGS = {"port": "--port", "baud": "--baud", "device_number": "--device-number", "state": "--state"}
#: what each option is, for the message that refuses it
OPTION_MEANS = {
    "port": "the serial port of a maestro or ssc32 controller",
    "baud": "the baud rate of a maestro or ssc32 controller",
    "device_number": "a Maestro's Pololu-protocol device number",
    "state": "the dry-run backend's state file, beside which the targets sent to a controller are kept",
}


def options_taken(cls) -> frozenset[str]:
    """The options (keys of :data:`OPTION_FLAGS`) a backend class takes: its ``takes``, or
    for a third-party class without one, those its constructor has parameters for."""
    takes = getattr(cls, "takes", None)
    if takes is not None:
        return frozenset(takes)
    try:
        params = inspect.signature(cls).parameters.values()
    except (TypeError, ValueError):  # no signature to read: let the constructor decide
        return frozenset(OPTION_FLAGS)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return frozenset(OPTION_FLAGS)
    return frozenset(OPTION_FLAGS).intersection(p.name for p in params)


def refuse_options(cls, name: str, options: dict[str, Any]) -> None:
    """:class:`BadInput` (exit 2) for the first option given (not None) that ``cls`` does not take."""
    takes = options_taken(cls)
    for key, value in options.items():
        if value is not None and key not in takes:
            flag = OPTION_FLAGS[key]
            raise BadInput(f"{flag}: --backend {name} does not take it ({flag} is {OPTION_MEANS[key]})")


def construct(cls, name: str, **kwargs: Any):
    """``cls(**kwargs)``; a value it refuses (ValueError, TypeError) is :class:`BadInput` naming the backend."""
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise BadInput(f"--backend {name}: {exc}") from None


def default_from_options(cls, name: str, profile, **options: Any):
    """How a backend without its own ``from_options`` (a third party's) is built: the
    profile's channel count (when its constructor takes ``channels``) and the options given."""
    refuse_options(cls, name, options)
    kwargs = {k: v for k, v in options.items() if v is not None}
    try:
        params = inspect.signature(cls).parameters
        wants_channels = "channels" in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    except (TypeError, ValueError):
        wants_channels = True
    if wants_channels:
        kwargs["channels"] = profile.controller.channel_count
    return construct(cls, name, **kwargs)


def _needs_connection(method):
    """``method``, refusing to run unless the backend is connected (or connecting)."""

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        if not (self.connected or self._connecting):
            label = self.name or type(self).__name__
            state = "closed (connect() again first)" if self._closed else "not connected (connect() first)"
            raise DeviceError(f"{label}: {state}")
        return method(self, *args, **kwargs)

    guarded.__spidercal_lifecycle__ = True
    return guarded


def _connects(method):
    """``connect``: its own calls may use the backend; connected once it returns."""

    @functools.wraps(method)
    def connect(self, *args, **kwargs):
        outer = self._connecting
        self._connecting = True
        try:
            text = method(self, *args, **kwargs)
        finally:
            self._connecting = outer
        if not outer:
            self.connected, self._closed = True, False
        return text

    connect.__spidercal_lifecycle__ = True
    return connect


def _closes(method):
    """``close``: afterwards the backend is closed (if it was connected) and refuses commands."""

    @functools.wraps(method)
    def close(self, *args, **kwargs):
        was = self.connected or self._closed
        try:
            return method(self, *args, **kwargs)
        finally:
            self.connected = False
            self._closed = was

    close.__spidercal_lifecycle__ = True
    return close


class Backend(abc.ABC):
    """A servo controller. Channels are 0-based; pulses in µs; 0 means "pulses off"."""

    #: registry name ("dry-run", "maestro", "ssc32")
    name: str = ""
    #: how far (µs) a read-back pulse may be from the target it reached: the controller's
    #: resolution (a Maestro's quarter-µs, an SSC-32's 10 µs ``QP``)
    readback_tolerance_us: float = 1.0
    #: why a pulse may stop short of its target, and what to do, for messages
    range_hint: str = "the controller clamps pulses to its own range; controller.min_us/max_us in the profile must lie within it"

    #: the methods that need a connection (see the module's docstring); a subclass may add its own
    guarded: tuple[str, ...] = ("set_targets", "set_speed", "set_acceleration", "positions", "moving",
                                "errors", "check", "relax", "home", "ask", "answer")
    #: whether the controller itself refuses a command the line garbled — a Maestro does (a data byte
    #: has its top bit clear, a command byte set; with CRC on, a wrong CRC-7 drops the packet). An
    #: SSC-32's plain ASCII carries no check: a lost ``S`` merges a speed's digits into the pulse
    #: (``#5P1451S4163`` → ``#5P14514163``). Where False, the rig reads the pulses back while it
    #: streams (:meth:`ask`) and after every move, and stops at the first that is not what it sent.
    line_checked: bool = True
    #: the options (:data:`OPTION_FLAGS`) :meth:`from_options` takes; None: read the constructor's
    takes: tuple[str, ...] | None = None

    # --- what a backend can do, declared (a caller asks these, never hasattr or the name) -----
    #: no servos of metal: a command may run it without real-time pacing (``--fast``)
    simulated: bool = False
    #: time passes for the servos by itself (a controller); False (a simulator): only when
    #: :meth:`hold` is called, and a caller waits by holding, not by sleeping
    keeps_time: bool = True
    #: each connect starts afresh (a simulator): nothing sent before is remembered between commands
    starts_afresh: bool = False
    #: its state lives in a file other commands write (the dry-run): a view that keeps looking
    #: connects again each time to see it
    state_elsewhere: bool = False
    #: the names of the bits :meth:`errors` reports, bit 0 first (a Maestro's); () where unknown
    error_names: tuple[str, ...] = ()
    #: whether closing writes the backend's state where the next command finds it (the dry-run's
    #: file); a command that only looks sets it False
    persist: bool = False

    connected: bool = False
    _asked: list[int] | None = None  # the channels of an ask not answered yet (this default's ask)
    _connecting: bool = False  # inside connect(): its own calls may use the backend
    _closed: bool = False  # close() came after a connection

    def __init__(self, channels: int):
        self.channels = channels
        self.connected = False

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls._install_lifecycle()

    @classmethod
    def _install_lifecycle(cls) -> None:
        """Wrap the methods this class itself defines in the lifecycle guard (once each)."""
        wrappers = {"connect": _connects, "close": _closes, **{name: _needs_connection for name in cls.guarded}}
        for name, wrap in wrappers.items():
            method = cls.__dict__.get(name)
            if callable(method) and not getattr(method, "__spidercal_lifecycle__", False):
                setattr(cls, name, wrap(method))

    @classmethod
    def from_options(cls, profile, port: str | None = None, baud: int | None = None,
                     device_number: int | None = None, state: str | None = None) -> "Backend":
        """A backend, not yet connected, for a command's options (None = not given) and the
        profile's controller section. Raises :class:`BadInput` (exit 2) for an option this
        backend does not take, or a value it refuses. This default serves a third party's
        backend: the options its constructor has parameters for, and ``channels``."""
        return default_from_options(cls, cls.name or cls.__name__, profile, port=port, baud=baud,
                                    device_number=device_number, state=state)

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

    # --- questions that do not hold up a stream ----------------------------------
    def ask(self, channels: Iterable[int] = ()) -> None:
        """Ask how the controller is (its liveness, as :meth:`check`) and — where the line is not
        checked (:attr:`line_checked`) — the pulses of ``channels``, *without waiting* for the
        answer: the rig asks after a frame and takes the answer (:meth:`answer`) before the next,
        so that a slow reply never holds up the frames. One question at a time: a question asked
        while the last is unanswered waits for that answer first (and drops it).

        This default, for a backend that answers at once (dry-run, a simulator, a third party's),
        asks nothing yet: :meth:`answer` checks and reads when called."""
        self._asked = list(channels)

    def readback_room(self, period: float) -> int:
        """How many channels one :meth:`ask` a ``period`` s apart may read back without crowding
        the line's frames (where the line is not checked): all of them by default."""
        return self.channels

    def answer(self, wait: float | None = 0.0) -> dict[int, float | None] | None:
        """The answer to the last :meth:`ask`: the pulses read (µs, None where off; {} where none
        were asked, or the line is checked, or nothing was asked). Waits at most ``wait`` s for it
        (on the port itself); None: not here yet. ``wait=None`` waits as any reply is waited for
        and raises :class:`~spidercal.errors.DeviceTimeout` when it does not come. Raises
        :class:`~spidercal.errors.DeviceError` for what :meth:`check` raises for, or a garbled
        answer. An answer is given once. Every question that waits for its reply (positions,
        moving, errors, check) first takes the answer to an ask on its way, and keeps it for
        this method: replies never cross."""
        channels = self._asked
        if channels is None:
            return {}
        self._asked = None
        self.check()
        return self.positions(channels) if channels and not self.line_checked else {}

    def stray_after(self) -> bytes:
        """Bytes the controller sent beyond its last reply (a reply a stray byte shifted); none
        for a backend without a line."""
        return b""

    @property
    def where(self) -> str:
        """Where the controller is, for messages and memory keys (a port; the dry-run's file); ""."""
        return ""

    @property
    def notes(self) -> list[str]:
        """What the line did that was not an error (stray bytes dropped), for a person; kept per
        backend (a third party's that never called ``Backend.__init__`` gets its own too)."""
        return self.__dict__.setdefault("_notes", [])

    def hold(self, seconds: float) -> None:
        """Let ``seconds`` pass for the servos where time does not pass by itself
        (:attr:`keeps_time` False: a simulator); nothing to do for a controller."""

    def report(self, expected: tuple[float, float, float] | None = None):
        """What a simulator saw of the motion so far (a report with ``lines()`` and
        ``as_dict()``), for the summary of a walk or a drive; None for a controller."""
        return None

    def relax(self, channels: Iterable[int]) -> None:
        """Pulses off: the servos go limp."""
        self.set_targets({ch: 0.0 for ch in channels})

    def home(self) -> None:
        """The controller's own "go home" where it has one; else pulses off on every channel."""
        self.relax(range(self.channels))


Backend._install_lifecycle()
