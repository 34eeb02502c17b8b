"""Balance: the body's path over the next steps, a small convex programme solved at every step.

The drive engine (:mod:`.drive`) asks this module, once per step, where the robot's
centre of mass should go over a window of the next ``N`` control ticks (a few
swings and a stop at rest), and where the feet that swing in that window should
land. It keeps every guarantee of the crawl on every tick of the window:

- the **zero-moment point** ``p_k = c_k − (h_k/g)·a_k`` and the **centre of mass**
  ``c_k`` at least the margin inside the polygon of the planted feet;
- every **planted foot** inside its reach sector, seen from the body;
- the CoM's **acceleration** and **jerk** within ``max_body_accel``, ``max_body_jerk``;
- the window ends **at rest** on four feet, so that a plan that is never replaced
  still stops the robot safely (the engine's fallback).

**The model.** ``c_k`` is the whole robot's CoM ground point (world, cm) on the tick
grid, driven by its jerk, which is held constant over blocks of ``B`` ticks laid on
the *absolute* tick grid (so that a plan made a step later can continue this one
exactly). Accelerations are the checks' own central differences,
``a_k = (c_{k+1} − 2c_k + c_{k−1})/dt²`` and the jerk ``(a_{k+1} − a_k)/dt`` — so the
programme constrains exactly what the ticks are later checked against. Given the
state at the window's origin (``c_{−1}, c_0, a_0``), every ``c_k`` and ``a_k`` is linear
in the block jerks: ``c = S·state + G·J`` (:class:`Window` keeps ``S`` and ``G``).

**The footholds** of the swings in the window are free points too. A support edge
from foot ``F_a`` to ``F_b`` keeps a point ``p`` inside when
``cross(F_b − F_a, p − F_a)/|F_b − F_a| ≥ margin`` — bilinear in the feet and the
point, so it is taken to first order at an estimate (the previous plan), and the
engine checks the answer exactly (:func:`exact_margins`) before it takes it; a
foothold may move only within its trust radius of the estimate.

**Rows that cannot bind** are left out: a polygon or sector row with more than
``PRUNE`` cm of room at the estimate. The exact check covers them, and the engine
solves again with them in (``Problem.keep_all``) when one turns out to be violated.
**Rows that seldom bind** (the jerk's, :data:`LAZY`) are left out of the first solve and
the answer is checked against them; those it breaks are put in and it is solved again — the
same answer as with every row, from a smaller programme.

The programme is dense and small (~85 variables: 24 jerk blocks each of x, z and yaw,
and the footholds; 1 200–3 000 rows), and the dual active-set solver of Goldfarb and
Idnani (``quadprog``), whose time grows with the rows, solves it in 5–10 ms on this machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..kinematics import LEGS
from ..robot import turn
from .support import hull_halfplanes, margins
from .zmp import G as GRAVITY

#: directions of the octagon that bounds a 2-D vector's length (acceleration, jerk)
OCTAGON = np.array([[math.cos(a), math.sin(a)] for a in np.arange(8) * math.pi / 4])
COS8 = math.cos(math.pi / 8)  # a vector inside the octagon of radius r·COS8 is shorter than r
PRUNE = 4.0  # cm: rows with more room than this at the estimate are left out


class Window:
    """The linear maps of a window of ``ticks`` control ticks with jerk blocks of ``block`` ticks.

    Index ``k + 1`` of every per-tick array is tick ``k`` of the window, from ``k = −1``
    (the tick before the origin) to ``k = N + 1``: ``N + 3`` rows. The maps depend on
    where the origin falls in the absolute block grid (``phase = origin mod block``);
    each phase's are built once.
    """

    def __init__(self, ticks: int, block: int, dt: float):
        if ticks % block:
            raise ValueError("a window is a whole number of blocks")
        self.N, self.B, self.dt = int(ticks), int(block), float(dt)
        self.rows = self.N + 3
        self._maps: dict[int, dict] = {}

    def maps(self, phase: int) -> dict:
        phase %= self.B
        if phase not in self._maps:
            self._maps[phase] = self._build(phase)
        return self._maps[phase]

    def _build(self, phase: int) -> dict:
        N, B, dt, S = self.N, self.B, self.dt, self.rows
        first = (B - phase) % B or B
        bounds = [0] + list(range(first, N, B)) + [N]
        n_blocks = len(bounds) - 1
        block_of = np.zeros(N + 1, dtype=int)
        for q in range(n_blocks):
            block_of[bounds[q]: bounds[q + 1]] = q
        block_of[N] = n_blocks - 1

        def respond(state, jerk):
            c, a = np.zeros(S), np.zeros(S)
            c[0], c[1], a[1] = state
            for k in range(N + 1):  # tick k sits at index k + 1
                c[k + 2] = 2.0 * c[k + 1] - c[k] + dt * dt * a[k + 1]
                if k + 2 < S:
                    a[k + 2] = a[k + 1] + dt * (jerk[block_of[k]] if k < N else 0.0)
            return c, a

        Gc, Ga = np.zeros((S, n_blocks)), np.zeros((S, n_blocks))
        for q in range(n_blocks):
            e = np.zeros(n_blocks)
            e[q] = 1.0
            Gc[:, q], Ga[:, q] = respond((0.0, 0.0, 0.0), e)
        Sc, Sa = np.zeros((S, 3)), np.zeros((S, 3))
        for q in range(3):
            e = np.zeros(3)
            e[q] = 1.0
            Sc[:, q], Sa[:, q] = respond(e, np.zeros(n_blocks))
        return {"Gc": Gc, "Ga": Ga, "Sc": Sc, "Sa": Sa, "blocks": n_blocks, "bounds": np.array(bounds),
                "Gv": (Gc[2:] - Gc[:-2]) / (2 * dt), "Sv": (Sc[2:] - Sc[:-2]) / (2 * dt),
                "AA": Ga[1: N + 2].T @ Ga[1: N + 2]}


@dataclass
class Problem:
    """One step's programme. Per-tick arrays have ``window.rows`` rows (ticks −1 … N + 1)."""

    window: Window
    origin: int  # absolute tick of the window's tick 0
    state: np.ndarray  # (3, 2): c at ticks −1 and 0, a at tick 0 (world, cm; cm/s²)
    planted: np.ndarray  # (S, 4) bool
    feet: np.ndarray  # (S, 4, 2) world; for a free foothold, its estimate
    foot_var: np.ndarray  # (S, 4) int: which free foothold a planted foot stands on, −1 for a fixed one
    foothold: np.ndarray  # (F, 2) the free footholds' estimates (the centres of their trust regions)
    trust: np.ndarray  # (F,) cm each may move from its estimate
    pull: np.ndarray  # (F, 2) where the gait would put each (the objective draws it there)
    yaw: np.ndarray  # (S,) body yaw the rows are linearised at (the previous plan), rad
    com_rel: np.ndarray  # (S, 2) the CoM in the body frame (x, z)
    height: np.ndarray  # (S,) cm: h of the ZMP
    c_lin: np.ndarray  # (S, 2) the CoM path the rows are linearised at (the previous plan)
    a_lin: np.ndarray  # (S, 2) its accelerations
    c_ref: np.ndarray  # (S, 2) where the command would take the CoM
    w_pos: np.ndarray  # (S,) weight of c_ref per tick
    w_vel: np.ndarray  # (S,) weight of its velocity per tick (central differences, ticks 0 … N)
    sectors: object  # reach.SectorSet
    margin: float  # cm, CoM and ZMP
    erosion: float  # cm of sector kept free
    accel: float  # cm/s²
    jerk: float  # cm/s³
    #: the body's yaw, planned with the CoM: its state at the origin (ψ at ticks −1 and 0, ψ'' at 0),
    #: the turn rate the command asks at each tick (rad/s), how much that weighs, and its bounds
    yaw_state: np.ndarray | None = None
    yaw_rate: np.ndarray | None = None
    w_yaw: np.ndarray | None = None
    yaw_hold: np.ndarray | None = None  # (S,) the heading the command keeps (its turn from a steady reference)
    yaw_accel: float = 2.0  # rad/s²
    yaw_jerk: float = 40.0  # rad/s³
    joints: list = field(default_factory=list)  # JointBox: joints of planted feet kept in boxes
    rates: list = field(default_factory=list)  # JointRate: planted joints' speeds
    old_erosion: np.ndarray | None = None  # (4,) cm for the feet planted before the window (the room the last plan left them, if less)
    foot_weight: np.ndarray | None = None  # (F,) per foothold, instead of WEIGHTS["foot"]
    keep_all: bool = False  # every row, pruned or not
    why: list | None = None  # after a failed solve with diagnose: the rows that would have to give
    weights: dict = field(default_factory=dict)


