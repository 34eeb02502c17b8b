"""A walk command from a ROS ``geometry_msgs/Pose`` (docs/reference.md#body-frame-and-names; ``walk --pose``).

``rostopic pub`` prints and takes a Pose as YAML::

    position: {x: 0.2, y: -0.05, z: 0.0}
    orientation: {x: 0.0, y: 0.0, z: 0.3827, w: 0.9239}

or as two flow lists ``'[x, y, z]' '[x, y, z, w]'``. ROS (REP-103) is metres and
radians, x forward, y left, z up, yaw counter-clockwise seen from above; the body
frame here is cm, z forward, x right, y up, and a positive turn is clockwise:

    dz = 100·ROS x      dx = −100·ROS y      phi = −ROS yaw

The yaw comes from the whole quaternion, about the up axis:
``yaw = atan2(2(w·z + x·y), 1 − 2(y² + z²))`` — not the thesis firmware's
``2·acos(orientation.x)``, which reads the wrong component and loses the sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import yaml

from ..errors import BadInput


@dataclass(frozen=True)
class WalkCommand:
    dx: float  # cm, to the right
    dz: float  # cm, forward
    phi: float  # rad, positive = a right turn


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Rotation about the up axis (ROS z) of a unit quaternion, counter-clockwise positive."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not norm > 1e-9:
        raise BadInput("--pose: the orientation quaternion is all zeros")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _numbers(value, count: int, what: str) -> list[float]:
    if isinstance(value, dict):
        keys = ("x", "y", "z", "w")[:count]
        missing = [k for k in keys if k not in value]
        unknown = [k for k in value if k not in keys]
        if missing or unknown:
            raise BadInput(f"--pose: {what} needs {', '.join(keys)}" + (f" (unknown: {', '.join(map(str, unknown))})" if unknown else ""))
        value = [value[k] for k in keys]
    if not isinstance(value, list) or len(value) != count:
        raise BadInput(f"--pose: {what} needs {count} numbers")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise BadInput(f"--pose: {what} holds {v!r}, not a finite number")
        out.append(float(v))
    return out


def parse_pose(text: str) -> WalkCommand:
    """A :class:`WalkCommand` from a Pose written as ``rostopic pub`` takes it."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        # 'position: {...}, orientation: {...}' on one line is a flow mapping without its braces
        try:
            doc = yaml.safe_load("{" + text + "}")
        except yaml.YAMLError:
            raise BadInput(f"--pose: cannot read {text!r}: {getattr(exc, 'problem', exc)}") from None
    if isinstance(doc, list) and len(doc) == 2:  # '[x, y, z]' '[x, y, z, w]' joined by the shell
        position, orientation = doc
    elif isinstance(doc, dict) and set(doc) <= {"position", "orientation"} and "position" in doc:
        position = doc["position"]
        orientation = doc.get("orientation", {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0})
    else:
        raise BadInput("--pose: expected 'position: {x: .., y: .., z: ..}, orientation: {x: .., y: .., z: .., w: ..}'")
    px, py, _pz = _numbers(position, 3, "position")
    qx, qy, qz, qw = _numbers(orientation, 4, "orientation")
    yaw = yaw_from_quaternion(qx, qy, qz, qw)
    return WalkCommand(dx=-100.0 * py, dz=100.0 * px, phi=-yaw)
