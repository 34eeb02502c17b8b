"""Footholds and the body's path, solved together: a short sequence of convex programmes per walk.

Given when each leg swings (the gait's timing), this module finds where every
foot is planted and how the centre of mass moves, all at once:

- the **centre of mass** path ``c(t)`` (world, seen from above) is a uniform cubic
  B-spline with knots every ~0.1 s: its value, acceleration ``c''`` and jerk
  ``c'''`` are linear in the spline's coefficients, and the walk starts and ends at
  rest (the first and last three coefficients are pinned to the standing CoM);
- every **foothold** between the first and the last (the neutral stance C_i at the
  start and at the end) is a free point;
- sampled twice in every knot interval and at every lift and landing, the constraints:

  - the CoM and the zero-moment point ``c − (h/g)·c''`` at least the margin inside
    the polygon of the planted feet (the edges bilinear in the feet and the point,
    taken to first order at the previous round's answer);
  - every planted foot inside its reach sector, seen from the body (``body = c −
    R·com``, R the yaw; the sector's straight edges exactly, its arcs as tangents at
    the previous round's foot);
  - ``|c''| ≤ a`` (an octagon) at the knots and ``|c'''| ≤ max_body_jerk`` on every
    knot interval;
  - the joints, to first order through the IK's Jacobian: every swing's cruise speed
    and its blends from and into the stances within what the joints can do, and every
    planted leg's joints within their speed (:func:`_joint_rows`, :func:`_stance_rows`;
    relaxed by slack that costs dearly, and reported: the caller gives a swing that
    needed it more time);

- and the objective: the smoothest body, ``∫|c''|² dt`` (exact for the spline),
  plus a small pull of each foothold toward the previous round's.

Each round is a convex quadratic programme, solved by Clarabel (an interior-point
solver: a few hundred variables, some thousand sparse rows, 0.1–0.4 s); a trust
region that shrinks round by round lets the rounds settle. The caller
(:mod:`.crawl`) chooses the timing and checks the result on every control tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .timelaw import blended as swing_law
from .tuning import CRAWL

_DEBUG = bool(__import__("os").environ.get("SPIDERCAL_CRAWL_DEBUG"))
_log = __import__("logging").getLogger("spidercal.gait")  # the library logs, it never prints

OCTAGON = np.array([[math.cos(a), math.sin(a)] for a in np.arange(8) * math.pi / 4])
COS8 = math.cos(math.pi / 8)  # |a| ≤ bound / COS8 when the octagon holds


@dataclass
class Spline:
    """A uniform cubic B-spline on [0, total] with ``n`` intervals of length ``h``."""

    total: float
    n: int

    @property
    def h(self) -> float:
        return self.total / self.n

    @property
    def count(self) -> int:
        return self.n + 3

    def basis(self, t: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(first coefficient index (S,), weights (S, 4)) of value/2nd/3rd derivative at ``t``."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.floor(t / self.h).astype(int), 0, self.n - 1)
        x = t / self.h - i
        if order == 0:
            w = np.stack([(1 - x) ** 3, 3 * x**3 - 6 * x**2 + 4, -3 * x**3 + 3 * x**2 + 3 * x + 1, x**3], axis=-1) / 6.0
        elif order == 1:
            w = np.stack([-(1 - x) ** 2, 3 * x**2 - 4 * x, -3 * x**2 + 2 * x + 1, x**2], axis=-1) / (2.0 * self.h)
        elif order == 2:
            w = np.stack([1 - x, 3 * x - 2, -3 * x + 1, x], axis=-1) / self.h**2
        elif order == 3:
            w = np.broadcast_to(np.array([-1.0, 3.0, -3.0, 1.0]) / self.h**3, x.shape + (4,)).copy()
        else:
            raise ValueError(order)
        return i, w

    def evaluate(self, coef: np.ndarray, t: np.ndarray, order: int = 0) -> np.ndarray:
        i, w = self.basis(t, order)
        idx = i[:, None] + np.arange(4)
        return np.einsum("sk,skd->sd", w, coef[idx])


@dataclass
class Stance:
    """One stance of one leg: planted from ``start`` to ``end`` (s) at a world point."""

    leg: int  # index in LEGS
    start: float
    end: float
    point: np.ndarray  # (2,) the current estimate (or the fixed point)
    fixed: bool


@dataclass
class Problem:
    """What stays fixed while the LP rounds run."""

    total: float
    stances: list[Stance]
    yaw: callable  # t -> yaw (rad), vectorised
    com_rel: object  # (2,) the CoM in the body frame, or a function t → (S, 2) (the legs move it)
    height: float  # h of the ZMP, cm
    margin: float  # stability margin, cm (CoM and ZMP)
    erosion: float  # cm of sector kept free
    accel: float  # max_body_accel, cm/s²
    jerk: float  # max_body_jerk, cm/s³
    start: np.ndarray  # (2,) CoM at rest at the start
    end: np.ndarray  # (2,) and at the end
    sectors: object  # reach.SectorSet
    swings: list[tuple[int, float, float]]  # (leg, lift, land)
    blend: float = 0.35  # the swings' time law (timelaw.blended)
    com_model: object = None  # (feet in the body frame (S, 4, 3)) → the CoM in the body frame (S, 2); None: com_rel
    ground: float = 0.0  # y of planted feet in the body frame (−H)
    lift: float = 0.0  # step height, for the swinging feet's CoM
    #: (fb (N, 2) feet in the body frame on the ground, legs (N,)) → (θ (N, 3), ∂θ/∂fb (N, 3, 2));
    #: None: no joint rows
    joints: object = None
    #: (legs (N,), durations (N,), ramp, feet (N, 2) in the body frame halfway) → ((N, 3) rad/s each
    #: joint's cruise may use in a swing, (N, 3) rad/s of speed change each of its blends may make)
    joint_budget: object = None
    ramp: float = 0.25  # the share of a swing its joints' speed takes to blend (timelaw.cruise)
    stance_speed: object = None  # (4, 3) rad/s the joints of a planted leg may turn at (None: no rows)


@dataclass
class Solution:
    spline: Spline
    coef: np.ndarray  # (count, 2)
    stances: list[Stance]
    peak_accel: float  # cm/s², the LP's bound (octagon)
    shortfall: float  # cm of margin the LP had to give up (0: everything held)
    worst_time: float | None  # where the shortfall is largest, s
    rounds: int
    status: str
    joint_excess: dict | None = None  # swing index (prob.swings) → how much longer it would have to be (≥ 1)


def _sample_times(prob: Problem, spline: Spline) -> np.ndarray:
    """Where the polygon and sector rows are written: inside every knot interval, and
    just before and after every lift and landing (where the polygon changes)."""
    h = spline.h
    inner = (np.arange(spline.n)[:, None] + np.array(CRAWL.body_path.sample_points)[None, :]).ravel() * h
    events = []
    eps = 1e-4
    for _, lift, land in prob.swings:
        events += [lift - eps, lift + eps, land - eps, land + eps]
    t = np.unique(np.clip(np.concatenate([inner, np.array(events), [0.0, prob.total]]), 0.0, prob.total))
    return t


class _Rows:
    """Sparse rows ``Σ v·x[c] ≤ b`` collected in blocks."""

    def __init__(self):
        self.r, self.c, self.v, self.b = [], [], [], []
        self.n = 0

    def add(self, cols: np.ndarray, vals: np.ndarray, rhs: np.ndarray, x_est: np.ndarray | None = None,
            prune: float | None = None) -> None:
        """With an estimate ``x_est``, rows whose slack there exceeds ``prune`` are left out:
        they cannot bind within a round's trust region."""
        rhs = np.asarray(rhs, dtype=float)
        if x_est is not None and prune is not None and len(rhs):
            lhs = np.sum(np.where(cols >= 0, vals * x_est[np.maximum(cols, 0)], 0.0), axis=1)
            keep = rhs - lhs <= prune
            cols, vals, rhs = cols[keep], vals[keep], rhs[keep]
        m = len(rhs)
        if not m:
            return
        rr = np.repeat((self.n + np.arange(m))[:, None], cols.shape[1], axis=1)
        keep = cols >= 0
        self.r.append(rr[keep])
        self.c.append(cols[keep])
        self.v.append(vals[keep])
        self.b.append(np.asarray(rhs, dtype=float))
        self.n += m

    def matrix(self, n_var: int):
        """The rows as a column-wise sparse matrix (start, index, value), duplicates summed, and b."""
        r = np.concatenate(self.r)
        c = np.concatenate(self.c)
        v = np.concatenate(self.v)
        key = c.astype(np.int64) * max(self.n, 1) + r
        order = np.argsort(key, kind="stable")
        key, v = key[order], v[order]
        uniq, first = np.unique(key, return_index=True)
        vals = np.add.reduceat(v, first) if len(v) else v
        cols, rows_ = np.divmod(uniq, max(self.n, 1))
        keep = vals != 0.0
        cols, rows_, vals = cols[keep], rows_[keep], vals[keep]
        start = np.searchsorted(cols, np.arange(n_var + 1))
        return (start.astype(np.int32), rows_.astype(np.int32), vals, (self.n, n_var)), np.concatenate(self.b)


