"""What the crawl can do, direction by direction: its swing order, timing, footholds and top speed.

A command is the body's velocity in its own frame, ``(vx, vz, wz)``: cm/s right, cm/s
forward, rad/s of right turn. Its *direction* is the unit twist
``(vx, vz, ρ·wz)/|…|`` with ``ρ`` the feet's distance from the body's centre at the
neutral stance (a foot moves about that fast when the body turns at ``wz``), so that
straight walks, turns on the spot and arcs are points of one sphere.

For each direction the crawl has one :class:`Gait`:

- the **swing order** whose cycle is shortest (the lateral sequence walking forward,
  front and back pairs sideways, round the body turning; :func:`~.crawl.choose_order`);
- each leg's **swing time**, the shortest its joints allow at the top speed, and the
  **four-feet gaps** the centre of mass needs to cross from one support triangle to the
  next (:func:`~.crawl.cycle_timing`), in control ticks;
- the **anchors**: where in its sector each foot is at mid-stance, chosen so that the
  stance's path through the sector is longest (:func:`~.crawl.anchors`);
- the **top speed** ``|u|`` (in the twist's norm): a stance of ``cycle − swing`` at that
  speed just fits the anchors' span, the swings just keep within the joints' limits.

Directions are kept on a grid (every 22.5° of heading, every 22.5° from straight to a
turn on the spot) and worked out when first needed — ~50 ms each — then kept in
memory and, between runs, in a cache file per profile (``$XDG_CACHE_HOME/spidercal``),
keyed by a digest of everything in the profile that moves the robot.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..kinematics import LEGS
from ..profile.model import Profile
from ..untrusted import read_regular

#: the grid: headings of the translation, and the share of turning (elevation of the twist)
HEADING_STEP = math.radians(22.5)
ELEVATION_STEP = math.radians(22.5)
#: what the crawl plans to of its top speed in a direction (it is checked at the limit)
SPEED_USE = 0.94
TURN_SPARE = 0.04  # … less this share turning on the spot (and in proportion on arcs)
ENVELOPE_VERSION = 2  # bump when what is cached changes
SLOW_SHARES = (0.2, 0.35, 0.5, 0.65, 0.8)  # of the top speed: where the gaps are worked out again


@dataclass(frozen=True)
class Gait:
    """How the crawl walks in one direction. Ticks of ``1/rate_hz``; legs in ``LEGS`` order."""

    heading: float  # rad of the translation (bearing from +z toward +x)
    elevation: float  # rad: 0 straight, ±π/2 a turn on the spot (+ = right)
    order: tuple[str, str, str, str]
    swing: tuple[int, int, int, int]  # ticks in the air, per leg
    gaps: tuple[int, int, int, int]  # ticks of four feet after each leg of ``order``
    anchors: tuple[tuple[float, float], ...]  # (4, 2) body frame x, z of each foot at mid-stance
    top_speed: float  # |u| the crawl reaches (twist norm: cm/s of foot speed)
    #: slower, the centre of mass has less way to make up during a gap: (|u|, gaps) from slow to fast
    slow_gaps: tuple = ()

    @property
    def cycle(self) -> int:
        return int(sum(self.swing) + sum(self.gaps))

    def swing_of(self, leg: str) -> int:
        return self.swing[LEGS.index(leg)]

    def gap_after(self, leg: str, speed: float | None = None) -> int:
        """Ticks of four feet after ``leg``'s swing, at ``speed`` (|u|; None: the top speed)."""
        gaps = self.gaps
        if speed is not None:
            for v, slow in self.slow_gaps:
                if speed <= v + 1e-9:
                    gaps = slow
                    break
        return gaps[self.order.index(leg)]

    def next_leg(self, leg: str | None) -> str:
        if leg is None:
            return self.order[0]
        return self.order[(self.order.index(leg) + 1) % 4]

    @property
    def anchor_array(self) -> np.ndarray:
        return np.array(self.anchors, dtype=float)


def foot_radius(profile: Profile) -> float:
    """ρ, cm: the mean distance of the neutral feet from the body's centre."""
    from ..reach import sectors

    secs = sectors(profile)
    return float(np.mean([np.hypot(*secs[leg].centre) for leg in LEGS]))


