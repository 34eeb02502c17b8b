"""Opening serial ports the same way for every backend, and saying clearly why one won't open.

Ports go through :func:`serial.serial_for_url`, so ``/dev/ttyACM0``, ``COM3``,
``loop://``, ``socket://host:port`` and pseudo-terminals all work; the port is
opened exclusively (a second spidercal, or another program, cannot write to the
same controller at the same time) with a read and a write timeout.
"""

from __future__ import annotations

import errno
import time

from ..errors import BadInput, DeviceError, DeviceTimeout
from .base import Backend

READ_TIMEOUT = 0.2  # s: every reply of both controllers is a few bytes
WRITE_TIMEOUT = 1.0  # s


def open_port(url: str, baudrate: int, read_timeout: float = READ_TIMEOUT, write_timeout: float = WRITE_TIMEOUT):
    """Open ``url`` with pyserial; raise :class:`DeviceError` (exit 3) with the reason."""
    import serial

    if not url:
        raise DeviceError("no port given: use --port (spidercal ports lists them)")
    try:
        port = serial.serial_for_url(
            url,
            baudrate=baudrate,
            timeout=read_timeout,
            write_timeout=write_timeout,
            exclusive=True,
            do_not_open=True,
        )
        port.open()
    except serial.SerialException as exc:
        raise DeviceError(describe_open_error(url, exc)) from None
    except ValueError as exc:  # a malformed URL or a baud rate the port refuses
        raise DeviceError(f"{url}: cannot open: {exc}") from None
    return port


def describe_open_error(url: str, exc: Exception) -> str:
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code in (errno.ENOENT, errno.ENXIO, errno.ENODEV) or "No such file" in text or "could not open port" in text and "No such" in text:
        return f"{url}: no such port (is the controller plugged in? `spidercal ports` lists what is there)"
    if code in (errno.EACCES, errno.EPERM) or "Permission denied" in text:
        return f"{url}: permission denied (on Linux add yourself to the 'dialout' group, then log in again)"
    if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in text or "busy" in text.lower():
        return f"{url}: port is busy: another program (or another spidercal) has it open"
    return f"{url}: cannot open: {text}"


class Shifted(DeviceError):
    """A reply that came with bytes too many (a stray byte shifted it); ``data`` is what was read."""

    def __init__(self, message: str, data: bytes):
        super().__init__(message)
        self.data = data


class EchoError(DeviceError):
    """The port sent back what we wrote: a loopback, a terminal with echo on, not a controller."""


def read_exactly(port, count: int, what: str, sent: bytes = b"") -> bytes:
    """Read ``count`` bytes or raise: :class:`DeviceTimeout` when fewer arrive in time,
    :class:`EchoError` when the reply begins with the bytes just ``sent``."""
    try:
        data = port.read(count)
    except _port_errors() as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise DeviceError(f"{port.name}: lost the controller while reading {what}: {reason}") from None
    if is_echo(data, sent):
        raise EchoError(echo_message(port.name, what, data))
    if len(data) != count:
        raise DeviceTimeout(
            f"{port.name}: no answer to {what} ({len(data)} of {count} bytes in {port.timeout:g} s): "
            "is it the right port, baud rate and protocol?"
        )
    return data


def shown(reply: bytes) -> str:
    """Bytes a controller sent, for a message: ``nothing``, ``"?"``, or ``"V2.0\\r" (56 32 2e …)``
    — never Python's ``b''``."""
    if not reply:
        return "nothing"
    text = reply.decode("ascii", "backslashreplace").replace("\r", "\\r").replace("\n", "\\n")
    if all(32 <= b < 127 or b in (10, 13) for b in reply):
        return f'"{text}"'
    return f"bytes {reply.hex(' ')}"


def is_echo(reply: bytes, sent: bytes) -> bool:
    n = min(len(reply), len(sent))
    return n > 0 and reply[:n] == sent[:n]


def echo_message(name: str, what: str, reply: bytes) -> str:
    return (f"{name}: the answer to {what} is an echo of what was sent ({reply.hex(' ')}): this port "
            "sends back what it receives (a loopback, or echo on), no controller answered")