class _Layout:
    """Where each unknown of the programme sits in its vector: the spline's free coefficients
    (x, z pairs; the first and last three are pinned to the start and the end), the free
    stances' footholds (x, z), one slack per swing and joint, and one per leg for its planted
    joints' speed."""

    def __init__(self, prob: Problem):
        self.spline = spline = Spline(prob.total, max(4, int(math.ceil(prob.total / CRAWL.body_path.knot))))
        K = self.count = spline.count
        self.free_coef = np.arange(3, K - 3)  # pinned: 0–2 at the start, K−3..K−1 at the end
        self.n_free = n_free = len(self.free_coef)
        self.coef_index = -np.ones(K, dtype=int)
        self.coef_index[self.free_coef] = np.arange(n_free)
        self.st_var = -np.ones(len(prob.stances), dtype=int)
        self.free_st = [k for k, st in enumerate(prob.stances) if not st.fixed]
        self.st_var[self.free_st] = 2 * n_free + 2 * np.arange(len(self.free_st))
        n_var = 2 * n_free + 2 * len(self.free_st)
        # one slack per swing (rad/s) for the joint rows: what the swing's joints would need beyond
        # their budget — paid for dearly, so that it is zero whenever the timing allows
        self.n_sw = len(prob.swings) if prob.joints is not None else 0
        self.slack0 = n_var
        n_var += 3 * self.n_sw  # per swing and joint
        # and one per leg for its planted joints' speed
        self.n_ss = 4 if prob.joints is not None and prob.stance_speed is not None else 0
        self.stance_slack0 = n_var
        self.n_var = n_var + self.n_ss
        self.pinned = np.zeros((K, 2))
        self.pinned[:3] = prob.start
        self.pinned[K - 3 :] = prob.end

    def spline_cols(self, idx, w, normal):
        """(cols (n, 8), vals (n, 8), constant (n,)) of normal·c from the basis rows (idx, w)."""
        ks = idx[:, None] + np.arange(4)
        ci = self.coef_index[ks]
        cols = np.concatenate([np.where(ci >= 0, 2 * ci, -1), np.where(ci >= 0, 2 * ci + 1, -1)], axis=1)
        vals = np.concatenate([w * normal[:, 0:1], w * normal[:, 1:2]], axis=1)
        const = np.einsum("nk,nkd,nd->n", w * (ci < 0), self.pinned[ks], normal)
        return cols, vals, const

    def foot_cols(self, stance_k, normal, points):
        """(cols (n, 2), vals (n, 2), constant (n,)) of normal·F for the stances ``stance_k``
        (a fixed foothold is a constant)."""
        v = self.st_var[stance_k]
        cols = np.stack([np.where(v >= 0, v, -1), np.where(v >= 0, v + 1, -1)], axis=1)
        vals = normal.copy()
        const = np.where(v < 0, np.einsum("nd,nd->n", normal, points[stance_k]), 0.0)
        return cols, vals, const

    def estimate(self, coef: np.ndarray, points: np.ndarray) -> np.ndarray:
        """The unknowns' vector at the estimate ``coef``, ``points`` (for pruning rows)."""
        x = np.zeros(self.n_var)
        x[: 2 * self.n_free] = coef[self.free_coef].ravel()
        if self.free_st:
            x[self.st_var[self.free_st]] = points[self.free_st, 0]
            x[self.st_var[self.free_st] + 1] = points[self.free_st, 1]
        return x


