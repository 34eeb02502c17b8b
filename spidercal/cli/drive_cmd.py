"""`spidercal drive` — the crawl steered live: from the keyboard, a command file or a program."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from . import app
from .common import console, profile_option
from .rigopts import refuse_fast_on_metal
from .rigopts import RigOptions, open_rig, with_rig_options

DRIVE_HELP = """\
Drive the robot live: the crawl follows a velocity — from the keyboard, a command file
or another program — keeping on every tick what walk keeps: the centre of mass and the
zero-moment point gait.stability_margin inside the planted feet, every planted foot in
its reach sector, the joints within their limits and speeds, the body's acceleration
and jerk bounded, and no servo asked for more than servo.max_load of its stall torque.
A change of command is taken up at the next touchdown (a stop, a turn or a reversal at
speed, part of the way at a time). When no step keeps all of that, the drive stops
with the servos holding the last tick sent, which kept the robot balanced (exit 1).

Without --input, a live view: ↑/↓ forward and backward, ←/→ sideways, , and . (or a and
d) turn left and right, space stop, + and − the speed step, q stop on four feet and quit.
It shows the command asked and followed, how the body really moves, the margins, the
servos' peak load and the tick time.

--input FILE (or - for standard input) takes JSON Lines, one command a line:
{"t": 1.5, "vx": 0, "vz": 10, "wz": 0} — from t (s since the drive began) the body's
velocity in its own frame: vx cm/s right, vz cm/s forward, wz °/s, + a right turn; a field
left out is 0, and a command holds until the next line. From standard input t may be
left out (the line takes effect when read); no line for 0.5 s slows the robot to a stop,
the next line goes on. The end of the input stops the robot on four feet and ends the
drive. A file is checked whole before anything moves; a bad line is an error naming it.

