"""The crawl planner's geometry: how far a foot can step, in which order.

These are the thesis's building blocks, as pure functions of the reach sectors
(:mod:`spidercal.reach`), all in the body frame seen from above, ``(x, z)`` cm:

- :func:`boundary_crossings` — a straight foot path through a point, against the
  sector's boundary (two arcs, two straight edges: at most six candidates, §2.4);
- :func:`step_limits` / :func:`max_step` — how far each foot may go from its
  sector centre C_i along the motion direction, and the minimum over the legs;
- :func:`rotation_limit` / :func:`max_rotation` — the same for a body turn;
- :func:`step_count` — k = ceil(|v| / max_step), or more steps when the turn
  needs them (§2.5);
- :func:`critical_angle` — eq. (3.4): the bearing of a sector centre seen from
  the centre of mass;
- :func:`step_order` — §2.7: the leg whose quadrant holds the motion direction,
  the diagonally opposite one, then of the other two the one whose critical
  direction the motion is nearer.

Bearings are measured as everywhere in spidercal: from +z toward +x.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics import LEGS, QUADRANT
from ..reach import Sector

DIAGONAL = {"RF": "LB", "LB": "RF", "RB": "LF", "LF": "RB"}
_TOL = 1e-9


def _unit(direction) -> np.ndarray:
    d = np.asarray(direction, dtype=float)
    norm = float(np.hypot(*d))
    if not norm > 0 or not math.isfinite(norm):
        raise ValueError(f"a motion direction needs a length, got {tuple(d)}")
    return d / norm


def boundary_crossings(sector: Sector, point, direction) -> list[float]:
    """Every ``t`` where ``point + t·direction`` meets the sector's boundary, sorted.

    The boundary in foot coordinates (see :mod:`spidercal.reach`): arcs of radius
    √(r² + d3x²) about the hip for r = r_off and r_off + r_reach, kept where the
    leg angle lies within the sector's span; and the two edges, straight lines
    ``hip + d3x·u⊥(φe) + r·u(φe)`` for the span's end bearings φe, kept for r
    within the radii. ``direction`` must have unit length for ``t`` to be cm.
    """
    p = np.asarray(point, dtype=float)
    n = _unit(direction)
    rel = p - sector.hip
    lo, hi = sector.phi_range
    hits: list[float] = []
    for r in (sector.r_inner, sector.r_outer):
        rho2 = r * r + sector.d3x**2
        # |rel + t n|² = rho²  →  t² + 2 (rel·n) t + |rel|² − rho² = 0
        b = float(rel @ n)
        c = float(rel @ rel) - rho2
        disc = b * b - c
        if disc < 0:
            continue
        for t in (-b - math.sqrt(disc), -b + math.sqrt(disc)):
            phi, _ = sector.leg_coords(p + t * n)
            if lo - _TOL <= float(phi) <= hi + _TOL:
                hits.append(t)
    for phi_e in (lo, hi):
        u = np.array([math.sin(phi_e), math.cos(phi_e)])
        u_perp = np.array([math.cos(phi_e), -math.sin(phi_e)])
        base = sector.hip + sector.d3x * u_perp
        # p + t n = base + r u   →   [n, −u] [t, r]ᵀ = base − p
        m = np.column_stack([n, -u])
        if abs(np.linalg.det(m)) < 1e-12:
            continue  # the path runs parallel to this edge
        t, r = np.linalg.solve(m, base - p)
        if sector.r_inner - _TOL <= r <= sector.r_outer + _TOL:
            hits.append(float(t))
    return sorted(hits)


def step_limits(sector: Sector, direction) -> tuple[float, float]:
    """How far the foot may go from C_i along ``+direction`` and along ``−direction``
    before it first leaves the sector (both ≥ 0, cm)."""
    hits = boundary_crossings(sector, sector.centre, direction)
    ahead = [t for t in hits if t > _TOL]
    behind = [-t for t in hits if t < -_TOL]
    if not ahead or not behind:  # pragma: no cover - C_i lies inside every valid sector
        raise ValueError(f"{sector.leg}: the sector centre is not inside its sector")
    return min(ahead), min(behind)


def max_step(sectors: dict[str, Sector], direction) -> float:
    """The thesis's maximum step along ``direction``: each leg's distance from C_i to
    its sector boundary in the motion direction, the minimum over the legs (§2.4)."""
    return min(step_limits(s, direction)[0] for s in sectors.values())


def _rotate(xz: np.ndarray, angle: float) -> np.ndarray:
    """Turn a point about the body origin by ``angle`` (positive: +z toward +x, a right turn)."""
    c, s = math.cos(angle), math.sin(angle)
    x, z = xz
    return np.array([c * x + s * z, -s * x + c * z])


def rotation_limit(sector: Sector, sign: int, resolution: float = 1e-6) -> float:
    """The largest turn ψ ≥ 0 of the foot about the body origin, from C_i, in the
    direction ``sign`` (+1 right, −1 left), with the whole arc inside the sector (rad)."""
    c = sector.centre
    # walk out in small steps to the first exit, then bisect it
    step = math.radians(0.5)
    inside = 0.0
    while inside < math.pi:
        nxt = inside + step
        if not bool(sector.contains(_rotate(c, sign * nxt))):
            lo, hi = inside, nxt
            while hi - lo > resolution:
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if bool(sector.contains(_rotate(c, sign * mid))) else (lo, mid)
            return lo
        inside = nxt
    return math.pi  # pragma: no cover - a sector holding a half turn around the body


def max_rotation(sectors: dict[str, Sector]) -> float:
    """The largest turn per step every foot can make from its centre, either way (rad)."""
    return min(rotation_limit(s, sign) for s in sectors.values() for sign in (+1, -1))


def step_count(distance: float, turn: float, max_step_cm: float, max_turn: float) -> tuple[int, float, float]:
    """§2.5: ``(k, step, turn_per_step)`` for a move of ``distance`` cm and a turn of ``turn`` rad.

    k = ceil(|v| / max_step); if the turn per step then exceeds ``max_turn``,
    k = ceil(|phi| / max_turn) instead. A move of nothing and no turn is 0 steps.
    """
    if not (math.isfinite(distance) and math.isfinite(turn)) or distance < 0:
        raise ValueError("distance and turn must be finite, distance not negative")
    if not (max_step_cm > 0 and max_turn > 0):
        raise ValueError("the maximum step and turn must be positive")
    k = math.ceil(distance / max_step_cm - 1e-12) if distance > 0 else 0
    if turn != 0 and (k == 0 or abs(turn) / k > max_turn):
        k = max(k, math.ceil(abs(turn) / max_turn - 1e-12))
    if k == 0:
        return 0, 0.0, 0.0
    return k, distance / k, turn / k


def critical_angle(sector: Sector, com_xz=(0.0, 0.0)) -> float:
    """Eq. (3.4): the bearing of the sector centre C_i seen from the centre of mass.

    The thesis writes α_c = atan((dx + C_ir·cos C_iφ) / (dz + C_ir·sin C_iφ)) for the
    CoM at the origin, with C_i relative to the hip; here C_i is the exact foot point
    (tip offset included) and the CoM may sit anywhere. Returns atan2(x, z) in rad.
    """
    cx, cz = sector.centre - np.asarray(com_xz, dtype=float)
    return math.atan2(cx, cz)


def _angle_between(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def leg_of_direction(direction) -> str:
    """The leg whose quadrant holds ``direction``; on an axis, the right and the front win."""
    x, z = _unit(direction)
    sx = 1 if x >= 0 else -1
    sz = 1 if z >= 0 else -1
    return next(leg for leg, q in QUADRANT.items() if q == (sx, sz))


def step_order(sectors: dict[str, Sector], direction, com_xz=(0.0, 0.0)) -> list[str]:
    """§2.7: the swing order of the four legs for a move along ``direction``.

    First the leg whose quadrant holds the direction, then its diagonal opposite
    (the body moves after these two); then, of the remaining two, the one whose
    critical direction (eq. 3.4) the motion direction is nearer, then the last.
    """
    first = leg_of_direction(direction)
    second = DIAGONAL[first]
    x, z = _unit(direction)
    heading = math.atan2(x, z)
    rest = [leg for leg in LEGS if leg not in (first, second)]
    rest.sort(key=lambda leg: _angle_between(heading, critical_angle(sectors[leg], com_xz)))
    return [first, second, *rest]