class _Contacts:
    """The samples the rows are written at, and at each which stance each leg stands on (−1 in
    the air); a swinging foot runs from its last stance to its next, w = (1 − s)·F_prev + s·F_next."""

    def __init__(self, prob: Problem, spline: Spline):
        self.t = t = _sample_times(prob, spline)
        S = self.count = len(t)
        self.yaw = prob.yaw(t)
        self.com_rel = prob.com_rel(t) if callable(prob.com_rel) else np.broadcast_to(np.asarray(prob.com_rel, dtype=float), (S, 2))
        self.cy, self.sy = np.cos(self.yaw), np.sin(self.yaw)
        self.on = on = -np.ones((S, 4), dtype=int)
        for k, st in enumerate(prob.stances):
            on[(t >= st.start - 1e-12) & (t <= st.end + 1e-12), st.leg] = k
        for leg, lift, land in prob.swings:
            on[(t > lift + 1e-12) & (t < land - 1e-12), leg] = -1
        self.air_prev = -np.ones((S, 4), dtype=int)
        self.air_next = -np.ones((S, 4), dtype=int)
        self.air_s = np.zeros((S, 4))
        by_leg = {leg: sorted((k for k, st in enumerate(prob.stances) if st.leg == leg), key=lambda k: prob.stances[k].start)
                  for leg in range(4)}
        for leg, ks in by_leg.items():
            for a, b in zip(ks, ks[1:]):
                lift, land = prob.stances[a].end, prob.stances[b].start
                sel = (t > lift + 1e-12) & (t < land - 1e-12)
                self.air_prev[sel, leg], self.air_next[sel, leg] = a, b
                self.air_s[sel, leg] = swing_law((t[sel] - lift) / (land - lift), prob.blend)


