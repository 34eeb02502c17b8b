"""`spidercal sim export` — the robot as a physics-simulator model (MuJoCo's MJCF).

Driving the simulated robot needs no command of its own: every command that
moves servos takes ``--backend sim`` (stand, home, jog, relax, walk).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from . import app
from .common import one_profile, profile_argument, profile_option
from .modelout import FOOT_HELP, OUTPUT_HELP, write_mjcf

sim_app = typer.Typer(
    help="The robot in a physics simulator (MuJoCo): export its model; drive it with --backend sim.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(sim_app, name="sim")


@sim_app.command("export")
def export(
    profile: Optional[str] = profile_argument(),
    profile_opt: Optional[str] = profile_option(),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help=OUTPUT_HELP, metavar="FILE"),
    foot_radius: Optional[str] = typer.Option(None, "--foot-radius", help=FOOT_HELP),
    friction: float = typer.Option(1.0, "--friction", help="Sliding friction coefficient of the feet and the floor."),
) -> None:
    """Write the robot as an MJCF model: REP-103 axes in metres, joints RF_1 … LB_3 whose
    positions are the kinematic angles θ of eq. (2.1), a position servo on each, feet
    touching the floor in the stance keyframe. Needs nothing but numpy (MuJoCo loads it).
    The same as `spidercal export mjcf`."""
    write_mjcf(one_profile(profile, profile_opt), output, foot_radius, friction)
