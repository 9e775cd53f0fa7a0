"""Training/evaluation data for the IRL estimators: resampled trajectories with omega labels."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from comtraj import SimulationBank, TemplateDataset


@dataclass(frozen=True, eq=False)
class IRLData:
    """Resampled trajectories ``X (n, n_points)`` with labels ``omega (n,)`` and ``trial (n,)``.

    Validates shapes, finiteness and ``0 <= omega <= 1`` on construction.
    """

    X: np.ndarray
    omega: np.ndarray
    trial: np.ndarray | None = None

    def __post_init__(self) -> None:
        X = np.array(self.X, dtype=np.float64)
        om = np.array(self.omega, dtype=np.float64).reshape(-1)
        if X.ndim != 2:
            raise ValueError(f"X must be (n, n_points), got shape {X.shape}")
        if om.shape != (X.shape[0],):
            raise ValueError(f"omega shape {om.shape} does not match X rows {X.shape[0]}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(om))):
            raise ValueError("X and omega must be finite")
        if om.size and (om.min() < 0 or om.max() > 1):
            raise ValueError(f"omega must lie in [0, 1], got range [{om.min()}, {om.max()}]")
        tr = None
        if self.trial is not None:
            tr = np.array(self.trial).reshape(-1)
            if tr.shape != om.shape:
                raise ValueError(f"trial shape {tr.shape} != omega shape {om.shape}")
        for a in (X, om) + ((tr,) if tr is not None else ()):
            a.setflags(write=False)
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "omega", om)
        object.__setattr__(self, "trial", tr)

    def __len__(self) -> int:
        return int(self.X.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.X.shape[1])

    @property
    def omegas(self) -> np.ndarray:
        """Sorted unique labels."""
        return np.unique(self.omega)

    @classmethod
    def from_dataset(cls, ds: TemplateDataset, level: str = "trial") -> IRLData:
        """From a template dataset: ``level="trial"`` (one mean trajectory per (omega, trial),
        the thesis's unit of data) or ``"episode"`` (the top-k episodes individually)."""
        if level == "trial":
            X, om, tr = ds.trial_trajectories()
        elif level == "episode":
            X, om, tr = ds.episode_trajectories()
        else:
            raise ValueError(f"level must be 'trial' or 'episode', got {level!r}")
        if X.shape[0] == 0:
            raise ValueError(f"{ds.root}: the template dataset has no usable units")
        return cls(X, om, tr)

    def take(self, index: np.ndarray) -> IRLData:
        """Rows ``index`` as a new :class:`IRLData`."""
        index = np.asarray(index)
        return IRLData(
            self.X[index], self.omega[index], None if self.trial is None else self.trial[index]
        )


def as_bank(X, omega=None, group=None) -> SimulationBank:
    """The fitting data of every IRL estimator's ``fit(X, omega, group=None)`` as a bank.

    ``X`` is a :class:`comtraj.SimulationBank` alone, a :class:`comtraj.TemplateDataset` alone
    (its trial-level data: one mean trajectory per (omega, trial) unit, the thesis's unit), an
    :class:`IRLData` alone, or an array ``X (n, n_points)`` with ``omega (n,)`` and optionally
    ``group (n,)``. Arguments in another order fail with a one-line ``ValueError`` naming the
    argument (``X`` must be 2-D, ``omega`` 1-D).
    """
    if isinstance(X, TemplateDataset):
        X = SimulationBank.from_dataset(X, level="trial")
    elif isinstance(X, IRLData):
        X = SimulationBank(X.omega, X.X)
    if isinstance(X, SimulationBank):
        if omega is not None or group is not None:
            raise ValueError("give either a SimulationBank (or dataset) alone or X, omega (and "
                             "group), not both")
        return X
    if omega is None:
        raise ValueError("omega is required with an array X: fit(X, omega, group=None)")
    X, omega = np.asarray(X, dtype=np.float64), np.asarray(omega, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (n, n_points), got shape {X.shape}: the order is "
                         f"fit(X, omega, group=None)")
    if omega.ndim != 1:
        raise ValueError(f"omega must be 1-D (n,), got shape {omega.shape}: the order is "
                         f"fit(X, omega, group=None)")
    return SimulationBank(omega, X, group)


def stratified_split(
    omega: np.ndarray, test_fraction: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Split indices into train/test with ``test_fraction`` of each omega in the test set.

    Per omega with ``m`` samples, ``round(test_fraction * m)`` go to test, but at least one when
    ``m >= 2`` and never all of them. Returns sorted ``(train_idx, test_idx)``.
    """
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    omega = np.asarray(omega)
    train, test = [], []
    for w in np.unique(omega):
        idx = np.flatnonzero(omega == w)
        idx = idx[rng.permutation(idx.size)]
        m = idx.size
        n_test = int(round(test_fraction * m))
        n_test = min(max(n_test, 1 if m >= 2 else 0), m - 1)
        test.append(idx[:n_test])
        train.append(idx[n_test:])
    return np.sort(np.concatenate(train)), np.sort(np.concatenate(test))


def stratified_folds(omega: np.ndarray, n_folds: int, rng: np.random.Generator) -> np.ndarray:
    """Fold number (0..n_folds-1) of each sample, dealt round-robin within each omega."""
    omega = np.asarray(omega)
    fold = np.empty(omega.size, dtype=np.int64)
    offset = 0
    for w in np.unique(omega):
        idx = np.flatnonzero(omega == w)
        idx = idx[rng.permutation(idx.size)]
        fold[idx] = (np.arange(idx.size) + offset) % n_folds
        offset += idx.size
    return fold


def group_folds(
    omega: np.ndarray, group: np.ndarray | None, n_folds: int, rng: np.random.Generator
) -> np.ndarray:
    """Fold (0..n_folds-1) of each sample, stratified by omega, whole groups kept together.

    Units (the groups, or the samples when ``group`` is None or has fewer than ``n_folds``
    distinct values) are sorted by their mean omega (random order among ties) and each run of
    ``n_folds`` consecutive units is dealt a random permutation of the folds, so every fold
    spans the omega range. Works for grid and continuous omegas alike.
    """
    omega = np.asarray(omega, dtype=np.float64)
    if n_folds < 2:
        raise ValueError(f"n_folds must be >= 2, got {n_folds}")
    if group is not None and np.unique(group).size >= n_folds:
        _, unit = np.unique(np.asarray(group), return_inverse=True)
    else:
        unit = np.arange(omega.size)
    n_units = int(unit.max()) + 1 if unit.size else 0
    unit_omega = np.bincount(unit, omega, n_units) / np.maximum(np.bincount(unit, None, n_units), 1)
    order = np.lexsort((rng.random(n_units), unit_omega))
    deal = np.concatenate([rng.permutation(n_folds) for _ in range(-(-n_units // n_folds))])
    unit_fold = np.empty(n_units, dtype=np.int64)
    unit_fold[order] = deal[:n_units]
    return unit_fold[unit]


def holdout_mask(
    omega: np.ndarray, group: np.ndarray | None, fraction: float, rng: np.random.Generator
) -> np.ndarray:
    """Boolean mask of about ``fraction`` of the samples (whole groups, spanning omega): fold 0
    of :func:`group_folds` with ``round(1 / fraction)`` folds."""
    if not 0 < fraction < 1:
        raise ValueError(f"fraction must be in (0, 1), got {fraction}")
    return group_folds(omega, group, max(2, int(round(1 / fraction))), rng) == 0
