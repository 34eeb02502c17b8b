"""`walk --animate`: the walk's legs moving, from its ticks (the same data as the trace).

Two panels: the top view (x to the right, z forward, as `walk --plot`) and the
side view (z forward across, height up), both in the world frame at the start.
The body is its outline through the four hip mounts; each leg is drawn as its
coxa, femur and tibia from forward kinematics of the tick's joint angles θ;
planted feet are filled, swinging feet hollow, and the top view shades the
planted feet's support polygon and the centre of mass's path so far.

The ticks are subsampled to about :data:`FPS` frames a second (every
:func:`frame_step`-th tick, and the last). A .gif is written with matplotlib's
PillowWriter, an .mp4 with FFMpegWriter when ``ffmpeg`` is on the PATH.
matplotlib is imported only here (``pip install 'spidercal[plot]'``).
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..kinematics import LEGS
from ..profile.model import Profile

FPS = 15.0  # frames a second, about
DPI = 80
SUFFIXES = (".gif", ".mp4")


def check_animation_path(path) -> Path:
    """The suffix (.gif or .mp4), ffmpeg for an .mp4, and matplotlib: BadInput (exit 2) before anything is planned."""
    import importlib.util

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise BadInput(f"--animate: {path.name}: write a .gif or an .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise BadInput(f"--animate: {path.name}: an .mp4 needs ffmpeg on the PATH; install ffmpeg or write a .gif")
    if importlib.util.find_spec("matplotlib") is None:
        raise BadInput("--animate needs matplotlib: pip install 'spidercal[plot]'")
    return path


def frame_step(rate_hz: float, fps: float = FPS) -> int:
    """Every how many ticks a frame is drawn (at least 1)."""
    return max(1, int(round(float(rate_hz) / fps)))


def frame_ticks(n_ticks: int, rate_hz: float, fps: float = FPS) -> list[int]:
    """The ticks drawn: every :func:`frame_step`-th from the first, and the last."""
    if n_ticks <= 0:
        return []
    idx = list(range(0, n_ticks, frame_step(rate_hz, fps)))
    if idx[-1] != n_ticks - 1:
        idx.append(n_ticks - 1)
    return idx


def gif_delay_ms(rate_hz: float, fps: float = FPS) -> int:
    """A GIF frame's delay: the ticks it stands for, to the nearest centisecond (at least 2)."""
    return 10 * max(2, int(round(100.0 * frame_step(rate_hz, fps) / float(rate_hz))))


def leg_chain(profile: Profile, theta: np.ndarray) -> np.ndarray:
    """Body-frame points ``(..., 4, 4, 3)`` of every leg for joint angles ``theta`` ``(..., 4, 3)``:
    the hip mount (joint 1), joint 2, joint 3 and the foot tip — the same forward kinematics as
    :func:`~spidercal.kinematics.forward` (the tip's sideways offset d3x sits on the tibia)."""
    theta = np.asarray(theta, dtype=float)
    out = np.empty(theta.shape[:-1] + (4, 3))
    for i, leg in enumerate(LEGS):
        g = profile.legs[leg].geometry
        t1, t2, t3 = theta[..., i, 0], theta[..., i, 1], theta[..., i, 2]
        s1, c1 = np.sin(t1), np.cos(t1)
        mount = g.mount_array
        radial = [np.zeros_like(t1), np.full_like(t1, g.d1), g.d1 + g.d2 * np.cos(t2),
                  g.d1 + g.d2 * np.cos(t2) + g.d3 * np.cos(t2 + t3)]
        down = [np.zeros_like(t1), np.zeros_like(t1), g.d2 * np.sin(t2), g.d2 * np.sin(t2) + g.d3 * np.sin(t2 + t3)]
        side = [0.0, 0.0, 0.0, g.d3x]
        for p in range(4):
            out[..., i, p, 0] = mount[0] + s1 * radial[p] + c1 * side[p]
            out[..., i, p, 1] = mount[1] - down[p]
            out[..., i, p, 2] = mount[2] + c1 * radial[p] - s1 * side[p]
    return out