@dataclass
class Path:
    """A solved window: the CoM's path and the free footholds."""

    origin: int
    c: np.ndarray  # (S, 2) world, ticks −1 … N + 1
    a: np.ndarray  # (S, 2) cm/s²
    foothold: np.ndarray  # (F, 2)
    jerk: np.ndarray  # (blocks, 2)
    yaw: np.ndarray  # (S,) rad
    rows: int = 0
    solves: int = 1  # quadprog's: 1, or more when rows it was first solved without had to be put in


WEIGHTS = {
    "vel": 1.0,  # per tick, per (cm/s)² of velocity off the command
    "pos": 0.3,  # per tick, per cm² off the command's path
    "accel": 2e-3,  # per tick, per (cm/s²)²: the smoothest body
    "jerk": 1e-7,  # per block, per (cm/s³)²: keeps the programme strictly convex
    "foot": 0.2,  # per cm² a foothold lands away from where the gait would put it
    "yaw": 300.0,  # per tick, per (rad/s)² of turn rate off the command's
    "yaw_accel": 0.05,  # per tick, per (rad/s²)²
    "heading": 300.0,  # per tick, per rad² the heading is off the one held
}


class _Rows:
    """Rows ``A·x ≤ b`` of the programme, built in blocks, each with what it bounds and at which
    ticks (for a diagnosis, :func:`_elastic`)."""

    def __init__(self, n: int, n_blocks: int):
        self.n, self.nb = n, n_blocks
        self.A: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.what: list[tuple] = []

    def add(self, A: np.ndarray, b: np.ndarray, what: str, ticks) -> None:
        if len(b):
            self.A.append(A)
            self.b.append(b)
            self.what.append((what, ticks))

    def add_pieces(self, A: np.ndarray, b: np.ndarray, ticks: np.ndarray, pieces) -> None:
        """Rows built in one pass, added piece by piece: ``pieces`` (count, what) in their order."""
        at = 0
        for count, what in pieces:
            self.add(A[at: at + count], b[at: at + count], what, ticks[at: at + count])
            at += count

    def lazy_mask(self) -> np.ndarray:
        """Per row of :meth:`stacked`: whether the programme is first solved without it (a
        :data:`LAZY` kind, :func:`_solve_lazily`)."""
        if not self.b:
            return np.zeros(0, dtype=bool)
        return np.concatenate([np.full(len(b), what in LAZY) for (what, _), b in zip(self.what, self.b)])

    def stacked(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.A:
            return np.zeros((0, self.n)), np.zeros(0)
        return np.concatenate(self.A), np.concatenate(self.b)


def solve(prob: Problem, diagnose: bool = False) -> Path | None:
    """The window's path (None when the programme has no solution; with ``diagnose``, the rows
    that would have to give, as :attr:`Problem.why`)."""
    win = prob.window
    mp = win.maps(prob.origin)
    nb = mp["blocks"]
    nF = len(prob.foothold)
    y0 = 2 * nb  # the yaw's jerk blocks
    f0 = 3 * nb  # the footholds
    n = f0 + 2 * nF
    state = np.asarray(prob.state, dtype=float)
    cx = mp["Sc"] @ state  # (S, 2) the free response: where the CoM goes with no jerk
    ax = mp["Sa"] @ state
    ystate = np.asarray(prob.yaw_state if prob.yaw_state is not None else [prob.yaw[0], prob.yaw[1], 0.0], dtype=float)
    yx = mp["Sc"] @ ystate  # (S,) the yaw's free response
    rows = _Rows(n, nb)
    kappa = prob.height / GRAVITY

    def on_c(idx, w, G, free):
        """(rows, n) of ``w·(G·J)`` at window rows ``idx``, and the constant ``w·free``."""
        A = np.zeros((len(idx), n))
        A[:, :nb] = w[:, :1] * G[idx]
        A[:, nb:y0] = w[:, 1:] * G[idx]
        return A, np.einsum("md,md->m", w, free[idx])

    def on_yaw(A, idx, w):
        """Adds ``w·(ψ − ψ_lin)`` at rows ``idx`` (w (M,)); returns its constant ``w·(ψ_free − ψ_lin)``."""
        A[:, y0:f0] += w[:, None] * mp["Gc"][idx]
        return w * (yx[idx] - prob.yaw[idx])

    def on_foot(A, idx, leg, w):
        """Adds ``w·F`` of the foot ``leg`` stands on at rows ``idx`` to ``A`` where it is free;
        returns the fixed feet's share as a constant."""
        v = prob.foot_var[idx, leg]
        free = v >= 0
        r = np.nonzero(free)[0]
        A[r, f0 + 2 * v[free]] += w[free, 0]
        A[r, f0 + 2 * v[free] + 1] += w[free, 1]
        return np.where(free, 0.0, np.einsum("md,md->m", w, prob.feet[idx, leg]))

    _polygon_rows(prob, rows, mp, on_c, on_foot, cx, ax, kappa)
    _sector_rows(prob, rows, on_c, on_foot, on_yaw, cx)
    _joint_rows(prob, rows, on_c, on_foot, on_yaw, cx)
    _rate_rows(prob, rows, on_c, on_foot, on_yaw, cx)
    kb = mp["bounds"] + 1
    for o in OCTAGON:
        A, k = on_c(kb, np.broadcast_to(o, (len(kb), 2)), mp["Ga"], ax)
        rows.add(A, prob.accel * COS8 - k, "body acceleration", kb - 1)
        A = np.zeros((nb, n))
        A[np.arange(nb), np.arange(nb)] = o[0]
        A[np.arange(nb), nb + np.arange(nb)] = o[1]
        rows.add(A, np.full(nb, prob.jerk * COS8), "body jerk", mp["bounds"][:-1])
    ya = mp["Sa"] @ ystate
    for sign in (1.0, -1.0):
        A = np.zeros((len(kb), n))
        A[:, y0:f0] = sign * mp["Ga"][kb]
        rows.add(A, prob.yaw_accel - sign * ya[kb], "turn acceleration", kb - 1)
        A = np.zeros((nb, n))
        A[np.arange(nb), y0 + np.arange(nb)] = sign
        rows.add(A, np.full(nb, prob.yaw_jerk), "turn jerk", mp["bounds"][:-1])
    if nF:
        idx = f0 + np.arange(2 * nF)
        A = np.zeros((4 * nF, n))
        A[np.arange(2 * nF), idx] = 1.0
        A[2 * nF + np.arange(2 * nF), idx] = -1.0
        t = np.repeat(prob.trust, 2)
        rows.add(A, np.concatenate([prob.foothold.ravel() + t, -(prob.foothold.ravel() - t)]), "foothold trust",
                 np.tile(np.repeat(np.arange(nF), 2), 2))
    A, b = rows.stacked()
    H, f = _objective(prob, mp, nb, n, f0, cx, ax, yx, ya)
    Aeq, beq = _rest_at_end(prob, mp, nb, n, cx, ax, yx, ya)
    x, solves = _solve_lazily(H, f, A, b, Aeq, beq, rows.lazy_mask())
    if x is None:  # "constraints are inconsistent, no solution"
        if diagnose:
            prob.why = _elastic(H, f, A, b, Aeq, beq, rows)
        return None
    J = np.stack([x[:nb], x[nb:y0]], axis=1)
    yaw = yx + mp["Gc"] @ x[y0:f0]
    return Path(prob.origin, cx + mp["Gc"] @ J, ax + mp["Ga"] @ J, x[f0:].reshape(nF, 2), J, yaw, rows=len(b),
                solves=solves)


#: rows the programme is first solved without: they seldom bind (the jerk's, held back by the
#: acceleration's bounds; measured: 18 of 492 solves needed one back), and the answer is checked
#: against them — those it breaks are put in and it is solved again — so the answer is the same
#: as with them all, while quadprog, whose time grows with the rows it is given, gets ~20 % fewer
LAZY = ("body jerk", "turn jerk")


def _solve_lazily(H, f, A, b, Aeq, beq, lazy: np.ndarray):
    """``(x, solves)``: ``argmin ½xᵀHx + fᵀx`` with ``A·x ≤ b`` and ``Aeq·x = beq`` (x None when there
    is none), solved first without the ``lazy`` rows, then with those the answer breaks, until it
    breaks none — a relaxation's optimum that keeps every row is the whole programme's (H is
    positive definite, so there is one optimum)."""
    import quadprog

    use = ~lazy
    solves = 0
    while True:
        solves += 1
        if solves == 4:
            use = np.ones_like(use)  # the last try: every row (an answer that still broke some was no answer)
        sel = np.nonzero(use)[0]
        try:
            x = quadprog.solve_qp(H, -f, np.vstack([Aeq, -A[sel]]).T, np.concatenate([beq, -b[sel]]), meq=len(beq))[0]
        except ValueError:  # a relaxation without a solution: the whole programme has none either
            return None, solves
        broken = ~use & (A @ x - b > 1e-9)
        if not broken.any():
            return x, solves
        use |= broken


def _elastic(H, f, A, b, Aeq, beq, rows: _Rows) -> list[tuple[float, str, int]]:
    """Which rows would have to give, and by how much: the programme with a slack on every row
    (Clarabel: sparse), the largest slacks first, each as (cm or the row's unit, what, tick)."""
    import clarabel
    import scipy.sparse as sp

    n, m = H.shape[0], len(b)
    P = sp.block_diag([sp.csc_matrix(H), sp.eye(m) * 1e-6], format="csc")
    q = np.concatenate([f, np.full(m, 1e3)])
    G = sp.vstack([sp.hstack([sp.csc_matrix(Aeq), sp.csc_matrix((len(beq), m))]),
                   sp.hstack([sp.csc_matrix(A), -sp.eye(m)]), sp.hstack([sp.csc_matrix((m, n)), -sp.eye(m)])], format="csc")
    h = np.concatenate([beq, b, np.zeros(m)])
    st = clarabel.DefaultSettings()
    st.verbose = False
    sol = clarabel.DefaultSolver(sp.triu(P, format="csc"), q, G, h,
                                 [clarabel.ZeroConeT(len(beq)), clarabel.NonnegativeConeT(2 * m)], st).solve()
    slack = np.array(sol.x)[n:]
    labels = [(what, int(t)) for what, ticks in rows.what for t in ticks]
    out = []
    if len(labels) == m:
        for r in np.argsort(-slack)[:12]:
            if slack[r] > 1e-4:
                out.append((float(slack[r]), labels[r][0], labels[r][1]))
    return out


def _polygon_rows(prob: Problem, rows: _Rows, mp, on_c, on_foot, cx, ax, kappa) -> None:
    """The CoM (ticks 1 … N + 1) and the ZMP (ticks 1 … N) ``margin`` inside the planted feet's
    polygon, its edges taken to first order in the feet and the point (the module's docstring).

    For an edge ``a → b`` (counter-clockwise, inside on the left) and a point ``p``:
    ``g = cross(e, p − F_a)/|e| − m`` with ``e = F_b − F_a``; at the estimate (``0``),
    ``∂g/∂p = ⊥e/|e|``, ``∂g/∂F_a = (⊥v − ⊥e + m·ê)/|e|``, ``∂g/∂F_b = −(⊥v + m·ê)/|e|``
    with ``v = p − F_a`` and ``⊥u = (−u_z, u_x)``."""
    N = prob.window.N
    m = prob.margin
    idx = np.arange(2, N + 3)  # ticks 1 … N + 1
    planted = prob.planted[idx]
    feet = prob.feet[idx]
    count = planted.sum(axis=1)
    centre = np.where(planted[..., None], feet, 0.0).sum(axis=1) / count[:, None]
    angle = np.where(planted, np.arctan2(feet[..., 1] - centre[:, None, 1], feet[..., 0] - centre[:, None, 0]), np.inf)
    ring = np.argsort(angle, axis=1)  # the planted feet counter-clockwise, the lifted one last
    parts = []
    for e in range(4):
        has = e < count
        k = idx[has]
        ia = ring[has, e]
        ib = np.where(e + 1 < count[has], ring[has, (e + 1) % 4], ring[has, 0])
        Fa, Fb = prob.feet[k, ia], prob.feet[k, ib]
        edge = Fb - Fa
        L = np.maximum(np.hypot(edge[:, 0], edge[:, 1]), 1e-9)
        unit = edge / L[:, None]
        perp_e = np.stack([-edge[:, 1], edge[:, 0]], axis=1)
        for zmp_row in (False, True):
            sel = k < N + 2 if zmp_row else np.ones(len(k), dtype=bool)  # the ZMP at ticks 1 … N
            kk, a_, b_ = k[sel], ia[sel], ib[sel]
            p0 = prob.c_lin[kk] - (kappa[kk, None] * prob.a_lin[kk] if zmp_row else 0.0)
            v0 = p0 - Fa[sel]
            g0 = (edge[sel, 0] * v0[:, 1] - edge[sel, 1] * v0[:, 0]) / L[sel] - m
            if not prob.keep_all:
                near = g0 < PRUNE
                kk, a_, b_, p0, v0, g0 = kk[near], a_[near], b_[near], p0[near], v0[near], g0[near]
                s2 = np.nonzero(sel)[0][near]
            else:
                s2 = np.nonzero(sel)[0]
            if not len(kk):
                continue
            Ls, us, pe = L[s2], unit[s2], perp_e[s2]
            perp_v = np.stack([-v0[:, 1], v0[:, 0]], axis=1)
            dp = pe / Ls[:, None]
            da = (perp_v - pe + m * us) / Ls[:, None]
            db = (-perp_v - m * us) / Ls[:, None]
            rhs = g0 - np.einsum("md,md->m", dp, p0) - np.einsum("md,md->m", da, Fa[s2]) - np.einsum("md,md->m", db, Fb[s2])
            parts.append((kk, a_, b_, dp, da, db, rhs, zmp_row))
    if not parts:
        return
    # g0 + dp·(p − p0) + da·(F_a − F_a0) + db·(F_b − F_b0) ≥ 0, p = c − κ·a for the ZMP: every
    # edge's rows in one pass, added edge by edge
    kk, a_, b_, dp, da, db = (np.concatenate([p[j] for p in parts]) for j in range(6))
    zmp = np.concatenate([np.full(len(p[0]), p[7]) for p in parts])
    A, const = on_c(kk, -dp, mp["Gc"], cx)
    if zmp.any():
        A2, c2 = on_c(kk[zmp], kappa[kk[zmp], None] * dp[zmp], mp["Ga"], ax)
        A[zmp] += A2
        const[zmp] = const[zmp] + c2
    const = const + on_foot(A, kk, a_, -da) + on_foot(A, kk, b_, -db)
    b = np.concatenate([p[6] for p in parts]) - const
    rows.add_pieces(A, b, kk - 1, [(len(p[0]), "ZMP margin" if p[7] else "CoM margin") for p in parts])


#: how much of the sector's outer radius the programme uses: its arc is taken as a tangent
#: at the estimate, which lets a foot a little outside where its direction turns; the exact
#: check catches the rest
ARC = 0.99
SECTOR_EVERY = 1  # ticks between the sector rows: every tick (turning, a foot crosses 0.35 cm of its sector a tick)


def _fb_form(prob: Problem, on_c, on_foot, on_yaw, cx, kk, legs, nrm):
    """``(A, k)`` with ``nrm·fb ≈ nrm·com_rel − (A·x + k)`` for planted feet seen from the body,
    ``fb = R(ψ)ᵀ·(F − c) + com_rel`` (``kk`` window rows, ``legs`` their legs, ``nrm`` (M, 2) body
    frame), to first order at the estimate. The yaw turns ``fb`` about the body's centre:
    ``∂fb/∂ψ = ⊥(fb − com_rel)`` with ``⊥u = (−u_z, u_x)``; so ``A·x + k = w·c − w·F − g·Δψ``
    with ``w = R·nrm`` and ``g = nrm·⊥(fb₀ − com_rel)``."""
    yaw = prob.yaw[kk]
    fb = turn(-yaw, prob.feet[kk, legs] - prob.c_lin[kk]) + prob.com_rel[kk]
    w = turn(yaw, nrm)
    lever = fb - prob.com_rel[kk]
    g = nrm[:, 0] * -lever[:, 1] + nrm[:, 1] * lever[:, 0]
    A, const = on_c(kk, w, prob.window.maps(prob.origin)["Gc"], cx)
    const = const + on_foot(A, kk, legs, -w)
    const = const + on_yaw(A, kk, -g)
    return A, const


def _foot_rows(prob: Problem, rows: _Rows, on_c, on_foot, on_yaw, cx, kk, legs, nrm, bound, what) -> None:
    """Rows ``nrm·fb ≥ bound`` for planted feet seen from the body (:func:`_fb_form`)."""
    A, const = _fb_form(prob, on_c, on_foot, on_yaw, cx, kk, legs, nrm)
    rows.add(A, np.einsum("md,md->m", nrm, prob.com_rel[kk]) - bound - const, what, kk - 1)


@dataclass
class JointRate:
    """Joint speeds of planted legs, to first order: at window rows ``rows`` (the central difference
    from ``rows − 1`` to ``rows + 1``), leg ``legs``, ``|G_j·(fb₊ − fb₋)|/(2·dt) ≤ top_j`` with
    ``grad`` = ∂θ/∂fb (M, 3, 2) at the estimate."""

    rows: np.ndarray
    legs: np.ndarray
    grad: np.ndarray
    top: np.ndarray  # (M, 3) rad/s


def _rate_rows(prob: Problem, rows: _Rows, on_c, on_foot, on_yaw, cx) -> None:
    dt = prob.window.dt
    for rate in prob.rates:
        kk, legs = rate.rows, rate.legs
        for j in range(3):
            G = np.ascontiguousarray(rate.grad[:, j, :])
            ok = np.isfinite(G).all(axis=1)
            if not ok.any():
                continue
            k1, k0, l, Gj = kk[ok] + 1, kk[ok] - 1, legs[ok], G[ok]
            A1, c1 = _fb_form(prob, on_c, on_foot, on_yaw, cx, k1, l, Gj)
            A0, c0 = _fb_form(prob, on_c, on_foot, on_yaw, cx, k0, l, Gj)
            # θ̇ ≈ (G·fb₊ − G·fb₋)/(2dt) = (−(A1·x + c1) + (A0·x + c0) + G·(com₊ − com₋))/(2dt)
            dcom = np.einsum("md,md->m", Gj, prob.com_rel[k1] - prob.com_rel[k0])
            A = (A0 - A1) / (2 * dt)
            k = (c0 - c1 + dcom) / (2 * dt)
            top = rate.top[ok, j]
            rows.add(A, top - k, f"stance joint {j + 1} speed", kk[ok] - 1)
            rows.add(-A, top + k, f"stance joint {j + 1} speed", kk[ok] - 1)


def _sector_rows(prob: Problem, rows: _Rows, on_c, on_foot, on_yaw, cx) -> None:
    """Every planted foot inside its sector shrunk by ``erosion``, seen from the body. The
    sector's straight edges are half-planes in ``fb``; its arcs are taken as tangents at the
    estimate (the inner one conservatively)."""
    ss = prob.sectors
    N = prob.window.N
    idx = np.arange(1, N + 2, SECTOR_EVERY) + 1
    parts = []
    for i in range(4):
        k = idx[prob.planted[idx, i]]
        if not len(k):
            continue
        # a foot planted since before the window keeps the room it has, if that is less
        e = np.where(prob.foot_var[k, i] < 0, prob.old_erosion[i], prob.erosion) if prob.old_erosion is not None \
            else np.full(len(k), prob.erosion)
        fb = turn(-prob.yaw[k], prob.feet[k, i] - prob.c_lin[k]) + prob.com_rel[k]
        rel = fb - ss.hip[i]
        dist = np.maximum(np.linalg.norm(rel, axis=1), 1e-9)
        u = rel / dist[:, None]
        rho_out = np.sqrt(np.maximum(ss.r_outer[i] - e, 0.0) ** 2 + ss.d3x[i] ** 2) * ARC
        rho_in = np.sqrt((ss.r_inner[i] + e) ** 2 + ss.d3x[i] ** 2)
        M = len(k)
        lo, hi = ss.perp_lo[i], ss.perp_hi[i]
        # nrm·fb ≥ bound, and the room at the estimate (for pruning)
        cases = (
            (np.broadcast_to(lo, (M, 2)), ss.d3x[i] + e + lo @ ss.hip[i], rel @ lo - ss.d3x[i] - e),
            (np.broadcast_to(-hi, (M, 2)), -ss.d3x[i] + e - hi @ ss.hip[i], ss.d3x[i] - rel @ hi - e),
            (-u, -rho_out - u @ ss.hip[i], rho_out - dist),
            (u, rho_in + u @ ss.hip[i], dist - rho_in),
        )
        for nrm, bound, room in cases:
            keep = np.ones(M, dtype=bool) if prob.keep_all else room < PRUNE
            if keep.any():
                parts.append((k[keep], i, nrm[keep], bound[keep]))
    if not parts:
        return
    # all legs' rows in one pass, added leg by leg (each names its leg, for a diagnosis)
    kk = np.concatenate([p[0] for p in parts])
    legs = np.concatenate([np.full(len(p[0]), p[1]) for p in parts])
    nrm = np.concatenate([p[2] for p in parts])
    A, const = _fb_form(prob, on_c, on_foot, on_yaw, cx, kk, legs, nrm)
    b = np.einsum("md,md->m", nrm, prob.com_rel[kk]) - np.concatenate([p[3] for p in parts]) - const
    rows.add_pieces(A, b, kk - 1, [(len(p[0]), f"{LEGS[p[1]]} sector") for p in parts])


@dataclass
class JointBox:
    """Joint angles of planted feet kept in boxes, to first order: at window rows ``rows``, leg
    ``legs``, ``lo ≤ θ + G·(fb − fb₀) ≤ hi`` with θ and ``grad`` = ∂θ/∂fb (M, 3, 2) at the estimate."""

    rows: np.ndarray
    legs: np.ndarray
    theta: np.ndarray
    grad: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    what: str


def _joint_rows(prob: Problem, rows: _Rows, on_c, on_foot, on_yaw, cx) -> None:
    """The joint boxes' rows, all at once: for every box entry and joint, ``G_j·fb ≥ lo_j − θ_j + G_j·fb₀``
    and ``−G_j·fb ≥ −(hi_j − θ_j + G_j·fb₀)``."""
    if not prob.joints:
        return
    kk = np.concatenate([b.rows for b in prob.joints])
    legs = np.concatenate([b.legs for b in prob.joints])
    theta = np.concatenate([b.theta for b in prob.joints])
    grad = np.concatenate([b.grad for b in prob.joints])
    lo = np.concatenate([b.lo for b in prob.joints])
    hi = np.concatenate([b.hi for b in prob.joints])
    fb0 = turn(-prob.yaw[kk], prob.feet[kk, legs] - prob.c_lin[kk]) + prob.com_rel[kk]
    K = np.repeat(kk, 3)
    L = np.repeat(legs, 3)
    G = grad.reshape(-1, 2)  # (M·3, 2): joint j of entry m at m·3 + j
    base = np.einsum("md,md->m", G, np.repeat(fb0, 3, axis=0)) - theta.reshape(-1)
    ok = np.isfinite(G).all(axis=1) & np.isfinite(base)
    nrm = np.concatenate([G[ok], -G[ok]])
    bound = np.concatenate([(lo.reshape(-1) + base)[ok], -(hi.reshape(-1) + base)[ok]])
    sel = np.isfinite(bound)
    if sel.any():
        _foot_rows(prob, rows, on_c, on_foot, on_yaw, cx, np.concatenate([K[ok], K[ok]])[sel],
                   np.concatenate([L[ok], L[ok]])[sel], np.ascontiguousarray(nrm[sel]), bound[sel], "joint box")


def _objective(prob: Problem, mp, nb, n, f0, cx, ax, yx, ya):
    """½xᵀHx + fᵀx: the command's velocity and path, a smooth body, footholds where the gait
    would put them."""
    w = dict(WEIGHTS, **prob.weights)
    N = prob.window.N
    H = np.zeros((n, n))
    f = np.zeros(n)
    Gv, Sv = mp["Gv"], mp["Sv"]  # velocities at ticks 0 … N (rows 0 … N)
    Gc = mp["Gc"]
    v_free = Sv @ prob.state
    v_ref = (prob.c_ref[2:] - prob.c_ref[:-2]) / (2 * prob.window.dt)  # ticks 0 … N
    wv = prob.w_vel[1: N + 2] * w["vel"]
    wp = prob.w_pos * w["pos"]
    for dim in range(2):
        sl = slice(dim * nb, (dim + 1) * nb)
        H[sl, sl] += Gv.T @ (wv[:, None] * Gv) + Gc.T @ (wp[:, None] * Gc) + w["accel"] * mp["AA"] + w["jerk"] * np.eye(nb)
        f[sl] += (Gv.T @ (wv * (v_free[:, dim] - v_ref[:, dim])) + Gc.T @ (wp * (cx[:, dim] - prob.c_ref[:, dim]))
                  + w["accel"] * mp["Ga"][1: N + 2].T @ ax[1: N + 2, dim])
    if prob.yaw_rate is not None:
        sl = slice(2 * nb, 3 * nb)
        wy = (prob.w_yaw if prob.w_yaw is not None else np.ones(len(prob.yaw)))[1: N + 2] * w["yaw"]
        rate_free = mp["Sv"] @ np.asarray(prob.yaw_state, dtype=float)
        H[sl, sl] += Gv.T @ (wy[:, None] * Gv) + w["yaw_accel"] * mp["AA"] + w["jerk"] * np.eye(nb)
        f[sl] += Gv.T @ (wy * (rate_free - prob.yaw_rate[1: N + 2])) + w["yaw_accel"] * mp["Ga"][1: N + 2].T @ ya[1: N + 2]
        if prob.yaw_hold is not None:  # the heading held: a body told not to turn does not drift round
            wh = (prob.w_yaw if prob.w_yaw is not None else np.ones(len(prob.yaw))) * w["heading"]
            H[sl, sl] += Gc.T @ (wh[:, None] * Gc)
            f[sl] += Gc.T @ (wh * (yx - prob.yaw_hold))
    else:
        H[2 * nb: 3 * nb, 2 * nb: 3 * nb] += np.eye(nb)
    for s in range(len(prob.foothold)):
        j = f0 + 2 * s
        wf = w["foot"] if prob.foot_weight is None else float(prob.foot_weight[s])
        H[j: j + 2, j: j + 2] += wf * np.eye(2)
        f[j: j + 2] -= wf * prob.pull[s]
    H[np.diag_indices(n)] += 1e-9
    return H, f


def _rest_at_end(prob: Problem, mp, nb, n, cx, ax, yx, ya):
    """At the window's last tick: no acceleration, no velocity, no turning."""
    N = prob.window.N
    Aeq, beq = [], []
    axes = [(slice(0, nb), cx[:, 0], ax[:, 0]), (slice(nb, 2 * nb), cx[:, 1], ax[:, 1]), (slice(2 * nb, 3 * nb), yx, ya)]
    for sl, free, acc in axes:
        row = np.zeros(n)
        row[sl] = mp["Ga"][N + 1]
        Aeq.append(row)
        beq.append(-acc[N + 1])
        row = np.zeros(n)
        row[sl] = mp["Gc"][N + 1] - mp["Gc"][N]
        Aeq.append(row)
        beq.append(-(free[N + 1] - free[N]))
    return np.array(Aeq), np.array(beq)


def exact_margins(feet: np.ndarray, planted: np.ndarray, c: np.ndarray, a: np.ndarray, height: np.ndarray):
    """(CoM margin (T,), ZMP margin (T,)) of a path over the polygons of ``feet`` (T, 4, 2)
    where ``planted`` (T, 4) — the checks' own numbers."""
    hp = hull_halfplanes(feet, planted)
    zmp = c - (np.asarray(height) / GRAVITY)[:, None] * a
    return margins(hp, c), margins(hp, zmp)
