"""Static stability: where the centre of mass sits against the support triangle.

All points are seen from above, as ``(x, z)`` pairs in cm. The *support margin*
of a centre of mass over a triangle of standing feet is its distance to the
nearest edge when inside (positive), and minus its distance to the triangle
when outside (negative). A static crawl is safe while the margin stays at or
above ``gait.stability_margin``.
"""

from __future__ import annotations

import numpy as np


def cross2(a, b):
    """z of the cross product of 2-D vectors (broadcasting): > 0 when b is left of a."""
    a = np.asarray(a)
    b = np.asarray(b)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def support_margin(triangle: np.ndarray, com: np.ndarray) -> np.ndarray:
    """Signed margin (cm) of ``com`` (shape ``(..., 2)``) over ``triangle`` (``(..., 3, 2)``)."""
    tri = np.asarray(triangle, dtype=float)
    p = np.asarray(com, dtype=float)
    a = tri
    b = np.roll(tri, -1, axis=-2)
    edge = b - a
    # orientation so that "inside" is to the left of every edge
    area2 = cross2(edge[..., 0, :], tri[..., 2, :] - tri[..., 0, :])
    sign = np.where(area2 >= 0, 1.0, -1.0)[..., None]
    length = np.linalg.norm(edge, axis=-1)
    rel = p[..., None, :] - a
    signed = sign * cross2(edge, rel) / np.where(length > 0, length, 1.0)  # + inside, per edge
    inside = np.all(signed >= 0, axis=-1)
    # distance to each edge segment, for the outside case
    t = np.clip(np.sum(rel * edge, axis=-1) / np.where(length > 0, length**2, 1.0), 0.0, 1.0)
    nearest = a + t[..., None] * edge
    dist = np.min(np.linalg.norm(p[..., None, :] - nearest, axis=-1), axis=-1)
    return np.where(inside, np.min(signed, axis=-1), -dist)


def shift_for_margin(triangle: np.ndarray, com: np.ndarray, margin: float) -> np.ndarray | None:
    """Smallest body shift ``(dx, dz)`` that puts ``com`` ``margin`` inside ``triangle``.

    Moving the body by ``s`` carries the centre of mass with it while the feet
    stay put, so the answer is the vector from ``com`` to the nearest point of
    the triangle shrunk by ``margin`` (each edge moved inward). ``None`` when the
    triangle is too small to hold the margin at all. Single triangle only.
    """
    tri = np.asarray(triangle, dtype=float)
    p = np.asarray(com, dtype=float)
    if support_margin(tri, p) >= margin:
        return np.zeros(2)
    area2 = cross2(tri[1] - tri[0], tri[2] - tri[0])
    if area2 < 0:
        tri = tri[::-1]
    # No point lies further inside a triangle than its incentre, at the inradius.
    perimeter = sum(np.linalg.norm(tri[(i + 1) % 3] - tri[i]) for i in range(3))
    if perimeter == 0 or margin > abs(area2) / perimeter + 1e-12:
        return None
    # inward normals and moved edge lines n·x = c
    lines = []
    for i in range(3):
        a, b = tri[i], tri[(i + 1) % 3]
        d = b - a
        n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        lines.append((n, float(n @ a) + margin))
    corners = []
    for i in range(3):
        (n1, c1), (n2, c2) = lines[i - 1], lines[i]
        m = np.array([n1, n2])
        if abs(np.linalg.det(m)) < 1e-12:
            return None
        corners.append(np.linalg.solve(m, np.array([c1, c2])))
    inner = np.array(corners)
    best = None
    for i in range(3):
        a, b = inner[i], inner[(i + 1) % 3]
        d = b - a
        t = np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0)
        q = a + t * d
        if best is None or np.linalg.norm(q - p) < np.linalg.norm(best - p):
            best = q
    return best - p
