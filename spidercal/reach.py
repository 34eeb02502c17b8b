"""Reach sectors: where each foot may stand, and proof that it can.

The thesis (§3.1) describes a foot by the hip angle φ = θ1 and the radial
extension r of the leg plane, and lets it stand in an annular sector around the
hip axis: ``r_off ≤ r ≤ r_off + r_reach``, ``φ`` over ``φ_op`` (90°) spanning
the leg's quadrant, from the body's ±z direction to its ±x direction, centred
on the quadrant's diagonal (RF: φ from 0 to 90°, centre 45°)::

            +z (forward)
             ^      . ' ' .  r_off + r_reach
             |   .'         `.
             |  /   . - - .   \\
             | /  .'  r_off `.  \\
             |/  /           \\   |        RF's sector, seen from above,
        hip  o--+-------------+--+---> +x  around its hip axis
                 φ = 90° edge

**The tip offset.** The tip sits ``d3x`` to the side of the leg plane, so the
foot is at ``hip + r·(sin φ, cos φ) + d3x·(cos φ, −sin φ)``. spidercal keeps the
thesis's coordinates: the sector is defined in (φ, r), and its image in foot
coordinates is a slightly shifted annulus — arcs of radius ``√(r² + d3x²)``
about the hip and straight edges running parallel to the ±z / ±x directions,
``d3x`` beside them. The planner and the validator both use this exact image
(:meth:`Sector.foot`, :meth:`Sector.leg_coords`); nothing is approximated.

Because θ1 = φ exactly in these coordinates, joint 1 only has to cover the
sector's angular span, and joints 2–3 only the radial band at each height.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import JOINTS, LEGS, QUADRANT, REACH_REASONS, inverse, theta_to_q
from .profile.model import Profile


@dataclass(frozen=True)
class Sector:
    """One leg's reach sector. Angles rad (bearing from +z toward +x), lengths cm."""

    leg: str
    hip: np.ndarray  # (x, z) of the joint-1 axis
    centre_bearing: float  # φ of the sector's bisector
    width: float  # φ_op
    r_inner: float  # r_off
    r_outer: float  # r_off + r_reach
    d3x: float
    ground_y: float  # −H: the feet stand here
    swing_top_y: float  # −H + h: the highest point of a swing

    @property
    def phi_range(self) -> tuple[float, float]:
        return self.centre_bearing - self.width / 2, self.centre_bearing + self.width / 2

    @property
    def r_centre(self) -> float:
        """Eq. (3.2): the mean of the two radii."""
        return (self.r_inner + self.r_outer) / 2

    def foot(self, phi, r, y=None) -> np.ndarray:
        """Foot position(s) for sector coordinates; ``(..., 3)`` when ``y`` is given, else ``(..., 2)``."""
        phi = np.asarray(phi, dtype=float)
        r = np.asarray(r, dtype=float)
        s, c = np.sin(phi), np.cos(phi)
        x = self.hip[0] + r * s + self.d3x * c
        z = self.hip[1] + r * c - self.d3x * s
        if y is None:
            return np.stack(np.broadcast_arrays(x, z), axis=-1)
        return np.stack(np.broadcast_arrays(x, np.asarray(y, dtype=float), z), axis=-1)

    def leg_coords(self, xz) -> tuple[np.ndarray, np.ndarray]:
        """``(φ, r)`` of foot points ``(..., 2)``; r is NaN inside the tip-offset circle."""
        xz = np.asarray(xz, dtype=float)
        dx = xz[..., 0] - self.hip[0]
        dz = xz[..., 1] - self.hip[1]
        r2 = dx * dx + dz * dz - self.d3x**2
        r = np.sqrt(np.where(r2 >= 0, r2, np.nan))
        phi = np.arctan2(dx, dz) - np.arctan2(self.d3x, r)
        phi = self.centre_bearing + np.mod(phi - self.centre_bearing + np.pi, 2 * np.pi) - np.pi
        return phi, r

    def contains(self, xz, tol: float = 1e-9) -> np.ndarray:
        phi, r = self.leg_coords(xz)
        lo, hi = self.phi_range
        with np.errstate(invalid="ignore"):
            return (phi >= lo - tol) & (phi <= hi + tol) & (r >= self.r_inner - tol) & (r <= self.r_outer + tol)

    @property
    def centre(self) -> np.ndarray:
        """C_i (eqs. 3.2–3.3) as a foot point ``(x, z)``."""
        return self.foot(self.centre_bearing, self.r_centre)


