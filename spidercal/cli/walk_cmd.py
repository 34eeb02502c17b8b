"""`spidercal walk --dx --dz --phi` — plan the crawl, show it, walk it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import typer

from . import app
from .bringup_cmd import stand_up
from .common import angle, console, length, profile_option, write_walk_files
from .rigopts import refuse_fast_on_metal
from ..units import count
from .common import NUMBERS
from .rigopts import RigOptions, open_rig, with_rig_options

WALK_HELP = """\
Walk: a relative move (--dx right, --dz forward, in cm) and turn (--phi, degrees,
+ = right turn) in the body frame at the start, as a crawl that holds up in physics.

The crawl (--gait crawl, the default and the only gait) keeps the body moving
while the legs swing: its footholds and the body's path are solved together so
that on every tick the centre of mass and the zero-moment point stay
gait.stability_margin inside the planted feet, every planted foot stays in its
reach sector, the body's and the joints' speed, acceleration and jerk stay
within the profile's limits, and no servo is asked for more than servo.max_load
of its stall torque (a walk that would is refused, naming the servo and the
phase). (--gait static, the first generation, was retired:
it balanced only the trunk's centre of mass and slid its feet.)

The plan is printed first (steps, swing order, expected duration and speed,
the smallest CoM and ZMP margins, how hard the servos work); nothing moves if
it cannot be walked. Loaded servos give a little (torque / servo.stiffness):
each is told to aim past its planned angle by that much, so that the legs
reach the plan (--no-sag sends the plan as it is); the feet roll on their
round tips (body.foot_radius).
--plan prints it and exits; --json prints it (and, after a walk, the result)
as JSON. Values may carry units: 20cm, 0.2m, 15deg, 0.3rad. Turns up to ±360°
in one command. The robot first stands (neutral stance), then walks, and ends
standing at the target. With --backend sim the walk runs in a physics
simulator (pip install 'spidercal[sim]') and its report follows: tilt, how far
planted feet slid, where the robot really ended.

--trace writes every tick: JSON Lines (the README's Walking section), or, when the file ends in
.mcap, ROS 2 messages (/joint_states, /tf, /spidercal/support) in MCAP, which
Foxglove opens and ros2 bag play plays (spidercal trace convert turns a JSON
Lines trace into one).

--plot draws the walk from above: the footholds numbered by step, the support
triangle of the tightest lift, the centre of mass coloured by its margin, the
reach sectors at the start and the end. --animate shows the legs moving, tick
by tick at about 15 frames a second, from above and from the side (.gif; .mp4
needs ffmpeg). Both are written before the robot moves.

--pose takes the thesis's ROS command instead: position in metres along ROS x
(forward) and y (left), the heading from the whole quaternion (REP-103).

--engine drive walks on the live engine instead (spidercal drive's), a step at a
time, so the robot moves at once however long the walk: the way first, the heading
held, then the turn, each slowing onto its end; it ends at rest on the goal in the
neutral stance, or says how far off it stopped (exit 1). Every tick keeps what the
crawl keeps; where no step can (a servo near its load cap), it stops part-way,
balanced on four feet (exit 1) — the crawl would have refused before moving. It is
slower than the crawl on most moves; it takes no --order, --no-sag or --animate, and
--trace and --plot are written after the walk.
"""

@app.command("walk", help=WALK_HELP, **NUMBERS)
@with_rig_options
def walk(
    dx: str = typer.Option("0", "--dx", help="Move to the right, cm (or 0.2m, 50mm)."),
    dz: str = typer.Option("0", "--dz", help="Move forward, cm."),
    phi: str = typer.Option("0", "--phi", help="Turn, degrees (or 0.5rad); + turns right; at most ±360."),
    pose: Optional[str] = typer.Option(
        None, "--pose", help="Instead of --dx/--dz/--phi: a geometry_msgs/Pose as rostopic pub takes it "
        "('position: {x: 0.2, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0.38, w: 0.92}'; ROS axes, metres)."
    ),
    gait: str = typer.Option("crawl", "--gait", help="crawl (continuous, ZMP-stable; the default and the only one: "
                              "static, the first generation, was retired)."),
    order: str = typer.Option("auto", "--order", help="Swing order: auto (the fastest for the direction), thesis (the thesis's rule: the leg the move heads toward, then its diagonal), or four legs, e.g. RF,LB,LF,RB."),
    plan_only: bool = typer.Option(False, "--plan", help="Print the plan and exit: nothing connects, nothing moves."),
    as_json: bool = typer.Option(False, "--json", help="Print the plan (and the walk's result) as JSON."),
    sag: bool = typer.Option(True, "--sag/--no-sag", help="Aim each loaded servo past its planned angle by what it "
                             "gives under the load (torque / servo.stiffness), so the legs reach the plan "
                             "(the default); --no-sag sends the plan as it is."),
    trace: Optional[Path] = typer.Option(None, "--trace", help="Write every control tick as JSON Lines (the README's Walking section), or, "
                                         "for a FILE ending in .mcap, as ROS 2 messages in MCAP for Foxglove and "
                                         "ros2 bag play (pip install 'spidercal[ros]')."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Draw the walk from above into a .png or .svg (needs matplotlib)."),
    animate: Optional[Path] = typer.Option(None, "--animate", help="Animate the legs moving (top and side view) into a "
                                           ".gif, or an .mp4 with ffmpeg (needs matplotlib)."),
    fast: bool = typer.Option(False, "--fast", help="dry-run and sim: no real-time pacing."),
    engine: str = typer.Option("crawl", "--engine", help="crawl: the whole walk planned, then walked (the default); "
                                "drive: the live engine, moving at once, a step at a time (trace and plot after the walk)."),
    profile: Optional[str] = profile_option(),
    rig_options: RigOptions = RigOptions(),
) -> None:
    x, z, turn = _the_move(dx, dz, phi, pose)
    _check_before_planning(gait, engine, order, sag, fast, rig_options, trace, plot, animate)
    from ..calibration import load_for_motion
    from ..gait.walk import plan_walk

    p = load_for_motion(profile)
    out = console()
    if engine == "drive" and not plan_only:
        from .walk_live import walk_live

        return walk_live(p, (x, z, turn), rig_options, fast, trace, plot, as_json, out)
    w = plan_walk(p, x, z, turn, gait=gait, order=None if order == "auto" else order, sag=sag, engine=engine)
    summary = w.summary()
    if as_json and plan_only:
        doc = {"spidercal_walk": 1, "profile": p.name, "plan": summary, "footfalls": _footfalls(w)}
        typer.echo(json.dumps(doc, indent=1))
        return
    if not as_json:
        out.print(_plan_line(w, p), soft_wrap=True)
        out.file.flush()  # the plan shows before the walk, through a pipe (| tee) too
    if plan_only:
        _print_footfalls(out, w)
        return
    write_walk_files(p, w, trace, plot)
    if animate is not None and len(w.ticks.t):
        from ..gait.animate import animate_walk

        animate_walk(animate, p, w)
    if not len(w.ticks.t):
        if as_json:
            typer.echo(json.dumps({"spidercal_walk": 1, "profile": p.name, "plan": summary, "result": None}, indent=1))
        else:
            out.print("nothing to walk" + (f"; {animate} not written: nothing moves" if animate is not None else ""))
        return
    rig, report = _walk_on_the_rig(p, w, rig_options, fast, as_json, out)
    if as_json:
        doc = {"spidercal_walk": 1, "profile": p.name, "plan": summary,
               "result": {"backend": rig_options.backend, "identity": rig.identity, "duration": w.duration,
                          "sim": None if report is None else report.as_dict()}}
        typer.echo(json.dumps(doc, indent=1))
        return
    _say_walked(out, w, turn, rig, report, trace, plot, animate)


def _the_move(dx: str, dz: str, phi: str, pose: Optional[str]) -> tuple[float, float, float]:
    """(x cm, z cm, turn rad) from --dx/--dz/--phi or --pose, checked (:func:`~spidercal.gait.walk.check_move`)."""
    from ..errors import BadInput
    from ..gait.walk import check_move

    if pose is not None:
        from ..gait.pose import parse_pose

        if (dx, dz, phi) != ("0", "0", "0"):
            raise BadInput("--pose: give either --pose or --dx/--dz/--phi, not both")
        command = parse_pose(pose)
        x, z, turn = command.dx, command.dz, command.phi
    else:
        x, z = length(dx, "--dx"), length(dz, "--dz")
        turn = angle(phi, "--phi", default_unit="deg")
    check_move(x, z, turn)
    return x, z, turn


def _check_before_planning(gait, engine, order, sag, fast, rig_options, trace, plot, animate) -> None:
    """Every option that can be wrong, refused before the profile is read or anything planned:
    nobody waits to learn the folder is missing."""
    from ..errors import BadInput
    from ..gait.trace import is_mcap
    from ..gait.walk import check_gait
    from .common import output_path

    if fast:
        refuse_fast_on_metal(rig_options.backend)
    if plot is not None and plot.suffix.lower() not in (".png", ".svg"):
        raise BadInput(f"--plot: {plot.name}: write a .png or an .svg")
    check_gait(gait, engine)
    if engine == "drive":
        from .walk_live import check_options

        check_options(order, sag, animate)
    if animate is not None:
        from ..gait.animate import check_animation_path

        check_animation_path(animate)
    for where, option in ((trace, "--trace"), (plot, "--plot"), (animate, "--animate")):
        if where is not None:
            output_path(where, option)
    if trace is not None and is_mcap(trace):
        from ..gait.mcap_trace import require

        require("--trace")  # the mcap packages, before planning too


def _walk_on_the_rig(p, w, rig_options, fast: bool, as_json: bool, out):
    """Stand up, stream the walk's ticks (a progress bar on a terminal), and the simulator's
    report where there is one: (rig, report). Ctrl-C: :class:`Interrupted` saying where."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ..errors import Interrupted
    from ..gait.ticks import stance_q

    ticks = w.ticks
    rig = open_rig(p, rig_options, realtime=not fast)
    sent = [-1]  # the last tick sent, for a Ctrl-C's message
    try:
        with rig:
            stand_up(rig, stance_q(p), out, say=not as_json)
            with Progress(TextColumn("{task.description:<22}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                          TimeElapsedColumn(), console=out, transient=True, disable=not out.is_terminal or as_json) as bar:
                task = bar.add_task("walking", total=len(ticks.t))

                def advance(k: int) -> None:
                    sent[0] = k
                    bar.update(task, completed=k + 1, description=ticks.phase[k])

                rig.stream(ticks.q, progress=advance)
            report = rig.backend.report(expected=w.final_pose)
    except KeyboardInterrupt:
        raise Interrupted(_stopped_where(w, sent[0])) from None
    return rig, report


def _say_walked(out, w, turn: float, rig, report, trace, plot, animate) -> None:
    end = w.final_pose
    out.print(
        f"walked {w.distance:.2f} cm and {math.degrees(turn):+.1f}° in {w.duration:.2f} s "
        f"({w.speed:.2f} cm/s, {math.degrees(w.turn_rate):.1f}°/s); body at x {end[0]:+.2f} z {end[1]:+.2f} cm, "
        f"yaw {math.degrees(end[2]):+.1f}° on {rig.identity}" + (f"; trace in {trace}" if trace else "")
        + (f"; plot in {plot}" if plot else "") + (f"; animation in {animate}" if animate else ""),
        soft_wrap=True,
    )
    if report is not None:
        for line in report.lines():
            out.print(f"sim: {line}", soft_wrap=True)
    if rig.slips:
        console(stderr=True).print(f"spidercal: note: {rig.slips} frame(s) left late, the motion slipping (never "
                                   "caught up in a burst): the machine was busy, or the controller answered slowly",
                                   soft_wrap=True, highlight=False)


def _stopped_where(w, k: int) -> str:
    """Where a walk stopped, for the Ctrl-C line: the tick, its time and phase, and what to do."""
    ticks = w.ticks
    if k < 0:
        where = "walk stopped before its first step (while standing up)"
    else:
        where = (f"walk stopped at {float(ticks.t[k]):.2f} s of {w.duration:.2f} s (tick {k + 1} of {len(ticks.t)}, "
                 f"{ticks.phase[k]})")
    return (where + "; the servos hold where they are, powered, and the robot may stand on three legs: "
            "`spidercal stand` puts it on four, `spidercal relax` turns them off")


def _plan_line(w, p) -> str:
    s = w.summary()
    parts = [f"plan: {w.gait} gait" + (f" on the {w.engine} engine" if w.engine != "crawl" else "")
             + f", {count(w.steps, 'step')}, swing order {' '.join(w.order)}"]
    if w.swing is not None:
        parts.append(f"swing {w.swing:.2f} s, cycle {w.cycle:.2f} s")
    parts.append(f"{s['ticks']} ticks at {float(p.gait.rate_hz):g} Hz, expected {w.duration:.2f} s "
                 f"({w.speed:.2f} cm/s, {s['turn_rate_deg']:.1f}°/s)")
    need = float(p.gait.stability_margin)
    m, zm = s["min_margin"], s["min_zmp_margin"]
    parts.append("margins: CoM " + ("—" if m is None else f"{m:.2f} cm") + ", ZMP "
                 + ("—" if zm is None else f"{zm:.2f} cm") + f" (required {need:g})")
    if s["max_body_accel"] is not None:
        parts.append(f"body up to {s['max_body_accel'] / 100:.2f} m/s²")
    if s["max_torque_share"] is not None:
        part = f"servos up to {s['max_torque_share']:.0%} of their stall torque"
        part += (f", aimed up to {s['max_sag']:.3f} rad past the plan for their sag" if s["max_sag"]
                 else ", sent as planned (--no-sag)")
        parts.append(part)
    parts.append(f"planned in {w.plan_seconds:.1f} s")
    return "; ".join(parts)


def _footfalls(w) -> list[dict]:
    return [{"step": f.step, "leg": f.leg, "lift": f.lift, "land": f.land,
             "from": [float(v) for v in f.start], "to": [float(v) for v in f.end]} for f in w.footfalls]


def _print_footfalls(out, w) -> None:
    from rich.table import Table

    table = Table(box=None, pad_edge=False, show_edge=False, padding=(0, 2, 0, 0))
    for col in ("step", "leg", "lifts at", "lands at", "from (x, z) cm", "to (x, z) cm"):
        table.add_column(col, justify="right" if col not in ("leg",) else "left")
    for f in w.footfalls:
        table.add_row(str(f.step), f.leg, f"{f.lift:.2f} s", f"{f.land:.2f} s", f"({f.start[0]:+.1f}, {f.start[1]:+.1f})",
                      f"({f.end[0]:+.1f}, {f.end[1]:+.1f})")
    out.print(table)
