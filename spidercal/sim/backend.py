"""``--backend sim``: the robot in a physics simulator (MuJoCo), driven by pulses.

The backend is a servo controller whose servos are simulated ones on a
simulated robot (:func:`~.model.mjcf`) standing on a floor. Everything in front
of it — the Rig, the safety gate, the gait — is the code that drives the real
robot, unchanged; only the pulses cross over:

- **Pulses → joints.** A channel is wired to a joint as the robot's profile
  says; a pulse becomes a kinematic angle through the calibration chain
  (docs/reference.md#calibration-chain) inverted: ``q = direction·(µs − center_us)/us_per_rad +
  assembly_offset``, ``θ = offset + q`` — which is the servo's position
  actuator's target. ``0`` µs is "pulses off": that servo's actuator gives no
  torque and the joint goes limp. Its motor is then open-circuit, so the
  back-EMF braking that makes the powered joint's damping is gone; what is
  left, the gears' drag, is taken as ``LIMP_DAMPING`` (10 %) of it — an
  assumption: weigh it against a real servo if a test depends on it. A servo
  coming on jumps at its first target, as a real one does.
- **Time is ticks, not the wall clock.** Every :meth:`set_targets` advances the
  simulation by one control tick, ``1 / gait.rate_hz`` (or by ``duration`` when
  one is given; rounded to whole physics steps), so a run is deterministic and
  a caller's pacing changes nothing. Within the tick each target moves
  **linearly** from the previous one to the new one: a 50 Hz staircase into a
  stiff servo would make every tick a saturated jerk, which no real servo (with
  its own deadband and speed limit) does. :meth:`hold` lets time pass with the
  targets held; nothing else does (a loop polling :meth:`moving` must hold).
- **Controller limits.** :meth:`set_speed` is applied as a real controller
  applies it: a slew limit on the target each servo is given (0 = none).
  :meth:`set_acceleration` is accepted and ignored.
- **Read-back is the truth.** :meth:`positions` gives the pulse at which each
  servo *is* — the simulated joint angle through the chain back to µs — not the
  pulse it was told; :meth:`moving` is any joint turning faster than
  ``MOVING_SPEED``.
- **The robot as built** may differ from the profile the commands are computed
  with: ``robot=`` (a flipped servo, a wrong offset). Wiring, chain, geometry,
  masses and servos are the robot's; the control rate is the profile's.
  Default: the robot is exactly what the profile says.

``connect()`` builds the model, puts the robot in its neutral stance
(:func:`~spidercal.gait.ticks.stance_q`) with its feet on the floor and every
servo holding, and lets it settle (``settle`` s). Each connect starts afresh:
nothing persists between commands.

**Metrics**, from every physics step since :meth:`connect` (or
:meth:`reset_metrics`), in :meth:`report`: the trunk's largest roll and pitch;
the slip of each foot — the material velocity of the foot *at its contact
point*, tangential to the floor, integrated over each contact episode (a sphere
rolling on the floor does not slip, though its centre moves a few mm within a
stance), the worst episode per leg. A foot is down while its lowest point is
within ``DOWN_BAND`` (0.1 mm) of the floor; an episode lasts from touchdown
until the foot lifts ``LIFT_CLEARANCE`` (1 mm) clear; a foot that leaves the
floor without lifting that far is bouncing (counted per leg) and its episode
goes on. Body contact (a trunk or link geom on the floor: how often, when
first, which); and where the trunk ended up in the world
frame of a walk (docs/reference.md#body-frame-and-names; here the trunk's pose on the
ground when the metrics began, x right, z forward, yaw + = a right turn), with the
error against an expected pose.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Iterable

import numpy as np

from ..backends.base import Backend
from ..errors import DeviceError
from ..kinematics import JOINTS, LEGS, servo_chain
from ..profile.model import Profile
from .model import mjcf, stance_theta

#: an unpowered servo's damping, as a fraction of the powered one (the gears' drag only)
LIMP_DAMPING = 0.1
#: a joint turning faster than this (rad/s) counts as moving
MOVING_SPEED = 0.05
#: a foot whose lowest point is at most this high (cm) is down: on the floor (a loaded
#: foot presses ~0.1 mm into MuJoCo's soft floor; an unloaded one hovers at ~0 and
#: flickers in and out of contact from one step to the next, which is not a bounce)
DOWN_BAND = 0.01
#: a foot this far (cm) above the floor has lifted: its contact episode is over.
#: Between the two, a foot that was down is bouncing, and its episode goes on.
LIFT_CLEARANCE = 0.1
INSTALL_HINT = "the sim backend needs MuJoCo: pip install 'spidercal[sim]'"


def import_mujoco():
    """The ``mujoco`` module, or :class:`DeviceError` (exit 3) saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise DeviceError(INSTALL_HINT) from None
    return mujoco


