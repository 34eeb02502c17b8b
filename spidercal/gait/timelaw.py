"""Time laws: how a motion of fraction 0 → 1 is spread over its duration.

Every law here starts and ends at rest (zero speed and acceleration), so that
a foot lifts off and touches down without a jolt, and has a bounded jerk.
"""

from __future__ import annotations

import numpy as np

#: the swing's accelerating fraction: speeds up over the first 35 % of the
#: swing, cruises, slows down over the last 35 %
SWING_BLEND = 0.35


def blended(tau: np.ndarray, blend: float = SWING_BLEND) -> np.ndarray:
    """Fraction done at normalised time ``tau`` in [0, 1].

    The speed rises as a raised cosine over ``blend`` of the time, holds at
    ``1 / (1 − blend)``, and falls the same way: a jerk-bounded trapezoid. Its
    peak speed is ``1/(1 − blend)`` (1.54 for 0.35; a quintic's is 1.88), so a
    swing gets closer to the joints' top speed for the same acceleration.
    """
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    b = float(blend)
    v = 1.0 / (1.0 - b)

    def ramp(x):  # ∫0..x of v·(1 − cos(π s / b))/2 ds, x ≤ b
        return v * (x / 2.0 - b * np.sin(np.pi * x / b) / (2.0 * np.pi))

    # the end mirrors the start: what is left to go is ramp(1 − τ)
    out = np.where(tau < b, ramp(np.minimum(tau, b)), ramp(b) + v * (tau - b))
    out = np.where(tau > 1.0 - b, 1.0 - ramp(np.clip(1.0 - tau, 0.0, b)), out)
    return np.clip(out, 0.0, 1.0)


def quintic(tau: np.ndarray) -> np.ndarray:
    """The minimum-jerk law 10τ³ − 15τ⁴ + 6τ⁵ (zero speed and acceleration at both ends)."""
    s = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def raised_cosine_progress(t: np.ndarray, total: float, up: float, down: float) -> tuple[np.ndarray, float]:
    """Progress ``u(t)`` from 0 to 1 over ``total`` s and its cruise rate ``U`` (1/s).

    The rate rises as a raised cosine over ``up`` s, holds, and falls over the
    last ``down`` s: ``U = 1 / (total − (up + down)/2)``. Rate and acceleration
    are continuous; the peak acceleration is ``U·π/(2·up)`` (and ``/down``).
    """
    t = np.asarray(t, dtype=float)
    up = min(up, total / 2)
    down = min(down, total / 2)
    rate = 1.0 / (total - (up + down) / 2.0)

    def area(x, length):  # ∫0..x of (1 − cos(π s/length))/2 ds
        return x / 2.0 - length * np.sin(np.pi * x / length) / (2.0 * np.pi) if length > 0 else 0.0 * x

    a = np.clip(t, 0.0, up)
    u = rate * area(a, up)
    u = u + rate * np.clip(t - up, 0.0, max(total - up - down, 0.0))
    left = np.clip(total - t, 0.0, down)
    u_end_full = 1.0
    u = np.where(t > total - down, u_end_full - rate * area(left, down), u)
    return np.clip(u, 0.0, 1.0), rate


#: the ramp shares a cruise swing may use (of its time, at each end), tried smallest first
RAMPS = np.array([0.06, 0.08, 0.1, 0.125, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5])


def _ramp_area(x):
    """∫0..x of the raised cosine (1 − cos πs)/2, x in [0, 1]."""
    return x / 2.0 - np.sin(np.pi * x) / (2.0 * np.pi)


def cruise_ramp(delta, v0, v1, duration, max_accel, max_jerk):
    """The ramp share ρ (per element) and the cruise speed of :func:`cruise` for a move of ``delta``.

    The smallest ramp whose acceleration and jerk stay within the bounds gives the lowest
    cruise speed (the shortest time at a joint's top speed); when none does, the gentlest (½).
    All arguments broadcast; returns (ρ, v_cruise) shaped like their broadcast.
    """
    delta, v0, v1, T = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (delta, v0, v1, duration)))
    rho = RAMPS.reshape((-1,) + (1,) * delta.ndim)
    vc = (delta / T - (v0 + v1) * rho / 2.0) / (1.0 - rho)
    dv = np.maximum(np.abs(vc - v0), np.abs(vc - v1))
    acc = dv * np.pi / (2.0 * rho * T)
    jerk = dv * np.pi**2 / (2.0 * (rho * T) ** 2)
    fine = (acc <= max_accel) & (jerk <= max_jerk)
    speed = np.where(fine, np.maximum(np.abs(vc), np.maximum(np.abs(v0), np.abs(v1))), np.inf)
    pick = np.where(fine.any(axis=0), np.argmin(speed, axis=0), len(RAMPS) - 1)
    chosen = np.take_along_axis(vc, pick[None], axis=0)[0]
    return RAMPS[pick], chosen


def cruise(tau: np.ndarray, p0, v0, p1, v1, duration, max_accel=np.inf, max_jerk=np.inf, a0=0.0, a1=0.0) -> np.ndarray:
    """From ``p0`` moving at ``v0`` (/s) to ``p1`` moving at ``v1`` in ``duration`` s: the speed
    blends from ``v0`` to a cruise speed by a raised cosine, holds, and blends into ``v1``.

    A joint at its top speed spends its time cruising: a quintic's peak speed is 1.88×
    its mean, this law's only ``1/(1 − ρ)`` of it, ρ being the share of the time each
    blend takes — the smallest that keeps acceleration (``π·Δv/(2ρT)``) and jerk
    (``π²·Δv/(2ρ²T²)``) within ``max_accel`` and ``max_jerk`` (:func:`cruise_ramp`).
    Speed is continuous; the acceleration starts at ``a0`` and ends at ``a1`` (a term
    that fades out within each blend: a foot leaves the ground the way its stance moved it).

    ``tau`` (S,) in [0, 1]; the rest broadcast to (..., D); returns (S, ..., D).
    """
    p0, v0, p1, v1, a0, a1 = (np.asarray(a, dtype=float) for a in (p0, v0, p1, v1, a0, a1))
    T = np.asarray(duration, dtype=float)
    rho, vc = cruise_ramp(p1 - p0, v0, v1, T, max_accel, max_jerk)
    s = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0).reshape((-1,) + (1,) * rho.ndim)
    head = p0 + T * (v0 * s + (vc - v0) * rho * _ramp_area(np.minimum(s / rho, 1.0)))
    middle = p0 + T * ((v0 + vc) * rho / 2.0 + vc * (s - rho))
    left = 1.0 - s
    tail = p1 - T * (v1 * left + (vc - v1) * rho * _ramp_area(np.minimum(left / rho, 1.0)))
    out = np.where(s < rho, head, np.where(s > 1.0 - rho, tail, middle))
    # the ends' accelerations: x²/2·(1 − x)³-like terms (value and slope 0 at both ends of the
    # blend, curvature 1 at its outer end and 0 at its inner one)
    x = np.minimum(s / rho, 1.0)
    y = np.minimum(left / rho, 1.0)
    bend = lambda u: 0.5 * u**2 * (1.0 - u) ** 3  # noqa: E731  (curvature 1 at u = 0, everything 0 at u = 1)
    return out + bend(x) * (rho * T) ** 2 * a0 + bend(y) * (rho * T) ** 2 * a1
