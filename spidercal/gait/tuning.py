"""The crawl's tuning knobs, in one place, by what they shape (as Stanford Pupper keeps its gait's
in one ``Configuration``). Each is a choice, not a fact of the robot: the profile holds the
facts (limits, speeds, masses, the margin); these say how much of them the planner uses, how
hard it tries, and how it splits its effort. ``CRAWL`` is the tuning the crawl plans with.

Changing one changes plans: the tests and the benchmarks say by how much. They are frozen so
that a plan can never depend on a knob changed behind it."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Timing:
    """How the walk's time is laid out."""

    min_duty: float = 0.75  # of a cycle each foot stands at least: one leg in the air at a time
    hold: float = 0.1  # s standing still at the start and at the end (the CoM moves first)
    yaw_ramp: float = 1.5  # s the heading takes to reach its cruise rate (and to stop)
    stride_use: float = 1.0  # the share of the anchors' span the first plan asks for
    stride_stretch: float = 1.25  # how far beyond the anchors' span a stance may be planned (the programme decides)
    joint_headroom: float = 0.9  # the swing time is chosen for this share of the joints' limits: the body's sway varies
    stance_headroom: float = 0.9  # of a joint's top speed a planted leg may use (the programme is first order)


@dataclass(frozen=True)
class Programme:
    """What the body path's programme keeps in reserve, and how many rounds it takes."""

    lp_buffer: float = 0.1  # cm the linear programme keeps beyond the margin (between its samples)
    lp_erosion: float = 0.4  # cm of sector the programme keeps free (the legs' own mass moves the body a little)
    com_rounds: int = 12  # at most, placing the body under the whole robot's CoM
    roll_rounds: int = 8  # at most, for the planted feet's roll (each round shrinks the change some 30-fold)
    warm_rounds: int = 4  # programme rounds when starting from an earlier solution


@dataclass(frozen=True)
class BodyPath:
    """The body path's programme itself (:mod:`.bodypath`): its spline, its samples, its rounds."""

    knot: float = 0.12  # s between B-spline knots
    sample_points: tuple = (0.25, 0.75)  # where, inside each knot interval, polygon and sector rows are written
    converged: float = 0.05  # cm: footholds that move less than this between rounds are settled
    prune: float = 7.0  # cm: rows with more room than this at the estimate cannot bind this round
    trust: float = 3.0  # cm a foothold may move in one round
    trust_first: float = 8.0  # cm: the first round may move a foothold far from its first guess
    trust_shrink: float = 0.6  # the trust region shrinks each round: the rounds settle
    proximal: float = 50.0  # per cm² a foothold moves from its last estimate, against ∫|c''|² (cm²/s³)
    body_headroom: float = 0.97  # of max_body_accel and max_body_jerk: the whole robot's CoM is not exactly the spline
    slack_cost: float = 1e5  # per rad/s a swing's joints need beyond their budget
    stance_prune: float = 0.5  # stance joint rows are written where the estimate turns a joint at more than this share


@dataclass(frozen=True)
class Checks:
    """How close to a limit a plan may go before the checks (which are at the limits)."""

    load_spare: float = 0.01  # of stall torque a plan keeps below servo.max_load: passing never hinges on round-off at the cap


@dataclass(frozen=True)
class Repairs:
    """How a plan that failed a check is tried again, and when a bolder one is tried beside it."""

    excess_rounds: int = 2  # at most, per attempt: swings lengthened where the programme says their joints need it
    excess_share: float = 0.5  # of the lengthening the programme asks for (it is first order and errs long)
    bolder_gain: float = 0.05  # a bolder timing (fewer cycles) is tried only when its estimate is this much quicker
    alternative_attempts: int = 3  # tries for the bolder timing; the cautious one gets max_attempts


@dataclass(frozen=True)
class CrawlTuning:
    timing: Timing = field(default_factory=Timing)
    programme: Programme = field(default_factory=Programme)
    body_path: BodyPath = field(default_factory=BodyPath)
    checks: Checks = field(default_factory=Checks)
    repairs: Repairs = field(default_factory=Repairs)


CRAWL = CrawlTuning()
