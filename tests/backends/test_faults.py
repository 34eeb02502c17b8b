"""Faults on the serial line: silence, garbage, a controller that vanishes, a busy or missing port.

Each fault must end as a :class:`DeviceError` in the library and, through the
command line, as exit 3 with exactly one line ``spidercal: error: ...`` on
stderr and no traceback (docs/reference.md, Exit codes). Servers run on real pseudo-terminals in
this process; every one is stopped when its test ends, and every wait has a
timeout, so no test can hang.
"""

from __future__ import annotations

import os
import threading
import time

import pytest

pty = pytest.importorskip("pty", reason="needs POSIX ptys")

import serial  # noqa: E402

from spidercal.backends.emulators import MaestroEmulator, Ssc32Emulator, start_pty_thread  # noqa: E402
from spidercal.backends.maestro import MaestroBackend  # noqa: E402
from spidercal.backends.ssc32 import Ssc32Backend  # noqa: E402
from spidercal.errors import DeviceError, DeviceTimeout  # noqa: E402

MISSING_PORT = "/dev/spidercal-no-such-port"


# ---------------------------------------------------------------------------------------
# Helpers and fixtures


def one_error_line(result, *needles: str) -> str:
    """Exit 3, one ``spidercal: error:`` line holding every needle, no traceback."""
    assert result.returncode == 3, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr + result.stdout
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("spidercal: error: "), line
    for needle in needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    return line


@pytest.fixture
def profile(write_profile, reference_text):
    """A writable copy of the reference profile."""
    return write_profile(reference_text)


@pytest.fixture
def pty_servers():
    """start_pty_thread, with every server stopped when the test ends."""
    stops = []

    def serve(emulator, log=None):
        path, stop = start_pty_thread(emulator, log=log)
        stops.append(stop)
        return path, stop

    yield serve
    for stop in reversed(stops):
        stop()  # stopping twice is harmless


@pytest.fixture
def silent_pty():
    """A pty whose master is held open but never read or answered."""
    master, slave = pty.openpty()
    try:
        yield os.ttyname(slave)
    finally:
        os.close(slave)
        os.close(master)


@pytest.fixture
def closing():
    """Close backends (and ports) the test opened, whatever happens."""
    things = []

    def keep(thing):
        things.append(thing)
        return thing

    yield keep
    for thing in reversed(things):
        thing.close()


class Garbage:
    """An emulator-like server that answers anything with three 0xFF bytes."""

    def __init__(self) -> None:
        self.fed = bytearray()

    def feed(self, data: bytes) -> bytes:
        self.fed += data
        return b"\xff\xff\xff"


def jog_args(port: str, profile, backend: str = "maestro", to: str = "0.1", *extra: str) -> list[str]:
    return ["jog", "RF.2", "--to", to, "--backend", backend, "--port", port, "--profile", str(profile), *extra]


# ---------------------------------------------------------------------------------------
# (1) Nothing answers


def test_maestro_where_nothing_answers(silent_pty, closing):
    backend = closing(MaestroBackend(silent_pty))
    started = time.monotonic()
    with pytest.raises(DeviceError) as info:
        backend.connect()
    assert time.monotonic() - started < 3.0  # the read timeout, not a hang
    message = str(info.value)
    assert message.startswith(f"{silent_pty}: no Maestro answered Get Errors within 0.2 s (compact, 115200 baud; "
                              "--device-number N speaks the Pololu protocol to device N)")
    # the likeliest cause on a new Maestro: its factory serial mode ignores the command port
    assert '"USB Dual Port" or "USB Chained"' in message and '"UART, detect baud rate" ignores it' in message
    assert "\n" not in message
    assert backend.connected is False and backend.port is None
    # the port was let go: a second try meets the same silence, not a busy port
    with pytest.raises(DeviceError, match="no Maestro answered"):
        backend.connect()


def test_cli_maestro_where_nothing_answers(cli, silent_pty, profile):
    before = profile.read_bytes()
    r = cli(*jog_args(silent_pty, profile))
    one_error_line(r, silent_pty, "no Maestro answered Get Errors", "USB Dual Port")
    assert r.stdout == ""
    assert profile.read_bytes() == before


# ---------------------------------------------------------------------------------------
# (2) Garbage answers


def test_maestro_garbled_answer(pty_servers, closing):
    server = Garbage()
    path, _ = pty_servers(server)
    backend = closing(MaestroBackend(path))
    with pytest.raises(DeviceError) as info:
        backend.connect()
    message = str(info.value)
    assert f"{path}: garbled answer to Get Errors: FF FF" in message
    assert "no Maestro answered" in message
    assert bytes(server.fed) == b"\xa1"  # it asked once (Get Errors is never asked twice), and nothing else went out
    assert backend.port is None


def test_cli_maestro_garbled_answer(cli, pty_servers, profile):
    path, _ = pty_servers(Garbage())
    r = cli(*jog_args(path, profile))
    one_error_line(r, path, "garbled answer to Get Errors: FF FF")