def _world(body: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Body-frame points ``(T, ..., 3)`` → world ``(T, ..., 2)`` (x, z) for body poses ``(T, 3)``."""
    c, s = np.cos(body[:, 2]), np.sin(body[:, 2])
    shape = (len(body),) + (1,) * (pts.ndim - 2)
    c, s = c.reshape(shape), s.reshape(shape)
    x, z = pts[..., 0], pts[..., 2]
    return np.stack([body[:, 0].reshape(shape) + c * x + s * z, body[:, 1].reshape(shape) - s * x + c * z], axis=-1)


def animate_walk(path: str | Path, profile: Profile, walk, fps: float = FPS) -> Path:
    """Write the walk's animation to ``path`` (.gif or .mp4); BadInput when it cannot be written."""
    path = check_animation_path(path)
    ticks = walk.ticks
    if not len(ticks.t):
        raise BadInput(f"--animate: {path.name}: the walk has no ticks to animate (it moves nothing)")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.animation import FFMpegWriter, PillowWriter
        from matplotlib.lines import Line2D
        from matplotlib.patches import Polygon
    except ImportError:
        raise BadInput("--animate needs matplotlib: pip install 'spidercal[plot]'") from None
    from .plot import LEG_COLOURS

    rate = float(profile.gait.rate_hz)
    frames = frame_ticks(len(ticks.t), rate, fps)
    step = frame_step(rate, fps)
    H = float(profile.body.height)
    chain = leg_chain(profile, ticks.theta[frames])  # (F, 4, 4, 3) body frame
    body = ticks.body[frames]
    top = _world(body, chain)  # (F, 4, 4, 2)
    height = chain[..., 1] + H  # (F, 4, 4): the ground is 0
    corners = np.array([[float(profile.legs[leg].mount[0]), float(profile.legs[leg].mount[1]), float(profile.legs[leg].mount[2])]
                        for leg in ("RF", "RB", "LB", "LF")])
    outline = _world(body, np.broadcast_to(corners, (len(frames),) + corners.shape))  # (F, 4, 2)
    hip_height = H + float(corners[:, 1].mean())  # the body's side seen at the hips' height
    com = ticks.com if ticks.com is not None else ticks.body[:, :2]

    # fixed limits that hold the whole walk
    xs = np.concatenate([top[..., 0].ravel(), outline[..., 0].ravel()])
    zs = np.concatenate([top[..., 1].ravel(), outline[..., 1].ravel()])
    pad = 3.0
    xlim = (float(xs.min()) - pad, float(xs.max()) + pad)
    zlim = (float(zs.min()) - pad, float(zs.max()) + pad)
    ylim = (-1.0, float(max(height.max(), H + float(corners[:, 1].max()))) + 3.0)
    w_top, h_top, h_side = xlim[1] - xlim[0], zlim[1] - zlim[0], ylim[1] - ylim[0]
    # the panels at about one scale: the side view spans the top view's z range
    scale = 5.6 / max(w_top, (zlim[1] - zlim[0]))  # inches per cm
    fig_w = max(w_top, h_top) * scale + 1.2
    fig_h = (h_top + h_side) * scale + 1.9
    # whole, even pixel counts: H.264 takes no odd frame sizes
    fig_w, fig_h = (math.ceil(v * DPI / 2) * 2 / DPI for v in (fig_w, fig_h))
    fig, (ax, side) = plt.subplots(2, 1, figsize=(fig_w, fig_h), height_ratios=[h_top, h_side], layout="constrained")
    for a in (ax, side):
        a.set_aspect("equal")
        a.grid(True, alpha=0.25, lw=0.5)
        a.tick_params(labelsize=7)
    ax.set_xlim(*xlim)
    ax.set_ylim(*zlim)
    ax.set_xlabel("x, to the right (cm)", fontsize=8)
    ax.set_ylabel("z, forward (cm)", fontsize=8)
    side.set_xlim(*zlim)
    side.set_ylim(*ylim)
    side.set_xlabel("z, forward (cm)", fontsize=8)
    side.set_ylabel("height (cm)", fontsize=8)
    side.axhline(0.0, color="0.35", lw=1.0)
    dx, dz, phi = walk.command
    fig.suptitle(f"{profile.name}, {walk.gait} gait: dx {dx:+.1f} cm, dz {dz:+.1f} cm, phi {np.degrees(phi):+.1f}°",
                 fontsize=9)
    ax.set_title("top view", loc="left", fontsize=8, color="0.4")
    side.set_title("side view (from the right)", loc="left", fontsize=8, color="0.4")

    support = Polygon(np.zeros((3, 2)), closed=True, fc="tab:purple", ec="tab:purple", alpha=0.15, lw=1.0)
    ax.add_patch(support)
    ax.plot(com[:, 0], com[:, 1], "-", color="0.8", lw=1.0)  # the whole path, faint
    (com_done,) = ax.plot([], [], "-", color="k", lw=1.2)
    (com_now,) = ax.plot([], [], "o", color="k", ms=4)
    (body_top,) = ax.plot([], [], "-", color="0.15", lw=1.8)
    (head_top,) = ax.plot([], [], "-D", color="0.15", lw=1.4, ms=3.5, markevery=[1])  # centre → front
    (body_side,) = side.plot([], [], "-", color="0.15", lw=3.0, solid_capstyle="butt")
    legs_top, legs_side, feet_top, feet_side = [], [], [], []
    for leg in LEGS:
        colour = LEG_COLOURS[leg]
        legs_top.append(ax.plot([], [], "-o", color=colour, lw=1.8, ms=2.5)[0])
        legs_side.append(side.plot([], [], "-o", color=colour, lw=1.5, ms=2.0)[0])
        feet_top.append(ax.plot([], [], "o", color=colour, ms=7, mew=1.6)[0])
        feet_side.append(side.plot([], [], "o", color=colour, ms=6, mew=1.5)[0])
    clock = ax.text(0.01, 0.99, "", transform=ax.transAxes, ha="left", va="top", fontsize=9, family="monospace")
    handles = [Line2D([], [], color="0.4", marker="o", ls="none", ms=7, label="planted foot"),
               Line2D([], [], color="0.4", marker="o", ls="none", ms=7, mfc="white", mew=1.6, label="swinging foot"),
               Polygon(np.zeros((3, 2)), fc="tab:purple", ec="tab:purple", alpha=0.3, label="support polygon"),
               Line2D([], [], color="k", marker="o", ms=4, lw=1.2, label="centre of mass")]
    handles += [Line2D([], [], color=LEG_COLOURS[leg], lw=1.8, label=leg) for leg in LEGS]
    fig.legend(handles=handles, loc="outside lower center", fontsize=7.5, ncols=4, frameon=False)

    def draw(n: int) -> None:
        k = frames[n]
        planted = [i for i, leg in enumerate(LEGS) if leg in ticks.stance[k]]
        ring = outline[n]
        body_top.set_data(*np.vstack([ring, ring[:1]]).T)
        centre = ring.mean(axis=0)
        front = 0.5 * (ring[0] + ring[3])  # RF and LF
        head_top.set_data([centre[0], front[0]], [centre[1], front[1]])
        body_side.set_data([ring[:, 1].min(), ring[:, 1].max()], [hip_height, hip_height])
        for i in range(4):
            legs_top[i].set_data(top[n, i, :, 0], top[n, i, :, 1])
            legs_side[i].set_data(top[n, i, :, 1], height[n, i])
            down = i in planted
            for marker, (u, v) in ((feet_top[i], top[n, i, 3]), (feet_side[i], (top[n, i, 3, 1], height[n, i, 3]))):
                marker.set_data([u], [v])
                marker.set_markerfacecolor(LEG_COLOURS[LEGS[i]] if down else "white")
        if len(planted) >= 3:
            pts = top[n, planted, 3]
            c = pts.mean(axis=0)
            support.set_xy(pts[np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))])
            support.set_visible(True)
        else:
            support.set_visible(False)
        com_done.set_data(com[: k + 1, 0], com[: k + 1, 1])
        com_now.set_data([com[k, 0]], [com[k, 1]])
        clock.set_text(f"t = {ticks.t[k]:5.2f} s  {ticks.phase[k]}")

    frame_fps = rate / step
    if path.suffix.lower() == ".gif":
        # a GIF keeps each frame's delay in whole centiseconds, and PillowWriter truncates
        # 1000 / fps twice: give it an fps just under the delay that the frame should have
        writer = PillowWriter(fps=1000.0 / (gif_delay_ms(rate, fps) + 0.5))
    else:
        writer = FFMpegWriter(fps=frame_fps, codec="h264")  # matplotlib adds -pix_fmt yuv420p
    part = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        with writer.saving(fig, str(part), DPI):
            for n in range(len(frames)):
                draw(n)
                writer.grab_frame()
        os.replace(part, path)
    except OSError as exc:
        raise BadInput(f"--animate: cannot write {path}: {exc.strerror or exc}") from None
    except Exception as exc:  # ffmpeg failing part-way comes back as a CalledProcessError
        import subprocess

        if isinstance(exc, subprocess.CalledProcessError):
            raise BadInput(f"--animate: ffmpeg could not write {path.name} (exit status {exc.returncode})") from None
        raise
    finally:
        plt.close(fig)
        if part.exists():
            part.unlink()
    return path