def _support_rows(rows, lay: _Layout, at: _Contacts, basis0, basis2, points, coef, c_est, kappa: float, margin: float,
                  x_est) -> None:
    """The CoM and the ZMP inside every edge of the planted feet, at every sample.

    For an edge a → b (counter-clockwise) and a point p (the CoM, or the ZMP c − κc''):
      g = cross(F_b − F_a, p − F_a) − margin·|F_b − F_a| ≥ 0,
    bilinear in the feet and p; taken to first order at the estimate (e = F_b − F_a,
    v = p − F_a, perp(u) = (−u_z, u_x), so that cross(u, w) = perp(u)·w):
      ∂g/∂p = perp(e),  ∂g/∂F_b = −perp(v) − m·e/|e|,  ∂g/∂F_a = perp(v) − perp(e) + m·e/|e|,
    all divided by |e| to stay in cm. The edge turns as its feet move; a fixed normal would not."""
    (i0, w0), (i2, w2) = basis0, basis2
    on = at.on
    e_s, e_a, e_b = [], [], []
    feet_est = points[np.maximum(on, 0)]  # (S, 4, 2)
    for s_idx in range(at.count):
        down = np.nonzero(on[s_idx] >= 0)[0]
        if len(down) < 3:
            continue
        pts = feet_est[s_idx, down]
        cen = pts.mean(axis=0)
        ring = down[np.argsort(np.arctan2(pts[:, 1] - cen[1], pts[:, 0] - cen[0]))]
        e_s.append(np.full(len(ring), s_idx))
        e_a.append(ring)
        e_b.append(np.roll(ring, -1))
    e_s, e_a, e_b = np.concatenate(e_s), np.concatenate(e_a), np.concatenate(e_b)
    ka, kb = on[e_s, e_a], on[e_s, e_b]
    Fa0, Fb0 = points[ka], points[kb]
    e0 = Fb0 - Fa0
    L0 = np.maximum(np.hypot(e0[:, 0], e0[:, 1]), 1e-9)
    unit_e = e0 / L0[:, None]
    perp_e = np.stack([-e0[:, 1], e0[:, 0]], axis=1)
    c2_est = np.einsum("sk,skd->sd", w2, coef[i2[:, None] + np.arange(4)])
    m = margin
    for zmp_row in (False, True):
        p0 = c_est[e_s] - (kappa * c2_est[e_s] if zmp_row else 0.0)
        v0 = p0 - Fa0
        perp_v = np.stack([-v0[:, 1], v0[:, 0]], axis=1)
        g0 = (e0[:, 0] * v0[:, 1] - e0[:, 1] * v0[:, 0]) - m * L0
        dp = perp_e / L0[:, None]
        da = (perp_v - perp_e + m * unit_e) / L0[:, None]
        db = (-perp_v - m * unit_e) / L0[:, None]
        g0 = g0 / L0
        # g0 + dp·(p − p0) + da·(F_a − Fa0) + db·(F_b − Fb0) ≥ 0
        #   →  −dp·p − da·F_a − db·F_b ≤ g0 − dp·p0 − da·Fa0 − db·Fb0
        cc, cv, ck = lay.spline_cols(i0[e_s], w0[e_s], dp)
        cols, vals, const = cc, -cv, -ck
        if zmp_row:
            c2, v2, k2 = lay.spline_cols(i2[e_s], w2[e_s], dp)
            cols = np.concatenate([cols, c2], axis=1)
            vals = np.concatenate([vals, kappa * v2], axis=1)
            const = const + kappa * k2
        fa_c, fa_v, fa_k = lay.foot_cols(ka, da, points)
        fb_c, fb_v, fb_k = lay.foot_cols(kb, db, points)
        rhs = g0 - np.einsum("nd,nd->n", dp, p0) - np.einsum("nd,nd->n", da, Fa0) - np.einsum("nd,nd->n", db, Fb0)
        rows.add(np.concatenate([cols, fa_c, fb_c], axis=1), np.concatenate([vals, -fa_v, -fb_v], axis=1),
                 rhs - const + fa_k + fb_k, x_est, CRAWL.body_path.prune)


def _sector_rows(rows, lay: _Layout, at: _Contacts, prob: Problem, basis0, points, c_est, com_rel, x_est) -> None:
    """Every planted foot inside its sector as seen from the body: the angular edges (joint 1's
    limits) and the inner and outer radii, less ``prob.erosion``."""
    i0, w0 = basis0
    ss = prob.sectors
    cy, sy = at.cy, at.sy
    for leg in range(4):
        sel = np.nonzero(at.on[:, leg] >= 0)[0]
        if not len(sel):
            continue
        stance_k = at.on[sel, leg]
        d = points[stance_k] - c_est[sel]
        fb = np.stack([cy[sel] * d[:, 0] - sy[sel] * d[:, 1], sy[sel] * d[:, 0] + cy[sel] * d[:, 1]], axis=-1) + com_rel[sel]
        hip = ss.hip[leg]
        rel = fb - hip
        unit = rel / np.maximum(np.linalg.norm(rel, axis=-1, keepdims=True), 1e-9)
        e = prob.erosion
        rho_out = math.sqrt(max(ss.r_outer[leg] - e, 0.0) ** 2 + ss.d3x[leg] ** 2)
        rho_in = math.sqrt((ss.r_inner[leg] + e) ** 2 + ss.d3x[leg] ** 2)
        n_s = len(sel)
        for nb, k in (
            (np.broadcast_to(ss.perp_lo[leg], (n_s, 2)), np.full(n_s, ss.d3x[leg] + e + ss.perp_lo[leg] @ hip)),
            (np.broadcast_to(-ss.perp_hi[leg], (n_s, 2)), np.full(n_s, -ss.d3x[leg] + e - ss.perp_hi[leg] @ hip)),
            (-unit, -rho_out - unit @ hip),
            (unit, rho_in + unit @ hip),
        ):
            # nb·fb ≥ k with fb = Rᵀ(F − c) + com  →  −(R nb)·F + (R nb)·c ≤ −(k − nb·com)
            nw = np.stack([cy[sel] * nb[:, 0] + sy[sel] * nb[:, 1], -sy[sel] * nb[:, 0] + cy[sel] * nb[:, 1]], axis=-1)
            cc, cv, ck = lay.spline_cols(i0[sel], w0[sel], nw)
            fc2, fv2, fk2 = lay.foot_cols(stance_k, nw, points)
            rows.add(np.concatenate([cc, fc2], axis=1), np.concatenate([cv, -fv2], axis=1),
                     -(k - np.einsum("nd,nd->n", nb, com_rel[sel])) - ck + fk2, x_est, CRAWL.body_path.prune)


def _body_rows(rows, lay: _Layout, prob: Problem, knots_basis, jerk_basis) -> None:
    """The body's acceleration at the knots (c'' is linear between them) and its jerk per
    interval, each within an octagon inscribed in its bound (COS8), less CRAWL.body_path.body_headroom."""
    (ik, wk), (ij, wj) = knots_basis, jerk_basis
    for o in OCTAGON:
        cc, cv, ck = lay.spline_cols(ik, wk, np.broadcast_to(o, (len(ik), 2)))
        rows.add(cc, cv, prob.accel * COS8 * CRAWL.body_path.body_headroom - ck)
        cc, cv, ck = lay.spline_cols(ij, wj, np.broadcast_to(o, (lay.spline.n, 2)))
        rows.add(cc, cv, prob.jerk * COS8 * CRAWL.body_path.body_headroom - ck)


