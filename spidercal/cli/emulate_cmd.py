"""`spidercal emulate maestro|ssc32` — a virtual servo controller on a pseudo-terminal.

Each controller is its own command with only its own options: ``emulate ssc32 --help``
shows what an SSC-32 can be told, and a Maestro option given to it (``--channels 12``)
is refused (exit 2) rather than ignored.
"""

from __future__ import annotations

import functools
import inspect
import sys
from pathlib import Path
from typing import List, Optional

import typer

from . import app
from .common import console, output_path

emulate_app = typer.Typer(
    help="A virtual servo controller on a pseudo-terminal: prints its device path and serves until Ctrl-C. "
    "Rehearse bring-up with it: spidercal emulate maestro, then --backend maestro --port PATH.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(emulate_app, name="emulate")

ECHO_HELP = "Fault: the port sends back every byte it receives, before any answer."
DROP_HELP = "Fault: the line loses every N-th byte it carries to the controller."
LOG_HELP = "Write every decoded command to this file."
DELAY_HELP = "Fault: every answer leaves MS milliseconds after its question (a busy controller, a slow hub)."

#: the Maestro's own options, which an SSC-32 refuses: (parameter, option, takes a value)
MAESTRO_ONLY = (
    ("channels", "--channels", True),
    ("device_number", "--device-number", True),
    ("min_us", "--min-us", True),
    ("max_us", "--max-us", True),
    ("serial_mode", "--serial-mode", True),
    ("crc", "--crc", False),
    ("serial_timeout", "--serial-timeout", True),
    ("lie_position", "--lie-position", True),
    ("freeze_after", "--freeze-after", True),
)
#: why the SSC-32 has no such setting, where it is not obvious
SSC32_HAS = {"--channels": "an SSC-32 has 32 channels", "--min-us": "an SSC-32 gives 500–2500 µs",
             "--max-us": "an SSC-32 gives 500–2500 µs"}


MAESTRO_EXAMPLES = """Examples:
spidercal emulate maestro                   # prints /dev/pts/N; Ctrl-C stops it
spidercal emulate maestro --channels 18 --device-number 12
spidercal emulate maestro --lie-position 0:2150 --log maestro.log"""

SSC32_EXAMPLES = """Examples:
spidercal emulate ssc32                     # prints /dev/pts/N; Ctrl-C stops it
spidercal emulate ssc32 --drop-every 50 --log ssc32.log
spidercal emulate ssc32 --reply-delay 150       # a controller that answers 150 ms late"""


@emulate_app.command("maestro", epilog=MAESTRO_EXAMPLES)
def maestro(
    channels: int = typer.Option(12, "--channels", help="12, 18 or 24 (Mini Maestro), or 6 (Micro)."),
    device_number: int = typer.Option(12, "--device-number", help="Its Pololu-protocol device number."),
    min_us: float = typer.Option(992.0, "--min-us", help="Channel minimum, µs (factory 992)."),
    max_us: float = typer.Option(2000.0, "--max-us", help="Channel maximum, µs (factory 2000)."),
    serial_mode: str = typer.Option("usb-dual-port", "--serial-mode", help="usb-dual-port, usb-chained, or the factory uart-detect-baud (which ignores the USB command port)."),
    crc: bool = typer.Option(False, "--crc", help="Every command must end with its CRC-7 byte."),
    serial_timeout: float = typer.Option(0.0, "--serial-timeout", help="Seconds without a command before a timeout error (0: none)."),
    lie_position: Optional[List[str]] = typer.Option(None, "--lie-position", metavar="CH:US[:N]", help="Fault: Get Position on channel CH answers US µs, N times (default 1; 0 = always)."),
    freeze_after: Optional[float] = typer.Option(None, "--freeze-after", metavar="S", help="Fault: it stops reading S seconds after the first byte (a hung controller)."),
    echo: bool = typer.Option(False, "--echo", help=ECHO_HELP),
    drop_every: Optional[int] = typer.Option(None, "--drop-every", metavar="N", help=DROP_HELP),
    reply_delay: float = typer.Option(0.0, "--reply-delay", metavar="MS", help=DELAY_HELP),
    log: Optional[Path] = typer.Option(None, "--log", help=LOG_HELP),
) -> None:
    """A virtual Pololu Maestro on a pseudo-terminal. It behaves as a real one does (speed 0
    jumps, acceleration ramps, any error sends the servos home, serial modes, CRC, serial
    timeout); the fault options make it lie, hang or echo, to see what spidercal does then.
    Connect with --backend maestro --port PATH."""
    from ..backends import emulators
    from ..errors import BadInput

    lies = {}
    for text in lie_position or []:
        parts = text.split(":")
        try:
            if len(parts) not in (2, 3):
                raise ValueError
            lies[int(parts[0])] = (float(parts[1]), int(parts[2]) if len(parts) == 3 else 1)
        except ValueError:
            raise BadInput(f"--lie-position: {text!r} is not CH:US or CH:US:N (e.g. 0:2150)") from None
    if channels not in (6, 12, 18, 24):
        raise BadInput(f"--channels: a Maestro has 6, 12, 18 or 24 channels, not {channels}")

    def build(write_log):
        try:
            return emulators.MaestroEmulator(channels=channels, device_number=device_number, log=write_log, min_us=min_us,
                                             max_us=max_us, serial_mode=serial_mode, crc=crc, serial_timeout=serial_timeout,
                                             lie_position=lies, freeze_after=freeze_after)
        except ValueError as exc:
            raise BadInput(f"emulate maestro: {exc}") from None

    _serve("maestro", "a Pololu Maestro", build, echo, drop_every, log, reply_delay)


def refuses_maestro_options(command):
    """Give ``command`` hidden Maestro options that refuse (exit 2) to be given, saying
    whose they are: better than click's bare "no such option"."""
    signature = inspect.signature(command)
    hidden = [
        inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY,
                          annotation=Optional[List[str]] if takes_value else bool,
                          default=typer.Option(None if takes_value else False, flag, hidden=True))
        for name, flag, takes_value in MAESTRO_ONLY
    ]

    @functools.wraps(command)
    def run(**kwargs):
        from ..errors import BadInput

        for name, flag, takes_value in MAESTRO_ONLY:
            value = kwargs.pop(name)
            if value:
                why = f"; {SSC32_HAS[flag]}" if flag in SSC32_HAS else ""
                raise BadInput(f"{flag}: emulate ssc32 does not take it, it is a Maestro option "
                               f"(spidercal emulate maestro --help){why}")
        return command(**kwargs)

    run.__signature__ = signature.replace(parameters=[*signature.parameters.values(), *hidden])
    run.__annotations__ = {**command.__annotations__, **{p.name: p.annotation for p in hidden}}
    return run


