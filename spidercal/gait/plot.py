"""`walk --plot`: the walk seen from above (the picture thesis figs. 19–20 try to show).

Footholds of every swing, the support triangle under each lift, the centre of
mass's path coloured by its margin, and the body's outline at the start and
at the end. matplotlib is imported only here (``pip install 'spidercal[plot]'``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..kinematics import LEGS
from ..profile.model import Profile
from .plan import Plan, Pose
from .run import Ticks

LEG_COLOURS = {"RF": "tab:red", "RB": "tab:orange", "LF": "tab:blue", "LB": "tab:cyan"}


def _outline(pose: Pose, profile: Profile) -> np.ndarray:
    """The body's rectangle through the four hip mounts, in the world."""
    corners = [(float(profile.legs[leg].mount[0]), float(profile.legs[leg].mount[2])) for leg in ("RF", "RB", "LB", "LF")]
    return np.array([pose.to_world(c) for c in corners + corners[:1]])


def plot_walk(path: str | Path, profile: Profile, plan: Plan, ticks: Ticks) -> Path:
    """Draw the walk into ``path`` (.png or .svg); BadInput for another kind of file."""
    path = Path(path)
    if path.suffix.lower() not in (".png", ".svg"):
        raise BadInput(f"--plot: {path.name}: write a .png or an .svg")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.patches import Polygon
    except ImportError:
        raise BadInput("--plot needs matplotlib: pip install 'spidercal[plot]'") from None

    com_body = np.array([float(profile.body.com[0]), float(profile.body.com[2])])
    fig, ax = plt.subplots(figsize=(8, 8))
    # our frame is left-handed seen from above (x right, z forward): draw x across, z up
    for phase in plan.phases:
        if phase.kind != "swing":
            continue
        standing = [leg for leg in LEGS if leg != phase.leg]
        tri = np.array([phase.feet_start[leg] for leg in standing])
        ax.add_patch(Polygon(tri, closed=True, fill=True, alpha=0.05, color="grey", lw=0))
        land = phase.feet_end[phase.leg]
        ax.plot(land[0], land[1], "o", color=LEG_COLOURS[phase.leg], ms=4)
    for leg in LEGS:
        start = plan.phases[0].feet_start[leg] if plan.phases else None
        if start is not None:
            ax.plot(start[0], start[1], "s", color=LEG_COLOURS[leg], ms=6, label=f"{leg} footholds")
    if len(ticks.t):
        c, s = np.cos(ticks.body[:, 2]), np.sin(ticks.body[:, 2])
        com = np.stack([ticks.body[:, 0] + c * com_body[0] + s * com_body[1], ticks.body[:, 1] - s * com_body[0] + c * com_body[1]], axis=1)
        lifted = np.array([len(st) == 3 for st in ticks.stance])
        shown = np.where(lifted, ticks.margin, np.nan)
        points = ax.scatter(com[:, 0], com[:, 1], c=shown, cmap="RdYlGn", s=6, vmin=0.0, vmax=max(2.0, 2 * float(profile.gait.stability_margin)), zorder=3)
        fig.colorbar(points, ax=ax, shrink=0.7, label="CoM margin with a foot in the air (cm)")
    for pose, style, name in ((Pose(0.0, 0.0, 0.0), "k--", "start"), (plan.final_pose, "k-", "end")):
        outline = _outline(pose, profile)
        ax.plot(outline[:, 0], outline[:, 1], style, lw=1.2, label=f"body at the {name}")
        tip = pose.to_world((0.0, 12.0))
        ax.annotate("", xy=tip, xytext=(pose.x, pose.z), arrowprops={"arrowstyle": "->", "lw": 1.2})
    dx, dz, phi = plan.command
    ax.set_title(f"{profile.name}: dx {dx:+.1f} cm, dz {dz:+.1f} cm, phi {math.degrees(phi):+.1f}°, {plan.steps} steps")
    ax.set_xlabel("x, to the right (cm)")
    ax.set_ylabel("z, forward (cm)")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize="small")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