def _first_coef(prob: Problem, count: int, coef: np.ndarray | None) -> np.ndarray:
    """The spline's coefficients to start from: a warm start's, or a straight line from the start
    to the end; the pinned ones set either way."""
    if coef is None:
        coef = np.empty((count, 2))
        frac = np.clip((np.arange(count) - 1.0) / max(count - 3.0, 1.0), 0.0, 1.0)
        coef[:] = prob.start + (prob.end - prob.start) * frac[:, None]
    coef = coef.copy()
    coef[:3], coef[count - 3 :] = prob.start, prob.end
    return coef


def solve(prob: Problem, rounds: int = 6, coef: np.ndarray | None = None, first_trust: float = CRAWL.body_path.trust_first) -> Solution:
    """The sequence of programmes; returns the last round's solution. A warm start (``coef``
    and the stances' points from an earlier solution) needs fewer rounds and a smaller
    ``first_trust``.

    Each round writes every row at the estimate — the support polygon (:func:`_support_rows`),
    the sectors (:func:`_sector_rows`), the body's acceleration and jerk (:func:`_body_rows`),
    the planted and the swinging joints' speeds — solves the programme within a trust region
    around the footholds, and stops once they settle (CRAWL.body_path.converged)."""
    lay = _Layout(prob)
    spline, K, n_free, free_st = lay.spline, lay.count, lay.n_free, lay.free_st
    n_sw, n_ss, slack0 = lay.n_sw, lay.n_ss, lay.slack0
    at = _Contacts(prob, spline)
    t, com_rel = at.t, at.com_rel
    basis0, basis1, basis2 = spline.basis(t, 0), spline.basis(t, 1), spline.basis(t, 2)
    i0, w0 = basis0
    yaw_rate_all = (prob.yaw(t + 1e-4) - prob.yaw(t - 1e-4)) / 2e-4
    if n_sw:
        sw_leg = np.array([leg for leg, _, _ in prob.swings], dtype=int)
        sw_T = np.array([land - lift for _, lift, land in prob.swings])
        sw_a = np.array([int(np.argmin(np.abs(t - (lift - 1e-4)))) for _, lift, _ in prob.swings])
        sw_b = np.array([int(np.argmin(np.abs(t - (land + 1e-4)))) for _, _, land in prob.swings])
        eps_t = 1e-4
        yaw_rate = (prob.yaw(t + eps_t) - prob.yaw(t - eps_t)) / (2 * eps_t)
    knots = np.arange(spline.n + 1) * spline.h
    knots_basis = spline.basis(knots, 2)
    jerk_basis = (np.arange(spline.n), np.broadcast_to(np.array([-1.0, 3.0, -3.0, 1.0]) / spline.h**3, (spline.n, 4)))

    points = np.array([st.point for st in prob.stances], dtype=float)
    coef = _first_coef(prob, K, coef)
    kappa = prob.height / 981.0
    status, x = "ok", None
    rnd = 0
    for rnd in range(1, rounds + 1):
        c_est = np.einsum("sk,skd->sd", w0, coef[i0[:, None] + np.arange(4)])
        if prob.com_model is not None and rnd > 1:
            com_rel = _model_com(prob, points, c_est, at.cy, at.sy, at.on, at.air_prev, at.air_next, at.air_s, com_rel)
        rows = _Rows()
        x_est = lay.estimate(coef, points)
        _support_rows(rows, lay, at, basis0, basis2, points, coef, c_est, kappa, prob.margin, x_est)
        _sector_rows(rows, lay, at, prob, basis0, points, c_est, com_rel, x_est)
        _body_rows(rows, lay, prob, knots_basis, jerk_basis)
        # --- the swinging joints: each swing's cruise speed, and the stance's at both ends ------
        if n_ss and rnd > 1:  # (the first round's estimate is too rough for first-order speeds)
            _stance_rows(rows, prob, at.on, points, c_est, com_rel, at.cy, at.sy, yaw_rate_all, basis1, lay.spline_cols,
                         x_est, lay.stance_slack0)
        if n_sw:
            _joint_rows(rows, prob, sw_leg, sw_T, sw_a, sw_b, at.on, points, c_est, com_rel, at.cy, at.sy, yaw_rate,
                        basis0, basis1, lay.spline_cols, lay.foot_cols, slack0)
        A, b = rows.matrix(lay.n_var)
        lo = np.full(lay.n_var, -np.inf)
        hi = np.full(lay.n_var, np.inf)
        fv_idx = lay.st_var[free_st]
        trust = first_trust if rnd == 1 else min(first_trust, CRAWL.body_path.trust) * CRAWL.body_path.trust_shrink ** (rnd - 2)
        lo[fv_idx], hi[fv_idx] = points[free_st, 0] - trust, points[free_st, 0] + trust
        lo[fv_idx + 1], hi[fv_idx + 1] = points[free_st, 1] - trust, points[free_st, 1] + trust
        lo[slack0 : slack0 + 3 * n_sw + n_ss] = 0.0
        Pq, qq = _objective(spline, lay.coef_index, lay.pinned, n_free, lay.n_var, fv_idx,
                            points[free_st] if free_st else np.zeros((0, 2)))
        qq[slack0 : slack0 + 3 * n_sw + n_ss] = CRAWL.body_path.slack_cost
        res_x, res_status = _qp(Pq, qq, A, b, lo, hi)
        if res_x is None:
            status = res_status
            break
        x = res_x
        coef = lay.pinned.copy()
        coef[lay.free_coef] = x[: 2 * n_free].reshape(n_free, 2)
        new_points = points.copy()
        new_points[free_st] = np.stack([x[fv_idx], x[fv_idx + 1]], axis=1)
        moved = float(np.max(np.abs(new_points - points))) if free_st else 0.0
        points = new_points
        if _DEBUG:
            _log.debug(f"    round {rnd}: {A[3][0]} rows, footholds moved up to {moved:.3f} cm")
        if moved < CRAWL.body_path.converged:
            break
    stances = [Stance(st.leg, st.start, st.end, points[k].copy(), st.fixed) for k, st in enumerate(prob.stances)]
    if x is None:
        return Solution(spline, coef, stances, float("inf"), float("inf"), None, rnd, status)
    peak = float(np.max(np.linalg.norm(spline.evaluate(coef, knots, 2), axis=1)))
    excess = {}
    if n_sw:
        # what each swing's joints would need beyond their budgets, as a time scale: speeds go as 1/T
        budget, _ = prob.joint_budget(sw_leg, sw_T, prob.ramp)
        over = x[slack0 : slack0 + 3 * n_sw].reshape(n_sw, 3)
        scale = np.max((budget + over) / np.maximum(budget, 1e-9), axis=1)
        excess = {w: float(scale[w]) for w in range(n_sw) if over[w].max() > 1e-3}
    return Solution(spline, coef, stances, peak, 0.0, None, rnd, status, excess)




