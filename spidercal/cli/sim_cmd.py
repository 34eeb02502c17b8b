"""`spidercal sim export` — the robot as a physics-simulator model (MuJoCo's MJCF).

Driving the simulated robot needs no command of its own: every command that
moves servos takes ``--backend sim`` (stand, home, jog, relax, walk).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Optional

import typer

from . import app
from .common import PROFILE_HELP, console, length

sim_app = typer.Typer(
    help="The robot in a physics simulator (MuJoCo): export its model; drive it with --backend sim.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(sim_app, name="sim")


@sim_app.command("export")
def export(
    profile: Optional[str] = typer.Argument(None, metavar="[PROFILE]", help=PROFILE_HELP),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="Write the model here (default: standard output).",
                                          metavar="FILE"),
    foot_radius: Optional[str] = typer.Option(None, "--foot-radius", help="Radius of the sphere feet (cm, or 4mm). Default: the profile's body.foot_radius (0.4 cm)."),
    friction: float = typer.Option(1.0, "--friction", help="Sliding friction coefficient of the feet and the floor."),
) -> None:
    """Write the robot as an MJCF model: REP-103 axes in metres, joints RF_1 … LB_3 whose
    positions are the kinematic angles θ of eq. (2.1), a position servo on each, feet
    touching the floor in the stance keyframe. Needs nothing but numpy (MuJoCo loads it)."""
    from ..errors import BadInput
    from ..fileio import atomic_write
    from ..profile import load
    from ..sim.model import mjcf
    from ..validation import require_structure

    radius = None if foot_radius is None else length(foot_radius, "--foot-radius")
    if radius is not None and not radius > 0:
        raise BadInput(f"--foot-radius: must be positive, got {foot_radius}")
    if not (math.isfinite(friction) and friction > 0):
        raise BadInput(f"--friction: must be a positive number, got {friction}")
    p = load(profile)
    require_structure(p)
    xml = mjcf(p, foot_radius=p.body.foot if radius is None else radius, friction=friction)
    if output is None or str(output) == "-":
        sys.stdout.write(xml)
        return
    if output.is_dir():
        raise BadInput(f"--output {output}: is a folder; give a file name (robot.xml)")
    try:
        atomic_write(output, xml.encode("utf-8"), like=output)
    except OSError as exc:
        raise BadInput(f"--output {output}: cannot write it ({exc.strerror or exc})") from None
    console().print(f"wrote {output}: {p.name} as MJCF (foot radius {radius:g} cm, friction {friction:g})")