def _contact_geoms(contacts) -> np.ndarray:
    """``(ncon, 2)`` geom ids of MuJoCo's active contacts (``geom`` since 3.x; ``geom1/2`` before)."""
    try:
        return contacts.geom
    except AttributeError:  # pragma: no cover - older MuJoCo
        return np.stack([contacts.geom1, contacts.geom2], axis=-1)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class SimReport:
    """What a simulated run did. Lengths cm, angles of the pose rad, tilt and errors degrees.

    ``slip`` is per leg the longest slide of its foot within one contact
    episode; ``pose`` is ``(x, z, yaw)`` of the trunk in the world frame (the
    trunk on the ground when the metrics began; yaw + = right turn);
    ``position_error``/``yaw_error`` are against ``expected`` when one was given.
    """

    duration: float  # s of simulated time the metrics cover
    max_roll: float  # deg, about the body's forward axis
    max_pitch: float  # deg, about its sideways axis
    slip: dict[str, float]  # cm, worst contact episode per leg
    bounces: dict[str, int]  # per leg: times a planted foot lost the floor and came back without lifting clear
    body_contacts: int  # times a trunk or link geom came down on the floor
    first_body_contact: float | None  # s after the metrics began
    first_body_geom: str | None  # which geom, e.g. "RF_tibia" or "trunk"
    feet_down: list[str]  # legs whose foot touches the floor at the end
    height: float  # cm: the trunk's origin (body's lowest point) above the floor at the end
    pose: tuple[float, float, float]  # x cm, z cm, yaw rad
    expected: tuple[float, float, float] | None = None
    position_error: float | None = None  # cm
    yaw_error: float | None = None  # deg, signed (reached − expected)
    body_geoms: list[str] = field(default_factory=list)  # every geom that touched the floor

    @property
    def max_slip(self) -> float:
        """The worst slip of any foot in any one contact episode, cm."""
        return max(self.slip.values()) if self.slip else 0.0

    def as_dict(self) -> dict:
        """Plain JSON types only."""
        out = asdict(self)
        out["pose"] = {"x": self.pose[0], "z": self.pose[1], "yaw": self.pose[2]}
        out["expected"] = None if self.expected is None else dict(zip(("x", "z", "yaw"), self.expected))
        out["max_slip"] = self.max_slip
        return _plain(out)

    def lines(self) -> list[str]:
        """Short human-readable lines."""
        x, z, yaw = self.pose
        out = [
            f"simulated {self.duration:.2f} s; trunk ended at x {x:+.2f} cm, z {z:+.2f} cm, "
            f"yaw {math.degrees(yaw):+.1f}°, {self.height:.2f} cm up",
            f"tilt: max roll {self.max_roll:.2f}°, max pitch {self.max_pitch:.2f}°",
            "slip (worst contact episode): " + ", ".join(f"{leg} {self.slip[leg]:.2f}" for leg in self.slip)
            + f" cm; max {self.max_slip:.2f} cm",
        ]
        if any(self.bounces.values()):
            out.append("feet bounced: " + ", ".join(f"{leg} {n}×" for leg, n in self.bounces.items() if n))
        if self.body_contacts:
            out.append(f"body contact: {self.body_contacts} time(s), first {self.first_body_geom} at "
                       f"{self.first_body_contact:.2f} s ({', '.join(self.body_geoms)})")
        else:
            out.append("body contact: none")
        out.append("feet down at the end: " + (", ".join(self.feet_down) or "none"))
        if self.expected is not None:
            ex, ez, eyaw = self.expected
            out.append(f"expected x {ex:+.2f} cm, z {ez:+.2f} cm, yaw {math.degrees(eyaw):+.1f}°: "
                       f"off by {self.position_error:.2f} cm and {self.yaw_error:+.2f}°")
        return out


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


