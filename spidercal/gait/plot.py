"""`walk --plot`: the walk seen from above (the picture thesis figs. 19–20 try to show).

Drawn in the world frame at the start (x to the right, z forward):

- every foothold, joined per leg, with the number of the step that lands there
  (the start footholds are squares);
- the support triangle under every lift as a thin, light outline, and the
  tightest one — the lift whose centre of mass comes nearest an edge — filled;
- the robot's centre of mass as one line coloured by its margin over the planted
  feet, the required margin (``gait.stability_margin``) marked on the colour bar,
  and the zero-moment point's path;
- the body's outline and heading, and the feet's reach sectors around each hip,
  at the start and at the end.

matplotlib is imported only here (``pip install 'spidercal[plot]'``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..kinematics import LEGS
from ..profile.model import Profile

LEG_COLOURS = {"RF": "tab:red", "RB": "tab:orange", "LF": "tab:blue", "LB": "tab:green"}
PLOT_SUFFIXES = (".png", ".svg")
CMAP = "RdYlGn"
AXES_HEIGHT = 6.2  # inches


def to_world(pose, xz) -> np.ndarray:
    """Body-frame points ``(..., 2)`` (x, z) in the world, for a body pose (x, z, yaw)."""
    x0, z0, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    xz = np.asarray(xz, dtype=float)
    x, z = xz[..., 0], xz[..., 1]
    return np.stack([x0 + c * x + s * z, z0 - s * x + c * z], axis=-1)


def world_feet(ticks) -> np.ndarray:
    """World (x, z) of every foot on every tick ``(T, 4, 2)``, from the body pose and the feet in the body frame."""
    c, s = np.cos(ticks.body[:, 2]), np.sin(ticks.body[:, 2])
    x, z = ticks.feet[..., 0], ticks.feet[..., 2]
    return np.stack([ticks.body[:, None, 0] + c[:, None] * x + s[:, None] * z,
                     ticks.body[:, None, 1] - s[:, None] * x + c[:, None] * z], axis=-1)


def body_outline(pose, profile: Profile) -> np.ndarray:
    """The body's rectangle through the four hip mounts, closed, in the world ``(5, 2)``."""
    corners = [(float(profile.legs[leg].mount[0]), float(profile.legs[leg].mount[2])) for leg in ("RF", "RB", "LB", "LF")]
    return to_world(pose, np.array(corners + corners[:1]))