def _stance_rows(rows, prob: Problem, on, points, c_est, com_rel, cy, sy, yaw_rate, basis1, spline_cols, x_est,
                 slack0: int) -> None:
    """Every planted leg's joints within ``stance_speed`` at every sample, to first order.

    A planted foot stands still in the world, so its joints turn with the body: seen from
    the body it moves at ``ψ̇·M'·(F − c) − M·ċ``, its joints at ``∂θ/∂fb`` times that (see
    :func:`_joint_rows`) — linear in the CoM's speed. Where the foot stands far out the knee
    turns fast for a small move of the body (∂θ/∂fb grows toward full reach), and this is
    what holds the body back there. Rows are written only where the estimate is close to
    the bound.
    """
    i1, w1 = basis1
    s_idx, legs = np.nonzero(on >= 0)
    k = on[s_idx, legs]
    d = points[k] - c_est[s_idx]
    cyy, syy = cy[s_idx], sy[s_idx]
    fb = np.stack([cyy * d[:, 0] - syy * d[:, 1], syy * d[:, 0] + cyy * d[:, 1]], axis=-1) + com_rel[s_idx]
    _, G = prob.joints(fb, legs)
    turn = yaw_rate[s_idx][:, None] * np.stack([-syy * d[:, 0] - cyy * d[:, 1], cyy * d[:, 0] - syy * d[:, 1]], axis=-1)
    nw = np.stack([cyy[:, None] * G[..., 0] + syy[:, None] * G[..., 1], -syy[:, None] * G[..., 0] + cyy[:, None] * G[..., 1]], axis=-1)
    const_v = np.einsum("njd,nd->nj", G, turn)
    bound = np.asarray(prob.stance_speed, dtype=float)[legs]  # (N, 3)
    slack = (slack0 + legs)[:, None]
    minus_one = -np.ones((len(legs), 1))
    for j in range(3):
        cc, vv, kk = spline_cols(i1[s_idx], w1[s_idx], -nw[:, j])  # v = const + vv·x + kk
        ok = np.isfinite(nw[:, j]).all(axis=1)
        cols = np.concatenate([cc, slack], axis=1)
        for sign in (1.0, -1.0):
            # sign·v ≤ bound + σ_leg (the slack's estimate is 0: pruning sees the speed alone)
            rows.add(cols[ok], np.concatenate([sign * vv, minus_one], axis=1)[ok],
                     (bound[:, j] - sign * (kk + const_v[:, j]))[ok], x_est, (1.0 - CRAWL.body_path.stance_prune) * bound[ok, j])