class SimBackend(Backend):
    """Simulated servos on a simulated robot; see the module's docstring.

    ``profile``: the profile the commands are computed with (default: the
    bundled one); ``robot``: the robot as built, when it differs. ``foot_radius``
    cm, ``friction`` of feet and floor, ``timestep`` s of a physics step,
    ``settle`` s the robot stands after :meth:`connect` before it takes commands.
    """

    name = "sim"
    simulated = True
    keeps_time = False  # its time passes only when held (hold)
    starts_afresh = True  # each connect builds the robot anew: nothing to remember between commands
    # positions read back are the simulated joints' true angles: a servo of finite stiffness
    # under the robot's weight sits up to ~0.05 rad (≈30 µs) off its target, as a real one does
    readback_tolerance_us = 40.0
    range_hint = "the simulated servo is held off its target by its load (its stiffness in the profile)"

    def __init__(self, channels: int | None = None, profile: Profile | None = None, robot: Profile | None = None, *,
                 foot_radius: float | None = None, friction: float = 1.0, timestep: float = 0.001, settle: float = 0.5):
        if profile is None:
            from ..profile import load

            profile = load()
        self.profile = profile
        self.robot = robot if robot is not None else profile
        super().__init__(channels if channels is not None else self.robot.controller.channel_count)
        if foot_radius is None:
            foot_radius = self.robot.body.foot  # the robot's own feet (body.foot_radius)
        for name, value in (("foot_radius", foot_radius), ("friction", friction), ("timestep", timestep)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(settle) and settle >= 0):
            raise ValueError(f"settle must be a number of seconds ≥ 0, got {settle!r}")
        self.foot_radius = float(foot_radius)
        self.friction = float(friction)
        self.timestep = float(timestep)
        self.settle = float(settle)
        self.tick = 1.0 / float(profile.gait.rate_hz)
        self.model = None
        self.data = None

        # the robot's wiring and calibration chain, joints in LEGS × JOINTS order
        cal = self.robot.calibration()
        self._index = {int(ch): k for k, ch in enumerate(cal.channel.ravel())}
        self._chain = [servo_chain(self.robot, leg, j) for leg in LEGS for j in JOINTS]
        self._per_rad = cal.us_per_rad.ravel()
        self._unwired: dict[int, float] = {}  # channels with nothing attached: the pulse they output

    takes = ()  # no port, no baud rate, no state: each connect starts afresh

    @classmethod
    def from_options(cls, profile, port=None, baud=None, device_number=None, state=None) -> "SimBackend":
        """The robot the profile describes, simulated; it takes none of the options."""
        from ..backends.base import construct, refuse_options

        refuse_options(cls, cls.name, dict(port=port, baud=baud, device_number=device_number, state=state))
        return construct(cls, cls.name, channels=profile.controller.channel_count, profile=profile)

    # --- lifecycle -------------------------------------------------------
    def connect(self) -> str:
        mujoco = import_mujoco()
        self._mj = mujoco
        xml = mjcf(self.profile, self.robot, foot_radius=self.foot_radius, friction=self.friction, timestep=self.timestep)
        try:
            self.model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:  # pragma: no cover - the generated model always compiles
            raise DeviceError(f"sim: MuJoCo refused the model: {exc}") from None
        m = self.model
        self.data = mujoco.MjData(m)
        names = [f"{leg}_{j}" for leg in LEGS for j in JOINTS]
        self._qadr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names])
        self._dadr = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names])
        self._act = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names])
        self._kp = m.actuator_gainprm[self._act, 0].copy()
        self._damping = m.dof_damping[self._dadr].copy()
        self._floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self._foot_geom = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in LEGS}
        self._tibia_body = {leg: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_tibia") for leg in LEGS}
        self._foot_site = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") for leg in LEGS]
        self._foot_r = self.foot_radius / 100.0
        self._geom_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}" for g in range(m.ngeom)]
        self._jacp = np.zeros((3, m.nv))

        mujoco.mj_resetDataKeyframe(m, self.data, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "stance"))
        stance = stance_theta(self.robot).ravel()
        self._target = stance.copy()  # θ each servo was last told (rad)
        self._previous = stance.copy()  # where the interpolation of the next tick starts
        self._ctrl = stance.copy()  # what the actuators get: the target after the speed limit
        self._on = np.ones(12, dtype=bool)
        self._slew = np.zeros(12)  # rad/s, 0 = no limit
        self.data.ctrl[self._act] = self._ctrl
        self._feet_down: list[str] = []
        mujoco.mj_forward(m, self.data)
        self.reset_metrics()
        self._advance(self.settle)
        self.reset_metrics()
        self.connected = True
        mass = float(np.sum(m.body_mass)) * 1000.0
        return (f"sim: MuJoCo {mujoco.__version__}, {self.robot.name} ({mass:.0f} g) on a floor of friction "
                f"{self.friction:g}, {self.timestep * 1000:g} ms steps, {self.tick * 1000:g} ms ticks")

    def close(self) -> None:
        self.model = None
        self.data = None
        super().close()

    def _require_connected(self) -> None:
        if self.data is None:
            raise DeviceError("sim: not connected (connect() builds the simulation)")

    # --- commands --------------------------------------------------------
    def _check_channel(self, ch: int) -> None:
        if not 0 <= ch < self.channels:
            raise DeviceError(f"channel {ch} does not exist on the {self.channels}-channel simulated controller")

    def set_targets(self, targets: dict[int, float], duration: float | None = None) -> None:
        """One frame (µs per channel; 0 = off), then one control tick of simulated time
        (``duration`` s instead, when given) with every target ramping linearly to it."""
        self._require_connected()
        for ch, us in targets.items():  # all or nothing: check the whole frame first
            self._check_channel(ch)
            if not (us == 0 or (math.isfinite(us) and 0 < us <= 4095.75)):
                raise DeviceError(f"channel {ch}: {us} µs is not a pulse the simulated controller can give")
        for ch, us in targets.items():
            k = self._index.get(ch)
            if k is None:
                self._unwired[ch] = float(us)
                continue
            if us == 0:
                self._power(k, False)
                continue
            theta = self._chain[k].theta_from_us(us)
            if not self._on[k]:
                # a servo coming on jumps at its first target: it does not know where it was
                self._previous[k] = self._ctrl[k] = theta
                self._power(k, True)
            self._target[k] = theta
        self._advance(self.tick if duration is None else max(float(duration), 0.0))

    def set_speed(self, channel: int, us_per_s: float) -> None:
        """A slew limit (µs/s, 0 = none) on the targets this channel's servo is given."""
        self._check_channel(channel)
        k = self._index.get(channel)
        if k is not None:
            self._slew[k] = max(0.0, float(us_per_s)) / self._per_rad[k]

    def set_acceleration(self, channel: int, us_per_s2: float) -> None:
        """Accepted and ignored: the simulated servo's own dynamics limit its acceleration."""
        self._check_channel(channel)

    def positions(self, channels: Iterable[int]) -> dict[int, float | None]:
        """The pulse at which each servo is: its simulated angle back through the chain (µs); None when off."""
        self._require_connected()
        out: dict[int, float | None] = {}
        for ch in channels:
            self._check_channel(ch)
            k = self._index.get(ch)
            if k is None:
                us = self._unwired.get(ch, 0.0)
                out[ch] = us or None
                continue
            if not self._on[k]:
                out[ch] = None
                continue
            out[ch] = float(self._chain[k].us_from_theta(float(self.data.qpos[self._qadr[k]])))
        return out

    def moving(self) -> bool:
        """Any joint turning faster than ``MOVING_SPEED`` now (simulated time stands still between calls)."""
        self._require_connected()
        return bool(np.any(np.abs(self.data.qvel[self._dadr]) > MOVING_SPEED))

    def feet(self) -> dict[str, np.ndarray]:
        """Each foot's centre (the eq. (2.1) tip) in the simulator's world with our axes:
        x right, y up (the floor is y = 0), z forward as the robot stood at connect; cm."""
        self._require_connected()
        out = {}
        for k, leg in enumerate(LEGS):
            x, y, z = self.data.site_xpos[self._foot_site[k]]
            out[leg] = np.array([-y, z, x]) * 100.0
        return out

    def hold(self, seconds: float) -> None:
        """Let ``seconds`` of simulated time pass with every target held."""
        self._require_connected()
        self._advance(seconds)

    # --- the simulation --------------------------------------------------
    def _power(self, k: int, on: bool) -> None:
        a = self._act[k]
        kp = self._kp[k] if on else 0.0
        # a position actuator: force = kp·ctrl − kp·qpos; no gain and no bias, no torque
        self.model.actuator_gainprm[a, 0] = kp
        self.model.actuator_biasprm[a, 1] = -kp
        self.model.dof_damping[self._dadr[k]] = self._damping[k] * (1.0 if on else LIMP_DAMPING)
        self._on[k] = on

    def _advance(self, seconds: float) -> None:
        mujoco, m, d = self._mj, self.model, self.data
        steps = int(round(seconds / self.timestep))
        start, end = self._previous.copy(), self._target.copy()
        limit = self._slew * self.timestep
        limited = limit > 0
        for i in range(1, steps + 1):
            wanted = start + (end - start) * (i / steps)
            if limited.any():
                step = wanted - self._ctrl
                step[limited] = np.clip(step[limited], -limit[limited], limit[limited])
                self._ctrl = self._ctrl + step
            else:
                self._ctrl = wanted
            mujoco.mj_step1(m, d)  # positions, velocities and contacts at this instant
            self._observe()
            d.ctrl[self._act] = self._ctrl
            mujoco.mj_step2(m, d)
        self._previous = end

    # --- metrics ---------------------------------------------------------
    def reset_metrics(self) -> None:
        """Start the metrics afresh; the trunk's pose now becomes the report's world frame."""
        self._t0 = float(self.data.time)
        self._max_roll = 0.0
        self._max_pitch = 0.0
        self._episode = {leg: 0.0 for leg in LEGS}  # cm slid in the current contact episode
        # per leg: True on the floor, False just off it (not yet clear), None lifted clear
        self._planted: dict[str, bool | None] = {leg: None for leg in LEGS}
        self._bounces = {leg: 0 for leg in LEGS}
        self._worst = {leg: 0.0 for leg in LEGS}
        self._touching: set[int] = set()  # non-foot geoms on the floor
        self._body_contacts = 0
        self._first_body: tuple[float, str] | None = None
        self._body_geoms: list[str] = []
        self._origin = self._trunk_pose()

    def _observe(self) -> None:
        d = self.data
        w, x, y, z = d.qpos[3:7]
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        self._max_roll = max(self._max_roll, abs(roll))
        self._max_pitch = max(self._max_pitch, abs(pitch))

        touching: set[int] = set()
        if d.ncon:
            pairs = _contact_geoms(d.contact)
            for c in range(d.ncon):
                g1, g2 = int(pairs[c, 0]), int(pairs[c, 1])
                other = g2 if g1 == self._floor else g1 if g2 == self._floor else -1
                if other >= 0 and other not in self._foot_geom:
                    touching.add(other)
        dt = self.timestep
        down = []
        for k, leg in enumerate(LEGS):
            bottom = d.site_xpos[self._foot_site[k]].copy()
            bottom[2] -= self._foot_r  # the sphere's lowest point: where it touches
            clearance = float(bottom[2]) * 100.0  # cm, negative while pressed into the floor
            if clearance <= DOWN_BAND:
                down.append(leg)
                if self._planted[leg] is False:
                    self._bounces[leg] += 1  # back down without having lifted clear: a bounce
                self._planted[leg] = True
                # the foot's own velocity at the contact point, along the floor: rolling is not slip
                self._mj.mj_jac(self.model, d, self._jacp, None, bottom, self._tibia_body[leg])
                v = self._jacp @ d.qvel
                self._episode[leg] += math.hypot(v[0], v[1]) * dt * 100.0
            elif self._planted[leg] is not None:
                if clearance > LIFT_CLEARANCE:
                    # lifted clear: the contact episode (the stance) is over
                    self._worst[leg] = max(self._worst[leg], self._episode[leg])
                    self._episode[leg] = 0.0
                    self._planted[leg] = None
                else:
                    self._planted[leg] = False  # off the floor, but not clear of it
        self._feet_down = down
        for g in touching - self._touching:
            self._body_contacts += 1
            name = self._geom_names[g]
            if name not in self._body_geoms:
                self._body_geoms.append(name)
            if self._first_body is None:
                self._first_body = (float(d.time) - self._t0, name)
        self._touching = touching

    def _trunk_pose(self) -> tuple[float, float, float]:
        """The trunk's (x, z, yaw) in our convention in the simulator's world (cm, rad)."""
        d = self.data
        w, x, y, z = d.qpos[3:7]
        ros_yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return -100.0 * float(d.qpos[1]), 100.0 * float(d.qpos[0]), -ros_yaw

    def report(self, expected: tuple[float, float, float] | None = None, settle: float = 0.5) -> SimReport:
        """Hold the last targets ``settle`` s, then the metrics so far (:class:`SimReport`).

        ``expected`` is ``(x cm, z cm, yaw rad)`` where the trunk should be in the
        report's world frame (the trunk's pose on the ground when the metrics
        began), e.g. a walk's planned final pose.
        """
        self._require_connected()
        self._advance(settle)
        x0, z0, yaw0 = self._origin
        x, z, yaw = self._trunk_pose()
        c, s = math.cos(yaw0), math.sin(yaw0)
        dx, dz = x - x0, z - z0
        pose = (c * dx - s * dz, s * dx + c * dz, _wrap(yaw - yaw0))
        slip = {leg: max(self._worst[leg], self._episode[leg]) for leg in LEGS}
        rep = SimReport(
            duration=float(self.data.time) - self._t0,
            max_roll=math.degrees(self._max_roll),
            max_pitch=math.degrees(self._max_pitch),
            slip=slip,
            bounces=dict(self._bounces),
            body_contacts=self._body_contacts,
            first_body_contact=None if self._first_body is None else self._first_body[0],
            first_body_geom=None if self._first_body is None else self._first_body[1],
            feet_down=list(self._feet_down),
            height=100.0 * float(self.data.qpos[2]),
            pose=pose,
            body_geoms=list(self._body_geoms),
        )
        if expected is not None:
            ex, ez, eyaw = (float(v) for v in expected)
            rep.expected = (ex, ez, eyaw)
            rep.position_error = math.hypot(pose[0] - ex, pose[1] - ez)
            rep.yaw_error = math.degrees(_wrap(pose[2] - eyaw))
        return rep


__all__ = ["INSTALL_HINT", "MOVING_SPEED", "SimBackend", "SimReport", "import_mujoco"]
