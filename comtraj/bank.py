"""A bank of simulated (omega, trajectory) pairs for simulation-based inference of omega.

A :class:`SimulationBank` holds ``n`` simulations: ``omega (n,)`` in [0, 1], ``X (n, n_points)``
the processed trajectories (section 5.5, :func:`comtraj.resample_x_of_y`: the same 60-point
x = f(y) curves IRL-TM and IRL-DANN take), an optional ``group (n,)`` int (the trial/policy that
produced each simulation; simulations of one group are correlated and are kept together when
data are split) and ``meta`` (the configuration that made it: source, seed, solver, ...).

On disk (format ``"comtraj-simulation-bank"``, version 1): ``PATH`` is an ``.npz`` with arrays
``omega``, ``X`` and optionally ``group``; ``PATH.json`` holds format, version, ``n``,
``n_points``, ``created`` and ``meta``. Both are written atomically (temporary file, then
``os.replace``), the ``.npz`` last, so a reader never sees a bank without its meta.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from comtraj.dataset import TemplateDataset
from plumbing.files import DatasetError, atomic_file, read_format_json, utc_now, write_json_atomic

BANK_FORMAT = "comtraj-simulation-bank"
BANK_VERSION = 1


def _checked(omega, X, group, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validated read-only copies of the bank arrays; ``DatasetError`` names ``where`` and field."""
    X = np.array(X, dtype=np.float64)
    om = np.array(omega, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] < 2:
        raise DatasetError(f"{where}: field 'X': expected shape (n, n_points), got {X.shape}")
    if om.shape != (X.shape[0],):
        raise DatasetError(f"{where}: field 'omega': shape {om.shape}, expected ({X.shape[0]},)")
    for name, a in (("omega", om), ("X", X)):
        bad = np.flatnonzero(~np.isfinite(a).reshape(a.shape[0], -1).all(axis=1))
        if bad.size:
            raise DatasetError(f"{where}: field '{name}': non-finite value in row {bad[0]}")
    out_of_range = np.flatnonzero((om < 0) | (om > 1))
    if out_of_range.size:
        i = out_of_range[0]
        raise DatasetError(f"{where}: field 'omega': row {i} is {om[i]:g}, outside [0, 1]")
    g = None
    if group is not None:
        g0 = np.asarray(group)
        if g0.shape != om.shape:
            raise DatasetError(f"{where}: field 'group': shape {g0.shape}, expected {om.shape}")
        if g0.size and not np.issubdtype(g0.dtype, np.integer):
            raise DatasetError(f"{where}: field 'group': dtype {g0.dtype}, expected integers")
        g = g0.astype(np.int64)
        g.setflags(write=False)
    X.setflags(write=False)
    om.setflags(write=False)
    return om, X, g