def _joint_rows(rows, prob: Problem, legs, T, sa, sb, on, points, c_est, com_rel, cy, sy, yaw_rate,
                basis0, basis1, spline_cols, foot_cols, slack0: int) -> None:
    """Rows that keep every swing's joints within their speed, to first order at the estimate.

    A swing leaves its stance at the stance's joint speed ``v_a`` and meets the next at
    ``v_b``; in between each joint cruises (timelaw.cruise with blend share ρ) at
    ``(Δθ/T − ρ·(v_a + v_b)/2)/(1 − ρ)``. All of it is a function of the two footholds and
    of the body at lift-off and touchdown: seen from the body a planted foot is
    ``fb = M(ψ)·(F − c) + com`` (M turns the world into the body frame), its joints
    ``θ(fb)`` by IK, taken to first order (``∂θ/∂fb`` at the estimate), and their speed
    ``∂θ/∂fb·(ψ̇·M'·(F − c) − M·ċ)`` — linear in the foothold, the CoM and its speed (the
    turn's share at the estimate). Rows: ``|cruise| ≤ budget``, ``|v_a|, |v_b| ≤ budget`` and
    ``|cruise − v_a|, |cruise − v_b| ≤ change`` (what a blend can do within the joint's
    acceleration and jerk: a foot lifting while its knee still turns the other way needs
    time to turn it round), each relaxed by the swing's slack.
    """
    rho = prob.ramp
    i0, w0 = basis0
    i1, w1 = basis1
    W = len(legs)
    ends = {}
    for name, s_idx in (("a", sa), ("b", sb)):
        k = on[s_idx, legs]
        ok = k >= 0
        k = np.maximum(k, 0)
        F = points[k]
        d = F - c_est[s_idx]
        cyy, syy = cy[s_idx], sy[s_idx]
        fb = np.stack([cyy * d[:, 0] - syy * d[:, 1], syy * d[:, 0] + cyy * d[:, 1]], axis=-1) + com_rel[s_idx]
        theta, G = prob.joints(fb, legs)  # (W, 3), (W, 3, 2)
        turn = yaw_rate[s_idx][:, None] * np.stack([-syy * d[:, 0] - cyy * d[:, 1], cyy * d[:, 0] - syy * d[:, 1]], axis=-1)
        # nw[:, j] = Mᵀ·G_j: θ_j moves by nw·(ΔF − Δc), its speed is const − nw·ċ
        nw = np.stack([cyy[:, None] * G[..., 0] + syy[:, None] * G[..., 1], -syy[:, None] * G[..., 0] + cyy[:, None] * G[..., 1]], axis=-1)
        const_v = np.einsum("wjd,wd->wj", G, turn)
        ends[name] = (k, ok, F, c_est[s_idx], s_idx, theta, nw, const_v, fb)
    ka, oka, Fa, ca, ia, tha, nwa, cva, fba = ends["a"]
    kb, okb, Fb, cb, ib, thb, nwb, cvb, fbb = ends["b"]
    budget, change = (np.asarray(v, dtype=float) for v in prob.joint_budget(legs, T, rho, 0.5 * (fba + fbb)))
    good = oka & okb & np.isfinite(tha).all(axis=1) & np.isfinite(thb).all(axis=1)
    good &= np.isfinite(nwa).all(axis=(1, 2)) & np.isfinite(nwb).all(axis=(1, 2))
    slack_cols = slack0 + 3 * np.arange(W)[:, None]  # + j: the swing's slack for joint j
    minus_one = -np.ones((W, 1))
    for j in range(3):
        slack_col = slack_cols + j
        na, nb = nwa[:, j], nwb[:, j]
        # E = Δθ/T − ρ/2·(v_a + v_b), split into its linear part (columns) and the estimate's constant
        e0 = ((thb[:, j] - np.einsum("wd,wd->w", nb, Fb) + np.einsum("wd,wd->w", nb, cb))
              - (tha[:, j] - np.einsum("wd,wd->w", na, Fa) + np.einsum("wd,wd->w", na, ca))) / T - rho / 2 * (cva[:, j] + cvb[:, j])
        parts = [
            foot_cols(kb, nb / T[:, None], points),
            foot_cols(ka, -na / T[:, None], points),
            spline_cols(i0[ib], w0[ib], -nb / T[:, None]),
            spline_cols(i0[ia], w0[ia], na / T[:, None]),
            spline_cols(i1[ia], w1[ia], rho / 2 * na),
            spline_cols(i1[ib], w1[ib], rho / 2 * nb),
        ]
        cols = np.concatenate([p_[0] for p_ in parts] + [slack_col], axis=1)
        vals = np.concatenate([p_[1] for p_ in parts] + [minus_one], axis=1)
        known = sum(p_[2] for p_ in parts)  # the pinned coefficients' and fixed feet's share
        bound = (1.0 - rho) * budget[:, j]
        lin_vals = vals[:, :-1]
        for sign in (1.0, -1.0):
            # (1 − ρ)·cruise = lin + known + e0:  sign·(lin + known + e0) ≤ (1 − ρ)·budget + σ
            rows.add(cols[good], np.concatenate([sign * lin_vals, minus_one], axis=1)[good],
                     (bound - sign * (known + e0))[good])
        # the blends: sign·((1 − ρ)·cruise − (1 − ρ)·v_end) ≤ (1 − ρ)·change + σ, v_end = const − nw·ċ
        for nrm, ii, cv in ((na, ia, cva[:, j]), (nb, ib, cvb[:, j])):
            cc, vv, kk = spline_cols(i1[ii], w1[ii], (1.0 - rho) * nrm)  # −(1 − ρ)·v_end's linear part
            cols_c = np.concatenate([cols[:, :-1], cc, slack_col], axis=1)
            for sign in (1.0, -1.0):
                rows.add(cols_c[good], np.concatenate([sign * lin_vals, sign * vv, minus_one], axis=1)[good],
                         ((1.0 - rho) * change[:, j] - sign * (known + e0 + kk - (1.0 - rho) * cv))[good])
        # the stance's own speed at lift-off and touchdown: v = const − nw·ċ
        for nrm, ii, cv in ((na, ia, cva[:, j]), (nb, ib, cvb[:, j])):
            cc, vv, kk = spline_cols(i1[ii], w1[ii], -nrm)
            cols_v = np.concatenate([cc, slack_col], axis=1)
            for sign in (1.0, -1.0):
                rows.add(cols_v[good], np.concatenate([sign * vv, minus_one], axis=1)[good],
                         (budget[:, j] - sign * (kk + cv))[good])


