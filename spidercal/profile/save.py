"""Write a profile: one canonical layout, atomically, with a backup.

Layout: keys in a fixed order, one joint per block, each with a comment naming
the servo; units in comments; numbers written as they were read (``0.34pi-0.1``
stays an expression). ``parse_profile(dump_profile(p)) == p`` for every profile.

Writing (:func:`save_profile`) never leaves a half-written file, and never loses a version
(:func:`~spidercal.fileio.replace_keeping_backup` has the steps):

1. the new text is checked by parsing it back;
2. under the folder's save lock, the file is read (and refused if it changed since the
   profile was loaded); the new text is written to a hidden file beside it and fsync'ed;
3. the file is checked again and swapped with the new text in one atomic step; the bytes it
   held, compared with the bytes read, become ``NAME.yaml.bak`` (only now is the previous
   backup replaced, by a whole file); the folder is fsync'ed.

A failure (a full disk) or an interrupt before the swap leaves the file and its backup as they
were; an interrupt after it finishes the save. After a kill, the next save's first step
(:func:`finish_interrupted`) puts the replaced version, which waits whole in a hidden file,
where it belongs. An edit made on disk while the save ran is never overwritten: the save is
refused.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


from ..errors import NotWritable, ProfileError, Refused
from ..fileio import Changed, LockTimeout, finish_interrupted, locked, replace_keeping_backup
from ..kinematics import LEGS
from .bundled import bundled_dir
from .model import JOINT_LABELS, SERVO_KEYS, Profile
from .scalars import block, history_rows, number, scalar, vector
from .yamltree import read_existing

HEADER = (
    "# spidercal profile (format 1). Units: cm, rad (expressions allowed: 0.25pi, 45deg, 20mm),\n"
    "# pulses in µs, speeds in rad/s. Check it with `spidercal validate FILE`.\n"
)


class _Writer:
    def __init__(self):
        self.rows: list[str] = []

    def key(self, indent: int, key: str, value: str | None = None, comment: str | None = None) -> None:
        line = " " * indent + f"{key}:" + (f" {value}" if value is not None else "")
        if comment:
            line = f"{line:<34} # {comment}"
        self.rows.append(line)

    def text(self) -> str:
        return "\n".join(self.rows) + "\n"


def dump_profile(profile: Profile) -> str:
    """The canonical text of ``profile``."""
    w = _Writer()
    w.rows.append(HEADER.rstrip("\n"))
    w.key(0, "spidercal", str(profile.version), "file-format version")
    w.key(0, "name", scalar(profile.name))
    if profile.description is not None:
        w.rows.extend(block("description", profile.description))

    s = profile.servo
    w.key(0, "servo", None, "defaults for every joint; a joint may override any of them")
    servo_comments = {
        "model": None,
        "center_us": "µs at the servo's pulse centre (σ = 0)",
        "us_per_rad": "µs per rad of servo angle",
        "range": "usable travel either side of centre",
        "travel": "nominal full travel (data sheet): the hard stop",
        "max_speed": "rad/s",
        "max_accel": "rad/s², what the gait may ask of a joint",
        "max_jerk": "rad/s³",
        "torque": "N·m at stall",
        "max_load": "share of the stall torque a plan may ask of a joint",
        "stiffness": "N·m/rad of position error (physics simulator)",
        "rotor_inertia": "kg·m², motor and gears at the output (physics simulator)",
        "spline_teeth": "teeth on the output spline (re-seating steps)",
    }
    for key in SERVO_KEYS:
        w.key(2, key, scalar(getattr(s, key)), servo_comments[key])

    c = profile.controller
    w.key(0, "controller")
    w.key(2, "type", scalar(c.type), "maestro | ssc32")
    for key, comment in (
        ("baud", None),
        ("min_us", "pulse range the controller is configured for, µs"),
        ("max_us", None),
        ("channels", None),
        ("crc", "a Maestro's Enable CRC: every command carries its CRC-7"),
    ):
        value = getattr(c, key)
        if value is not None:
            w.key(2, key, scalar(value), comment)

    b = profile.body
    w.key(0, "body")
    w.key(2, "height", number(b.height), "H: ground to the body's lowest point, cm")
    w.key(2, "com", vector(b.com), "the trunk's centre of mass in the body frame, cm")
    if b.mass is not None:
        w.key(2, "mass", number(b.mass), "g: the trunk with what it carries")
    if b.foot_radius is not None:
        w.key(2, "foot_radius", number(b.foot_radius), "cm: the round tips of the feet")

    g = profile.gait
    w.key(0, "gait")
    for key, comment in (
        ("step_height", "h: foot lift during a swing, cm"),
        ("r_off", "inner radius of the reach sector, cm"),
        ("r_reach", "radial depth of the sector, cm"),
        ("phi_op", "angular width of the sector"),
        ("stability_margin", "CoM and ZMP this far inside the support polygon, cm"),
        ("rate_hz", "control ticks per second"),
        ("max_body_accel", "cm/s², the body's horizontal acceleration"),
        ("max_body_jerk", "cm/s³"),
    ):
        w.key(2, key, number(getattr(g, key)), comment)

    w.key(0, "legs")
    for leg_name in LEGS:
        if leg_name not in profile.legs:
            continue
        leg = profile.legs[leg_name]
        w.key(2, leg_name)
        w.key(4, "mount", vector(leg.mount), "joint 1 axis at joint 2's height, cm")
        for key in ("d1", "d2", "d3", "d3x"):
            w.key(4, key, number(getattr(leg, key)))
        if leg.masses is not None:
            w.key(4, "masses", vector(leg.masses), "g: coxa, femur, tibia, each with the servo it carries")
        w.key(4, "joints", None, "1 hip yaw, 2 hip pitch, 3 knee")
        for j, joint in enumerate(leg.joints, start=1):
            label = f"{leg_name}.{j} {JOINT_LABELS.get(j, '')}".rstrip()
            w.rows.append(f"{'      - channel: ' + str(joint.channel):<34} # {label}")
            w.key(8, "offset", number(joint.offset), "θ = offset + q")
            w.key(8, "direction", str(joint.direction))
            w.key(8, "assembly_offset", number(joint.assembly_offset), "q at the servo's pulse centre")
            if joint.negative_limit is not None:
                w.key(8, "negative_limit", number(joint.negative_limit))
            if joint.positive_limit is not None:
                w.key(8, "positive_limit", number(joint.positive_limit))
            for key in SERVO_KEYS:
                if key in joint.servo:
                    w.key(8, key, scalar(joint.servo[key]), "this joint's own servo")

    if profile.history:
        w.key(0, "history", None, "what recording changed: when, what, old, new")
        w.rows.extend(history_rows(profile.history))
    else:
        w.key(0, "history", "[]", "what recording changed: when, what, old, new")
    return w.text()


def in_place_text(raw: bytes, filename: str, profile: Profile) -> str | None:
    """The file's own text with ``profile``'s changes edited in, if that reads back as exactly
    ``profile``; else None (the canonical layout is written)."""
    from .inplace import edit_in_place
    from .load import parse_profile

    try:
        original_text = raw.decode("utf-8")
        original = parse_profile(original_text, filename)
        edited = edit_in_place(original_text, filename, original, profile)
        if edited is not None and parse_profile(edited, filename) == profile:
            return edited
    except (ProfileError, UnicodeDecodeError, ValueError, TypeError):
        pass
    return None


def backup_path(path: Path) -> Path:
    return path.with_name(path.name + ".bak")


def save_profile(profile: Profile, path: str | Path | None = None, *, overwrite_changed: bool = False) -> Path:
    """Write ``profile`` atomically to ``path`` (default: where it was read from).

    Keeps the previous file as ``PATH.bak``. Raises :class:`Refused` when the
    file changed on disk since ``profile`` was read from it (someone else's
    edits would be lost), unless ``overwrite_changed``.
    Returns the path written. Updates ``profile.source`` and ``profile.digest``.
    """
    from .load import parse_profile

    target = Path(path) if path is not None else profile.source
    if target is None:
        raise ValueError("save_profile needs a path for a profile that was not read from a file")
    if target.is_symlink():
        # write the file the link points to, and keep the link
        target = Path(os.path.realpath(target))
    if bundled_dir().resolve() in target.resolve().parents:
        raise Refused(
            f"{target}: a bundled profile is never written; make your own first: "
            f"spidercal profile new myspider --from {profile.name}"
        )
    canonical = dump_profile(profile)
    # Never write what we could not read back.
    check = parse_profile(canonical, str(target))
    if check != profile:  # pragma: no cover - a bug in the writer, not the user's doing
        raise RuntimeError(f"internal error: the canonical text of {profile.name!r} does not read back the same")
    text = canonical

    changed = Refused(
        f"{target}: changed on disk since it was read; not overwriting it. "
        "Nothing was saved: read it again and repeat the change."
    )
    try:
        with locked(target):  # the check and the write, one saver at a time
            finish_interrupted(target)  # what a save or a restore that was stopped left
            raw = read_existing(target, "nothing was saved")
            same_file = profile.source is not None and raw is not None and Path(profile.source).resolve() == target.resolve()
            if same_file and not overwrite_changed and profile.digest is not None:
                if hashlib.sha256(raw).hexdigest() != profile.digest:
                    raise changed
                # the user's file, edited where the values changed: comments, order and
                # expressions stay as they were written
                text = in_place_text(raw, str(target), profile) or canonical
            data = text.encode("utf-8")
            # the bytes read become the backup, and only while the file still holds them
            replace_keeping_backup(target, data, raw, like=target)
    except Changed:
        raise changed from None
    except LockTimeout as exc:
        raise Refused(f"{exc}; nothing was saved: try again when it is done") from None
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise NotWritable(f"{target}: cannot write here ({reason}); nothing was saved, the file is as it was") from None
    profile.source = target
    profile.digest = hashlib.sha256(data).hexdigest()
    return target
