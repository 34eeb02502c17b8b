"""Support polygons, vectorised over ticks: margins, shrinking, projection.

Seen from above, ``(x, z)`` cm. A support polygon is the convex hull of the
planted feet — a triangle with one leg in the air, a quadrilateral with all
four down. Every tick of a walk has its own, so everything here works on
arrays with a leading tick axis ``T``.

A polygon is held as up to four half-planes ``n·p ≥ c`` (``n`` the unit inward
normal of an edge, ``c = n·(a point of that edge)``), shape ``(T, 4, 3)`` as
``(nx, nz, c)``; a triangle fills the fourth row with ``(0, 0, −inf)``, which
every point satisfies. Shrinking by a margin ``m`` is then just ``c + m``: the
points at least ``m`` inside. The *margin* of a point is the smallest signed
distance to the edges' lines (positive inside) — for a point inside the
polygon that is its distance to the nearest edge, as in
:func:`spidercal.gait.stability.support_margin`.
"""

from __future__ import annotations

import numpy as np

from .stability import cross2

_OPEN = np.array([0.0, 0.0, -np.inf])


def hull_halfplanes(feet: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """Half-planes ``(T, 4, 3)`` of the convex hull of the planted feet.

    ``feet`` is ``(T, 4, 2)`` (world x, z per leg), ``planted`` ``(T, 4)`` bool with
    three or four feet down on every tick. The corners are ordered by their
    angle about the planted feet's centroid; a corner that then turns the wrong
    way (a foot inside the triangle of the other three) is left out of the hull.
    """
    feet = np.asarray(feet, dtype=float)
    planted = np.asarray(planted, dtype=bool)
    T = len(feet)
    count = planted.sum(axis=1)
    if np.any(count < 3):
        raise ValueError("a support polygon needs three feet or more on every tick")
    centre = np.where(planted[..., None], feet, 0.0).sum(axis=1) / count[:, None]
    angle = np.arctan2(feet[..., 1] - centre[:, None, 1], feet[..., 0] - centre[:, None, 0])
    angle = np.where(planted, angle, np.inf)  # the lifted foot sorts last
    order = np.argsort(angle, axis=1)
    corners = np.take_along_axis(feet, order[..., None], axis=1)  # (T, 4, 2)
    n = count.copy()
    # a triangle: repeat its first corner in the fourth slot (a zero-length edge)
    tri = n == 3
    corners[tri, 3] = corners[tri, 0]
    # a quadrilateral with a reflex corner: drop it (its hull is a triangle)
    quad = ~tri
    if quad.any():
        prev = np.roll(corners, 1, axis=1)
        nxt = np.roll(corners, -1, axis=1)
        turn = cross2(corners - prev, nxt - corners)  # > 0: a left (convex, counter-clockwise) turn
        reflex = quad[:, None] & (turn <= 1e-12)
        for t in np.nonzero(reflex.any(axis=1))[0]:  # rare: fix such ticks one by one
            keep = [corners[t, i] for i in range(4) if not reflex[t, i]]
            while len(keep) < 4:
                keep.append(keep[0])
            corners[t] = np.array(keep[:4])
    a = corners
    b = np.roll(corners, -1, axis=1)
    edge = b - a
    length = np.linalg.norm(edge, axis=-1)
    # counter-clockwise (angles increase about the centre): inside is to the left
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = np.stack([-edge[..., 1], edge[..., 0]], axis=-1) / length[..., None]
    out = np.empty((T, 4, 3))
    out[..., :2] = normal
    out[..., 2] = np.einsum("tkx,tkx->tk", normal, a)
    degenerate = length < 1e-12
    out[degenerate] = _OPEN
    return out


def margins(halfplanes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed margin (cm) of ``points`` ``(T, 2)`` over their tick's polygon: min over edges of n·p − c."""
    hp = np.asarray(halfplanes)
    p = np.asarray(points, dtype=float)
    d = hp[..., 0] * p[:, None, 0] + hp[..., 1] * p[:, None, 1] - hp[..., 2]
    return d.min(axis=1)


def project(halfplanes: np.ndarray, points: np.ndarray, inset: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The nearest point to each of ``points`` ``(T, 2)`` that is ``inset`` inside its polygon.

    ``halfplanes`` is ``(T, K, 3)`` for any K (an intersection of polygons is
    their half-planes side by side). Returns ``(projected (T, 2), feasible
    (T,))``; where the polygon shrunk by ``inset`` is empty, ``feasible`` is
    False and the point is left as it was. Exact for convex polygons: the
    answer is the point itself, or its projection onto one violated edge line,
    or a corner where two moved edges meet — whichever of those candidates is
    inside and nearest.
    """
    hp = np.array(halfplanes, dtype=float)
    p = np.asarray(points, dtype=float)
    inset = np.asarray(inset, dtype=float)
    hp[..., 2] = hp[..., 2] + (inset.reshape(-1, 1) if inset.ndim else inset)
    n, c = hp[..., :2], hp[..., 2]  # (T, K, 2), (T, K)
    T, K = c.shape
    finite = np.isfinite(c)
    cw = np.where(finite, c, -1e300)
    slack = n[..., 0] * p[:, None, 0] + n[..., 1] * p[:, None, 1] - cw  # ≥ 0 inside
    inside = np.all(slack >= -1e-12, axis=1)
    out = p.copy()
    feasible = inside.copy()
    todo = np.nonzero(~inside)[0]
    if not len(todo):
        return out, feasible
    n, cw, finite, q, sl = n[todo], cw[todo], finite[todo], p[todo], slack[todo]
    on_line = q[:, None, :] - np.where(finite, sl, 0.0)[..., None] * n  # (M, K, 2)
    i, j = np.triu_indices(K, 1)
    det = n[:, i, 0] * n[:, j, 1] - n[:, i, 1] * n[:, j, 0]
    ok = (np.abs(det) > 1e-12) & finite[:, i] & finite[:, j]
    safe = np.where(ok, det, 1.0)
    cx = (cw[:, i] * n[:, j, 1] - cw[:, j] * n[:, i, 1]) / safe
    cz = (n[:, i, 0] * cw[:, j] - n[:, j, 0] * cw[:, i]) / safe
    corner = np.stack([np.where(ok, cx, np.nan), np.where(ok, cz, np.nan)], axis=-1)  # (M, P, 2)
    cands = np.concatenate([on_line, corner], axis=1)
    with np.errstate(invalid="ignore"):
        s = np.einsum("mkx,mcx->mck", n, cands) - cw[:, None, :]
        good = np.all(s >= -1e-9, axis=2) & np.all(np.isfinite(cands), axis=2)
        dist = np.where(good, np.hypot(cands[..., 0] - q[:, None, 0], cands[..., 1] - q[:, None, 1]), np.inf)
    best = np.argmin(dist, axis=1)
    found = np.isfinite(dist[np.arange(len(todo)), best])
    out[todo] = np.where(found[:, None], cands[np.arange(len(todo)), best], q)
    feasible[todo] = found
    return out, feasible


def stance_runs(planted: np.ndarray, stance_of: np.ndarray | None = None) -> list[tuple[int, int, int]]:
    """(leg, first tick, last tick) of every stance in ``planted`` (T, 4): a run of planted
    ticks, split where ``stance_of`` (T, 4; which stance a tick stands on) changes."""
    planted = np.asarray(planted, dtype=bool)
    out = []
    n = len(planted)
    for i in range(planted.shape[1]):
        k = 0
        while k < n:
            if not planted[k, i]:
                k += 1
                continue
            j = k
            while j + 1 < n and planted[j + 1, i] and (stance_of is None or stance_of[j + 1, i] == stance_of[k, i]):
                j += 1
            out.append((i, k, j))
            k = j + 1
    return out