def _model_com(prob: Problem, points, c_est, cy, sy, on, air_prev, air_next, air_s, com_rel) -> np.ndarray:
    """The whole robot's CoM in the body frame at the samples, for the current estimate.

    Feet in the body frame: planted ones where they stand, swinging ones between their
    two stances (in leg coordinates, lifted by eq. 3.1) — close enough for the legs'
    share of the mass; two rounds of the fixed point body = c − R·com(feet(body)).
    """
    ss = prob.sectors
    for _ in range(2):
        def to_body_frame(F):
            d = F - c_est[:, None, :]
            return np.stack([cy[:, None] * d[..., 0] - sy[:, None] * d[..., 1],
                             sy[:, None] * d[..., 0] + cy[:, None] * d[..., 1]], axis=-1) + com_rel[:, None, :]
        planted_pts = points[np.maximum(on, 0)]
        prev_pts = points[np.maximum(air_prev, 0)]
        next_pts = points[np.maximum(air_next, 0)]
        fb = to_body_frame(planted_pts)
        air = air_prev >= 0
        if air.any():
            a = ss.leg_coords(to_body_frame(prev_pts))
            b = ss.leg_coords(to_body_frame(next_pts))
            mid = ss.foot(a + (b - a) * air_s[..., None])
            fb = np.where(air[..., None], mid, fb)
        height = np.where(air, (1.0 - (2.0 * air_s - 1.0) ** 2) * prob.lift, 0.0)
        feet = np.concatenate([fb[..., :1], (prob.ground + height)[..., None], fb[..., 1:]], axis=-1)
        com_rel = prob.com_model(feet)
    return com_rel


def _objective(spline: Spline, coef_index, pinned, n_free: int, n_var: int, foot_idx, foot_est):
    """½xᵀPx + qᵀx: ∫|c''|² dt over the walk, plus CRAWL.body_path.proximal·|F − F_est|² for the footholds.

    c'' is linear between knots: with a_j = c''(t_j) = (P_j − 2P_{j+1} + P_{j+2})/h²,
    ∫|c''|² = Σ h/3·(a_j² + a_j·a_{j+1} + a_{j+1}²). Pinned coefficients give the linear part.
    """
    import scipy.sparse as sp

    n, h, K = spline.n, spline.h, spline.count
    j = np.arange(n + 1)
    D = sp.csr_matrix((np.tile([1.0, -2.0, 1.0], n + 1) / h**2, (np.repeat(j, 3), (j[:, None] + np.arange(3)).ravel())),
                      shape=(n + 1, K))
    main = np.full(n + 1, 2.0 * h / 3.0)
    main[0] = main[-1] = h / 3.0
    M = sp.diags([main, np.full(n, h / 6.0), np.full(n, h / 6.0)], [0, 1, -1])
    Q = (D.T @ M @ D).tocsr() * 2.0  # the ½ of ½xᵀPx
    free = np.nonzero(coef_index >= 0)[0]
    fixed = np.nonzero(coef_index < 0)[0]
    Qff = Q[free][:, free]
    Qfp = Q[free][:, fixed]
    rows, cols, vals = [], [], []
    q = np.zeros(n_var)
    coo = Qff.tocoo()
    for dim in (0, 1):
        rows.append(2 * coo.row + dim)
        cols.append(2 * coo.col + dim)
        vals.append(coo.data)
        q[dim : 2 * n_free : 2] = Qfp @ pinned[fixed, dim]
    if len(foot_idx):
        for dim in (0, 1):
            rows.append(foot_idx + dim)
            cols.append(foot_idx + dim)
            vals.append(np.full(len(foot_idx), 2.0 * CRAWL.body_path.proximal))
            q[foot_idx + dim] = -2.0 * CRAWL.body_path.proximal * foot_est[:, dim]
    P = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_var, n_var))
    return sp.triu(P, format="csc"), q


def _qp(P, q, A, b, lo, hi):
    """The minimiser of ``½xᵀPx + qᵀx`` over ``A x ≤ b, lo ≤ x ≤ hi`` (Clarabel), or (None, why)."""
    import clarabel
    import scipy.sparse as sp

    start, index, value, shape = A
    Am = sp.csc_matrix((value, index, start), shape=shape)
    n = shape[1]
    has_hi, has_lo = np.isfinite(hi), np.isfinite(lo)
    up, down = np.nonzero(has_hi)[0], np.nonzero(has_lo)[0]
    bounds = sp.csr_matrix((np.concatenate([np.ones(len(up)), -np.ones(len(down))]),
                            (np.arange(len(up) + len(down)), np.concatenate([up, down]))), shape=(len(up) + len(down), n))
    G = sp.vstack([Am, bounds], format="csc")
    h = np.concatenate([b, hi[has_hi], -lo[has_lo]])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # a round is one of a sequence, each linearised at the last: 1e-7 is plenty
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-7
    solver = clarabel.DefaultSolver(P, q, G, h, [clarabel.NonnegativeConeT(len(h))], settings)
    sol = solver.solve()
    status = str(sol.status)
    if "Solved" not in status or "Almost" in status and False:
        return None, f"infeasible ({status})"
    return np.array(sol.x), "ok"
