"""The zero-moment point, and the centre-of-mass path that puts it where we want.

Cart-table model (SPEC §6): a centre of mass at height ``h`` above the ground
whose horizontal acceleration is ``a`` presses on the ground as if it stood at

    p_zmp = c − (h / g) · a            c: the CoM's ground projection, g = 981 cm/s²

On the tick grid (period ``dt``), with ``a`` the central second difference,
``p_k = c_k − κ (c_{k+1} − 2 c_k + c_{k−1})``, ``κ = h / (g dt²)``. Read the
other way round this is the planner's tool: choose where the ZMP must be on
every tick (a *ZMP reference*, inside the support polygons), and the CoM path
that produces exactly that ZMP is the reference convolved with the symmetric
kernel ``G_k = C λ^|k|`` (:func:`com_for_zmp`), where λ < 1 solves
``κ λ² − (1 + 2κ) λ + κ = 0`` and ``C = 1 / (1 + 2κ − 2κλ)``. The CoM is the
reference smoothed over about ``√(h/g)`` (0.1 s for the bundled robot), and
it moves *before* the reference does — to speed up forward, the ZMP must first
go back behind the CoM. Its acceleration is ``(c − p)·g/h``: a CoM that stays
within ``max_body_accel · h/g`` of the reference is within the acceleration bound.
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


def kernel(height: float, dt: float, tol: float = 1e-13) -> np.ndarray:
    """The symmetric kernel ``G`` (2K + 1,) with ``com = G * zmp_reference``."""
    kappa = height / (G * dt * dt)
    lam = ((1.0 + 2.0 * kappa) - np.sqrt((1.0 + 2.0 * kappa) ** 2 - 4.0 * kappa * kappa)) / (2.0 * kappa)
    c = 1.0 / (1.0 + 2.0 * kappa - 2.0 * kappa * lam)
    k = max(1, int(np.ceil(np.log(tol) / np.log(lam))))
    idx = np.arange(-k, k + 1)
    return c * lam ** np.abs(idx)


def com_for_zmp(reference: np.ndarray, height: float, dt: float) -> np.ndarray:
    """The CoM path (T, 2) whose ZMP is ``reference`` (T, 2), the reference held before and after.

    Exact on the tick grid (to the kernel's 1e-13 tail) wherever the reference
    is held long enough at both ends; :func:`settle_ends` makes the ends rest exactly.
    """
    ref = np.asarray(reference, dtype=float)
    g = kernel(height, dt)
    k = (len(g) - 1) // 2
    padded = np.concatenate([np.repeat(ref[:1], k, axis=0), ref, np.repeat(ref[-1:], k, axis=0)])
    return np.stack([np.convolve(padded[:, i], g, mode="valid") for i in range(ref.shape[1])], axis=-1)


def settle_ends(com: np.ndarray, start: np.ndarray, end: np.ndarray, window: int) -> np.ndarray:
    """Blend the first and last ``window`` ticks into exact rest at ``start`` and ``end``.

    The kernel's tails make the CoM drift, very slightly, before the reference
    moves; a smooth blend (zero slope at both ends of the window) removes that,
    so the walk starts and stops exactly at rest. The ZMP moves by as little as
    the drift was; the walk's checks measure it like everything else.
    """
    c = np.array(com, dtype=float)
    n = len(c)
    w = min(window, n // 2)
    if w < 2:
        return c
    s = np.arange(w) / w
    blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)  # 0 → 1 with zero slope and curvature
    c[:w] = start + (c[:w] - start) * blend[:, None]
    c[n - w :] = end + (c[n - w :] - end) * blend[::-1][:, None]
    return c
