"""The zero-moment point of a centre-of-mass path, and its finite differences.

Cart-table model (docs/reference.md#what-every-tick-keeps): a centre of mass at height
``h`` above the ground whose horizontal acceleration is ``a`` presses on the ground as if
it stood at

    p_zmp = c − (h / g) · a            c: the CoM's ground projection, g = 981 cm/s²

On the tick grid (period ``dt``), with ``a`` the central second difference,
``p_k = c_k − κ (c_{k+1} − 2 c_k + c_{k−1})``, ``κ = h / (g dt²)``. The ZMP runs
ahead of the CoM's swings: to speed up forward, the ZMP must first go back behind
the CoM — which is why a body that lurches keeps its static margin and still
loses its ZMP (the crawl's programme keeps both inside, :mod:`.bodypath`).
"""

from __future__ import annotations

import numpy as np

G = 981.0  # cm/s²


def zmp(com: np.ndarray, height: float | np.ndarray, dt: float) -> np.ndarray:
    """ZMP (T, 2) of a CoM ground path ``com`` (T, 2) sampled every ``dt`` s, at rest before and after."""
    c = np.asarray(com, dtype=float)
    acc = accel(c, dt)
    h = np.asarray(height, dtype=float)
    return c - (h.reshape(-1, 1) if h.ndim else h) / G * acc


def accel(path: np.ndarray, dt: float) -> np.ndarray:
    """Central second difference (T, ...) of a path at rest before its first and after its last sample."""
    p = np.asarray(path, dtype=float)
    padded = np.concatenate([p[:1], p, p[-1:]])
    return (padded[2:] - 2.0 * padded[1:-1] + padded[:-2]) / (dt * dt)


def jerk(path: np.ndarray, dt: float) -> np.ndarray:
    """Third difference (T − 1, ...) of a path at rest before and after: the change of :func:`accel` per tick."""
    return np.diff(accel(path, dt), axis=0) / dt
