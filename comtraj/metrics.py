"""Trajectory metrics on resampled trajectories (outputs of :func:`comtraj.resample_x_of_y`).

* :func:`area`: the area between the vertical axis and the normalised trajectory (section 5.6),
  ``integral_0^1 x(y) dy`` by the trapezoidal rule on the evenly spaced height grid. **Signed** by
  default (forward lean positive, backward negative), so that it orders trajectories by lean even
  when a trajectory crosses the axis; ``absolute=True`` gives ``integral |x(y)| dy``. The two agree
  for trajectories that stay forward of the axis, which is the usual case.
* :func:`similarity`: equation 15, ``sum_i |a_i - b_i|``. It is a **distance** (0 = identical,
  larger = less similar). :func:`pairwise_similarity` is the many-vs-many version.
"""

from __future__ import annotations

import numpy as np


def area(x_resampled: np.ndarray, *, absolute: bool = False) -> np.ndarray | float:
    """Area between the vertical axis and a resampled trajectory (or each row of a 2-D array).

    Units: the square of the rise (the trajectory is normalised to unit rise).
    """
    x = np.asarray(x_resampled, dtype=np.float64)
    if x.shape[-1] < 2:
        raise ValueError("need at least 2 points")
    if absolute:
        x = np.abs(x)
    h = 1.0 / (x.shape[-1] - 1)
    out = h * (x.sum(axis=-1) - 0.5 * (x[..., 0] + x[..., -1]))
    return float(out) if np.ndim(out) == 0 else out


def similarity(a: np.ndarray, b: np.ndarray) -> np.ndarray | float:
    """Equation 15: ``sum_i |a_i - b_i|`` over the last axis (broadcasting). A distance."""
    d = np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)).sum(axis=-1)
    return float(d) if np.ndim(d) == 0 else d


def pairwise_similarity(
    a: np.ndarray, b: np.ndarray, *, reduction: str = "sum", chunk: int = 4096
) -> np.ndarray:
    """Equation 15 for every pair: ``D[i, j] = sum_p |a[i, p] - b[j, p]|``.

    Args:
        a: ``(n_a, n_points)`` trajectories.
        b: ``(n_b, n_points)`` trajectories (e.g. templates).
        reduction: ``"sum"`` (equation 15 as written) or ``"mean"`` (divided by ``n_points``).
        chunk: rows of ``a`` processed at a time (bounds memory to ``chunk * n_b * n_points``).

    Returns:
        float64 ``(n_a, n_b)`` distance matrix.
    """
    a = np.atleast_2d(np.asarray(a, dtype=np.float64))
    b = np.atleast_2d(np.asarray(b, dtype=np.float64))
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"point counts differ: {a.shape[1]} vs {b.shape[1]}")
    if reduction not in ("sum", "mean"):
        raise ValueError(f"reduction must be 'sum' or 'mean', got {reduction!r}")
    out = np.empty((a.shape[0], b.shape[0]))
    for start in range(0, a.shape[0], chunk):
        block = a[start : start + chunk, None, :] - b[None, :, :]
        np.abs(block, out=block)
        out[start : start + chunk] = block.sum(axis=-1)
    if reduction == "mean":
        out /= a.shape[1]
    return out
