"""Thesis section 5.5 post-processing: one implementation, used by templates and by IRL.

Pipeline of :func:`resample_x_of_y` (input: raw COM x/y in any length unit):

1. **Translate** so that the first sample is at (0, 0).
2. **Rotate** (proper rotation, no reflection) so that the last sample lies on the +y axis.
3. **Scale** uniformly so that the last sample is (0, 1). Steps 1-3 are one similarity transform:
   the height is "normalised to [0, 1]" and the aspect ratio is kept, so the horizontal excursion
   is expressed in units of the start-to-end distance ("the rise"). Forward stays positive.
4. **Make the height monotonic** (:func:`monotone_subsequence`). Rule: the first point (0, 0) and
   the last point (0, 1) are always kept; an interior sample is kept only if ``0 < y < 1`` and its
   ``y`` exceeds the ``y`` of every earlier kept sample by at least ``min_dy`` (the running-maximum
   subsequence, clipped to the open interval). Samples of a dip (y below an earlier maximum), of an
   overshoot (y >= 1) or of an undershoot (y <= 0) are dropped; an interior sample closer than
   ``min_dy`` to the end height is dropped so that the end stays at (0, 1). This never fails on a
   trajectory that dips or overshoots; at worst only the two endpoints remain (a straight line).
5. **Fit a cubic spline** ``x = f(y)`` through the kept samples (``scipy.interpolate.CubicSpline``,
   not-a-knot ends; with 2 or 3 kept samples it degrades to a line / parabola). ``min_dy`` removes
   near-duplicate heights, which would make the spline ill-conditioned.
6. **Resample** ``x`` at ``n_points`` (default 60) evenly spaced heights in [0, 1]
   (``np.linspace(0, 1, n_points)``); the result starts and ends at exactly 0.

The time axis is discarded: after step 6 a trajectory is a vector of ``n_points`` horizontal
positions indexed by normalised height ("phase").
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from comtraj.trajectory import ComTrajectory, TrajectoryError

#: Number of resampled points of a trajectory (thesis: the IRL-DANN input size is 60).
DEFAULT_N_POINTS = 60
#: Minimum height step (in units of the rise) between kept samples in step 4.
DEFAULT_MIN_DY = 1e-3


def height_grid(n_points: int = DEFAULT_N_POINTS) -> np.ndarray:
    """The evenly spaced normalised heights at which trajectories are resampled."""
    return np.linspace(0.0, 1.0, int(n_points))


def _as_xy(traj: ComTrajectory | tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(traj, ComTrajectory):
        return traj.com_x, traj.com_y
    x, y = traj
    return np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)


def normalise(com_x: np.ndarray, com_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steps 1-3: similarity transform mapping the first point to (0, 0) and the last to (0, 1).

    Raises:
        TrajectoryError: if first and last points coincide (nothing to normalise by) or the data
            are not finite 1-D arrays of equal length >= 2.
    """
    x = np.asarray(com_x, dtype=np.float64)
    y = np.asarray(com_y, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape or x.shape[0] < 2:
        raise TrajectoryError(f"need two equal-length 1-D arrays of >= 2 samples, got {x.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise TrajectoryError("non-finite value in trajectory")
    dx, dy = x - x[0], y - y[0]
    ex, ey = dx[-1], dy[-1]
    length = float(np.hypot(ex, ey))
    if length <= 1e-12:
        raise TrajectoryError("first and last points coincide; cannot normalise")
    # Rotation taking the end vector (ex, ey) onto +y, combined with the 1/length scale.
    c, s = ey / length, ex / length
    xn = (c * dx - s * dy) / length
    yn = (s * dx + c * dy) / length
    xn[0], yn[0], xn[-1], yn[-1] = 0.0, 0.0, 0.0, 1.0
    return xn, yn


def monotone_subsequence(y: np.ndarray, min_dy: float = DEFAULT_MIN_DY) -> np.ndarray:
    """Step 4: indices of the kept samples of a normalised height profile (see module docstring).

    ``y`` must start at 0 and end at 1 (as :func:`normalise` returns). The returned indices are
    increasing, start with 0, end with ``len(y) - 1``, and ``y[idx]`` is strictly increasing.
    """
    y = np.asarray(y, dtype=np.float64)
    n = y.shape[0]
    keep = [0]
    last = 0.0
    for i in range(1, n - 1):
        yi = y[i]
        if yi >= last + min_dy and yi <= 1.0 - min_dy:
            keep.append(i)
            last = yi
    keep.append(n - 1)
    return np.asarray(keep, dtype=np.int64)


def resample_x_of_y(
    traj: ComTrajectory | tuple[np.ndarray, np.ndarray],
    n_points: int = DEFAULT_N_POINTS,
    *,
    min_dy: float = DEFAULT_MIN_DY,
) -> np.ndarray:
    """Full section 5.5 pipeline: normalised ``x`` at ``n_points`` evenly spaced heights.

    Args:
        traj: a :class:`ComTrajectory` or a pair ``(com_x, com_y)`` of arrays (any length unit).
        n_points: number of output points (>= 2).
        min_dy: minimum height step between kept samples, in units of the rise.

    Returns:
        float64 array of shape ``(n_points,)``; element ``i`` is the horizontal COM position (in
        units of the rise, forward positive) at normalised height ``i / (n_points - 1)``. The first
        and last elements are exactly 0.
    """
    if n_points < 2:
        raise ValueError(f"n_points must be >= 2, got {n_points}")
    x, y = _as_xy(traj)
    xn, yn = normalise(x, y)
    idx = monotone_subsequence(yn, min_dy=min_dy)
    grid = height_grid(n_points)
    if idx.size == 2:
        out = np.zeros(n_points)
    else:
        out = CubicSpline(yn[idx], xn[idx], bc_type="not-a-knot")(grid)
    out[0] = 0.0
    out[-1] = 0.0
    return out


def resample_many(
    trajs: Iterable[ComTrajectory | tuple[np.ndarray, np.ndarray]],
    n_points: int = DEFAULT_N_POINTS,
    *,
    min_dy: float = DEFAULT_MIN_DY,
) -> np.ndarray:
    """Batch helper: :func:`resample_x_of_y` of each trajectory, stacked to ``(n, n_points)``."""
    rows = [resample_x_of_y(t, n_points, min_dy=min_dy) for t in trajs]
    if not rows:
        return np.zeros((0, n_points))
    return np.stack(rows)


def mean_trajectory(resampled: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """Point-wise mean of resampled trajectories (same ``n_points``); shape ``(n_points,)``."""
    arr = np.asarray(resampled, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise ValueError(f"need a non-empty (n, n_points) array, got shape {arr.shape}")
    return arr.mean(axis=0)


def select_top_k(returns: Sequence[float] | np.ndarray, k: int = 10) -> np.ndarray:
    """Indices of the ``k`` largest returns, best first (Algorithm 4: "top 10 by reward").

    Ties keep the earlier episode first (stable). If fewer than ``k`` returns are given, all are
    returned. Non-finite returns are never selected.
    """
    r = np.asarray(returns, dtype=np.float64)
    if r.ndim != 1:
        raise ValueError(f"returns must be 1-D, got shape {r.shape}")
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    finite = np.flatnonzero(np.isfinite(r))
    order = finite[np.argsort(-r[finite], kind="stable")]
    return order[:k].astype(np.int64)
