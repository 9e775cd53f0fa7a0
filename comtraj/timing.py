"""The timing of a rise, by one rule for simulations and recorded data alike.

The x = f(y) path of section 5.5 has no time in it. What omega does to the optimum shows in how
fast the body rises (docs/results.md), so estimators may also be given the rise's duration, and
a duration is only comparable between a simulation and a recording if both are measured the
same way: from the movement's onset, the first moment the COM is ``low`` of the whole rise away
from where it started (in any direction: the forward lean comes first), to the first moment it
has risen ``high`` of the rise. Quiet standing before or after the movement, which recordings
have and simulations do not, then changes nothing.
:func:`observe` turns a simulated COM path into what a motion-capture system would record.
"""

from __future__ import annotations

import numpy as np

from comtraj.trajectory import TrajectoryError

#: Fractions of the rise that mark its onset and its end.
RISE_ONSET, RISE_END = 0.05, 0.95


def rise_window(time: np.ndarray, com_x: np.ndarray, com_y: np.ndarray,
                low: float = RISE_ONSET, high: float = RISE_END) -> tuple[float, float]:
    """``(onset, end)`` times (s) of the rise (linearly interpolated crossings).

    The rise runs from the first sample's height to the highest one. The onset is the first
    moment the COM is ``low`` of the rise away from its first sample (distance in the plane);
    the end, the first moment the height is ``high`` of the rise above the start. Raises
    :class:`TrajectoryError` if the COM does not rise or the arrays are unusable.
    """
    t = np.asarray(time, dtype=np.float64)
    y = np.asarray(com_y, dtype=np.float64)
    x = np.asarray(com_x, dtype=np.float64)
    if t.ndim != 1 or t.shape != y.shape or x.shape != y.shape or t.size < 3:
        raise TrajectoryError(f"rise timing: need equal-length 1-D time and COM of >= 3 "
                              f"samples, got {t.shape}, {y.shape} and {x.shape}")
    if not (np.isfinite(t).all() and np.isfinite(y).all() and np.isfinite(x).all()) or np.any(
            np.diff(t) <= 0):
        raise TrajectoryError("rise timing: time must increase and every value be finite")
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"rise timing: need 0 <= low < high <= 1, got {low}, {high}")
    rise = y.max() - y[0]
    if rise <= 1e-9:
        raise TrajectoryError("rise timing: the COM never rises above its start height")
    moved = np.hypot(x - x[0], y - y[0]) / rise
    risen = (y - y[0]) / rise

    def crossing(frac: np.ndarray, level: float) -> float:
        i = int(np.argmax(frac >= level))
        if i == 0:
            return float(t[0])
        f0, f1 = frac[i - 1], frac[i]
        return float(t[i - 1] + (level - f0) / (f1 - f0) * (t[i] - t[i - 1]))

    return crossing(moved, low), crossing(risen, high)


def rise_duration(time: np.ndarray, com_x: np.ndarray, com_y: np.ndarray,
                  low: float = RISE_ONSET, high: float = RISE_END) -> float:
    """Seconds from the movement's onset to the end of the rise (:func:`rise_window`)."""
    onset, end = rise_window(time, com_x, com_y, low, high)
    return end - onset


def observe(time: np.ndarray, com: np.ndarray, rate: float, noise: float,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A COM path ``com (T, 2)`` as a recording would give it: sampled at ``rate`` Hz over its
    span by a cubic spline, with independent Gaussian noise of ``noise`` (same unit as ``com``)
    on every coordinate. Returns ``(time, com)``."""
    from scipy.interpolate import CubicSpline

    t = np.asarray(time, dtype=np.float64)
    c = np.asarray(com, dtype=np.float64)
    if c.shape != (t.size, 2) or t.size < 2:
        raise ValueError(f"observe: need time (T,) and com (T, 2), got {t.shape}, {c.shape}")
    if not rate > 0 or not noise >= 0:
        raise ValueError(f"observe: need rate > 0 and noise >= 0, got {rate}, {noise}")
    ts = t[0] + np.arange(0.0, t[-1] - t[0] + 1e-9, 1.0 / rate)
    cs = CubicSpline(t, c, axis=0)(ts)
    return ts, cs + rng.normal(0.0, noise, cs.shape)
