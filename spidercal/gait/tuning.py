"""The gaits' tuning knobs — the crawl's (``CRAWL``) and the live engine's (``DRIVE``) — in one place, by what they shape (as Stanford Pupper keeps its gait's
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


@dataclass(frozen=True)
class DriveTuning:
    """The live engine's knobs (:mod:`.drive`): its window, its references, its reserves, when
    it stops, settles and starts again."""

    window: int = 120  # ticks planned ahead at every touchdown
    block: int = 5  # ticks in each of the window's jerk blocks
    settle: int = 20  # ticks at rest at the window's end, four feet down
    lead: int = 12  # ticks with four feet down before the first lift from a stand
    ref_accel: float = 40.0  # cm/s²: how fast the command's reference speeds up and slows down
    yaw_rate_gain: float = 6.0  # 1/s: how fast the planned turn rate follows the command's (a critically damped filter)
    trust_kept: float = 1.5  # cm a foothold may move from its last plan
    trust_new: float = 3.0  # cm a foothold may move from its first guess
    part_way: tuple = (0.5, 0.25, 0.1)  # of the way from the last plan's command to a new one, tried when no plan reaches it
    trust_settle: float = 6.0  # cm a settling foot may move from its place under the body at rest
    margin_buffer: float = 0.15  # cm the programme keeps beyond stability_margin (checked at the margin itself)
    erosion: float = 0.35  # cm of sector the programme keeps free
    old_erosion: float = 0.1  # cm kept free, while the feet step back to their places, for the ones not yet moved
    rounds_first: int = 6  # programme rounds (relinearised at the last) from a stand
    rounds: int = 3  # … and live
    swing_speed: float = 0.9  # of each joint's top speed a swing's cruise is planned to
    rate_near: float = 0.6  # planted joints get speed rows from this share of their top speed …
    stance_speed: float = 0.9  # … and keep to this share
    stuck_after: int = 4  # starts from a stand that find no plan before a command is given up on (until it changes)
    fallback_step: float = 0.93  # the direction's share of top speed, times this after a plan that did not pass (the last went on)
    turn_away: float = 0.5  # cos of the angle (60°) between twists beyond which a new command is taken as a stop first
    start_retries: int = 2  # from a stand, starts tried again at once, each FALLBACK_STEP slower, before standing a while
    caution_step: float = 0.8  # after a stop: the share of top speed it starts from
    caution_floor: float = 0.3  # … never below this share
    caution_recover: float = 1.02  # … and given back this factor per step
    exact_spare: float = 0.05  # cm a plan keeps beyond the margins and the sectors in its exact check: the ticks differ a little
    room_spare: float = 0.15  # cm of sector, likewise (a sector's angular edge is joint 1's limit)
    swing_accept: float = 0.97  # of each joint's top speed, the most a swing may need for its plan to be taken (the lift and blends come on top)
    settle_room: float = 1.5  # cm: standing still, a foot with less room than this in its sector steps to its place
    stop_distance: float = 6.0  # cm: standing still, a foot this far from its neutral place steps there
    still_q: float = 0.02  # rad: joints that move less than this from here on stand still
    at_rest: float = 0.05  # cm: a plan whose CoM moves less than this from here on (its feet turning as little) stands still
    reanchor_yaw: float = 0.3  # rad: a heading reference this far from the body's starts again from it
    reanchor: float = 10.0  # cm: a reference this far from the CoM starts again where the CoM is
    target_decel: float = 20.0  # cm/s²: how a reference headed for a pose slows to it
    target_yaw_decel: float = 1.5  # rad/s²: … and its heading
    still_speed: float = 3.0  # cm/s: a body slower than this stands nearly still
    goal_foot: float = 0.2  # cm: stopping at a pose, a foot further than this from its neutral place steps there
    goal_foot_weight: float = 200.0  # … and the programme's weight per cm² it lands off that place (a walk's: balance.WEIGHTS)
    #: … and its weights on the CoM's place and the heading, times a walk's: the body settles on the pose
    #: sooner (at a walk's it crept the last 0.5° for 1.6 s; forward 1 m took 11.3 s, 10.7)
    goal_hold: tuple = (30.0, 10.0)
    stop_hold: float = 30.0  # a plain stop's weight on the heading, times a walk's (at a walk's it swung 1° off and crept back)


DRIVE = DriveTuning()