def test_ssc32_garbled_answer_to_ver(pty_servers, closing):
    path, _ = pty_servers(Garbage())
    backend = closing(Ssc32Backend(path))
    with pytest.raises(DeviceError, match=r"no SSC-32 answered VER .*: got bytes ff ff ff$"):
        backend.connect()
    assert backend.port is None


class GarbledAfterConnect:
    """A Maestro that answers Get Errors properly, then garbles every other answer."""

    def __init__(self) -> None:
        self.maestro = MaestroEmulator(min_us=500, max_us=2500)

    def feed(self, data: bytes) -> bytes:
        reply = self.maestro.feed(data)
        return reply if data == b"\xa1" else b"\xff" * len(reply)


def test_maestro_garbled_position_and_moving_state(pty_servers, closing):
    path, _ = pty_servers(GarbledAfterConnect())
    backend = closing(MaestroBackend(path))
    assert backend.connect().startswith(f"Pololu Maestro on {path}")
    with pytest.raises(DeviceError, match=r"garbled answer to Get Position for channel 3: FF FF"):
        backend.positions([3])
    with pytest.raises(DeviceError, match=r"garbled answer to Get Moving State: FF"):
        backend.moving()


# ---------------------------------------------------------------------------------------
# (3) The controller vanishes mid-stream


def test_maestro_lost_mid_stream(pty_servers, closing):
    emulator = MaestroEmulator(min_us=500, max_us=2500)
    path, stop = pty_servers(emulator)
    backend = closing(MaestroBackend(path))
    backend.connect()
    backend.set_targets({2: 1500.0})
    assert backend.positions([2]) == {2: 1500.0}
    stop()  # the server closes the pty: the USB cable is out
    with pytest.raises(DeviceError, match=rf"{path}: lost the controller while sending a target for channel 2"):
        backend.set_targets({2: 1510.0})
    with pytest.raises(DeviceError, match=r"lost the controller while sending Get Position for channel 2"):
        backend.positions([2])
    with pytest.raises(DeviceError, match=r"lost the controller"):
        backend.moving()
    assert emulator.target_us(2) == 1500.0  # the frame after the loss never arrived


def test_ssc32_lost_mid_stream(pty_servers, closing):
    path, stop = pty_servers(Ssc32Emulator())
    backend = closing(Ssc32Backend(path))
    backend.connect()
    backend.set_targets({0: 1500.0})
    assert backend.positions([0]) == {0: 1500.0}
    stop()
    with pytest.raises(DeviceError, match=r"lost the controller while sending a group move"):
        backend.set_targets({0: 1510.0})
    with pytest.raises(DeviceError, match=r"lost the controller while sending QP"):
        backend.positions([0])


