"""The IRL estimators' data: every estimator fits on a :class:`comtraj.SimulationBank` (labelled
resampled trajectories; the one container, validated once), given alone or as arrays
(:func:`as_bank`), and the stratified splits and folds used to cross-validate on it."""

from __future__ import annotations

import numpy as np

from comtraj import SimulationBank, TemplateDataset


def as_bank(X, omega=None, group=None) -> SimulationBank:
    """The fitting data of every IRL estimator's ``fit(X, omega, group=None)`` as a bank.

    ``X`` is a :class:`comtraj.SimulationBank` alone, a :class:`comtraj.TemplateDataset` alone
    (its trial-level bank: one mean trajectory per (omega, trial) unit, the thesis's unit of
    data), or an array ``X (n, n_points)`` with ``omega (n,)`` and optionally
    ``group (n,)``. Arguments in another order fail with a one-line ``ValueError`` naming the
    argument (``X`` must be 2-D, ``omega`` 1-D).
    """
    if isinstance(X, TemplateDataset):
        X = SimulationBank.from_dataset(X, level="trial")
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
