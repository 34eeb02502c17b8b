"""`walk --plot`: the walk seen from above (the picture thesis figs. 19–20 try to show).

Footholds of every swing (joined per leg), the support triangle under each lift
as a thin outline with the tightest one filled, the path of the robot's centre
of mass coloured by its margin, its zero-moment point's path, and the body's
outline at the start and at the end. matplotlib is imported only here
(``pip install 'spidercal[plot]'``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..kinematics import LEGS
from ..profile.model import Profile

LEG_COLOURS = {"RF": "tab:red", "RB": "tab:orange", "LF": "tab:blue", "LB": "tab:cyan"}


def _to_world(pose, xz) -> np.ndarray:
    x0, z0, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    x, z = xz
    return np.array([x0 + c * x + s * z, z0 - s * x + c * z])


def _outline(pose, profile: Profile) -> np.ndarray:
    """The body's rectangle through the four hip mounts, in the world."""
    corners = [(float(profile.legs[leg].mount[0]), float(profile.legs[leg].mount[2])) for leg in ("RF", "RB", "LB", "LF")]
    return np.array([_to_world(pose, c) for c in corners + corners[:1]])


def plot_walk(path: str | Path, profile: Profile, walk) -> Path:
    """Draw the walk into ``path`` (.png or .svg); BadInput for another kind of file or an unwritable one."""
    path = Path(path)
    if path.suffix.lower() not in (".png", ".svg"):
        raise BadInput(f"--plot: {path.name}: write a .png or an .svg")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        from matplotlib.patches import Polygon
    except ImportError:
        raise BadInput("--plot needs matplotlib: pip install 'spidercal[plot]'") from None

    ticks = walk.ticks
    need = float(profile.gait.stability_margin)
    fig, ax = plt.subplots(figsize=(8, 8))
    # our frame is left-handed seen from above (x right, z forward): draw x across, z up
    feet = dict(walk.start_feet)
    worst = None
    for f in walk.footfalls:
        standing = [leg for leg in LEGS if leg != f.leg]
        tri = np.array([feet[leg] for leg in standing])
        ax.add_patch(Polygon(tri, closed=True, fill=False, lw=0.4, color="grey", alpha=0.5))
        if len(ticks.t):
            sel = (ticks.t > f.lift) & (ticks.t < f.land)
            if sel.any():
                m = float(np.min(ticks.margin[sel]))
                if worst is None or m < worst[0]:
                    worst = (m, tri, f)
        feet[f.leg] = f.end
    if worst is not None:
        m, tri, f = worst
        ax.add_patch(Polygon(tri, closed=True, fill=True, alpha=0.15, color="tab:purple", lw=1.0,
                             label=f"tightest lift: {f.leg} in step {f.step}, CoM {m:.2f} cm inside"))
    for leg in LEGS:
        pts = [walk.start_feet[leg]] + [f.end for f in walk.footfalls if f.leg == leg]
        arr = np.array(pts)
        ax.plot(arr[:, 0], arr[:, 1], "-o", color=LEG_COLOURS[leg], ms=3, lw=0.6, label=f"{leg} footholds")
        ax.plot(arr[0, 0], arr[0, 1], "s", color=LEG_COLOURS[leg], ms=7)
    if len(ticks.t) and ticks.com is not None:
        com = ticks.com
        segs = np.stack([com[:-1], com[1:]], axis=1)
        lc = LineCollection(segs, cmap="RdYlGn", norm=plt.Normalize(0.0, max(2.0, 2 * need)), lw=2.2)
        lc.set_array(ticks.margin[:-1])
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, shrink=0.7, label=f"CoM margin over the planted feet (cm; required {need:g})")
        ax.plot(ticks.zmp[:, 0], ticks.zmp[:, 1], "-", color="k", lw=0.5, alpha=0.6, label="zero-moment point")
    for pose, style, name in (((0.0, 0.0, 0.0), "k--", "start"), (walk.final_pose, "k-", "end")):
        outline = _outline(pose, profile)
        ax.plot(outline[:, 0], outline[:, 1], style, lw=1.2, label=f"body at the {name}")
        tip = _to_world(pose, (0.0, 12.0))
        ax.annotate("", xy=tip, xytext=(pose[0], pose[1]), arrowprops={"arrowstyle": "->", "lw": 1.2})
    dx, dz, phi = walk.command
    ax.set_title(f"{profile.name}, {walk.gait} gait: dx {dx:+.1f} cm, dz {dz:+.1f} cm, phi {math.degrees(phi):+.1f}°; "
                 f"{walk.steps} steps, {walk.duration:.1f} s")
    ax.set_xlabel("x, to the right (cm)")
    ax.set_ylabel("z, forward (cm)")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize="x-small")
    fig.tight_layout()
    try:
        fig.savefig(path)
    except OSError as exc:
        raise BadInput(f"--plot: cannot write {path}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return path
