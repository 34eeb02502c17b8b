"""Writing a model file (``export urdf``, ``export mjcf``, ``sim export``): the options
they share, and the file written atomically or the model to standard output."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from .common import console, length, output_path

OUTPUT_HELP = "Write the model here (default: standard output)."
FOOT_HELP = "Radius of the sphere feet (cm, or 4mm). Default: the profile's body.foot_radius (0.4 cm)."


def robot_profile(name: str | None):
    from ..profile import load
    from ..validation import require_structure

    p = load(name)
    require_structure(p)
    return p


def foot_radius_cm(text: str | None) -> float | None:
    from ..errors import BadInput

    if text is None:
        return None
    radius = length(text, "--foot-radius")
    if not (math.isfinite(radius) and radius > 0):
        raise BadInput(f"--foot-radius: must be positive, got {text}")
    return radius


def write_model(text: str, output: Path | None, what: str) -> None:
    """``text`` to standard output (no ``output``, or ``-``), or atomically into the file
    ``output`` with one line saying so; an unwritable path is :class:`BadInput` (exit 2)."""
    from ..errors import BadInput
    from ..fileio import atomic_write

    if output is None or str(output) == "-":
        from ..untrusted import escaped

        sys.stdout.write(escaped(text, newlines=True))  # a name from the profile must not drive the terminal
        return
    try:
        atomic_write(output, text.encode("utf-8"), like=output)
    except OSError as exc:
        raise BadInput(f"--output {output}: cannot write it ({exc.strerror or exc})") from None
    console().print(f"wrote {output}: {what}")


def check_output(output: Path | None) -> None:
    """Refuse an output path that cannot be written before anything is computed."""
    if output is not None and str(output) != "-":
        output_path(output, "--output")


def write_mjcf(profile: str | None, output: Path | None, foot_radius: str | None, friction: float) -> None:
    """``export mjcf`` and ``sim export``: the profile's MJCF model to ``output``."""
    from ..errors import BadInput
    from ..sim.model import mjcf

    radius = foot_radius_cm(foot_radius)
    if not (math.isfinite(friction) and friction > 0):
        raise BadInput(f"--friction: must be a positive number, got {friction:g}")
    check_output(output)
    p = robot_profile(profile)
    radius = p.body.foot if radius is None else radius
    write_model(mjcf(p, foot_radius=radius, friction=friction), output,
                f"{p.name} as MJCF (foot radius {radius:g} cm, friction {friction:g})")
