"""`spidercal walk --dx --dz --phi` — plan the crawl, show it, walk it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from . import app
from .bringup_cmd import backend_option, baud_option, device_option, load_for_motion, open_rig, port_option, state_option
from .common import angle, console, length, profile_option

WALK_HELP = """\
Walk: a relative move (--dx right, --dz forward, in cm) and turn (--phi, degrees,
+ = right turn) in the body frame at the start, as a statically stable crawl.

The plan is printed first (steps, step length, turn per step, swing order,
expected duration, minimum stability margin); nothing moves if it cannot be
walked. Values may carry units: 20cm, 0.2m, 15deg, 0.3rad. The robot first
stands (neutral stance), then walks, and ends standing at the target.

--pose takes the thesis's ROS command instead: position in metres along ROS x
(forward) and y (left), the heading from the whole quaternion (REP-103).
"""

_NUMBERS = {"ignore_unknown_options": True, "help_option_names": ["-h", "--help"]}


@app.command("walk", help=WALK_HELP, context_settings=_NUMBERS)
def walk(
    dx: str = typer.Option("0", "--dx", help="Move to the right, cm (or 0.2m, 50mm)."),
    dz: str = typer.Option("0", "--dz", help="Move forward, cm."),
    phi: str = typer.Option("0", "--phi", help="Turn, degrees (or 0.5rad); + turns right."),
    pose: Optional[str] = typer.Option(
        None, "--pose", help="Instead of --dx/--dz/--phi: a geometry_msgs/Pose as rostopic pub takes it "
        "('position: {x: 0.2, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0.38, w: 0.92}'; ROS axes, metres)."
    ),
    trace: Optional[Path] = typer.Option(None, "--trace", help="Write every control tick as JSON Lines (SPEC §3.3)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Draw the walk from above into a .png or .svg (needs matplotlib)."),
    fast: bool = typer.Option(False, "--fast", help="dry-run: no real-time pacing."),
    profile: Optional[str] = profile_option(),
    backend: str = backend_option(),
    port: Optional[str] = port_option(),
    baud: Optional[int] = baud_option(),
    device_number: Optional[int] = device_option(),
    state: Optional[str] = state_option(),
) -> None:
    from ..errors import BadInput
    from ..gait.plan import plan_walk
    from ..gait.run import build_ticks, stance_q, write_trace

    if pose is not None:
        from ..gait.pose import parse_pose

        if (dx, dz, phi) != ("0", "0", "0"):
            raise BadInput("--pose: give either --pose or --dx/--dz/--phi, not both")
        command = parse_pose(pose)
        x, z, turn = command.dx, command.dz, command.phi
    else:
        x, z = length(dx, "--dx"), length(dz, "--dz")
        turn = angle(phi, "--phi", default_unit="deg")
    for name, value, limit in (("--dx", x, 10_000.0), ("--dz", z, 10_000.0), ("--phi", turn, 100 * math.pi)):
        if abs(value) > limit:
            raise BadInput(f"{name}: {value:g} is more than one command should ask (at most {limit:g})")
    if fast and backend != "dry-run":
        raise BadInput("--fast: only the dry-run backend may skip real-time pacing")
    p = load_for_motion(profile)
    plan = plan_walk(p, x, z, turn)
    ticks = build_ticks(p, plan)
    out = console()
    distance = math.hypot(x, z)
    margin = ticks.min_margin
    out.print(
        f"plan: {plan.steps} step(s) of {plan.step_length:.2f} cm and {math.degrees(plan.turn_per_step):+.2f}°, "
        f"swing order {' '.join(plan.order)}; {len(ticks.t)} ticks at {float(p.gait.rate_hz):g} Hz, "
        f"expected {ticks.duration:.1f} s; minimum stability margin "
        + ("—" if margin is None else f"{margin:.2f} cm (required {float(p.gait.stability_margin):g})")
    )
    if trace is not None:
        write_trace(trace, p, plan, ticks)
    if plot is not None:
        from ..gait.plot import plot_walk

        plot_walk(plot, p, plan, ticks)
    if not len(ticks.t):
        out.print("nothing to walk")
        return
    rig = open_rig(p, backend, port, baud, device_number, state, realtime=not fast)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with rig:
        from ..kinematics import JOINTS, LEGS

        q0 = stance_q(p)
        rig.move({(leg, j): float(q0[i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}, speed_limit=1.0)
        with Progress(TextColumn("{task.description:<22}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                      TimeElapsedColumn(), console=out, transient=True, disable=not out.is_terminal) as bar:
            task = bar.add_task("walking", total=len(ticks.t))

            def advance(k: int) -> None:
                bar.update(task, completed=k + 1, description=ticks.phase[k])

            rig.stream(ticks.q, progress=advance)
    end = plan.final_pose
    speed = distance / ticks.duration if ticks.duration else 0.0
    out.print(
        f"walked {distance:.1f} cm and {math.degrees(turn):+.1f}° in {ticks.duration:.1f} s "
        f"({speed:.2f} cm/s); body at x {end.x:+.2f} z {end.z:+.2f} cm, yaw {math.degrees(end.yaw):+.1f}° "
        f"on {rig.identity}" + (f"; trace in {trace}" if trace else "") + (f"; plot in {plot}" if plot else "")
    )
