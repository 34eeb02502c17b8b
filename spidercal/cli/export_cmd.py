"""`spidercal export urdf|mjcf` — the calibrated robot as a model file for other tools.

- ``export urdf``: a URDF for ROS 2 (robot_state_publisher, RViz, Foxglove,
  ros2_control's mock hardware) — :func:`spidercal.urdf.urdf`.
- ``export mjcf``: MuJoCo's MJCF — :func:`spidercal.sim.model.mjcf`, exactly what
  ``spidercal sim export`` writes (both run :func:`spidercal.cli.modelout.write_mjcf`).

Both are written from one description of the robot (:mod:`spidercal.description`):
REP-103 axes, metres, joints ``RF_1`` … ``LB_3`` whose positions are θ of eq. (2.1).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from . import app
from .common import one_profile, profile_argument, profile_option
from .modelout import FOOT_HELP, OUTPUT_HELP, check_output, foot_radius_cm, robot_profile, write_mjcf, write_model

export_app = typer.Typer(
    help="The robot as a model file: URDF (ROS 2, Foxglove) or MJCF (MuJoCo).",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(export_app, name="export")


@export_app.command("urdf", short_help="A URDF for ROS 2: RViz, Foxglove, ros2_control.")
def export_urdf(
    profile: Optional[str] = profile_argument(),
    profile_opt: Optional[str] = profile_option(),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help=OUTPUT_HELP, metavar="FILE"),
    foot_radius: Optional[str] = typer.Option(None, "--foot-radius", help=FOOT_HELP),
    plugin: str = typer.Option("mock_components/GenericSystem", "--plugin", metavar="NAME",
                               help="The ros2_control hardware plugin named in the URDF (a placeholder: ros2_control's mock hardware)."),
) -> None:
    """Write the robot as a URDF for ROS 2: REP-103 axes in metres, base_link at the body
    frame's origin, revolute joints RF_1 … LB_3 whose positions are the kinematic angles θ
    of eq. (2.1) (a walk trace's theta drives them as is), a link RF_foot … at each tip,
    the profile's limits, servo speeds and torques, and a ros2_control block."""
    from ..errors import BadInput
    from ..urdf import urdf

    radius = foot_radius_cm(foot_radius)
    if not plugin.strip():
        raise BadInput("--plugin: give the name of a ros2_control hardware plugin")
    check_output(output)
    p = robot_profile(one_profile(profile, profile_opt))
    write_model(urdf(p, foot_radius=radius, plugin=plugin), output,
                f"{p.name} as URDF (12 joints, ros2_control plugin {plugin.strip()})")


@export_app.command("mjcf", short_help="An MJCF model for MuJoCo (the same as sim export).")
def export_mjcf(
    profile: Optional[str] = profile_argument(),
    profile_opt: Optional[str] = profile_option(),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help=OUTPUT_HELP, metavar="FILE"),
    foot_radius: Optional[str] = typer.Option(None, "--foot-radius", help=FOOT_HELP),
    friction: float = typer.Option(1.0, "--friction", help="Sliding friction coefficient of the feet and the floor."),
) -> None:
    """Write the robot as an MJCF model for MuJoCo — the same as `spidercal sim export`:
    REP-103 axes in metres, joints RF_1 … LB_3 whose positions are the kinematic angles θ
    of eq. (2.1), a position servo on each, feet touching the floor in the stance keyframe."""
    write_mjcf(one_profile(profile, profile_opt), output, foot_radius, friction)