@dataclass(frozen=True, eq=False)
class SimulationBank:
    """Simulated pairs ``omega (n,)``, ``X (n, n_points)`` [, ``group (n,)``] plus ``meta``;
    optionally ``duration (n,)``, each rise's duration in seconds (the path ``X`` has no time)."""

    omega: np.ndarray
    X: np.ndarray
    group: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    duration: np.ndarray | None = None

    def __post_init__(self) -> None:
        om, X, g = _checked(self.omega, self.X, self.group, "SimulationBank")
        if not isinstance(self.meta, dict):
            raise DatasetError(f"SimulationBank: field 'meta': expected a dict, got "
                               f"{type(self.meta).__name__}")
        object.__setattr__(self, "omega", om)
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "group", g)
        object.__setattr__(self, "meta", dict(self.meta))
        if self.duration is not None:
            d = np.array(self.duration, dtype=np.float64)
            if d.shape != om.shape:
                raise DatasetError(f"SimulationBank: field 'duration': shape {d.shape}, "
                                   f"expected {om.shape}")
            bad = np.flatnonzero(~(np.isfinite(d) & (d > 0)))
            if bad.size:
                raise DatasetError(f"SimulationBank: field 'duration': row {bad[0]} is "
                                   f"{d[bad[0]]:g}, need a positive number of seconds")
            d.setflags(write=False)
            object.__setattr__(self, "duration", d)

    def __len__(self) -> int:
        return int(self.X.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.X.shape[1])

    @property
    def rise_window(self) -> tuple[float, float]:
        """The (onset, end) fractions of the rise by which ``duration`` was timed
        (:func:`comtraj.rise_duration`; meta field ``rise_window``), so that recorded trials are
        timed by the same rule; 5 % and 95 % for banks that do not record it."""
        from comtraj.timing import RISE_END, RISE_ONSET

        window = self.meta.get("rise_window", (RISE_ONSET, RISE_END))
        try:
            low, high = (float(v) for v in window)
        except (TypeError, ValueError):
            low = high = float("nan")
        if not 0.0 <= low < high <= 1.0:
            raise DatasetError(f"SimulationBank: meta field 'rise_window': expected [onset, end] "
                               f"with 0 <= onset < end <= 1, got {window!r}")
        return low, high

    @property
    def omegas(self) -> np.ndarray:
        """Sorted distinct omegas."""
        return np.unique(self.omega)

    @property
    def synthetic(self) -> bool:
        """Whether ``meta`` says the bank was drawn from a synthetic model, not simulated."""
        return bool(self.meta.get("synthetic"))

    def take(self, index: np.ndarray) -> SimulationBank:
        """Rows ``index`` (indices or boolean mask) as a new bank with the same meta."""
        index = np.asarray(index)
        g = None if self.group is None else self.group[index]
        d = None if self.duration is None else self.duration[index]
        return SimulationBank(self.omega[index], self.X[index], g, self.meta, d)

    def with_duration_feature(self, weight: float = 1.0) -> SimulationBank:
        """The bank with ``weight * log(duration)`` appended to every row of ``X`` (for
        estimators that may use the rise's timing as well as its path)."""
        if self.duration is None:
            raise DatasetError("SimulationBank: field 'duration' is missing (needed for the "
                               "duration feature)")
        return SimulationBank(self.omega, np.c_[self.X, weight * np.log(self.duration)], self.group,
                              self.meta, self.duration)

    @classmethod
    def from_dataset(cls, ds: TemplateDataset, level: str = "episode",
                     group: str = "unit") -> SimulationBank:
        """A bank from a template dataset: every top-k episode (``"episode"``) or one mean per
        unit (``"trial"``); ``group`` = the unit's index, unique per (omega, trial), or with
        ``group="trial"`` the trial's number (one policy's units at every omega, for a solver
        whose trial is one training for all omegas)."""
        if level not in ("episode", "trial"):
            raise ValueError(f"level must be 'episode' or 'trial', got {level!r}")
        if group not in ("unit", "trial"):
            raise ValueError(f"group must be 'unit' or 'trial', got {group!r}")
        us = ds.usable_units
        if not us:
            raise DatasetError(f"{ds.root}: the template dataset has no usable units")
        if level == "trial":
            X = np.stack([u.mean for u in us])
            counts = np.ones(len(us), dtype=np.int64)
        else:
            X = np.concatenate([u.top_k_trajectories for u in us])
            counts = np.asarray([u.n_top for u in us], dtype=np.int64)
        idx = np.repeat(np.arange(len(us)), counts)
        om = np.asarray([u.omega for u in us])[idx]
        meta = {"source": f"template dataset {ds.root}", "level": level,
                "synthetic": bool(ds.manifest.get("config", {}).get("synthetic")),
                "group": "index of the (omega, trial) unit"}
        if group == "trial":
            meta["group"] = "the unit's trial number"
            return cls(om, X, np.asarray([u.trial for u in us], dtype=np.int64)[idx], meta)
        return cls(om, X, idx, meta)

    @classmethod
    def from_csv(cls, files: list[str | Path], truth: dict[str, float],
                 n_points: int = 60,
                 rise_window: tuple[float, float] | None = None) -> SimulationBank:
        """A bank of recorded trials whose omega is known (``truth``: subject -> omega, e.g. the
        demo subjects' ``truth.csv``): each trial's path and rise duration by the rules used
        for simulations (``rise_window``: the simulation bank's :attr:`rise_window`; default
        5-95 %); ``group`` = the subject's index, so a subject's trials stay together."""
        from comtraj.csvio import read_csv
        from comtraj.preprocess import resample_x_of_y
        from comtraj.timing import RISE_END, RISE_ONSET, rise_duration

        low, high = rise_window or (RISE_ONSET, RISE_END)

        om, X, g, d, names = [], [], [], [], []
        for f in files:
            for t in read_csv(f):
                if t.subject not in truth:
                    raise DatasetError(f"{f}: field subject: {t.subject!r} has no true omega")
                if t.subject not in names:
                    names.append(t.subject)
                om.append(truth[t.subject])
                X.append(resample_x_of_y(t, n_points))
                d.append(rise_duration(t.time, t.com_x, t.com_y, low, high))
                g.append(names.index(t.subject))
        if not om:
            raise DatasetError(f"{list(map(str, files))}: no trials")
        meta = {"source": "recorded trials", "files": [str(f) for f in files],
                "subjects": names, "group": "index of the subject in 'subjects'",
                "synthetic": False, "rise_window": [low, high]}
        return cls(np.array(om), np.array(X), np.array(g, dtype=np.int64), meta, np.array(d))

    @classmethod
    def concat(cls, banks: list[SimulationBank], names: list[str]) -> SimulationBank:
        """One bank of the rows of ``banks`` (called ``names`` in errors and in the meta, which
        keeps each part's): their paths must have one length, their durations be all recorded
        or none, timed by one rule; groups are kept apart (part ``k``'s offset past the last)."""
        if not banks or len(banks) != len(names):
            raise DatasetError("SimulationBank.concat: give one name per bank, at least one bank")
        first = banks[0]
        for bank, name in zip(banks[1:], names[1:], strict=True):
            if bank.n_points != first.n_points:
                raise DatasetError(f"{name}: field 'X': {bank.n_points} points, {names[0]} has "
                                   f"{first.n_points}")
            if (bank.duration is None) != (first.duration is None):
                raise DatasetError(f"{name}: field 'duration': recorded in one of {names[0]} "
                                   f"and {name} only")
            if bank.duration is not None and bank.rise_window != first.rise_window:
                raise DatasetError(f"{name}: meta field 'rise_window': {bank.rise_window}, "
                                   f"{names[0]} has {first.rise_window}")
        groups, offset = [], 0
        for bank in banks:
            g = np.arange(len(bank)) if bank.group is None else bank.group - bank.group.min()
            groups.append(g + offset)
            offset = int(groups[-1].max()) + 1
        meta = {"source": "concatenation", "parts": [{"name": n, "n": len(b), "meta": b.meta}
                                                     for n, b in zip(names, banks, strict=True)],
                "synthetic": any(b.synthetic for b in banks)}
        if first.duration is not None:
            meta["rise_window"] = list(first.rise_window)
        return cls(np.concatenate([b.omega for b in banks]), np.vstack([b.X for b in banks]),
                   np.concatenate(groups), meta,
                   None if first.duration is None else np.concatenate([b.duration
                                                                       for b in banks]))

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (.npz arrays) and ``path.json`` (format, version, meta), atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        info = {"format": BANK_FORMAT, "version": BANK_VERSION, "n": len(self),
                "n_points": self.n_points, "has_group": self.group is not None,
                "has_duration": self.duration is not None,
                "created": utc_now(), "meta": self.meta}
        write_json_atomic(_meta_path(path), info)
        arrays = {"omega": self.omega, "X": self.X}
        if self.group is not None:
            arrays["group"] = self.group
        if self.duration is not None:
            arrays["duration"] = self.duration
        with atomic_file(path, "wb") as fh:
            np.savez(fh, **arrays)
        return path


def load_bank(path: str | Path) -> SimulationBank:
    """Load a bank written by :meth:`SimulationBank.save`; ``DatasetError`` names file and field."""
    path = Path(path)
    mp = _meta_path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: simulation bank not found")
    info = read_format_json(mp, BANK_FORMAT, BANK_VERSION, "the bank's meta file")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: not a readable .npz ({exc})") from exc
    for name in ("omega", "X"):
        if name not in arrays:
            raise DatasetError(f"{path}: field '{name}' missing")
    if info.get("has_group") and "group" not in arrays:
        raise DatasetError(f"{path}: field 'group' missing (the meta file says it exists)")
    if info.get("has_duration") and "duration" not in arrays:
        raise DatasetError(f"{path}: field 'duration' missing (the meta file says it exists)")
    om, X, g = _checked(arrays["omega"], arrays["X"], arrays.get("group"), str(path))
    try:
        return SimulationBank(om, X, g, dict(info.get("meta") or {}), arrays.get("duration"))
    except DatasetError as exc:
        raise DatasetError(str(exc).replace("SimulationBank", str(path), 1)) from None


def _meta_path(path: Path) -> Path:
    return path.with_name(path.name + ".json")
