"""How the body follows its command: its velocity over a stretch of ticks, and how soon a change
of command is taken up.

A crawl's body does not move at a steady speed: it sways over each support triangle in
turn and surges while four feet are down, so its velocity tick by tick says little. Over a
whole gait cycle the sway cancels; :func:`velocity` is the mean over any stretch, in the
body's own frame (``vx`` right, ``vz`` forward, ``wz`` right turn, as a command), and
:func:`half_taken_up` looks at it over one cycle centred on each tick (a centred window:
a steady ramp crosses its midpoint when the ramp does, not half a cycle later).
"""

from __future__ import annotations

import math

import numpy as np


def velocity(ticks, i: int, j: int) -> np.ndarray:
    """The body's mean velocity from tick ``i`` to tick ``j`` (indices into ``ticks``): (vx, vz cm/s,
    wz rad/s) in its frame at the middle heading."""
    a, b = ticks[i].body, ticks[j].body
    dt = ticks[j].t - ticks[i].t
    yaw = 0.5 * (a[2] + b[2])
    c, s = math.cos(yaw), math.sin(yaw)
    rel = b[:2] - a[:2]  # world x, z; the body's frame turned yaw to the right of it
    return np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1], b[2] - a[2]]) / dt


def half_taken_up(ticks, t_change: float, before, after, cycle: int, rho: float) -> float | None:
    """Seconds from ``t_change`` (when the command went from ``before`` to ``after``, both as
    followed) until the body's velocity, over one ``cycle`` (ticks) centred on each tick, has
    come half the way: its progress along the change (twists, ``wz`` weighed by ``rho``, a
    foot's distance from the centre) reaches 0.5. None when it never does in ``ticks``."""
    h = max(1, int(cycle) // 2)
    w0 = np.array([before[0], before[1], rho * before[2]], dtype=float)
    w1 = np.array([after[0], after[1], rho * after[2]], dtype=float)
    change = w1 - w0
    size = float(change @ change)
    if size < 1e-12:
        return 0.0
    for i in range(h, len(ticks) - h):
        t = ticks[i].t
        if t < t_change - 1e-9:
            continue
        v = velocity(ticks, i - h, i + h)
        got = np.array([v[0], v[1], rho * v[2]])
        if float((got - w0) @ change) / size >= 0.5:
            return t - t_change
    return None
