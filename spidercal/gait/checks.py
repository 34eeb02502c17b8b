"""Every check a tick must pass before it is sent, for a planned walk and a live drive alike.

The joint rules — limits, pulses, speed — are the safety gate's (:meth:`SafetyGate.check_q`,
one vectorised pass over a (T, 4, 3) frame array); the rest are the gait's:

- every foot reachable, and the joints within their limits where they really are (under
  their load: ``θ − offset``) as well as where they are told to go (``q``);
- every joint's acceleration and jerk within ``servo.max_accel`` and ``servo.max_jerk``;
- the centre of mass and the zero-moment point ``stability_margin`` inside the planted feet;
- every planted foot in its reach sector;
- the body's acceleration and jerk within ``gait.max_body_accel`` and ``max_body_jerk``;
- no servo asked for more than ``servo.max_load`` of its stall torque.

:class:`~spidercal.errors.Refused` names the tick (its time and phase), the servo or the
leg, the value and the bound.
"""

from __future__ import annotations

import numpy as np

from ..errors import Overloaded, Refused, TooFast
from ..kinematics import JOINTS, LEGS

TOLERANCE = 1e-6  # cm / rad of round-off a check forgives
NAMES = [[f"{leg}.{j}" for j in JOINTS] for leg in LEGS]


class History:
    """The last three ticks' q and CoM, for the differences that span a step's edge."""

    def __init__(self, q: np.ndarray, com: np.ndarray):
        self.q = np.repeat(np.asarray(q, dtype=float)[None], 3, axis=0)
        self.com = np.repeat(np.asarray(com, dtype=float)[None], 3, axis=0)

    def push(self, q: np.ndarray, com: np.ndarray) -> None:
        self.q = np.concatenate([self.q, q])[-3:]
        self.com = np.concatenate([self.com, com])[-3:]


def check_ticks(robot, ticks, history: History, gate, loads_strict: bool = True) -> None:
    """Check ``ticks`` (a list of :class:`~.drive.Tick`, in order, following ``history``);
    :class:`Refused` at the first that fails. ``history`` moves on to them."""
    if not ticks:
        return
    where = [f"{t.t:.2f} s ({t.phase})" for t in ticks]
    theta = np.array([t.theta for t in ticks])
    if not np.isfinite(theta).all():
        k, i = np.argwhere(~np.isfinite(theta).all(axis=-1))[0]
        raise Refused(f"{where[k]}: {LEGS[i]} cannot reach its foot; nothing moved")
    q = np.array([t.q for t in ticks])
    gate.check_q(q, start=history.q[-1], labels=where)
    cal = robot.cal
    reached = cal.q(theta)
    below, above = reached < cal.lower - 1e-9, reached > cal.upper + 1e-9
    if below.any() or above.any():
        k, i, j = np.argwhere(below | above)[0]
        side = "negative_limit" if below[k, i, j] else "positive_limit"
        raise Refused(f"{where[k]}: {NAMES[i][j]} under its load would sit at q {reached[k, i, j]:+.4f} rad, past its "
                      f"{side}; nothing moved")
    dt = robot.dt
    seq = np.concatenate([history.q, q])  # three before, then these
    acc = (seq[2:] - 2 * seq[1:-1] + seq[:-2]) / dt**2  # centred on ticks −2 … T − 2
    jerk = np.diff(acc, axis=0) / dt
    # each (T, 4, 3), entry k the difference whose newest tick is tick k: it is named
    for order, kind, val, lim, unit in ((2, "acceleration", acc[1:], cal.max_accel, "rad/s²"),
                                        (3, "jerk", jerk, cal.max_jerk, "rad/s³")):
        bad = np.abs(val) > lim * (1 + 1e-9)
        if bad.any():
            k, i, j = np.argwhere(bad)[0]
            raise TooFast(f"{where[k]}: {NAMES[i][j]} would need {abs(val[k, i, j]):.3g} {unit} "
                          f"of {kind}, above its {lim[i, j]:g}; nothing moved", (LEGS[i], JOINTS[j]),
                          abs(val[k, i, j]) / lim[i, j], order)
    need = robot.margin
    for k, t in enumerate(ticks):
        if t.margin < need - TOLERANCE:
            raise Refused(f"{where[k]}: the centre of mass is {t.margin:+.2f} cm inside the support polygon "
                          f"(stability_margin {need:g}); nothing moved")
        if t.zmp_margin < need - TOLERANCE:
            raise Refused(f"{where[k]}: the ZMP is {t.zmp_margin:+.2f} cm inside the support polygon "
                          f"(stability_margin {need:g}); nothing moved")
    tips = np.array([[tt[0], tt[2]] for t in ticks for tt in t.feet]).reshape(len(ticks), 4, 2)
    planted = np.array([t.planted for t in ticks])
    room = np.where(planted, robot.sector_set.room(tips), np.inf)
    if (room < -TOLERANCE).any():
        k, i = np.argwhere(room < -TOLERANCE)[0]
        raise Refused(f"{where[k]}: {LEGS[i]}'s planted foot is {-room[k, i]:.2f} cm outside its sector; nothing moved")
    com = np.array([t.com for t in ticks])
    cseq = np.concatenate([history.com, com])
    a = (cseq[2:] - 2 * cseq[1:-1] + cseq[:-2]) / dt**2
    j = np.diff(a, axis=0) / dt
    an, jn = np.linalg.norm(a[1:], axis=1), np.linalg.norm(j, axis=1)
    if (an > robot.body_accel * (1 + 1e-6) + 1e-6).any():
        k = int(np.argmax(an > robot.body_accel * (1 + 1e-6) + 1e-6))
        raise Refused(f"{where[max(k - 1, 0)]}: the body would accelerate at {an[k]:.0f} cm/s² (max_body_accel "
                      f"{robot.body_accel:g}); nothing moved")
    if (jn > robot.body_jerk * (1 + 1e-6) + 1e-6).any():
        k = int(np.argmax(jn > robot.body_jerk * (1 + 1e-6) + 1e-6))
        raise Refused(f"{where[k]}: the body's jerk would be {jn[k]:.0f} cm/s³ (max_body_jerk "
                      f"{robot.body_jerk:g}); nothing moved")
    if loads_strict:
        load = np.array([t.load for t in ticks])
        cap = robot.max_load
        over = load > cap + 1e-9
        if over.any():
            k, i, jj = np.argwhere(over)[0]
            raise Overloaded(f"{where[k]}: {NAMES[i][jj]} would need {load[k, i, jj]:.1%} of its stall torque "
                             f"(servo.max_load {cap[i, jj]:.0%}); nothing moved", (LEGS[i], JOINTS[jj]),
                             load[k, i, jj])
    history.push(q, com)

