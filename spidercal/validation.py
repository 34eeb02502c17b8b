"""Is this profile right? Structure, servo travel, geometry, reach, stance.

:func:`validate_profile` runs every check and returns a :class:`Report`;
nothing here prints. Each :class:`Finding` names the check, the key path and
its line in the file, so the CLI can write ``FILE:LINE: path: message`` and
GitHub annotations. Errors make a profile invalid (exit 1); warnings do not,
unless ``--strict``.

Checks, in order (later ones need the earlier ones to pass):

``structure``  four legs, three joints each, unique channels within the
               controller, direction ±1, negative_limit < 0 < positive_limit,
               positive lengths and rates, pulses within the controller's range
``travel``     each limit's servo angle σ: a warning past the usable range
               (``servo.range``), an error past the nominal travel (the stop)
``geometry``   each mount in its leg's quadrant, each hip zero pointing into
               it; assembly offsets beyond half a spline tooth (a warning)
``reach``      every point of every sector, on the ground and over the whole
               swing, reachable by IK within the joint limits
``stance``     the neutral stance (all feet at their sector centres) holds the
               centre of mass ``stability_margin`` inside every three-leg
               support triangle (a warning: the gait shifts the body); with
               masses, standing on three feet (shifted for the margin) asks no
               servo for more than ``servo.max_load`` of its stall torque (an
               error: no walk could lift that leg)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import Problem, ProfileError, ProfileInvalid, Refused
from .gait.stability import shift_for_margin, support_margin
from .kinematics import JOINTS, LEGS, QUADRANT, servo_chain
from .profile.load import read_profile
from .profile.model import Profile
from .profile.yamltree import format_path

ERROR = "error"
WARNING = "warning"


@dataclass
class Finding:
    severity: str  # "error" | "warning"
    check: str  # "load" | "structure" | "travel" | "geometry" | "reach" | "stance"
    path: str  # dotted key path, "" for the whole file
    line: int | None
    message: str


@dataclass
class StanceLift:
    """The neutral stance with one leg lifted."""

    lifted: str
    margin: float  # cm, signed: negative = the CoM is outside the triangle
    shift: tuple[float, float] | None  # body shift (x, z) cm that gives the required margin
    shift_in_sectors: bool  # the three standing feet stay in their sectors after that shift
    load: float | None = None  # the largest share of its stall torque a standing servo needs (after the shift)
    load_servo: str | None = None  # … and which servo


@dataclass
class Report:
    file: str
    name: str | None = None
    findings: list[Finding] = field(default_factory=list)
    reach: dict = field(default_factory=dict)  # leg -> reach.LegReach
    stance: list[StanceLift] = field(default_factory=list)
    required_margin: float | None = None
    com: tuple[float, float, float] | None = None  # the robot's CoM in the neutral stance, body frame, cm
    mass: float | None = None  # g, when the profile gives masses (then com is the whole robot's)
    checks_run: list[str] = field(default_factory=list)
    unreadable: bool = False

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == ERROR]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == WARNING]

    def status(self, strict: bool = False) -> str:
        if self.unreadable:
            return "unreadable"
        if self.errors or (strict and self.warnings):
            return "invalid"
        return "valid"


class _Checker:
    def __init__(self, profile: Profile, report: Report):
        self.p = profile
        self.report = report

    def add(self, severity: str, check: str, path: tuple, message: str) -> None:
        self.report.findings.append(Finding(severity, check, format_path(path), self.line(path), message))

    def line(self, path: tuple) -> int | None:
        lines = self.p.lines
        while path:
            if path in lines:
                return lines[path]
            path = path[:-1]
        return lines.get((), None)

    def error(self, check: str, path: tuple, message: str) -> None:
        self.add(ERROR, check, path, message)

    def warning(self, check: str, path: tuple, message: str) -> None:
        self.add(WARNING, check, path, message)

    # --- structure -------------------------------------------------------
    def structure(self) -> None:
        p = self.p
        for leg in LEGS:
            if leg not in p.legs:
                self.error("structure", ("legs",), f"leg {leg} is missing: a profile needs all four legs (RF, RB, LF, LB)")
        channels: dict[int, str] = {}
        count = p.controller.channel_count
        lo_us, hi_us = p.controller.pulse_range
        if not lo_us < hi_us:
            self.error("structure", ("controller", "min_us"), f"min_us {lo_us:g} must be below max_us {hi_us:g}")
        if p.controller.baud is not None and p.controller.baud <= 0:
            self.error("structure", ("controller", "baud"), f"baud must be positive, got {p.controller.baud}")
        if count <= 0:
            self.error("structure", ("controller", "channels"), f"channels must be positive, got {count}")
        if p.controller.crc and p.controller.type != "maestro":
            self.error("structure", ("controller", "crc"), f"crc: an {p.controller.type} has no CRC mode (a Maestro's "
                       "Enable CRC; an SSC-32's commands carry no checksum, and spidercal reads its pulses back instead)")
        self._positive(("body", "height"), p.body.height, "body height")
        if p.body.foot_radius is not None and not p.body.foot_radius >= 0:
            self.error("structure", ("body", "foot_radius"), f"foot_radius must not be negative, got {p.body.foot_radius:g}")
        for key in ("step_height", "r_off", "r_reach", "rate_hz", "max_body_accel", "max_body_jerk"):
            self._positive(("gait", key), getattr(p.gait, key), key)
        self._masses()
        if p.gait.stability_margin < 0:
            self.error("structure", ("gait", "stability_margin"), "stability_margin must not be negative")
        if not 0 < p.gait.phi_op <= math.pi / 2 + 1e-12:
            self.error(
                "structure",
                ("gait", "phi_op"),
                f"phi_op {math.degrees(p.gait.phi_op):.1f}° must be above 0° and at most 90°: "
                "a leg's sector stays within its quadrant",
            )
        self._servo_spec(("servo",), p.servo)
        for leg, legdef in p.legs.items():
            for key in ("d1", "d2", "d3"):
                self._positive(("legs", leg, key), getattr(legdef, key), f"{leg} {key}")
            # the tip's offset across the shin is a small bend, not a second shin
            if abs(float(legdef.d3x)) > 0.5 * float(legdef.d3) > 0:
                self.error("structure", ("legs", leg, "d3x"),
                           f"{leg} d3x {float(legdef.d3x):g} cm is more than half of d3 ({float(legdef.d3):g} cm): the foot "
                           "tip's offset across the shin is a small bend (the reference robot's is 0.45 cm); check the value")
            if len(legdef.joints) != 3:
                self.error(
                    "structure",
                    ("legs", leg, "joints"),
                    f"leg {leg} has {len(legdef.joints)} joints; it needs 3 (1 hip yaw, 2 hip pitch, 3 knee)",
                )
                continue
            for j, joint in enumerate(legdef.joints, start=1):
                base = ("legs", leg, "joints", j - 1)
                name = f"{leg}.{j}"
                if joint.channel in channels:
                    self.error(
                        "structure",
                        base + ("channel",),
                        f"{name} uses channel {joint.channel}, already used by {channels[joint.channel]}",
                    )
                else:
                    channels[joint.channel] = name
                if not 0 <= joint.channel < count:
                    self.error(
                        "structure",
                        base + ("channel",),
                        f"{name}: channel {joint.channel} does not exist on a {count}-channel {p.controller.type}",
                    )
                if joint.direction not in (1, -1):
                    self.error(
                        "structure",
                        base + ("direction",),
                        f"{name}: direction must be +1 or -1, got {joint.direction}",
                    )
                if joint.servo:
                    self._servo_spec(base, p.servo_for(leg, j), only=set(joint.servo))
                neg, pos = p.limits(leg, j)
                if not neg < 0:
                    self.error(
                        "structure",
                        base + ("negative_limit",),
                        f"{name}: negative_limit {neg:+.4f} rad must be below 0 (the joint's zero)",
                    )
                if not pos > 0:
                    self.error(
                        "structure",
                        base + ("positive_limit",),
                        f"{name}: positive_limit {pos:+.4f} rad must be above 0 (the joint's zero)",
                    )

    def _masses(self) -> None:
        """Masses are all or nothing: the trunk and every leg's three links, in grams."""
        p = self.p
        given = [leg for leg in LEGS if leg in p.legs and p.legs[leg].masses is not None]
        if p.body.mass is not None:
            self._positive(("body", "mass"), p.body.mass, "body mass")
        for leg in given:
            for i, m in enumerate(p.legs[leg].masses):
                if not m >= 0:
                    self.error("structure", ("legs", leg, "masses", i), f"{leg} link masses must not be negative, got {m:g} g")
        if p.body.mass is None and given:
            self.error("structure", ("legs", given[0], "masses"),
                       "leg masses need the trunk's too (body.mass, g): the robot's centre of mass needs every part")
        elif p.body.mass is not None and len(given) < 4:
            missing = [leg for leg in LEGS if leg in p.legs and leg not in given]
            if missing:
                self.error("structure", ("body", "mass"),
                           f"body.mass is given but {', '.join(missing)} {'has' if len(missing) == 1 else 'have'} no masses "
                           "(masses: [coxa, femur, tibia] in g): give every part, or none")

    def _positive(self, path: tuple, value: float, what: str) -> None:
        if not value > 0:
            self.error("structure", path, f"{what} must be positive, got {value:g}")

    def _servo_spec(self, path: tuple, servo, only: set[str] | None = None) -> None:
        def want(key: str) -> bool:
            return only is None or key in only

        for key in ("us_per_rad", "range", "travel", "max_speed", "max_accel", "max_jerk", "torque", "stiffness",
                    "rotor_inertia", "spline_teeth"):
            if want(key) and not getattr(servo, key) > 0:
                self.error("structure", path + (key,), f"servo {key} must be positive, got {getattr(servo, key):g}")
        if (want("range") or want("travel")) and servo.range > servo.travel / 2 + 1e-12:
            self.error(
                "structure",
                path + ("range",),
                f"usable range ±{math.degrees(servo.range):.1f}° is wider than the nominal travel "
                f"{math.degrees(servo.travel):.1f}° allows (±{math.degrees(servo.travel / 2):.1f}°)",
            )
        lo_us, hi_us = self.p.controller.pulse_range
        if want("center_us") and not lo_us <= servo.center_us <= hi_us:
            self.error(
                "structure",
                path + ("center_us",),
                f"center_us {servo.center_us:g} µs is outside the controller's {lo_us:g}–{hi_us:g} µs",
            )

    # --- travel: limits against the servo --------------------------------
    def travel(self) -> None:
        p = self.p
        lo_us, hi_us = p.controller.pulse_range
        for leg in LEGS:
            for j in JOINTS:
                joint = p.joint(leg, j)
                servo = p.servo_for(leg, j)
                name = f"{leg}.{j}"
                base = ("legs", leg, "joints", j - 1)
                for key, q in zip(("negative_limit", "positive_limit"), p.limits(leg, j)):
                    path = base + (key,) if getattr(joint, key) is not None else base
                    chain = servo_chain(p, leg, j)
                    sigma = chain.sigma(q)
                    us = chain.us(q)
                    where = f"{name} {key} {q:+.4f} rad" + ("" if getattr(joint, key) is not None else " (default)")
                    if abs(sigma) > servo.travel / 2 + 1e-9:
                        self.error(
                            "travel",
                            path,
                            f"{where} puts the servo at σ = {math.degrees(sigma):+.1f}°, past its nominal travel "
                            f"±{math.degrees(servo.travel / 2):.1f}°: it would drive the servo into its stop",
                        )
                    elif abs(sigma) > servo.range + 1e-9:
                        self.warning(
                            "travel",
                            path,
                            f"{where} puts the servo at σ = {math.degrees(sigma):+.1f}°, "
                            f"{math.degrees(abs(sigma) - servo.range):.1f}° past its usable range "
                            f"±{math.degrees(servo.range):.1f}°",
                        )
                    if not lo_us - 1e-9 <= us <= hi_us + 1e-9:
                        self.error(
                            "travel",
                            path,
                            f"{where} needs a {us:.0f} µs pulse, outside the controller's {lo_us:g}–{hi_us:g} µs "
                            "(set controller.min_us/max_us to what the controller is configured for)",
                        )

    # --- geometry --------------------------------------------------------
    def geometry(self) -> None:
        p = self.p
        wrong_quadrant: dict[str, str] = {}
        for leg in LEGS:
            sx, sz = QUADRANT[leg]
            x, _, z = (float(v) for v in p.legs[leg].mount)
            owner = _quadrant_of(x, z)
            if owner != leg:
                wrong_quadrant[leg] = owner
        for leg, owner in wrong_quadrant.items():
            x, _, z = (float(v) for v in p.legs[leg].mount)
            hint = ""
            if owner is not None and wrong_quadrant.get(owner) == leg:
                hint = f"; the {leg} and {owner} mounts look swapped"
            where = f"{owner}'s quadrant" if owner else "on an axis"
            self.error(
                "geometry",
                ("legs", leg, "mount"),
                f"{leg} mount (x {x:+.4f}, z {z:+.4f}) lies {where if owner is None else 'in ' + where}, "
                f"not in {leg}'s ({_quadrant_text(leg)}){hint}",
            )
        for leg in LEGS:
            zero = float(p.joint(leg, 1).offset)
            sx, sz = QUADRANT[leg]
            bx, bz = math.sin(zero), math.cos(zero)
            if not (bx * sx > 1e-9 and bz * sz > 1e-9):
                self.error(
                    "geometry",
                    ("legs", leg, "joints", 0, "offset"),
                    f"{leg}.1 zero (offset {math.degrees(zero):+.1f}°) points the leg at "
                    f"(x {bx:+.2f}, z {bz:+.2f}), out of {leg}'s quadrant ({_quadrant_text(leg)}); "
                    f"expected about {math.degrees(math.atan2(sx, sz)):+.0f}°",
                )
        for leg in LEGS:
            for j in JOINTS:
                joint = p.joint(leg, j)
                servo = p.servo_for(leg, j)
                a = float(joint.assembly_offset)
                half = servo.half_tooth
                if abs(a) > half + 1e-12:
                    # the horn sits n whole teeth off: moving it back n teeth (toward −q for a
                    # positive offset) leaves a − n·tooth, within half a tooth
                    tooth = 2 * half
                    n = round(a / tooth)
                    better = a - n * tooth
                    teeth = "one tooth" if abs(n) == 1 else f"{abs(n)} teeth"
                    toward = "negative" if n > 0 else "positive"
                    self.warning(
                        "geometry",
                        ("legs", leg, "joints", j - 1, "assembly_offset"),
                        f"{leg}.{j} assembly_offset {a:+.3f} rad ({math.degrees(a):+.1f}°) is more than half a "
                        f"spline tooth (±{math.degrees(half):.1f}° with {servo.spline_teeth} teeth): re-seat the "
                        f"horn {teeth} toward {toward} q and record the zero again (it would be about "
                        f"{better:+.3f} rad, {math.degrees(better):+.1f}°)",
                    )

    # --- reach -----------------------------------------------------------
    def reach(self) -> None:
        from .reach import analyse_reach

        results = analyse_reach(self.p)
        self.report.reach = results
        for leg, r in results.items():
            if r.failing_points:
                x, y, z = r.worst_point
                self.error(
                    "reach",
                    ("gait", "r_reach"),
                    f"{leg} serves {r.coverage:.1f}% of its sector: worst at (x {x:+.2f}, y {y:+.2f}, z {z:+.2f}), "
                    f"{r.worst_joint} {r.worst_reason}; try `spidercal reach` for the sector it can serve",
                )

    # --- stance ----------------------------------------------------------
    def stance(self) -> None:
        from .gait.ticks import stance_q
        from .mass import robot_com, total_mass
        from .reach import sectors

        p = self.p
        secs = sectors(p)
        feet = {leg: secs[leg].centre for leg in LEGS}
        cal = p.calibration()
        try:
            theta = cal.theta(stance_q(p))
        except Refused as exc:  # a sector centre no leg can reach: said, not raised
            self.error("stance", ("gait", "r_off"), f"{exc}".replace("; nothing moved", "") +
                       ": the neutral stance stands every foot at its sector centre; check body.height, the sector "
                       "and the legs (spidercal reach)")
            return
        com3 = robot_com(p, theta)
        self.report.com = tuple(float(v) for v in com3)
        self.report.mass = total_mass(p)
        com = np.array([float(com3[0]), float(com3[2])])
        # with masses, a lifted leg moves the robot's CoM too: its foot up by the step height
        lifted_com = {}
        for i, lifted in enumerate(LEGS):
            if p.has_masses:
                up = np.array([[secs[leg].centre[0], secs[leg].ground_y + (p.gait.step_height if leg == lifted else 0.0),
                                secs[leg].centre[1]] for leg in LEGS])[None]
                from .gait.ticks import joint_angles

                th = joint_angles(p, up, lambda k: "the neutral stance")[0]
                c = robot_com(p, th)
                lifted_com[lifted] = np.array([float(c[0]), float(c[2])])
            else:
                lifted_com[lifted] = com
        need = float(p.gait.stability_margin)
        self.report.required_margin = need
        short = []
        for lifted in LEGS:
            standing = [leg for leg in LEGS if leg != lifted]
            tri = np.array([feet[leg] for leg in standing])
            margin = float(support_margin(tri, lifted_com[lifted]))
            shift = shift_for_margin(tri, lifted_com[lifted], need)
            in_sectors = False
            if shift is not None:
                # feet stay put in the world; in the body frame they move by −shift
                in_sectors = all(bool(secs[leg].contains(feet[leg] - shift)) for leg in standing)
            lift = StanceLift(lifted, margin, None if shift is None else (float(shift[0]), float(shift[1])), in_sectors)
            short_of = margin < need - 1e-9
            if p.has_masses and (in_sectors or not short_of):  # (a lift no shift within the sectors makes possible: no load)
                lift.load, lift.load_servo = self._standing_load(secs, lifted, feet, lifted_com[lifted],
                                                                 shift if short_of else None)
            self.report.stance.append(lift)
            if margin < need - 1e-9:
                short.append(lift)
        self._loads_within_cap()
        if not short:
            return
        worst = min(short, key=lambda s: s.margin)
        side = "inside" if worst.margin >= 0 else "outside"
        if all(s.shift is not None and s.shift_in_sectors for s in short):
            biggest = max(math.hypot(*s.shift) for s in short)
            fix = (
                f"a body shift of at most {biggest:.2f} cm before each lift gives the margin "
                "with the standing feet inside their sectors"
            )
        else:
            bad = [s.lifted for s in short if s.shift is None or not s.shift_in_sectors]
            fix = f"no body shift within the sectors gives it when lifting {', '.join(bad)}"
        self.warning(
            "stance",
            ("body", "com"),
            f"neutral stance: {len(short)} of 4 lifts leave the centre of mass less than stability_margin "
            f"{need:g} cm inside the support triangle (worst: lifting {worst.lifted}, {abs(worst.margin):.2f} cm "
            f"{side}); {fix}",
        )

    def _standing_load(self, secs, lifted: str, feet: dict, com: np.ndarray, shift) -> tuple[float | None, str | None]:
        """Standing on three feet with ``lifted`` up (the body shifted by ``shift`` for the margin, if
        given; the CoM is then inside the three): the share of its stall torque the servo nearest its
        ``max_load`` needs, and which. At rest the ZMP is the CoM: the weight stands on the three feet
        centred there (:func:`~.gait.loads.foot_forces`), each joint carrying its foot's force through
        the leg's lever and the links' weight (:func:`~.gait.loads.joint_torques`)."""
        from .gait.loads import foot_forces, joint_torques, servo_array
        from .stance import foot_angles

        p = self.p
        off = np.zeros(2) if shift is None else np.asarray(shift, dtype=float)
        pts = np.array([feet[leg] - (0.0 if leg == lifted else off) for leg in LEGS])  # body frame (x, z)
        y = np.array([secs[leg].ground_y + (p.gait.step_height if leg == lifted else 0.0) for leg in LEGS])
        try:
            theta = foot_angles(p, np.stack([pts[:, 0], y, pts[:, 1]], axis=-1)[None],
                                lambda k: f"the neutral stance with {lifted} lifted")
        except Refused:
            return None, None
        planted = np.array([[leg != lifted for leg in LEGS]])
        forces = foot_forces(p, pts[None], planted, np.asarray(com, dtype=float)[None], np.zeros((1, 2)), None,
                             weights=planted.astype(float))
        need = np.abs(joint_torques(p, theta, forces)[0]) / servo_array(p, "torque")
        i, j = np.unravel_index(int(np.argmax(need / servo_array(p, "max_load"))), need.shape)
        return float(need[i, j]), f"{LEGS[i]}.{j + 1}"

    def _loads_within_cap(self) -> None:
        """An error for a lift whose standing servos already need more than ``servo.max_load``: no walk
        can lift that leg (a foot nearer the hip carries the weight on a shorter lever)."""
        cap = {f"{leg}.{j}": float(self.p.servo_for(leg, j).max_load) for leg in LEGS for j in JOINTS}
        over = [s for s in self.report.stance if s.load is not None and s.load > cap[s.load_servo] + 1e-9]
        if not over:
            return
        worst = max(over, key=lambda s: s.load - cap[s.load_servo])
        leg, j = worst.load_servo.split(".")
        where = ("servo", "max_load") if self.p.servo_for(leg, int(j)).max_load == self.p.servo.max_load else (
            "legs", leg, "joints", int(j) - 1, "max_load")
        self.error("stance", where,
                   f"standing on three feet with {worst.lifted} lifted (the neutral stance, the body shifted for the "
                   f"margin), {worst.load_servo} needs {worst.load:.0%} of its stall torque, above its servo.max_load "
                   f"{cap[worst.load_servo]:.0%}: no walk can lift {worst.lifted}; feet nearer the hips (a smaller "
                   "gait.r_off + r_reach) load the femurs less")


