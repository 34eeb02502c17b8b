"""Leg kinematics of the spider: forward and inverse, and the calibration chain.

Frames and units (docs/reference.md#body-frame-and-names): body frame with ``z``
forward, ``x`` to the right (seen from behind), ``y`` up, origin at the body centre seen
from above and at the lowest point of the body. Centimetres and radians throughout.

Array convention (after StanfordQuadruped): the four legs are ordered
``LEGS = ("RF", "RB", "LF", "LB")``; joint ``1`` hip yaw, ``2`` hip pitch,
``3`` knee. Angles of many targets are arrays of shape ``(..., 3)`` and feet
are arrays of shape ``(..., 3)`` holding ``(x, y, z)``.

Forward kinematics is thesis equation (2.1)::

    p = T(mount) · Ry(θ1) · T(0,0,d1) · Rx(θ2) · T(0,0,d2) · Rx(θ3) · T(d3x,0,d3) · o

Multiplied out (``s23 = sin(θ2+θ3)`` and so on)::

    R    = d1 + d2·cos θ2 + d3·cos(θ2+θ3)      radial extension in the leg plane
    down =      d2·sin θ2 + d3·sin(θ2+θ3)      how far the tip sits below joint 2
    p    = mount + (sin θ1·R + cos θ1·d3x,  −down,  cos θ1·R − sin θ1·d3x)

so seen from above the leg points along ``(sin θ1, cos θ1)`` — θ1 = 0 is the
body's +z (forward), θ1 = π/2 is +x (right): a positive angle turns +z toward
+x, a right turn. ``d3x`` moves the tip sideways, perpendicular to the leg
plane, by ``(cos θ1, −sin θ1)·d3x``. Positive θ2 turns the femur *down*
(``Rx`` turns +z toward −y), positive θ3 bends the knee further down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEGS: tuple[str, ...] = ("RF", "RB", "LF", "LB")
JOINTS: tuple[int, ...] = (1, 2, 3)

#: quadrant sign vectors (thesis table 2): ``(sx, sz)`` of each leg
QUADRANT: dict[str, tuple[int, int]] = {
    "RF": (+1, +1),
    "RB": (+1, -1),
    "LF": (-1, +1),
    "LB": (-1, -1),
}


@dataclass(frozen=True)
class LegGeometry:
    """The fixed dimensions of one leg (thesis table 1), cm.

    ``mount`` is joint 1's axis in the body frame, at the height of joint 2
    (the table's ``dx, dy, dz``); ``d1`` joint 1 → joint 2, ``d2`` joint 2 →
    joint 3, ``d3`` joint 3 → tip, ``d3x`` the tip's sideways offset.
    """

    mount: tuple[float, float, float]
    d1: float
    d2: float
    d3: float
    d3x: float

    @property
    def mount_array(self) -> np.ndarray:
        return np.asarray(self.mount, dtype=float)


def forward(leg: LegGeometry, theta: np.ndarray) -> np.ndarray:
    """Foot tip in the body frame for kinematic angles ``theta`` (rad).

    ``theta`` has shape ``(..., 3)``; the result has the same shape, in cm.
    """
    return _tip(leg.mount_array, leg.d1, leg.d2, leg.d3, leg.d3x, np.asarray(theta, dtype=float))


def _tip(mount, d1, d2, d3, d3x, theta: np.ndarray) -> np.ndarray:
    """Eq. (2.1) multiplied out (the module's docstring); the lengths broadcast against θ's
    leading axes (one leg's floats, or every leg's arrays)."""
    t1, t2, t3 = theta[..., 0], theta[..., 1], theta[..., 2]
    t23 = t2 + t3
    radial = d1 + d2 * np.cos(t2) + d3 * np.cos(t23)
    down = d2 * np.sin(t2) + d3 * np.sin(t23)
    s1, c1 = np.sin(t1), np.cos(t1)
    foot = np.empty(theta.shape, dtype=float)
    foot[..., 0] = s1 * radial + c1 * d3x
    foot[..., 1] = -down
    foot[..., 2] = c1 * radial - s1 * d3x
    return foot + mount


# Why a target can't be reached, in the order IK discovers it.
REACH_OK = 0
REACH_INSIDE_D3X = 1  # closer to the hip axis (seen from above) than the tip offset
REACH_TOO_FAR = 2  # beyond d2 + d3 from joint 2
REACH_TOO_CLOSE = 3  # nearer joint 2 than |d2 − d3|

REACH_REASONS = {
    REACH_OK: "reachable",
    REACH_INSIDE_D3X: "inside the tip offset circle around the hip axis",
    REACH_TOO_FAR: "beyond the leg's full extension",
    REACH_TOO_CLOSE: "closer to the hip than the folded leg reaches",
}


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`inverse` for N targets.

    ``theta`` (shape ``(..., 3)``, rad) is NaN where a target is unreachable;
    ``reachable`` is the boolean mask, ``reason`` one of the ``REACH_*`` codes.
    Nothing is clipped: an unreachable target stays unreachable.
    """

    theta: np.ndarray
    reachable: np.ndarray
    reason: np.ndarray

    @property
    def all_reachable(self) -> bool:
        return bool(np.all(self.reachable))


def inverse(
    leg: LegGeometry,
    foot: np.ndarray,
    hip_zero: float = 0.0,
    hip_range: tuple[float, float] | None = None,
) -> IKSolution:
    """Closed-form inverse kinematics, vectorised over targets.

    ``foot`` has shape ``(..., 3)`` (cm, body frame). ``hip_zero`` is the
    kinematic angle of joint 1 at its zero (the joint's ``offset``); θ1 is
    returned within ``hip_zero ± π`` so that it never wraps through ±π in the
    middle of a leg's working range (the back legs work around ±180°).

    Joint 1: seen from above, the tip lies at ``R·u + d3x·u⊥`` from the hip
    axis, with ``u = (sin θ1, cos θ1)`` and ``u⊥ = (cos θ1, −sin θ1)``; so its
    distance is ``ρ = √(R² + d3x²)`` and its bearing
    ``atan2(x, z) = θ1 + atan2(d3x, R)``. That leaves two leg planes: ``R ≥ 0``
    (the leg points toward the foot) and ``R < 0`` (it points away, the knee
    folded back past the hip axis), apart in θ1 by ``π − 2·atan(|d3x|/|R|)``.
    The one whose θ1 lies in ``hip_range`` (kinematic θ1 limits; default
    ``hip_zero ± π/2``) is taken, reachable or not; if both do — only possible
    for a foot within ``|d3x|`` of the hip axis, tucked under the hip — the
    ``R ≥ 0`` one unless only the other reaches; if neither, the one nearer
    the range.

    Joints 2–3: a planar two-link arm in the leg plane from joint 2 to the tip,
    ``(R − d1, down)``; the knee-down branch (θ3 > 0) is taken.
    """
    foot = np.asarray(foot, dtype=float)
    shape = foot.shape[:-1]
    rel = (foot - leg.mount_array).reshape(-1, 3)
    lo, hi = hip_range if hip_range is not None else (hip_zero - np.pi / 2, hip_zero + np.pi / 2)
    theta, cos3, inside = _closed_form(rel, leg.d1, leg.d2, leg.d3, leg.d3x, hip_zero, lo, hi)
    reason = np.zeros(len(rel), dtype=np.int8)
    reason[cos3 > 1.0 + _EPS] = REACH_TOO_FAR
    reason[cos3 < -1.0 - _EPS] = REACH_TOO_CLOSE
    reason[inside] = REACH_INSIDE_D3X
    reachable = reason == REACH_OK
    theta[~reachable] = np.nan
    return IKSolution(theta=theta.reshape(shape + (3,)), reachable=reachable.reshape(shape), reason=reason.reshape(shape))


#: rounding tolerated right at full extension and full fold (on cos θ3)
_EPS = 1e-12


def _planar_ok(cos3: np.ndarray) -> np.ndarray:
    return (cos3 <= 1.0 + _EPS) & (cos3 >= -1.0 - _EPS)


def _closed_form(rel, d1, d2, d3, d3x, zero, lo, hi):
    """:func:`inverse`'s closed form for targets ``rel`` (N, 3) from the leg's mount: θ (N, 3),
    cos θ3 (N,) and whether each is inside the tip offset's circle (N,). The lengths, the hip's
    zero and its range (lo, hi) are one leg's floats, or (N,) arrays — each target's own leg."""

    def at(a, s):
        return a if np.ndim(a) == 0 else a[s]

    px, py, pz = rel[:, 0], rel[:, 1], rel[:, 2]
    radial2 = px * px + pz * pz - d3x * d3x
    inside = radial2 < 0.0
    root = np.sqrt(np.maximum(radial2, 0.0))
    bearing = np.arctan2(px, pz)
    down = -py

    def branch(radial, bearing, down, s):
        z, l1, l2, l3 = at(zero, s), at(d1, s), at(d2, s), at(d3, s)
        theta1 = bearing - np.arctan2(at(d3x, s), radial)
        theta1 = z + np.mod(theta1 - z + np.pi, 2.0 * np.pi) - np.pi
        u = radial - l1
        cos3 = (u * u + down * down - l2**2 - l3**2) / (2.0 * l2 * l3)
        theta3 = np.arccos(np.clip(cos3, -1.0, 1.0))
        theta2 = np.arctan2(down, u) - np.arctan2(l3 * np.sin(theta3), l2 + l3 * np.cos(theta3))
        return np.stack([theta1, theta2, theta3], axis=-1), cos3

    def outside(theta1, s):
        # a hair's tolerance: a foot on the sector edge sits exactly on the limit
        return np.maximum(at(lo, s) - theta1 - 1e-9, 0.0) + np.maximum(theta1 - at(hi, s) - 1e-9, 0.0)

    every = slice(None)
    theta, cos3 = branch(root, bearing, down, every)
    # The leg plane toward the foot wins wherever it reaches within joint 1's range;
    # only the other targets need the folded-back plane, and joint 1's range decides
    # between the two (reachability only between two in-range planes).
    out_ahead = outside(theta[:, 0], every)
    undecided = np.nonzero(~((out_ahead == 0.0) & _planar_ok(cos3)))[0]
    if undecided.size:
        alt, alt_cos3 = branch(-root[undecided], bearing[undecided], down[undecided], undecided)
        out_a, out_b = out_ahead[undecided], outside(alt[:, 0], undecided)
        ok_a, ok_b = _planar_ok(cos3[undecided]), _planar_ok(alt_cos3)
        use_behind = ~((out_a < out_b) | ((out_a == out_b) & (ok_a | ~ok_b)))
        pick = undecided[use_behind]
        theta[pick] = alt[use_behind]
        cos3[pick] = alt_cos3[use_behind]
    return theta, cos3, inside


@dataclass(frozen=True)
class Legs:
    """Several legs' geometry as arrays (one entry per leg), for :func:`inverse_legs`."""

    mount: np.ndarray  # (L, 3)
    d1: np.ndarray  # (L,)
    d2: np.ndarray
    d3: np.ndarray
    d3x: np.ndarray
    hip_zero: np.ndarray  # (L,) θ1 at joint 1's zero
    hip_lo: np.ndarray  # (L,) θ1 limits (the IK branch's range)
    hip_hi: np.ndarray

    @classmethod
    def of(cls, geometries, hip_zero, hip_range) -> "Legs":
        g = list(geometries)
        return cls(np.array([x.mount_array for x in g]), np.array([x.d1 for x in g]), np.array([x.d2 for x in g]),
                   np.array([x.d3 for x in g]), np.array([x.d3x for x in g]), np.asarray(hip_zero, dtype=float),
                   np.array([r[0] for r in hip_range], dtype=float), np.array([r[1] for r in hip_range], dtype=float))


def inverse_legs(legs: Legs, foot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`inverse` for all legs at once: feet ``(..., L, 3)`` (the last but one axis the legs
    of ``legs``) → θ ``(..., L, 3)`` (NaN where unreachable) and reachable ``(..., L)``. The same
    closed form, branch choice and tolerances, in one pass of numpy instead of one per leg."""
    foot = np.asarray(foot, dtype=float)
    shape = foot.shape[:-1]
    rel = (foot - legs.mount).reshape(-1, 3)
    which = np.broadcast_to(np.arange(len(legs.d1)), shape).reshape(-1)  # each target's leg
    theta, cos3, inside = _closed_form(rel, legs.d1[which], legs.d2[which], legs.d3[which], legs.d3x[which],
                                       legs.hip_zero[which], legs.hip_lo[which], legs.hip_hi[which])
    reachable = ~inside & _planar_ok(cos3)
    theta[~reachable] = np.nan
    return theta.reshape(shape + (3,)), reachable.reshape(shape)


def forward_legs(legs: Legs, theta: np.ndarray) -> np.ndarray:
    """:func:`forward` for all legs at once: θ ``(..., L, 3)`` → feet ``(..., L, 3)``."""
    return _tip(legs.mount, legs.d1, legs.d2, legs.d3, legs.d3x, np.asarray(theta, dtype=float))


# --- the calibration chain (docs/reference.md#calibration-chain) ----------
#
#   θ  = offset + q                         kinematic angle, eq. (2.1)
#   σ  = direction · (q − assembly_offset)  servo angle from its pulse centre
#   µs = center_us + us_per_rad · σ         pulse width
#
# This is the only place these formulas are written. Every other module —
# the safety gate, the gait's ticks, fk/ik's table, `profile show`, the
# validator, record/calibrate, the simulator — goes through the functions
# below, or through :class:`CalibrationChain`'s methods on an object holding
# the five parameters: :class:`ServoChain` for one servo (floats), the
# profile's :class:`~spidercal.profile.model.Calibration` for the robot
# ((4, 3) arrays, leg in ``LEGS`` order × joint), the safety gate's JointSpec.
#
# All functions broadcast: plain numbers give plain numbers; arrays of shape
# (..., 3) for one leg or (..., 4, 3) for the robot go with parameter arrays
# of matching shape. Sequences (lists, tuples) are taken as float arrays.


def _number(x):
    if isinstance(x, (int, float, np.ndarray, np.generic)):
        return x
    return np.asarray(x, dtype=float)


def theta_to_q(theta, offset):
    """Joint command q (rad) of kinematic angle θ: ``q = θ − offset``."""
    return _number(theta) - offset


def q_to_theta(q, offset):
    """Kinematic angle θ (rad) of joint command q: ``θ = offset + q``."""
    return _number(q) + offset


def q_to_sigma(q, direction, assembly_offset):
    """Servo angle σ (rad from the pulse centre): ``σ = direction·(q − assembly_offset)``."""
    return direction * (_number(q) - assembly_offset)


def sigma_to_q(sigma, direction, assembly_offset):
    """Joint command q of servo angle σ: ``q = direction·σ + assembly_offset``."""
    # direction is ±1, so dividing by it is multiplying by it
    return direction * _number(sigma) + assembly_offset


def sigma_to_us(sigma, center_us, us_per_rad):
    """Pulse width (µs) of servo angle σ: ``µs = center_us + us_per_rad·σ``."""
    return center_us + us_per_rad * _number(sigma)


def us_to_sigma(us, center_us, us_per_rad):
    """Servo angle σ (rad) of a pulse width: ``σ = (µs − center_us) / us_per_rad``."""
    return (_number(us) - center_us) / us_per_rad


class CalibrationChain:
    """The chain's conversions for anything holding ``offset``, ``direction``,
    ``assembly_offset``, ``center_us`` and ``us_per_rad`` — floats for one servo,
    arrays (the profile's ``(4, 3)``) for many. Angles rad, pulses µs."""

    offset: float
    direction: int
    assembly_offset: float
    center_us: float
    us_per_rad: float

    def q(self, theta):
        """q of kinematic angle θ."""
        return theta_to_q(theta, self.offset)

    def theta(self, q):
        """Kinematic angle θ of q."""
        return q_to_theta(q, self.offset)

    def sigma(self, q):
        """Servo angle σ of q."""
        return q_to_sigma(q, self.direction, self.assembly_offset)

    def us(self, q):
        """Pulse width of q."""
        return sigma_to_us(self.sigma(q), self.center_us, self.us_per_rad)

    def q_from_us(self, us):
        """q of a pulse width."""
        return sigma_to_q(us_to_sigma(us, self.center_us, self.us_per_rad), self.direction, self.assembly_offset)

    def us_from_theta(self, theta):
        """Pulse width of kinematic angle θ."""
        return self.us(self.q(theta))

    def theta_from_us(self, us):
        """Kinematic angle θ of a pulse width."""
        return self.theta(self.q_from_us(us))


@dataclass(frozen=True)
class ServoChain(CalibrationChain):
    """One servo's calibration chain (docs/reference.md#calibration-chain), plain floats: rad, µs, µs/rad."""

    offset: float
    direction: int
    assembly_offset: float
    center_us: float
    us_per_rad: float


def servo_chain(profile, leg: str, joint: int) -> ServoChain:
    """The chain of one joint of ``profile`` (its servo's overrides applied)."""
    jt = profile.joint(leg, joint)
    servo = profile.servo_for(leg, joint)
    return ServoChain(
        offset=float(jt.offset),
        direction=jt.direction,
        assembly_offset=float(jt.assembly_offset),
        center_us=float(servo.center_us),
        us_per_rad=float(servo.us_per_rad),
    )
