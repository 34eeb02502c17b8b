"""Opening serial ports the same way for every backend, and saying clearly why one won't open.

Ports go through :func:`serial.serial_for_url`, so ``/dev/ttyACM0``, ``COM3``,
``loop://``, ``socket://host:port`` and pseudo-terminals all work; the port is
opened exclusively (a second spidercal, or another program, cannot write to the
same controller at the same time) with a read and a write timeout.
"""

from __future__ import annotations

import errno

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


class SerialBackend(Backend):
    """A backend on a serial port: opens it with :func:`open_port`, closes it on :meth:`close`."""

    def __init__(self, port: str, channels: int, baud: int):
        super().__init__(channels)
        self.url = port
        self.baud = baud
        self.port = None

    def open(self):
        self.port = open_port(self.url, self.baud)
        return self.port

    def _drop_port(self) -> None:
        """Let go of a port that did not answer as the controller should (connect failed)."""
        self.port.close()
        self.port = None

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            finally:
                self.port = None
        super().close()