def _quadrant_of(x: float, z: float) -> str | None:
    for leg, (sx, sz) in QUADRANT.items():
        if x * sx > 0 and z * sz > 0:
            return leg
    return None


def _quadrant_text(leg: str) -> str:
    sx, sz = QUADRANT[leg]
    return f"x {'>' if sx > 0 else '<'} 0, z {'>' if sz > 0 else '<'} 0"


def validate_profile(profile: Profile, file: str | None = None) -> Report:
    """Run every check on a parsed profile."""
    report = Report(file=file or str(profile.source or profile.name), name=profile.name)
    c = _Checker(profile, report)
    c.structure()
    report.checks_run.append("structure")
    if report.errors:
        return report  # the rest needs four legs of three well-formed joints
    for check in (c.travel, c.geometry, c.reach, c.stance):
        try:
            check()
        except Refused as exc:  # a computation the robot cannot do (a pose it cannot reach): a finding
            c.error(check.__name__, ("gait",), str(exc).replace("; nothing moved", ""))
        report.checks_run.append(check.__name__)
    return report


def validate_file(path: str | Path) -> Report:
    """Read and validate one file; an unreadable file gives a report with its load problems."""
    try:
        profile = read_profile(path)
    except ProfileError as exc:
        report = Report(file=str(path), unreadable=True)
        for prob in exc.problems:
            report.findings.append(Finding(ERROR, "load", prob.path, prob.line, prob.message))
        return report
    try:
        return validate_profile(profile, str(path))
    except Exception as exc:  # noqa: BLE001 - one file's surprise must not stop a folder's others
        report = Report(file=str(path), name=profile.name, unreadable=True)
        report.findings.append(Finding(ERROR, "load", "", 1, f"internal error while checking it: {type(exc).__name__}: "
                                                             f"{exc} (please report this file)"))
        return report


def require_structure(profile: Profile) -> None:
    """Raise :class:`ProfileInvalid` (exit 1) unless the structure checks pass.

    For commands that compute with a profile (fk, ik, reach) but don't move.
    """
    report = Report(file=str(profile.source or profile.name), name=profile.name)
    _Checker(profile, report).structure()
    if report.errors:
        raise ProfileInvalid(
            [Problem(report.file, f.line, f.path, f.message) for f in report.errors],
            hint=f"run `spidercal validate {report.file}` for the full report",
        )