def twist_norm(command, rho: float) -> float:
    vx, vz, wz = command
    return math.sqrt(vx * vx + vz * vz + (rho * wz) ** 2)


def direction_of(command, rho: float) -> tuple[float, float]:
    """(heading, elevation) of a command; (0, 0) for no motion."""
    vx, vz, wz = command
    v = math.hypot(vx, vz)
    return (math.atan2(vx, vz) if v > 1e-12 else 0.0), math.atan2(rho * wz, v)


def grid_point(heading: float, elevation: float) -> tuple[int, int]:
    """The grid cell nearest a direction: (heading index, elevation index); at ±π/2 the heading
    does not matter (index 0)."""
    e = int(round(elevation / ELEVATION_STEP))
    e_max = int(round((math.pi / 2) / ELEVATION_STEP))
    e = max(-e_max, min(e_max, e))
    if abs(e) == e_max:
        return 0, e
    n = int(round(2 * math.pi / HEADING_STEP))
    return int(round(heading / HEADING_STEP)) % n, e


def motion_digest(profile: Profile) -> str:
    """A digest of what moves the robot (geometry, calibration, servo, body, gait): comments,
    the description and the history do not change it."""
    legs = {leg: (asdict(profile.legs[leg]) if hasattr(profile.legs[leg], "__dataclass_fields__") else repr(profile.legs[leg]))
            for leg in LEGS}
    doc = {"servo": repr(profile.servo), "controller": repr(profile.controller), "body": repr(profile.body),
           "gait": repr(profile.gait), "legs": repr(legs), "v": ENVELOPE_VERSION}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()[:20]


def cache_dir() -> Path | None:
    """Where envelopes are kept between runs (None: nowhere; ``SPIDERCAL_CACHE=off``)."""
    own = os.environ.get("SPIDERCAL_CACHE", "").strip()
    if own.lower() in ("off", "0", "no"):
        return None
    if own:
        return Path(own)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "spidercal"


class Envelope:
    """The crawl's gaits for one profile, direction by direction (computed when first asked)."""

    def __init__(self, profile: Profile):
        self.profile = profile
        self.rho = foot_radius(profile)
        self.rate = float(profile.gait.rate_hz)
        self._gaits: dict[tuple[int, int], Gait] = {}
        where = cache_dir()
        self._file = None if where is None else where / f"gaits-{motion_digest(profile)}.json"
        self._load()

    # --- the cache ----------------------------------------------------------------
    def _load(self) -> None:
        if self._file is None or not self._file.exists():
            return
        try:
            doc = json.loads(read_regular(self._file, 10_000_000).decode("utf-8"))
            for key, g in doc.get("gaits", {}).items():
                h, e = (int(v) for v in key.split(","))
                self._gaits[(h, e)] = Gait(g["heading"], g["elevation"], tuple(g["order"]), tuple(g["swing"]),
                                           tuple(g["gaps"]), tuple(tuple(a) for a in g["anchors"]), g["top_speed"],
                                           tuple((v, tuple(gs)) for v, gs in g.get("slow_gaps", ())))
        except (OSError, ValueError, KeyError, TypeError):
            self._gaits.clear()  # a cache that cannot be read is no cache

    def _save(self) -> None:
        if self._file is None:
            return
        try:
            from ..fileio import atomic_write

            self._file.parent.mkdir(parents=True, exist_ok=True)
            doc = {"spidercal_gaits": ENVELOPE_VERSION,
                   "gaits": {f"{h},{e}": asdict(g) for (h, e), g in sorted(self._gaits.items())}}
            atomic_write(self._file, (json.dumps(doc, indent=0) + "\n").encode("utf-8"))
        except OSError:
            pass  # a cache is a help, not a duty

    # --- gaits --------------------------------------------------------------------
    def gait(self, command) -> Gait:
        """The gait for a command's direction (the nearest grid direction)."""
        key = self.key(command)
        if key not in self._gaits:
            self._gaits[key] = self._design(*key)
            self._save()
        return self._gaits[key]

    def key(self, command) -> tuple[int, int]:
        """The grid direction of a command."""
        return grid_point(*direction_of(command, self.rho))

    def top_speed(self, command) -> float:
        """|u| the crawl can follow in the command's direction: SPEED_USE of its gait's top, less
        for turning (the body's sway carries the feet along their arcs, where the anchors' span
        assumed a steady body)."""
        g = self.gait(command)
        return g.top_speed * (SPEED_USE - TURN_SPARE * abs(math.sin(g.elevation)))

    def clip(self, command, share: float = 1.0) -> tuple[tuple[float, float, float], bool]:
        """The command scaled down (direction kept) to what the crawl can do (``share`` of it); and
        whether it was."""
        size = twist_norm(command, self.rho)
        if size <= 1e-12:
            return (0.0, 0.0, 0.0), False
        top = self.top_speed(command) * share
        if size <= top:
            return tuple(float(v) for v in command), False
        s = top / size
        return tuple(float(v) * s for v in command), True

    def _design(self, h_index: int, e_index: int) -> Gait:
        import warnings

        heading, elevation = h_index * HEADING_STEP, e_index * ELEVATION_STEP
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # candidate swings a leg cannot reach are NaN
            return design(self.profile, heading, elevation, self.rho)