def sectors(profile: Profile) -> dict[str, Sector]:
    """The four legs' sectors at the profile's body height and step height."""
    out = {}
    for leg in LEGS:
        geo = profile.legs[leg]
        sx, sz = QUADRANT[leg]
        out[leg] = Sector(
            leg=leg,
            hip=np.array([float(geo.mount[0]), float(geo.mount[2])]),
            centre_bearing=float(np.arctan2(sx, sz)),
            width=float(profile.gait.phi_op),
            r_inner=float(profile.gait.r_off),
            r_outer=float(profile.gait.r_off + profile.gait.r_reach),
            d3x=float(geo.d3x),
            ground_y=-float(profile.body.height),
            swing_top_y=-float(profile.body.height) + float(profile.gait.step_height),
        )
    return out


LIMIT_TOLERANCE = 1e-9  # rad: rounding at a sector edge that sits exactly on a limit


@dataclass
class LegReach:
    """How well one leg serves its sector (all of it, from the ground to the swing top)."""

    leg: str
    samples: int
    coverage: float  # percent of sample points reachable within the joint limits
    worst_point: tuple[float, float, float]  # foot (x, y, z) with the smallest margin
    worst_joint: str  # servo name, e.g. "RF.3"
    worst_limit: str  # "negative_limit", "positive_limit", or "reach" (out of the leg's length)
    worst_margin: float  # rad; negative where a limit is exceeded, -inf where unreachable
    worst_reason: str
    margins: dict[str, tuple[float, float]]  # servo → (to negative limit, to positive limit), rad
    failing_points: int


def sample_sector(sector: Sector, n_phi: int = 91, n_r: int = 41, n_y: int = 9) -> np.ndarray:
    """A grid of foot points ``(N, 3)`` over the sector, edges included, from ground to swing top."""
    lo, hi = sector.phi_range
    phi = np.linspace(lo, hi, n_phi)
    r = np.linspace(sector.r_inner, sector.r_outer, n_r)
    y = np.linspace(sector.ground_y, sector.swing_top_y, n_y)
    P, R, Y = np.meshgrid(phi, r, y, indexing="ij")
    return sector.foot(P.ravel(), R.ravel(), Y.ravel())