def test_cli_jog_loses_the_controller_mid_move(cli_process, pty_servers, profile):
    """A 5 s jog; the controller goes away 1 s into it: exit 3, the profile untouched (a real
    process in real time: the move must still be going when the controller goes)."""
    log: list[str] = []
    emulator = MaestroEmulator(min_us=500, max_us=2500)
    # RF.2 (channel 1) is on at its pulse centre, so the jog streams a slow move
    # (q 0.02 -> 1.0 at 0.2 rad/s: 4.9 s, 1500 -> 876 µs) instead of a power-up jump
    emulator.feed(bytes.fromhex("84 01 70 2e"))
    path, stop = pty_servers(emulator, log.append)
    before = profile.read_bytes()
    files_before = sorted(p.name for p in profile.parent.iterdir())

    outcome: dict = {}

    def run() -> None:
        try:
            outcome["result"] = cli_process(*jog_args(path, profile, "maestro", "1.0", "--speed", "0.2"))
        except BaseException as exc:  # noqa: BLE001 - handed to the test below
            outcome["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()

    def frames_on_channel_1() -> int:
        return " ".join(line[3:] for line in list(log) if line.startswith("rx ")).count("84 01")

    deadline = time.monotonic() + 30.0
    while frames_on_channel_1() < 3 and thread.is_alive() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert frames_on_channel_1() >= 3, f"the jog never started streaming: {outcome}"
    time.sleep(1.0)
    assert thread.is_alive(), f"the 5 s move ended early: {outcome}"
    mid_move = emulator.target_us(1)
    stopped_at = time.monotonic()
    stop()
    thread.join(30.0)
    assert not thread.is_alive(), "spidercal kept running after the controller went away"
    assert "error" not in outcome, outcome.get("error")
    assert time.monotonic() - stopped_at < 10.0
    assert 876.0 < mid_move < 1498.0, mid_move  # it was on its way (the first frame is 1497.4 µs)
    result = outcome["result"]
    assert "RF.2 at q" not in result.stdout
    assert profile.read_bytes() == before
    assert sorted(p.name for p in profile.parent.iterdir()) == files_before
    # (if the pty closes between a frame's write and its flush, termios.error must not
    # escape as "internal error", exit 1: test_controller_lost_between_write_and_flush)
    # the loss shows on the next byte exchanged: a frame's target, or the liveness check between
    # frames (every 0.25 s) — whichever the race gives, one line that says the controller went
    line = one_error_line(result, path, "lost the controller while")
    assert "sending a target for channel 1" in line or "reading Get Errors" in line, line


@pytest.mark.parametrize("kind", ["maestro", "ssc32"])
def test_controller_lost_between_write_and_flush(pty_servers, closing, kind):
    """The cable comes out after write() but before flush() (tcdrain): still a DeviceError.

    Found as a flaky CLI exit 1 "internal error: error: (5, 'Input/output error')":
    pyserial's flush raises termios.error, which is not an OSError.
    """
    if kind == "maestro":
        path, stop = pty_servers(MaestroEmulator())
        backend = closing(MaestroBackend(path))
    else:
        path, stop = pty_servers(Ssc32Emulator())
        backend = closing(Ssc32Backend(path))
    backend.connect()
    real_write = backend.port.write

    def write_then_unplug(data: bytes) -> int:
        written = real_write(data)  # the bytes left the computer...
        stop()  # ...and then the cable came out
        return written

    backend.port.write = write_then_unplug
    with pytest.raises(DeviceError, match="lost the controller"):
        backend.set_targets({2: 1500.0})


# ---------------------------------------------------------------------------------------
# (4) The port is busy


@pytest.fixture
def held_port(pty_servers):
    """A pty with an emulator behind it, already opened exclusively by someone else."""
    path, _ = pty_servers(MaestroEmulator())
    other = serial.serial_for_url(path, baudrate=115200, timeout=0.2, exclusive=True)
    try:
        yield path
    finally:
        other.close()


@pytest.mark.parametrize("backend_class", [MaestroBackend, Ssc32Backend], ids=["maestro", "ssc32"])
def test_port_busy(held_port, closing, backend_class):
    backend = closing(backend_class(held_port))
    with pytest.raises(DeviceError) as info:
        backend.connect()
    assert str(info.value) == f"{held_port}: port is busy: another program (or another spidercal) has it open"
    assert backend.connected is False


def test_port_busy_then_free(pty_servers, closing):
    path, _ = pty_servers(MaestroEmulator())
    other = serial.serial_for_url(path, baudrate=115200, timeout=0.2, exclusive=True)
    backend = closing(MaestroBackend(path))
    try:
        with pytest.raises(DeviceError, match="port is busy"):
            backend.connect()
    finally:
        other.close()
    assert backend.connect().startswith(f"Pololu Maestro on {path}")  # busy was the only reason


def test_a_connected_backend_holds_the_port_exclusively(pty_servers, closing):
    path, _ = pty_servers(MaestroEmulator())
    closing(MaestroBackend(path)).connect()
    with pytest.raises(serial.SerialException, match="exclusively lock"):
        serial.serial_for_url(path, baudrate=115200, exclusive=True)


def test_cli_port_busy(cli, held_port, profile):
    r = cli(*jog_args(held_port, profile))
    one_error_line(r, f"{held_port}: port is busy")


# ---------------------------------------------------------------------------------------
# (5) The port does not exist


@pytest.mark.parametrize("backend_class", [MaestroBackend, Ssc32Backend], ids=["maestro", "ssc32"])
def test_missing_port(closing, backend_class):
    backend = closing(backend_class(MISSING_PORT))
    with pytest.raises(DeviceError) as info:
        backend.connect()
    assert str(info.value).startswith(f"{MISSING_PORT}: no such port")
    assert "spidercal ports" in str(info.value)


@pytest.mark.parametrize("backend", ["maestro", "ssc32"])
def test_cli_missing_port(cli, profile, backend):
    r = cli(*jog_args(MISSING_PORT, profile, backend))
    one_error_line(r, f"{MISSING_PORT}: no such port")


# ---------------------------------------------------------------------------------------
# (6) An SSC-32 that does not answer VER


def test_ssc32_where_nothing_answers_ver(silent_pty, closing):
    backend = closing(Ssc32Backend(silent_pty, baud=9600))
    started = time.monotonic()
    with pytest.raises(DeviceTimeout) as info:
        backend.connect()
    assert time.monotonic() - started < 3.0
    assert str(info.value) == f"{silent_pty}: no SSC-32 answered VER (9600 baud): got nothing"
    assert isinstance(info.value, DeviceError)
    assert backend.connected is False and backend.port is None


def test_ssc32_where_a_maestro_answers(pty_servers, closing):
    # the wrong controller on the port: a Maestro ignores "VER\r" (it is data without a command)
    path, _ = pty_servers(MaestroEmulator())
    with pytest.raises(DeviceError, match="no SSC-32 answered VER"):
        closing(Ssc32Backend(path)).connect()


def test_cli_ssc32_where_nothing_answers_ver(cli, silent_pty, profile):
    r = cli(*jog_args(silent_pty, profile, "ssc32"))
    one_error_line(r, silent_pty, "no SSC-32 answered VER (9600 baud)")


def test_maestro_with_a_device_number_where_nothing_answers(silent_pty, closing):
    backend = closing(MaestroBackend(silent_pty, device_number=12))
    with pytest.raises(DeviceError) as info:
        backend.connect()
    message = str(info.value)
    assert "(Pololu protocol, device 12, 115200 baud: is 12 the board's device number? Maestro Control Center" in message
    assert "USB Dual Port" in message