@emulate_app.command("ssc32", epilog=SSC32_EXAMPLES)
@refuses_maestro_options
def ssc32(
    echo: bool = typer.Option(False, "--echo", help=ECHO_HELP),
    drop_every: Optional[int] = typer.Option(None, "--drop-every", metavar="N", help=DROP_HELP),
    reply_delay: float = typer.Option(0.0, "--reply-delay", metavar="MS", help=DELAY_HELP),
    log: Optional[Path] = typer.Option(None, "--log", help=LOG_HELP),
) -> None:
    """A virtual Lynxmotion SSC-32 on a pseudo-terminal. 32 channels, 500–2500 µs, group
    moves, Q and QP, VER; --echo and --drop-every make the line misbehave. Connect with
    --backend ssc32 --port PATH."""
    from ..backends import emulators

    _serve("ssc32", "an SSC-32", lambda write_log: emulators.Ssc32Emulator(log=write_log), echo, drop_every, log,
           reply_delay)


def _serve(kind: str, name: str, build, echo: bool, drop_every: Optional[int], log: Optional[Path],
           reply_delay: float = 0.0) -> None:
    """Build the emulator (``build(write_log)``), wrap it in the line's faults, serve it on a
    pty until Ctrl-C."""
    import threading
    import time as _time

    from ..backends import emulators
    from ..errors import BadInput

    if drop_every is not None and drop_every < 2:
        raise BadInput(f"--drop-every: must be 2 or more, got {drop_every}")
    if not (0 <= reply_delay <= 10_000):  # (NaN fails this too)
        raise BadInput(f"--reply-delay: must be 0–10000 ms, got {reply_delay:g}")
    if log is not None:
        output_path(log, "--log")
    try:
        log_file = open(log, "a", encoding="utf-8") if log else None
    except OSError as exc:
        raise BadInput(f"--log: cannot write {log} ({exc.strerror or exc})") from None

    def write_log(text: str) -> None:
        if log_file:
            log_file.write(f"{_time.strftime('%H:%M:%S')} {text}\n")
            log_file.flush()

    try:
        emu = build(write_log)
        if drop_every is not None:
            emu = emulators.Lossy(emu, drop_every)
        if echo:
            emu = emulators.Echo(emu)
        if reply_delay:
            emu = emulators.Slow(emu, reply_delay / 1000.0)
        out = console()

        def ready(path: str) -> None:
            out.print(f"{path}", soft_wrap=True)
            out.print(f"emulating {name} on {path}; connect with: --backend {kind} --port {path}  (Ctrl-C stops)",
                      style="dim", soft_wrap=True)
            sys.stdout.flush()

        emulators.serve_pty(emu, ready, threading.Event())
    finally:
        if log_file:
            log_file.close()