def analyse_leg(profile: Profile, leg: str, points: np.ndarray) -> LegReach:
    """IK every point, compare with the joint limits, and sum up."""
    geo = profile.legs[leg].geometry
    offsets = np.array([float(profile.joint(leg, j).offset) for j in JOINTS])
    lower, upper = np.array([profile.limits(leg, j) for j in JOINTS]).T
    sol = inverse(geo, points, hip_zero=offsets[0], hip_range=profile.hip_range(leg))
    q = theta_to_q(sol.theta, offsets)
    # room to each limit, (N, 6): joints 1-3 to their negative, then positive limits
    room = np.concatenate([q - lower, upper - q], axis=1)
    room[~sol.reachable] = -np.inf
    per_point = room.min(axis=1)
    ok = per_point >= -LIMIT_TOLERANCE
    names = [f"{leg}.{j}" for j in JOINTS]

    ranked = room
    if ok.all():
        # Everything is served. The sector's angular edges sit exactly on joint 1's
        # limits by design (θ1 = φ): a limit whose least room is 0 is an edge, not
        # news. Rank the points by the room to the other limits.
        on_edge = np.abs(room.min(axis=0)) <= LIMIT_TOLERANCE
        if not on_edge.all():
            ranked = np.where(on_edge, np.inf, room)
    worst, col = np.unravel_index(int(np.argmin(ranked)), ranked.shape)
    if not sol.reachable[worst]:
        worst_joint, worst_limit = f"{leg}.2", "reach"
        reason = REACH_REASONS[int(sol.reason[worst])]
    else:
        side, j = divmod(int(col), 3)
        worst_joint = names[j]
        worst_limit = ("negative_limit", "positive_limit")[side]
        reason = (
            "within the limits"
            if ok[worst]
            else f"q = {q[worst, j]:+.4f} rad is past {worst_limit} {(lower, upper)[side][j]:+.4f} rad"
        )
    served = sol.reachable
    margins = {
        name: (
            float(np.min(room[served, j])) if served.any() else float("-inf"),
            float(np.min(room[served, j + 3])) if served.any() else float("-inf"),
        )
        for j, name in enumerate(names)
    }
    return LegReach(
        leg=leg,
        samples=len(points),
        coverage=100.0 * float(np.mean(ok)),
        worst_point=tuple(float(v) for v in points[worst]),
        worst_joint=worst_joint,
        worst_limit=worst_limit,
        worst_margin=float(room[worst, col]),
        worst_reason=reason,
        margins=margins,
        failing_points=int(np.count_nonzero(~ok)),
    )


def analyse_reach(profile: Profile) -> dict[str, LegReach]:
    """Every leg against its sector at standing height and over the whole swing."""
    return {leg: analyse_leg(profile, leg, sample_sector(s)) for leg, s in sectors(profile).items()}


@dataclass
class LargestSector:
    leg: str
    r_off: float | None  # None when no radius serves the whole angular span and heights
    r_reach: float
    phi_ok: bool  # joint 1 covers the sector's angular span


def largest_sector(profile: Profile, leg: str, step: float = 0.01, n_y: int = 41) -> LargestSector:
    """The widest radial band [r_off, r_off + r_reach] this leg can serve from the
    ground to the top of the swing, and whether joint 1 covers the angular span.

    In sector coordinates θ1 = φ, so the angular span depends on joint 1 only
    and each radius on joints 2–3 only (and not on φ): a radius is served when
    every height from −H to −H + h is reachable within the limits of joints 2–3.
    """
    sector = sectors(profile)[leg]
    d = profile.legs[leg]
    offsets = np.array([float(profile.joint(leg, j).offset) for j in JOINTS])
    lower, upper = np.array([profile.limits(leg, j) for j in JOINTS]).T
    lo, hi = sector.phi_range
    phi_ok = bool(theta_to_q(lo, offsets[0]) >= lower[0] - LIMIT_TOLERANCE and theta_to_q(hi, offsets[0]) <= upper[0] + LIMIT_TOLERANCE)

    radii = np.arange(step, float(d.d1 + d.d2 + d.d3) + step, step)
    y = np.linspace(sector.ground_y, sector.swing_top_y, n_y)
    R, Y = np.meshgrid(radii, y, indexing="ij")
    pts = sector.foot(sector.centre_bearing, R.ravel(), Y.ravel())
    sol = inverse(d.geometry, pts, hip_zero=offsets[0], hip_range=profile.hip_range(leg))
    q = theta_to_q(sol.theta, offsets)
    with np.errstate(invalid="ignore"):
        ok = (q[:, 1:] >= lower[1:] - LIMIT_TOLERANCE) & (q[:, 1:] <= upper[1:] + LIMIT_TOLERANCE)
    served = (sol.reachable & ok.all(axis=1)).reshape(R.shape).all(axis=1)
    best_len, best_start = 0, None
    i = 0
    while i < len(radii):
        if served[i]:
            j = i
            while j < len(radii) and served[j]:
                j += 1
            if j - i > best_len:
                best_len, best_start = j - i, i
            i = j
        else:
            i += 1
    if best_start is None:
        return LargestSector(leg, None, 0.0, phi_ok)
    r0 = float(radii[best_start])
    r1 = float(radii[best_start + best_len - 1])
    return LargestSector(leg, r0, r1 - r0, phi_ok)