A command beyond what the crawl can do in its direction is scaled down to what it can
(direction kept) and said once. The robot first stands (neutral stance). --trace writes
every tick as walk's does (JSON Lines, or MCAP for a .mcap file), each frame with the
command followed (cmd) and the tick's compute time (compute_ms); --plot draws the drive
from above. --fast (dry-run and sim) runs without real time. Ctrl-C stops at once: the
servos hold where they are (spidercal stand, spidercal relax).
"""


@app.command("drive", help=DRIVE_HELP)
@with_rig_options
def drive(
    input_: Optional[str] = typer.Option(None, "--input", metavar="FILE", help="JSON Lines commands from FILE, or - "
                                         "for standard input (a program); without it, the keyboard."),
    trace: Optional[Path] = typer.Option(None, "--trace", help="Write every tick as JSON Lines, or MCAP for a FILE ending "
                                         "in .mcap (pip install 'spidercal[ros]')."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Draw the drive from above into a .png or .svg (needs matplotlib)."),
    fast: bool = typer.Option(False, "--fast", help="dry-run and sim: no real-time pacing."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    from ..errors import Refused

    keyboard = input_ is None
    script = _check_before_moving(input_, trace, plot, fast, rig_options)
    from ..calibration import load_for_motion

    p = load_for_motion(profile)
    out = console()
    from ..robot import Robot

    robot = Robot(p)
    realtime = not fast
    engine = _engine(p, robot, realtime)
    rig = open_rig(p, rig_options, realtime=realtime)
    result = None
    sent: list = []  # every tick sent so far: what a trace holds when the drive is cut short
    try:
        with rig:
            from .bringup_cmd import stand_up

            stand_up(rig, robot.neutral.q, out)
            if keyboard:
                result = _keyboard(rig, engine, out, realtime, sent)
            else:
                result = _from_input(rig, engine, out, realtime, script, sent)
            report = None
            if result.ticks:
                report = rig.backend.report(expected=tuple(float(v) for v in result.ticks[-1].body))
    except (KeyboardInterrupt, Refused) as why:
        ticks = result.ticks if result is not None else sent
        _write_outputs(p, ticks, trace, plot, out, quiet=True)
        raise stopped("drive", ticks, why, "before it moved") from None
    finally:
        close = getattr(engine, "close", None)  # (LiveDrive's process; the in-process engine has none)
        if close is not None:
            close()
    _write_outputs(p, result.ticks, trace, plot, out)
    out.print(_summary(result, rig.identity), soft_wrap=True)
    if report is not None:
        for line in report.lines():
            out.print(f"sim: {line}", soft_wrap=True)


def _check_before_moving(input_, trace, plot, fast: bool, rig_options):
    """Every option refused before the profile is read; a command file read and checked whole
    (its commands, or None for the keyboard or standard input)."""
    from ..errors import BadInput
    from ..gait import commands as cmds
    from ..gait.trace import is_mcap
    from .common import output_path

    if fast:
        refuse_fast_on_metal(rig_options.backend)
    if plot is not None and plot.suffix.lower() not in (".png", ".svg"):
        raise BadInput(f"--plot: {plot.name}: write a .png or an .svg")
    for where, option in ((trace, "--trace"), (plot, "--plot")):
        if where is not None:
            output_path(where, option)
    if trace is not None and is_mcap(trace):
        from ..gait.mcap_trace import require

        require("--trace")
    if input_ is None and not (sys.stdin.isatty() and sys.stdout.isatty()):
        raise BadInput("drive: the live view needs a terminal; give --input FILE (or --input - to read commands "
                       "from standard input)")
    if input_ is not None and input_ != "-":
        return cmds.read_file(Path(input_))  # every line checked before anything moves
    return None


def _engine(p, robot, realtime: bool):
    """The engine: in a process of its own, a step ahead of the servos, in real time
    (:class:`~spidercal.gait.live.LiveDrive`); in this process without it."""
    if realtime:
        from ..gait.live import LiveDrive

        return LiveDrive(p, robot)
    from ..gait.drive import Drive

    return Drive(p, robot)


def _from_input(rig, engine, out, realtime: bool, script, sent: list):
    """Drive from a checked command file (``script``) or from standard input, saying what it does."""
    from ..driving import Fixed, Stream, run_drive
    from ..gait import commands as cmds

    if script is not None:
        _say_first(out, engine, script[0])
        source = Fixed(cmds.Script(script))
    else:
        source = Stream(cmds.StreamReader(getattr(sys.stdin, "buffer", sys.stdin), time.monotonic))
    out.print(f"drive: standing on {rig.identity}; driving (Ctrl-C stops at once)", soft_wrap=True)
    out.file.flush()
    return run_drive(rig, engine, source, realtime=realtime, on_tick=lambda tick, eng: sent.append(tick),
                     say=lambda text: out.print(f"drive: {text}", soft_wrap=True))


def stopped(what: str, ticks: list, why: BaseException, before: str) -> Exception:
    """What a live drive (or a walk on its engine) says when it stops short: Ctrl-C
    (:class:`~spidercal.errors.Interrupted`) or a step nothing could make (``why``, a Refused)."""
    from ..errors import Interrupted, Refused

    if isinstance(why, KeyboardInterrupt):
        where = f"at {ticks[-1].t:.2f} s ({ticks[-1].phase})" if ticks else before
        return Interrupted(f"{what} stopped {where}; the servos hold where they are, powered, and the robot may stand "
                           "on three legs: `spidercal stand` puts it on four, `spidercal relax` turns them off")
    at = f" at {ticks[-1].t:.2f} s" if ticks else ""
    return Refused(f"{what} stopped{at}: {why}; the servos hold the last tick sent (it kept the robot balanced)")


def _say_first(out, engine, first) -> None:
    """The plan of the first steps: the gait the first command takes, and how fast it can go."""
    gait = engine.envelope.gait(first.velocity if any(first.velocity) else (0.0, 1.0, 0.0))
    followed, clipped = engine.envelope.clip(first.velocity)
    rate = float(engine.robot.rate)
    out.print(f"drive: first command vx {first.vx:g} vz {first.vz:g} cm/s, wz {math.degrees(first.wz):g}°/s from "
              f"{first.t:g} s; the crawl swings {' '.join(gait.order)}, {max(gait.swing) / rate:.2f} s a swing, a "
              f"cycle of {gait.cycle / rate:.2f} s" + (f"; following vx {followed[0]:.1f} vz {followed[1]:.1f} cm/s, wz "
                                                        f"{math.degrees(followed[2]):.1f}°/s (its top that way)" if clipped else ""),
              soft_wrap=True)


def _keyboard(rig, engine, out, realtime: bool, sent: list):
    from ..driving import run_drive
    from .drive_view import DriveState, KeyboardSource, ScreenWriter, TerminalKeys, build_view

    state = DriveState(identity=rig.identity)
    with TerminalKeys(sys.stdin.fileno()) as keys, ScreenWriter(out) as screen:
        source = KeyboardSource(state, keys)

        def on_tick(tick, eng) -> None:
            sent.append(tick)
            state.observe(tick, eng)
            screen.show(build_view(state), time.monotonic())

        def say(text: str) -> None:
            state.message = text

        result = run_drive(rig, engine, source, realtime=realtime, on_tick=on_tick, say=say, stop=lambda: state.quit)
        screen.show(build_view(state), time.monotonic(), force=True)
    return result


def _write_outputs(profile, ticks, trace, plot, out, quiet: bool = False) -> None:
    if not ticks:
        return
    from ..gait.walk import drive_walk
    from .common import write_walk_files

    write_walk_files(profile, drive_walk(profile, ticks), trace, plot, mode="drive")
    if not quiet:
        for what, path in (("trace", trace), ("plot", plot)):
            if path is not None:
                out.print(f"drive: {what} in {path}")


def _summary(result, identity: str) -> str:
    import numpy as np

    ticks = result.ticks
    if not ticks:
        return "drive: nothing driven"
    b0, b1 = ticks[0].body, ticks[-1].body
    net = float(np.hypot(*(b1[:2] - b0[:2])))
    turned = math.degrees(float(b1[2] - b0[2]))
    three = [t.margin for t in ticks if np.count_nonzero(t.planted) == 3]
    zm = min(t.zmp_margin for t in ticks)
    compute = np.array([t.compute_ms for t in ticks])
    parts = [f"moved {net:.1f} cm and turned {turned:+.1f}° in {result.duration:.2f} s ({result.how})",
             f"stands at x {b1[0]:+.1f} z {b1[1]:+.1f} cm, yaw {math.degrees(float(b1[2])):+.1f}° on {identity}",
             "margins: CoM " + (f"{min(three):.2f}" if three else "—") + f" cm, ZMP {zm:.2f} cm",
             f"servos up to {max(float(t.load.max()) for t in ticks):.0%} of stall",
             f"tick compute p99 {np.percentile(compute, 99):.2f} ms"]
    if result.late:
        parts.append(f"{result.late} tick(s) late (up to {result.worst_late_ms:.0f} ms)")
    return "drive: " + "; ".join(parts)