def design(profile: Profile, heading: float, elevation: float, rho: float) -> Gait:
    """Work out the gait of one direction (see the module's docstring)."""
    from .crawl import Designer, Motion, choose_order, cycle_gaps, cycle_timing
    from .tuning import CRAWL

    c = math.cos(elevation)
    unit = (c * math.sin(heading), c * math.cos(heading), math.sin(elevation) / rho)  # per cm/s of |u|
    d = Designer(profile, Motion(*unit))
    order = tuple(choose_order(d))
    an = d.anchors_at(0.0, 0.3)
    span = 2.0 * float(np.min(an.half_span))  # cm of |u|-progress a stance may cover
    dt = 1.0 / float(profile.gait.rate_hz)
    speed = 10.0
    swings = np.full(4, 0.3)
    gaps = (0.1,) * 4
    for _ in range(4):
        cycle = float(np.sum(swings)) + sum(gaps)
        swings, gaps = cycle_timing(d, order, [an], [0.0], speed, cycle, gaps)
        cycle = float(np.sum(swings)) + sum(gaps)
        stance = cycle - float(np.max(swings))
        speed = span / stance
    swing_t = tuple(max(2, int(math.ceil(s / dt - 1e-9))) for s in swings)
    gap_t = tuple(max(0, int(math.ceil(g / dt - 1e-9))) for g in gaps)
    cycle_t = sum(swing_t) + sum(gap_t)
    spans = 2.0 * np.asarray(an.half_span, dtype=float)  # per leg (LEGS order), cm of |u|
    # each leg stands for the cycle less its own swing; its stance must fit its anchor's span
    top = float(np.min(spans / ((cycle_t - np.array(swing_t)) * dt)))
    anchors = tuple((float(x), float(z)) for x, z in an.point)
    # the gaps at lower speeds: more of the CoM's crossing is left to the gap itself — but never so
    # long that a stance outgrows its span at that speed
    slow = []
    for share in SLOW_SHARES:
        v = share * top
        need = cycle_gaps(d, order, an, 0.0, swings, gaps, v, d.need + CRAWL.programme.lp_buffer)
        g_t = np.array([max(g0, int(math.ceil(g / dt - 1e-9))) for g, g0 in zip(need, gap_t)], dtype=float)
        longest = float(np.min(spans / (v * dt) + np.array(swing_t)))  # the longest cycle, ticks
        extra = sum(g_t) - sum(gap_t)
        room = longest - cycle_t
        if extra > room > 0:
            g_t = np.array(gap_t) + (g_t - np.array(gap_t)) * room / extra
        elif room <= 0:
            g_t = np.array(gap_t, dtype=float)
        slow.append((float(v), tuple(int(math.floor(g)) for g in g_t)))
    return Gait(heading, elevation, order, swing_t, gap_t, anchors, float(top), tuple(slow))
