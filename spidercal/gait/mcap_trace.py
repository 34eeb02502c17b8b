"""A walk's trace as MCAP: ROS 2 messages (CDR) that Foxglove and ``ros2 bag play`` read.

From the records of :func:`spidercal.gait.trace.trace_records` (or a JSON Lines trace read
back by :func:`~spidercal.gait.trace.read_trace`), one message per tick on each of:

``/joint_states`` — ``sensor_msgs/msg/JointState``
    ``name`` the twelve joints as in the URDF (``RF_1`` … ``LB_3``:
    docs/reference.md#body-frame-and-names), ``position`` θ of eq. (2.1) (the trace's
    ``theta``, rad), ``velocity`` dθ/dt (rad/s) by finite differences over the ticks' θ
    and t: central, (θ[k+1] − θ[k−1]) / (t[k+1] − t[k−1]), one-sided at the first and the
    last tick (0 for a walk of one tick) — from the trace alone, so that a converted JSON
    Lines trace gives the very same numbers; ``effort`` empty; ``header.frame_id`` empty.
``/tf`` — ``tf2_msgs/msg/TFMessage``
    one ``world → base_link`` transform: :func:`spidercal.rep103.body_pose` of the tick's
    body x, z, yaw and height (REP-103 axes, m).
``/spidercal/support`` — ``spidercal_msgs/msg/Support``
    the tick's phase, the legs on the ground, the CoM's and the ZMP's margins (cm) and the
    CoM's and ZMP's ground points (world x, z, cm, as in the JSON Lines trace). Its
    definition travels in the file, so Foxglove decodes it; ``ros2 bag play`` skips it
    (with a warning) where no ``spidercal_msgs`` package is installed. It is CDR like the
    others, not JSON: rosbag2 refuses a bag whose topics mix serialization formats.

Every stamp (and the MCAP log time) is the trace's ``start`` + the tick's ``t``. The
header and the summary are MCAP metadata records ``spidercal`` and ``spidercal.summary``.
``mcap`` and ``mcap-ros2-support`` are imported only here (``pip install 'spidercal[ros]'``).
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..kinematics import LEGS
from ..rep103 import BASE_LINK, JOINT_NAMES, WORLD, body_pose

INSTALL_HINT = "pip install 'spidercal[ros]'"

JOINT_STATES, TF, SUPPORT = "/joint_states", "/tf", "/spidercal/support"

_SEP = "=" * 80

_TIME = """\
int32 sec
uint32 nanosec"""

_HEADER = """\
builtin_interfaces/Time stamp
string frame_id"""

#: sensor_msgs/msg/JointState with the definitions it uses, as ROS 2 writes them into a bag
JOINT_STATE_DEF = f"""\
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
{_SEP}
MSG: std_msgs/Header
{_HEADER}
{_SEP}
MSG: builtin_interfaces/Time
{_TIME}
"""

TF_MESSAGE_DEF = f"""\
geometry_msgs/TransformStamped[] transforms
{_SEP}
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
Transform transform
{_SEP}
MSG: std_msgs/Header
{_HEADER}
{_SEP}
MSG: builtin_interfaces/Time
{_TIME}
{_SEP}
MSG: geometry_msgs/Transform
Vector3 translation
Quaternion rotation
{_SEP}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
{_SEP}
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
"""

SUPPORT_DEF = f"""\
# spidercal: how a walk's tick stands on the ground
std_msgs/Header header
# seconds from the start of the walk
float64 t
string phase
# legs on the ground (RF, RB, LF, LB)
string[] stance
# the centre of mass's margin inside the support polygon, cm
float64 margin
# the zero-moment point's margin, cm (NaN when the plan has none)
float64 zmp_margin
# ground points in the world frame of the walk (x right, z forward, cm); empty when none
float64[] com
float64[] zmp
{_SEP}
MSG: std_msgs/Header
{_HEADER}
{_SEP}
MSG: builtin_interfaces/Time
{_TIME}
"""


def require(option: str) -> None:
    """:class:`BadInput` (exit 2) unless ``mcap`` and ``mcap-ros2-support`` import."""
    try:
        import mcap.writer  # noqa: F401
        import mcap_ros2.writer  # noqa: F401
    except ImportError:
        raise BadInput(f"{option}: writing MCAP needs the mcap packages: {INSTALL_HINT}") from None


def joint_velocities(t: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """dθ/dt (T, 12) at the ticks ``t`` (T,) of ``theta`` (T, 12): central differences
    inside, one-sided at both ends, zeros for a single tick."""
    v = np.zeros_like(theta)
    if len(t) >= 2:
        v[1:-1] = (theta[2:] - theta[:-2]) / (t[2:] - t[:-2])[:, None]
        v[0] = (theta[1] - theta[0]) / (t[1] - t[0])
        v[-1] = (theta[-1] - theta[-2]) / (t[-1] - t[-2])
    return v


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def mcap_bytes(records: list[dict]) -> bytes:
    """The MCAP file of a trace's records (a header, frames, a summary)."""
    from mcap_ros2.writer import Writer

    header, frames, summary = records[0], records[1:-1], records[-1]
    start = int(header.get("start", 0))
    t = np.array([float(f["t"]) for f in frames])
    theta = np.array([[v for leg in LEGS for v in f["theta"][leg]] for f in frames], dtype=float).reshape(len(frames), 12)
    velocity = joint_velocities(t, theta)

    out = io.BytesIO()
    writer = Writer(out)
    command = header["command"]
    meta = {
        "profile": header["profile"], "gait": _text(header.get("gait", "")),
        "mode": _text(header.get("mode", "walk")),  # walk or drive, as the JSON Lines header says
        "dx": _text(command["dx"]), "dz": _text(command["dz"]), "phi": _text(command["phi"]),
        "rate_hz": _text(header["rate_hz"]), "start": _text(start),
        "units": "dx, dz cm (right, forward); phi rad (+ turns right); rate_hz Hz; start ns since 1970",
    }
    if "engine" in header:  # a walk the drive engine made
        meta["engine"] = _text(header["engine"])
    writer.add_metadata("spidercal", meta)
    joint_schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
    tf_schema = writer.register_msgdef("tf2_msgs/msg/TFMessage", TF_MESSAGE_DEF)
    support_schema = writer.register_msgdef("spidercal_msgs/msg/Support", SUPPORT_DEF)
    for k, f in enumerate(frames):
        ns = start + round(t[k] * 1e9)
        stamp = _stamp(ns)
        writer.write_message(JOINT_STATES, joint_schema, {
            "header": {"stamp": stamp, "frame_id": ""}, "name": list(JOINT_NAMES),
            "position": theta[k].tolist(), "velocity": velocity[k].tolist(), "effort": [],
        }, log_time=ns, publish_time=ns, sequence=k)
        body = f["body"]
        (tx, ty, tz), (qx, qy, qz, qw) = body_pose(body["x"], body["z"], body["yaw"], body["height"])
        writer.write_message(TF, tf_schema, {"transforms": [{
            "header": {"stamp": stamp, "frame_id": WORLD}, "child_frame_id": BASE_LINK,
            "transform": {"translation": {"x": tx, "y": ty, "z": tz}, "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}},
        }]}, log_time=ns, publish_time=ns, sequence=k)
        writer.write_message(SUPPORT, support_schema, {
            "header": {"stamp": stamp, "frame_id": WORLD}, "t": float(t[k]), "phase": f["phase"],
            "stance": list(f["stance"]), "margin": float(f["margin"]),
            "zmp_margin": float(f["zmp_margin"]) if "zmp_margin" in f else math.nan,
            "com": [float(v) for v in f.get("com", [])], "zmp": [float(v) for v in f.get("zmp", [])],
        }, log_time=ns, publish_time=ns, sequence=k)
    writer.add_metadata("spidercal.summary", {
        "steps": _text(summary["steps"]), "x": _text(summary["body"]["x"]), "z": _text(summary["body"]["z"]),
        "yaw": _text(summary["body"]["yaw"]), "min_margin": _text(summary.get("min_margin")),
        "min_zmp_margin": _text(summary.get("min_zmp_margin")), "duration": _text(summary.get("duration")),
        "ticks": str(len(frames)),
    })
    writer.finish()
    return out.getvalue()


def write_mcap(path, records: list[dict], option: str = "--trace") -> None:
    """Write the trace's records to ``path`` as MCAP (atomically)."""
    require(option)
    from ..fileio import atomic_write

    data = mcap_bytes(records)
    try:
        atomic_write(Path(path), data)
    except OSError as exc:
        raise BadInput(f"{option}: cannot write {path}: {exc.strerror or exc}") from None
