"""IRL-TM: omega by softmax-weighted template matching (thesis section 5.7).

For a demonstration ``D`` (resampled, ``n_points``) and per-omega templates ``T_j`` (the mean
over trials of the simulated trajectories of ``omega_j``):

    d_j = eq15(D, T_j) / n_points          (mean absolute difference; see ``reduction``)
    w   = softmax(-k * d)                   (temperature T = 1/k)
    omega_hat = sum_j w_j * omega_j

``k`` is chosen from ``k_grid = (1, 2, 4, ..., 256)`` by the mean squared error of omega on
trajectories that were *not* used to build the templates: stratified ``n_folds``-fold
cross-validation over the fitting data (each fold predicted from templates of the other folds).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from comtraj import pairwise_similarity
from irl.data import as_bank, stratified_folds

K_GRID = tuple(2**i for i in range(9))  # 1, 2, 4, ..., 256


@dataclass(frozen=True)
class TMConfig:
    """IRL-TM settings.

    Attributes:
        k_grid: candidate inverse temperatures ``k`` (``T = 1/k``).
        k: fixed ``k``; ``None`` selects it from ``k_grid`` by cross-validation in :meth:`fit`.
        reduction: ``"mean"`` divides eq 15 by ``n_points`` (so ``k`` does not depend on the
            resampling size); ``"sum"`` uses eq 15 as written.
        n_folds: folds of the cross-validation that selects ``k``.
        seed: seed of the fold assignment.
    """

    k_grid: tuple[float, ...] = K_GRID
    k: float | None = None
    reduction: str = "mean"
    n_folds: int = 5
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.k_grid or any(k <= 0 for k in self.k_grid):
            raise ValueError(f"k_grid must be non-empty and positive, got {self.k_grid}")
        if self.k is not None and self.k <= 0:
            raise ValueError(f"k must be positive, got {self.k}")
        if self.reduction not in ("mean", "sum"):
            raise ValueError(f"reduction must be 'mean' or 'sum', got {self.reduction!r}")
        if self.n_folds < 2:
            raise ValueError(f"n_folds must be >= 2, got {self.n_folds}")


def build_templates(X: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-omega mean trajectory: ``(omegas (m,), templates (m, n_points))``."""
    om = np.unique(omega)
    return om, np.stack([X[omega == w].mean(axis=0) for w in om])


def softmax_weights(distances: np.ndarray, k: float | np.ndarray) -> np.ndarray:
    """IRL-TM's weights ``softmax(-k d)`` over templates for each row of ``distances (n, m)``.

    ``k`` may be a scalar (result ``(n, m)``) or a 1-D grid (result ``(len(k), n, m)``).
    """
    d = distances - distances.min(axis=1, keepdims=True)
    ks = np.atleast_1d(np.asarray(k, dtype=np.float64))
    w = np.exp(-ks[:, None, None] * d[None])
    w /= w.sum(axis=2, keepdims=True)
    return w[0] if np.ndim(k) == 0 else w


def softmax_omega(
    distances: np.ndarray, template_omegas: np.ndarray, k: float | np.ndarray
) -> np.ndarray:
    """``sum_j softmax(-k d)_j omega_j`` for each row of ``distances (n, m)``.

    ``k`` may be a scalar (result ``(n,)``) or a 1-D grid (result ``(len(k), n)``).
    """
    return softmax_weights(distances, k) @ template_omegas


def cv_template_distances(
    X: np.ndarray, labels: np.ndarray, folds: np.ndarray, reduction: str = "mean"
):
    """For each fold: ``(held mask, template omegas, distances held -> templates of the other
    folds)``; the templates never contain the trajectories they are compared with."""
    for f in np.unique(folds):
        held = folds == f
        if held.all():
            continue
        tw, T = build_templates(X[~held], labels[~held])
        yield held, tw, pairwise_similarity(X[held], T, reduction=reduction)


@dataclass(eq=False)
class TemplateMatcher:
    """IRL-TM estimator: ``fit`` on simulated trajectories, ``predict`` omega of new ones."""

    config: TMConfig = field(default_factory=TMConfig)
    template_omegas_: np.ndarray | None = None
    templates_: np.ndarray | None = None
    k_: float | None = None
    cv_mse_: np.ndarray | None = None  # CV MSE per k in config.k_grid

    def fit(self, X, omega=None, group=None) -> TemplateMatcher:
        """Build the templates from all of ``X (n, n_points)`` labelled ``omega (n,)`` (or a
        bank or dataset alone, :func:`irl.data.as_bank`); select ``k`` by CV unless fixed.
        ``group`` is accepted for the one signature but not used: the folds are stratified by
        omega."""
        bank = as_bank(X, omega, group)
        X, om = bank.X, bank.omega
        self.template_omegas_, self.templates_ = build_templates(X, om)
        if self.config.k is not None:
            self.k_ = float(self.config.k)
        else:
            self.cv_mse_ = self.cross_validate(X, om)
            self.k_ = float(self.config.k_grid[int(np.argmin(self.cv_mse_))])
        return self

    def cross_validate(self, X: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Stratified CV MSE of omega for each ``k`` in ``k_grid`` (templates never contain the
        predicted trajectories)."""
        rng = np.random.default_rng(self.config.seed)
        folds = stratified_folds(omega, self.config.n_folds, rng)
        sq = np.zeros((len(self.config.k_grid), X.shape[0]))
        for held, tw, D in cv_template_distances(X, omega, folds, self.config.reduction):
            pred = softmax_omega(D, tw, np.asarray(self.config.k_grid, dtype=np.float64))
            sq[:, held] = (pred - omega[held]) ** 2
        return sq.mean(axis=1)

    def _check(self) -> None:
        if self.templates_ is None:
            raise RuntimeError("TemplateMatcher is not fitted; call fit() first")

    def distances(self, X: np.ndarray) -> np.ndarray:
        """Distance of each trajectory to each template, ``(n, n_templates)``."""
        self._check()
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[1] != self.templates_.shape[1]:
            raise ValueError(f"expected {self.templates_.shape[1]} points, got {X.shape[1]}")
        return pairwise_similarity(X, self.templates_, reduction=self.config.reduction)

    def predict(self, X: np.ndarray, k: float | None = None) -> np.ndarray:
        """Estimated omega of each trajectory ``X (n, n_points)``, with the selected ``k``."""
        D = self.distances(X)
        return softmax_omega(D, self.template_omegas_, self.k_ if k is None else float(k))

    def predict_k_grid(self, X: np.ndarray) -> np.ndarray:
        """Estimates for every ``k`` in ``k_grid``: ``(len(k_grid), n)``."""
        D = self.distances(X)
        return softmax_omega(D, self.template_omegas_, np.asarray(self.config.k_grid, float))
