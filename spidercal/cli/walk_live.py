"""`spidercal walk --engine drive`: the relative move made by the live engine, a step ahead of the servos.

The crawl (``--engine crawl``, the default) plans the whole walk before anything moves. The
drive engine (:mod:`spidercal.gait.drive`) plans a step at a time, so the robot moves
within a step's planning of the command, whatever the distance: it steers the way, then
the turn, each to rest on its end (:mod:`spidercal.gait.goal`). The trace and the plot are
written after the walk — there is no plan before it.
"""

from __future__ import annotations

import json
import math

import typer

from .bringup_cmd import stand_up
from .rigopts import open_rig

MISSED, MISSED_DEG = 0.5, 0.5  # cm, °: a walk that ends further than this from its goal did not do what it was asked


def check_options(order: str, sag: bool, animate) -> None:
    """What the drive engine cannot do, before anything is read or connected."""
    from ..errors import BadInput

    if order != "auto":
        raise BadInput("--order: the drive engine takes each direction's own swing order; leave --order out, or "
                       "give --engine crawl")
    if not sag:
        raise BadInput("--no-sag: the drive engine always aims the loaded servos past their sag; give --engine crawl")
    if animate is not None:
        raise BadInput("--animate: the animation is made from the whole plan before the walk, which the drive "
                       "engine does not have; give --engine crawl (or --plot, written after the walk)")


def walk_live(p, command, rig_options, fast: bool, trace, plot, as_json: bool, out) -> None:
    """Stand, then walk ``command`` (dx, dz cm, phi rad) on the rig with the drive engine."""
    from ..driving import Errand, run_drive
    from ..errors import Refused
    from ..gait.drive import Drive
    from ..gait.walk import drive_order
    from ..robot import Robot

    robot = Robot(p)
    rig = open_rig(p, rig_options, realtime=not fast)
    if fast:
        engine = Drive(p, robot)
    else:
        from ..gait.live import LiveDrive

        engine = LiveDrive(p, robot)
    engine.go(*command)  # planned while the robot stands up: its first steps are ready when it has
    result, sent, report = None, [], None
    order = drive_order(engine.envelope, command)
    try:
        with rig:
            stand_up(rig, robot.neutral.q, out, say=not as_json)
            if not as_json:
                out.print(f"walk: standing on {rig.identity}; walking on the drive engine, a step at a time "
                          "(Ctrl-C stops at once)", soft_wrap=True)
                out.file.flush()
            result = run_drive(rig, engine, Errand(engine), realtime=not fast,
                               on_tick=lambda tick, eng: sent.append(tick))
            if result.ticks:
                report = rig.backend.report(expected=tuple(float(v) for v in result.ticks[-1].body))
    except (KeyboardInterrupt, Refused) as why:
        from .drive_cmd import stopped

        _outputs(p, sent, command, order, trace, plot)
        raise stopped("walk", sent, why, "before its first step (while standing up)") from None
    finally:
        close = getattr(engine, "close", None)
        if close is not None:
            close()
    w = _outputs(p, result.ticks, command, order, trace, plot)
    if w is None:
        out.print("nothing to walk")
        return
    end = w.final_pose
    goal = command  # the robot stood with its body frame on the world's origin
    off, off_deg = math.hypot(end[0] - goal[0], end[1] - goal[1]), abs(math.degrees(end[2] - goal[2]))
    if as_json:
        doc = {"spidercal_walk": 1, "profile": p.name, "plan": None,
               "result": {"backend": rig_options.backend, "identity": rig.identity, "engine": "drive",
                          "summary": w.summary(), "late": result.late, "off_goal_cm": off, "off_goal_deg": off_deg,
                          "sim": None if report is None else report.as_dict()}}
        typer.echo(json.dumps(doc, indent=1))
        _missed(off, off_deg)
        return
    s = w.summary()
    out.print(f"walked {w.distance:.2f} cm and {math.degrees(command[2]):+.1f}° in {w.duration:.2f} s "
              f"({w.speed:.2f} cm/s, {s['turn_rate_deg']:.1f}°/s); body at x {end[0]:+.2f} z {end[1]:+.2f} cm, "
              f"yaw {math.degrees(end[2]):+.1f}° on {rig.identity}"
              + f", {off:.2f} cm and {off_deg:.2f}° off the goal"
              + f"; margins CoM {s['min_margin'] or 0:.2f} cm, ZMP {s['min_zmp_margin']:.2f} cm; servos up to "
              f"{s['max_torque_share']:.0%} of stall" + (f"; {result.late} tick(s) late" if result.late else "")
              + (f"; trace in {trace}" if trace else "") + (f"; plot in {plot}" if plot else ""), soft_wrap=True)
    if report is not None:
        for line in report.lines():
            out.print(f"sim: {line}", soft_wrap=True)
    _missed(off, off_deg)


def _missed(off: float, off_deg: float) -> None:
    """A walk that ended off its goal did not do what it was asked: exit 1, saying so."""
    from ..errors import Refused

    if off > MISSED or off_deg > MISSED_DEG:
        raise Refused(f"walk ended {off:.2f} cm and {off_deg:.2f}° off its goal: the drive engine could not bring "
                      "the body to rest there (it stands balanced, on four feet); --engine crawl plans the whole "
                      "walk before it moves")


def _outputs(p, ticks, command, order, trace, plot):
    """The walk as far as it went, its trace and its plot (None: nothing moved)."""
    if not ticks:
        return None
    from ..gait.walk import as_walk
    from .common import write_walk_files

    w = as_walk(p, ticks, command, order)
    write_walk_files(p, w, trace, plot)
    return w
