"""Is a trajectory one the simulator family can produce? A Monte-Carlo test against a bank.

Statistic: the mean eq-15 distance (mean absolute difference per point, as IRL-TM uses) from
the trajectory to its ``k`` nearest simulations of the reference bank. Null distribution: the
same statistic of every bank simulation against the rest of the bank (leave-one-out: itself
excluded and, when the bank has groups, every simulation of its own group, so that a held-out
simulation is compared with other trials/policies only, as an observation is). p-value =
``(1 + #{null >= statistic}) / (1 + n_null)``; the trajectory is flagged when ``p < alpha``
(default 0.01). The smallest attainable p-value is ``1 / (1 + n_null)``: with fewer than
``1 / alpha - 1`` simulations in the bank nothing can be flagged (:attr:`MisspecificationTest.
min_p` says so).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from comtraj import SimulationBank, pairwise_similarity
from irl.data import as_bank


@dataclass(frozen=True)
class MisspecConfig:
    """``k_neighbours``: neighbours averaged; ``alpha``: flag threshold on the p-value;
    ``reduction``: eq-15 distance reduction (``"mean"`` = per point, as IRL-TM)."""

    k_neighbours: int = 5
    alpha: float = 0.01
    reduction: str = "mean"

    def __post_init__(self) -> None:
        if self.k_neighbours < 1 or not 0 < self.alpha < 1 or self.reduction not in ("mean",
                                                                                     "sum"):
            raise ValueError(f"invalid MisspecConfig {self}")

    @property
    def name(self) -> str:
        return (f"kNN eq-15 distance (k={self.k_neighbours}, {self.reduction}) vs leave-one-out "
                f"simulations, Monte-Carlo p-value, alpha={self.alpha:g}")


@dataclass(frozen=True, eq=False)
class MisspecResult:
    """Per trajectory: ``statistic``, ``p_value``, ``flagged`` (p < alpha); the test's name."""

    statistic: np.ndarray
    p_value: np.ndarray
    flagged: np.ndarray
    test: str
    alpha: float
    n_null: int


def _chunk(n_ref: int, n_points: int) -> int:
    return max(1, int(5e6 // max(n_ref * n_points, 1)))


def knn_statistic(D: np.ndarray, k: int) -> np.ndarray:
    """Mean of the ``k`` smallest entries of each row of ``D`` (inf entries are excluded)."""
    k = min(k, D.shape[1])
    part = np.partition(D, k - 1, axis=1)[:, :k]
    return part.mean(axis=1)


@dataclass(eq=False)
class MisspecificationTest:
    """``fit(bank)`` builds the null distribution; ``test(X)`` gives statistic, p-value, flag."""

    config: MisspecConfig = field(default_factory=MisspecConfig)
    reference_: np.ndarray | None = None
    null_: np.ndarray | None = None

    def fit(self, X, omega=None, group=None) -> MisspecificationTest:
        """Reference = the whole bank; null = each simulation against the others (see module).
        ``X, omega[, group]`` or a bank alone (:func:`irl.data.as_bank`); omega is not used."""
        bank: SimulationBank = as_bank(X, omega, group)
        k = self.config.k_neighbours
        if len(bank) < k + 2:
            raise ValueError(f"the misspecification test needs more than {k + 1} simulations, "
                             f"got {len(bank)}")
        R = bank.X
        null = np.empty(len(bank))
        step = _chunk(len(bank), bank.n_points)
        g = bank.group if bank.group is not None and np.unique(bank.group).size > 1 else None
        for s in range(0, len(bank), step):
            rows = np.arange(s, min(s + step, len(bank)))
            D = pairwise_similarity(R[rows], R, reduction=self.config.reduction)
            D[np.arange(rows.size), rows] = np.inf
            if g is not None:
                same = g[rows][:, None] == g[None]
                few = (~same).sum(axis=1) < k  # too few others: exclude only itself
                same[few] = False
                same[np.arange(rows.size), rows] = True
                D[same] = np.inf
            null[rows] = knn_statistic(D, k)
        self.reference_, self.null_ = R, np.sort(null)
        return self

    @property
    def min_p(self) -> float:
        """Smallest attainable p-value, ``1 / (1 + n_null)``."""
        if self.null_ is None:
            raise RuntimeError("MisspecificationTest is not fitted; call fit() first")
        return 1.0 / (1 + self.null_.size)

    def statistic(self, X: np.ndarray) -> np.ndarray:
        """Mean distance of each trajectory to its ``k`` nearest reference simulations."""
        if self.reference_ is None:
            raise RuntimeError("MisspecificationTest is not fitted; call fit() first")
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[1] != self.reference_.shape[1]:
            raise ValueError(f"expected {self.reference_.shape[1]} points, got {X.shape[1]}")
        step = _chunk(self.reference_.shape[0], X.shape[1])
        return np.concatenate([
            knn_statistic(pairwise_similarity(X[s:s + step], self.reference_,
                                              reduction=self.config.reduction),
                          self.config.k_neighbours)
            for s in range(0, X.shape[0], step)])

    def test(self, X: np.ndarray) -> MisspecResult:
        """Statistic, Monte-Carlo p-value and flag (``p < alpha``) of each trajectory."""
        stat = self.statistic(X)
        n_ge = self.null_.size - np.searchsorted(self.null_, stat, side="left")
        p = (1.0 + n_ge) / (1.0 + self.null_.size)
        return MisspecResult(stat, p, p < self.config.alpha, self.config.name,
                             self.config.alpha, int(self.null_.size))