def _port_errors() -> tuple[type[BaseException], ...]:
    """What a vanished port can raise: pyserial's errors, OSError, and termios.error (tcdrain)."""
    import serial

    errors: tuple[type[BaseException], ...] = (serial.SerialException, OSError)
    try:
        import termios

        errors += (termios.error,)
    except ImportError:  # pragma: no cover - Windows
        pass
    return errors


def write_all(port, data: bytes, what: str) -> None:
    import serial

    try:
        port.write(data)
        port.flush()
    except serial.SerialTimeoutException:
        raise DeviceTimeout(f"{port.name}: the controller did not take {what} in time (write timeout)") from None
    except _port_errors() as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise DeviceError(f"{port.name}: lost the controller while sending {what}: {reason}") from None


def require_port(backend: str, port: str | None) -> str:
    """``port``, or :class:`BadInput` (exit 2) saying that ``--backend backend`` needs one."""
    if not port:
        raise BadInput(f"--port is needed with --backend {backend} (spidercal ports lists the ports)")
    return port


STRAY_WAIT = 0.0005  # s: after a reply, how long bytes beyond it are waited for (a reply shifted by a stray byte: 6 byte times at 115200)


class SerialBackend(Backend):
    """A backend on a serial port: opens it with :func:`open_port`, closes it on :meth:`close`.

    **One question at a time, and replies that never cross.** A question that waits for its
    reply (:meth:`_exchange`) first takes the answer to an :meth:`ask` still on its way (kept
    for :meth:`answer`), then drops bytes nobody asked for — a stray byte (noise, a reset) would
    otherwise shift every reply after it, and a Maestro's Get Errors would read a shifted
    position as "serial overrun" — and says so in :attr:`notes`. Bytes beyond a reply mean it
    was shifted: they are dropped and the question asked once more (Get Errors, which clears
    what it reports, is not asked again: that is an error naming the unexpected byte). An
    answer that spells an error is first checked for such a shift.
    """

    #: said after "no answer" once the controller has answered before (a subclass's words)
    silence_hint = ""

    def __init__(self, port: str, channels: int, baud: int):
        super().__init__(channels)
        self.url = port
        self.baud = baud
        self.port = None
        self._pending = None  # an ask on its way: (query, reply length, channels, what, bytes so far)
        self._ready = None  # its answer, taken by a question that waited, not yet handed to answer()

    # --- the subclass's questions ------------------------------------------------
    def _question(self, channels: list[int]) -> tuple[bytes, int, str]:
        """An :meth:`ask`: (the bytes to send, the reply's length, what it is, for messages)."""
        raise NotImplementedError

    def _reply(self, data: bytes, query: bytes, channels: list[int], what: str) -> dict[int, float | None]:
        """The answer to an ask from its reply ``data``; raises DeviceError as check() does."""
        raise NotImplementedError

    def _asked_channels(self, channels: list[int]) -> list[int]:
        """The channels an ask reads back (an SSC-32's; a checked line reads none)."""
        return []

    # --- asking without waiting ----------------------------------------------------
    def ask(self, channels=()) -> None:
        self._wait_pending()
        self._ready = None  # an answer not taken is not wanted
        self._drop_stray("a question")
        chs = self._asked_channels(list(channels))
        query, count, what = self._question(chs)
        write_all(self.port, query, what)
        self._pending = (query, count, chs, what, bytearray())

    def answer(self, wait: float | None = 0.0) -> dict[int, float | None] | None:
        if wait is None:
            self._wait_pending()
        if self._ready is not None:
            out, self._ready = self._ready, None
            return out
        if self._pending is None:
            return {}
        query, count, chs, what, got = self._pending
        try:
            waiting = self.port.in_waiting
            if waiting:
                got += self.port.read(min(waiting, count - len(got)))
            if len(got) < count and wait > 0:  # block on the port itself, at most ``wait`` s
                kept = self.port.timeout
                self.port.timeout = wait
                try:
                    got += self.port.read(count - len(got))
                finally:
                    self.port.timeout = kept
        except _port_errors() as exc:
            self._pending = None
            reason = getattr(exc, "strerror", None) or exc
            raise DeviceError(f"{self.url}: lost the controller while reading {what}: {reason}") from None
        if len(got) < count:
            return None
        self._pending = None
        return self._taken(bytes(got), query, chs, what)

    def _wait_pending(self) -> None:
        """Wait for the reply to an ask on its way (at most the read timeout) and keep its answer."""
        if self._pending is None:
            return
        query, count, chs, what, got = self._pending
        self._pending = None
        got += self._read(count - len(got), what, b"" if got else query)
        self._ready = self._taken(bytes(got), query, chs, what)

    def _taken(self, data: bytes, query: bytes, channels: list[int], what: str) -> dict[int, float | None]:
        """:meth:`_reply`; where it finds an error, first whether the reply came shifted by a byte
        nobody asked for — then that is what is said, not the error the shifted bytes spell."""
        try:
            return self._reply(data, query, channels, what)
        except DeviceError:
            self._shifted(data, what)
            raise

    def stray_after(self) -> bytes:
        """Bytes waiting beyond the last reply (after a moment for them to come): a reply shifted by
        a byte nobody asked for leaves its last byte(s) here."""
        time.sleep(STRAY_WAIT)
        try:
            waiting = self.port.in_waiting
            return self.port.read(waiting) if waiting else b""
        except _port_errors():
            return b""

    def _shifted(self, data: bytes, what: str) -> None:
        """Raise DeviceError naming the unexpected byte(s) if the reply ``data`` came shifted."""
        extra = self.stray_after()
        if extra:
            raise DeviceError(
                f"{self.url}: the answer to {what} came with {len(extra)} byte(s) more than a reply has "
                f"({shown(data + extra)}): an unexpected byte on the line (noise? a reset?) shifted it, so what the "
                "controller answered cannot be told; stopped")

    def _read(self, count: int, what: str, sent: bytes) -> bytes:
        """:func:`read_exactly`; a controller silent after it answered before is said to be so."""
        try:
            return read_exactly(self.port, count, what, sent)
        except DeviceTimeout:
            if not (self.connected and self.silence_hint):
                raise
            raise DeviceTimeout(f"{self.url}: no answer to {what} within {self.port.timeout:g} s: "
                                f"{self.silence_hint}") from None

    # --- asking and waiting ----------------------------------------------------------
    def _drop_stray(self, what: str) -> None:
        """Drop bytes nobody asked for, before asking ``what``; :attr:`notes` says so."""
        try:
            waiting = self.port.in_waiting
            stray = self.port.read(waiting) if waiting else b""
        except _port_errors():
            return  # the question itself will say the port is gone
        if stray:
            self.notes.append(f"{self.url}: dropped {len(stray)} byte(s) the controller sent unasked ({shown(stray)}) "
                              f"before {what}: noise on the line, or the controller reset?")

    def _exchange(self, query: bytes, count: int, what: str, again: bool = True) -> bytes:
        """Send ``query`` and wait for its ``count``-byte reply (see the class's docstring). A reply
        that came shifted is asked for again — unless ``again`` is False (a question whose asking
        changes the answer: Get Errors clears the errors it reports), which raises naming it."""
        self._wait_pending()
        for attempt in (1, 2):
            self._drop_stray(what)
            write_all(self.port, query, what)
            data = self._read(count, what, query)
            extra = self.stray_after()
            if not extra:
                return data
            if not again:
                raise Shifted(
                    f"{self.url}: the answer to {what} came with {len(extra)} byte(s) more than a reply has "
                    f"({shown(data + extra)}): an unexpected byte on the line (noise? a reset?) shifted it, and asking "
                    "again would find the errors cleared, so whether the controller had one cannot be told; stopped",
                    data)
            if attempt == 2:
                raise DeviceError(f"{self.url}: garbled answer to {what}: {data.hex(' ').upper()} — and {len(extra)} "
                                  "byte(s) more than a reply has, twice: noise on the line, another program on this "
                                  "port, or not the controller it was taken for?")
            self.notes.append(f"{self.url}: the answer to {what} came shifted ({shown(data + extra)}: "
                              f"{len(extra)} byte(s) too many): dropped, and asked again")
        raise AssertionError("unreachable")

    @property
    def where(self) -> str:
        return self.url

    def open(self):
        self.port = open_port(self.url, self.baud)
        return self.port

    def _drop_port(self) -> None:
        """Let go of a port that did not answer as the controller should (connect failed)."""
        self.port.close()
        self.port = None

    def close(self) -> None:
        self._pending = self._ready = None
        if self.port is not None:
            try:
                self.port.close()
            finally:
                self.port = None
        super().close()