class SectorSet:
    """The four sectors as arrays, for fast tests over many foot points at once.

    In the basis of an edge's bearing φe, a foot point ``hip + r·u(φ) + d3x·u⊥(φ)``
    has ``(foot − hip)·u⊥(φe) = r·sin(φ − φe) + d3x·cos(φ − φe)``, which grows
    with φ: so ``φ ≥ lo`` is ``(foot − hip)·u⊥(lo) ≥ d3x`` and ``φ ≤ hi`` is
    ``(foot − hip)·u⊥(hi) ≤ d3x`` — two half-planes (the edges are straight
    lines, see the module docstring) — and the radial band is
    ``r_in² ≤ |foot − hip|² − d3x² ≤ r_out²``. :meth:`room` is the smallest slack
    of the four, in cm (positive inside): how far a foot may still move.
    """

    def __init__(self, secs: dict[str, Sector]):
        legs = [secs[leg] for leg in LEGS]
        self.hip = np.array([s.hip for s in legs])  # (4, 2)
        lo = np.array([s.phi_range[0] for s in legs])
        hi = np.array([s.phi_range[1] for s in legs])
        self.perp_lo = np.stack([np.cos(lo), -np.sin(lo)], axis=-1)
        self.perp_hi = np.stack([np.cos(hi), -np.sin(hi)], axis=-1)
        self.d3x = np.array([s.d3x for s in legs])
        self.r_inner = np.array([s.r_inner for s in legs])
        self.r_outer = np.array([s.r_outer for s in legs])
        self.bearing = np.array([s.centre_bearing for s in legs])

    def leg_coords(self, feet: np.ndarray) -> np.ndarray:
        """``(φ, r)`` (``(..., 4, 2)``) of foot points ``(..., 4, 2)``: the hip angle and radial
        extension of :meth:`Sector.leg_coords`, φ unwrapped about each sector's bisector."""
        feet = np.asarray(feet, dtype=float)
        x = feet[..., 0] - self.hip[:, 0]
        z = feet[..., 1] - self.hip[:, 1]
        r = np.sqrt(np.maximum(x * x + z * z - self.d3x * self.d3x, 0.0))
        phi = np.arctan2(x, z) - np.arctan2(self.d3x, r)
        phi = self.bearing + np.mod(phi - self.bearing + np.pi, 2 * np.pi) - np.pi
        return np.stack([phi, r], axis=-1)

    def foot(self, coords: np.ndarray) -> np.ndarray:
        """Foot points ``(..., 4, 2)`` of leg coordinates ``(..., 4, 2)`` (the inverse of :meth:`leg_coords`)."""
        coords = np.asarray(coords, dtype=float)
        phi, r = coords[..., 0], coords[..., 1]
        s, c = np.sin(phi), np.cos(phi)
        return np.stack([self.hip[:, 0] + r * s + self.d3x * c, self.hip[:, 1] + r * c - self.d3x * s], axis=-1)

    def room(self, feet: np.ndarray) -> np.ndarray:
        """Slack (cm, ``(..., 4)``) of foot points ``(..., 4, 2)`` (legs in ``LEGS`` order) in their sectors."""
        feet = np.asarray(feet, dtype=float)
        x = feet[..., 0] - self.hip[:, 0]
        z = feet[..., 1] - self.hip[:, 1]
        a = x * self.perp_lo[:, 0] + z * self.perp_lo[:, 1] - self.d3x
        b = self.d3x - (x * self.perp_hi[:, 0] + z * self.perp_hi[:, 1])
        r = np.sqrt(np.maximum(x * x + z * z - self.d3x * self.d3x, 0.0))
        return np.minimum(np.minimum(a, b), np.minimum(r - self.r_inner, self.r_outer - r))

    def contains(self, feet: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        return self.room(feet) >= -tol
