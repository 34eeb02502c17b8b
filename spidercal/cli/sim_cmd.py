"""`spidercal sim export` — the robot as a physics-simulator model (MuJoCo's MJCF).

Driving the simulated robot needs no command of its own: every command that
moves servos takes ``--backend sim`` (stand, home, jog, relax, walk).
"""

from __future__ import annotations

import typer

from . import app
from .export_cmd import export_mjcf

sim_app = typer.Typer(
    help="The robot in a physics simulator (MuJoCo): export its model; drive it with --backend sim.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(sim_app, name="sim")


# the same command as `export mjcf` (one function, two names), with its own help line
sim_app.command("export", help="""Write the robot as an MJCF model: REP-103 axes in metres, joints RF_1 … LB_3
whose positions are the kinematic angles θ of eq. (2.1), a position servo on each, feet touching the floor in
the stance keyframe. Needs nothing but numpy (MuJoCo loads it). The same as `spidercal export mjcf`.""")(export_mjcf)
