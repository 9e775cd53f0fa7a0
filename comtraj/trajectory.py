"""The validated COM trajectory type.

A :class:`ComTrajectory` holds the sagittal-plane whole-body COM path of one movement:
``time`` (s), ``com_x`` (m, forward positive) and ``com_y`` (m, up), as float64 1-D arrays.
Construction validates the data and raises :class:`TrajectoryError` (a ``ValueError``) with a
one-line message that names the source (usually a file) and the problem.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

#: Default minimum number of samples of a usable trajectory.
MIN_SAMPLES = 10
#: Default minimum rise (end height minus start height, in metres) of a usable trajectory.
MIN_RISE_M = 0.01


class TrajectoryError(ValueError):
    """A trajectory (or a file holding trajectories) is unusable; the message is one line."""


def _where(index: int, rows: Sequence[int] | np.ndarray | None) -> str:
    if rows is None:
        return f"sample {index}"
    return f"row {int(rows[index])}"


def _prefix(source: str | None) -> str:
    return f"{source}: " if source else ""


def validate_arrays(
    time: np.ndarray,
    com_x: np.ndarray,
    com_y: np.ndarray,
    *,
    source: str | None = None,
    rows: Sequence[int] | np.ndarray | None = None,
    min_samples: int = MIN_SAMPLES,
    min_rise: float = MIN_RISE_M,
) -> None:
    """Check one trajectory's arrays; raise :class:`TrajectoryError` on the first problem.

    ``rows`` optionally maps sample indices to the row numbers of a file, so that messages say
    ``row 17`` instead of ``sample 15``. Checks, in order: 1-D and equal lengths, finite values
    (first non-finite row named), at least ``min_samples`` samples, strictly increasing time
    (first offending row named), and a rise ``com_y[-1] - com_y[0] >= min_rise``.
    """
    p = _prefix(source)
    arrays = {"time": time, "com_x": com_x, "com_y": com_y}
    for name, arr in arrays.items():
        if arr.ndim != 1:
            raise TrajectoryError(f"{p}{name} must be 1-D, got shape {arr.shape}")
    lengths = {name: arr.shape[0] for name, arr in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise TrajectoryError(f"{p}mismatched lengths {lengths}")
    for name, arr in arrays.items():
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            raise TrajectoryError(f"{p}{_where(i, rows)}: column {name}: non-finite value {arr[i]}")
    n = lengths["time"]
    if n < min_samples:
        raise TrajectoryError(f"{p}too few samples: {n} (need at least {min_samples})")
    bad = np.flatnonzero(np.diff(time) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise TrajectoryError(
            f"{p}{_where(i, rows)}: time not strictly increasing "
            f"({float(time[i])!r} after {float(time[i - 1])!r})"
        )
    rise = float(com_y[-1] - com_y[0])
    if rise < min_rise:
        raise TrajectoryError(
            f"{p}trajectory never rises: end height - start height = {rise:.4g} m "
            f"(need at least {min_rise:g} m)"
        )


@dataclass(frozen=True, eq=False)
class ComTrajectory:
    """One sagittal COM trajectory, validated on construction.

    Attributes:
        time: sample times in s, strictly increasing.
        com_x: horizontal COM position in m, forward positive.
        com_y: vertical COM position in m, up positive; must rise by at least ``min_rise``.
        subject: optional subject label (used in reports).
        trial: optional trial label.
        source: optional origin (file path, "simulation", ...) used in error messages.
        min_samples: minimum number of samples (validation only).
        min_rise: minimum end-start rise in m (validation only).

    Raises:
        TrajectoryError: on mismatched lengths, non-finite values, too few samples, time not
            strictly increasing, or a trajectory that never rises.
    """

    time: np.ndarray
    com_x: np.ndarray
    com_y: np.ndarray
    subject: str | None = None
    trial: str | int | None = None
    source: str | None = None
    min_samples: int = field(default=MIN_SAMPLES, repr=False, compare=False)
    min_rise: float = field(default=MIN_RISE_M, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("time", "com_x", "com_y"):
            try:
                arr = np.array(getattr(self, name), dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise TrajectoryError(f"{_prefix(self.source)}{name}: not numeric ({exc})") from exc
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        validate_arrays(
            self.time,
            self.com_x,
            self.com_y,
            source=self._label(),
            min_samples=self.min_samples,
            min_rise=self.min_rise,
        )

    def _label(self) -> str | None:
        parts = [str(self.source)] if self.source else []
        if self.trial is not None:
            parts.append(f"trial {self.trial}")
        return ", ".join(parts) or None

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def duration(self) -> float:
        """Movement duration in s."""
        return float(self.time[-1] - self.time[0])

    @property
    def rise(self) -> float:
        """End height minus start height in m."""
        return float(self.com_y[-1] - self.com_y[0])
