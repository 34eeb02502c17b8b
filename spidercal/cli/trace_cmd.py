"""`spidercal trace convert IN OUT` — a walk's JSON Lines trace as MCAP (Foxglove, ROS 2)."""

from __future__ import annotations

from pathlib import Path

import typer

from . import app

trace_app = typer.Typer(
    help="Walk traces (walk --trace): turn a JSON Lines trace into MCAP for Foxglove and ROS 2.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(trace_app, name="trace")


@trace_app.command("convert", short_help="A JSON Lines trace as MCAP, as walk --trace FILE.mcap writes it.")
def convert(
    source: Path = typer.Argument(..., metavar="IN", help="A JSON Lines trace (spidercal walk --trace FILE.jsonl)."),
    target: Path = typer.Argument(..., metavar="OUT", help="The MCAP file to write (.mcap)."),
) -> None:
    """Write a JSON Lines trace (walk --trace FILE.jsonl) as MCAP, exactly as walk --trace FILE.mcap
    writes it: per tick a sensor_msgs/JointState on /joint_states (the joints RF_1 …
    LB_3 of the URDF, θ in rad and dθ/dt), a world → base_link transform on /tf and
    the support (phase, stance, CoM and ZMP margins) on /spidercal/support; the header
    and summary as MCAP metadata. Every line of IN is checked first: a missing header, a
    line that is not a trace record, a trace cut short are refused (exit 2), naming the
    line. Needs pip install 'spidercal[ros]'."""
    from ..errors import BadInput
    from ..gait.mcap_trace import JOINT_STATES, SUPPORT, TF, require, write_mcap
    from ..gait.trace import is_mcap, read_trace
    from .common import console, output_path

    if not is_mcap(target):
        raise BadInput(f"OUT {target}: trace convert writes MCAP; give a file name ending in .mcap")
    output_path(target, "OUT")
    require("trace convert")
    records = read_trace(source)
    write_mcap(target, records, option="OUT")
    ticks = len(records) - 2
    console().print(f"{target}: {ticks} tick{'' if ticks == 1 else 's'} on {JOINT_STATES}, {TF} and {SUPPORT} "
                    f"(from {source})", soft_wrap=True)