def sector_outline(sector, pose, n: int = 40) -> np.ndarray:
    """The exact boundary of a reach sector (:class:`~spidercal.reach.Sector`) in the world ``(N, 2)``:
    the outer arc, one straight edge, the inner arc back, the other edge."""
    lo, hi = sector.phi_range
    phi = np.linspace(lo, hi, n)
    r = np.linspace(sector.r_outer, sector.r_inner, max(2, n // 4))
    pts = np.concatenate([
        sector.foot(phi, sector.r_outer),
        sector.foot(hi, r),
        sector.foot(phi[::-1], sector.r_inner),
        sector.foot(lo, r[::-1]),
    ])
    return to_world(pose, pts)


@dataclass
class Lift:
    """One swing with the tick on which its centre of mass is nearest the support triangle's edge."""

    footfall: object  # a :class:`~.walk.Footfall`
    tick: int
    margin: float  # cm, the CoM's margin on that tick
    triangle: np.ndarray  # (3, 2) world x, z of the three planted feet on that tick


def lifts(walk) -> list[Lift]:
    """Every swing of the walk that has ticks with its foot in the air, in order."""
    ticks = walk.ticks
    if not len(ticks.t):
        return []
    feet = world_feet(ticks)
    out = []
    for f in walk.footfalls:
        ks = [k for k in range(len(ticks.t))
              if f.lift - 1e-9 <= ticks.t[k] <= f.land + 1e-9 and f.leg not in ticks.stance[k] and len(ticks.stance[k]) == 3]
        if not ks:
            continue
        k = min(ks, key=lambda i: ticks.margin[i])
        planted = [i for i, leg in enumerate(LEGS) if leg in ticks.stance[k]]
        out.append(Lift(f, k, float(ticks.margin[k]), feet[k, planted]))
    return out


def worst_lift(walk) -> Lift | None:
    """The lift with the smallest CoM margin (the first of equals); None for a walk without lifts."""
    every = lifts(walk)
    return min(every, key=lambda lift: lift.margin) if every else None


def _label_offsets(points: np.ndarray, centre: np.ndarray, pts: float = 7.0) -> np.ndarray:
    """Text offsets (points) pushing each label away from ``centre``."""
    d = points - centre
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    d = np.where(n > 1e-9, d / np.maximum(n, 1e-9), np.array([0.0, 1.0]))
    return d * pts


def plot_walk(path: str | Path, profile: Profile, walk) -> Path:
    """Draw the walk into ``path`` (.png or .svg); BadInput for another kind of file or an unwritable one."""
    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise BadInput(f"--plot: {path.name}: write a .png or an .svg")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch, Polygon
    except ImportError:
        raise BadInput("--plot needs matplotlib: pip install 'spidercal[plot]'") from None
    from ..reach import sectors

    ticks = walk.ticks
    need = float(profile.gait.stability_margin)
    secs = sectors(profile)
    start_pose, end_pose = (0.0, 0.0, 0.0), tuple(walk.final_pose)

    fig, ax = plt.subplots(figsize=(8, 8), layout="constrained")
    body_handles, lift_handles, foot_handles, com_handles = [], [], [], []

    # reach sectors and the body, at the start (dashed) and the end (solid)
    for pose, ls in ((start_pose, (0, (3, 2))), (end_pose, "-")):
        for leg in LEGS:
            outline = sector_outline(secs[leg], pose)
            ax.plot(outline[:, 0], outline[:, 1], ls=ls, lw=0.7, color=LEG_COLOURS[leg], alpha=0.35, zorder=1)
        body = body_outline(pose, profile)
        ax.plot(body[:, 0], body[:, 1], ls=ls, lw=1.4, color="0.15", zorder=4)
        heading = to_world(pose, np.array([0.0, 10.0]))
        ax.annotate("", xy=heading, xytext=(pose[0], pose[1]), zorder=4,
                    arrowprops={"arrowstyle": "-|>", "lw": 1.2, "color": "0.15", "shrinkA": 0, "shrinkB": 0})
    body_handles.append(Line2D([], [], ls=(0, (3, 2)), lw=1.4, color="0.15", label="body and heading at the start"))
    body_handles.append(Line2D([], [], ls="-", lw=1.4, color="0.15", label="body and heading at the end"))
    body_handles.append(Line2D([], [], ls=(0, (3, 2)), lw=0.8, color="0.6",
                          label="reach sectors at the start (dashed) and the end"))

    # every lift's support triangle, thin; the tightest filled
    every = lifts(walk)
    worst = min(every, key=lambda lift: lift.margin) if every else None
    for lift in every:
        if lift is not worst:
            ax.add_patch(Polygon(lift.triangle, closed=True, fill=False, lw=0.4, ec="0.6", alpha=0.3, zorder=2))
    if every:
        lift_handles.append(Line2D([], [], lw=0.6, color="0.6", alpha=0.6, label="support triangle of every other lift"))
    if worst is not None:
        f = worst.footfall
        ax.add_patch(Polygon(worst.triangle, closed=True, fc="tab:purple", ec="tab:purple", alpha=0.18, lw=0, zorder=2))
        ax.add_patch(Polygon(worst.triangle, closed=True, fill=False, ec="tab:purple", lw=1.6, zorder=3))
        com = ticks.com[worst.tick] if ticks.com is not None else None
        if com is not None:
            ax.plot(*com, marker="o", ms=7, mfc="none", mec="tab:purple", mew=1.5, zorder=8)
        lift_handles.insert(0, Patch(fc=(0.58, 0.40, 0.74, 0.25), ec="tab:purple", lw=1.6,
                             label=f"tightest lift: {f.leg}, step {f.step}, {ticks.t[worst.tick]:.2f} s; "
                                   f"CoM (circled) {worst.margin:.2f} cm inside"))

    # footholds per leg, numbered by the step that lands there
    everything = [np.asarray(walk.start_feet[leg]) for leg in LEGS] + [f.end for f in walk.footfalls]
    centre = np.mean(np.array(everything), axis=0)
    for leg in LEGS:
        colour = LEG_COLOURS[leg]
        falls = [f for f in walk.footfalls if f.leg == leg]
        pts = np.array([walk.start_feet[leg]] + [f.end for f in falls])
        ax.plot(pts[:, 0], pts[:, 1], "-", color=colour, lw=1.0, alpha=0.8, zorder=5)
        ax.plot(pts[1:, 0], pts[1:, 1], "o", color=colour, ms=4.5, mec="white", mew=0.6, zorder=5)
        ax.plot(pts[0, 0], pts[0, 1], "s", color=colour, ms=7, mec="white", mew=0.6, zorder=5)
        offsets = _label_offsets(pts[1:], centre)
        for f, p, o in zip(falls, pts[1:], offsets):
            ax.annotate(str(f.step), p, xytext=o, textcoords="offset points", ha="center", va="center",
                        fontsize=7, color=colour, zorder=7)
        foot_handles.append(Line2D([], [], color=colour, lw=1.0, marker="o", ms=4.5, mec="white", label=f"{leg} footholds"))
    foot_handles.append(Line2D([], [], ls="none", marker="s", ms=7, color="0.4", label="footholds at the start"))
    foot_handles.append(Line2D([], [], ls="none", marker="$2$", ms=6, color="0.3", label="the step that lands there"))

    # the centre of mass, coloured by its margin; the zero-moment point
    if len(ticks.t) > 1 and ticks.com is not None:
        com = ticks.com
        # the scale covers what matters, up to a few times the required margin; four
        # feet down give far more, drawn in the top colour
        top = 3.0 * need if need > 0 else max(1.0, float(np.max(ticks.margin)))
        bottom = min(0.0, float(np.min(ticks.margin)))
        norm = plt.Normalize(bottom, top)
        segs = np.stack([com[:-1], com[1:]], axis=1)
        ax.add_collection(LineCollection(segs, colors="0.3", lw=4.0, capstyle="round", zorder=6))
        lc = LineCollection(segs, cmap=CMAP, norm=norm, lw=2.8, capstyle="round", zorder=6)
        lc.set_array(0.5 * (ticks.margin[:-1] + ticks.margin[1:]))
        ax.add_collection(lc)
        bar = fig.colorbar(lc, ax=ax, shrink=0.75, pad=0.01, aspect=30, extend="max")
        bar.set_label("CoM margin over the planted feet (cm)")
        bar.ax.axhline(need, color="k", lw=2.0)
        marks = sorted({bottom, need, 2.0 * need, top})
        bar.set_ticks(marks, labels=[f"{v:g} required" if v == need else f"{v:g}" for v in marks])
        com_handles.append(Line2D([], [], color=plt.get_cmap(CMAP)(0.75), lw=2.8,
                              label="centre of mass (colour: its margin)"))
        if ticks.zmp is not None:
            ax.plot(ticks.zmp[:, 0], ticks.zmp[:, 1], "-", color="k", lw=0.7, zorder=7)
            com_handles.append(Line2D([], [], color="k", lw=0.7, label="zero-moment point"))

    dx, dz, phi = walk.command
    ax.set_title(f"{profile.name}, {walk.gait} gait: dx {dx:+.1f} cm, dz {dz:+.1f} cm, phi {math.degrees(phi):+.1f}°; "
                 f"{walk.steps} steps, {walk.duration:.1f} s", fontsize=11)
    ax.set_xlabel("x, to the right (cm)")
    ax.set_ylabel("z, forward (cm)")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.04)
    # the figure takes the drawing's shape: no wide white bands beside a square walk
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    width = min(max(AXES_HEIGHT * (x1 - x0) / max(y1 - y0, 1e-9), 4.5), 11.0)
    fig.set_size_inches(max(width + 2.5, 8.0), AXES_HEIGHT + 2.4)
    ax.grid(True, alpha=0.25, lw=0.5)
    ax.tick_params(labelsize=8)
    fig.legend(handles=foot_handles + com_handles + lift_handles + body_handles, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    try:
        fig.savefig(path, dpi=110, bbox_inches="tight", pad_inches=0.15)
    except OSError as exc:
        raise BadInput(f"--plot: cannot write {path}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return path
