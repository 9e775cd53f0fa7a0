"""IRL-DANN: an MLP from a resampled trajectory to omega (thesis section 5.8).

Architecture (thesis): 60 inputs -> 5 hidden layers of 128 units with LeakyReLU -> 1 output.
Inputs are standardised per point with the training set's mean and std (std floored at 1e-3;
the endpoints are always 0). Training: MSE loss, Adam, mini-batches, a fixed number of steps with
a cosine learning-rate decay to 10 % (the thesis gives no training schedule).

Output bounded to [0, 1]: ``output="clamp"`` (default) trains the linear output unbounded with
MSE and clamps it to [0, 1] whenever the model predicts (so exact 0 and 1 are reachable and the
labels 0 and 1 are not pulled inward); ``output="sigmoid"`` passes it through a sigmoid instead.

Saved as two files: ``PATH`` (torch state dict) and ``PATH.json`` (config, normalisation, info).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from irl._torch import load_standardised_model, save_model, seed_all, to_tensor
from irl.data import as_bank, group_folds

MODEL_FORMAT = "irl-dann"
MODEL_VERSION = 1
#: weight decays :func:`weight_decay_by_cv` chooses from where IRL-DANN is fitted on a bank
WEIGHT_DECAY_GRID = (0.0, 1e-3, 1e-2, 3e-2)


@dataclass(frozen=True)
class DANNConfig:
    """IRL-DANN hyper-parameters."""

    n_points: int = 60
    hidden: int = 128
    n_hidden: int = 5
    negative_slope: float = 0.01
    output: str = "clamp"
    lr: float = 1e-3
    batch_size: int = 64
    n_steps: int = 2000
    weight_decay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.output not in ("clamp", "sigmoid"):
            raise ValueError(f"output must be 'clamp' or 'sigmoid', got {self.output!r}")
        if min(self.n_points, self.hidden, self.n_hidden, self.batch_size) < 1 or self.n_steps < 0:
            raise ValueError(f"invalid DANNConfig {self}")


def build_mlp(cfg: DANNConfig, n_out: int = 1) -> nn.Sequential:
    """The IRL-DANN MLP: ``n_points -> n_hidden x hidden`` LeakyReLU ``-> n_out`` (linear)."""
    layers: list[nn.Module] = []
    d = cfg.n_points
    for _ in range(cfg.n_hidden):
        layers += [nn.Linear(d, cfg.hidden), nn.LeakyReLU(cfg.negative_slope)]
        d = cfg.hidden
    layers.append(nn.Linear(d, n_out))
    return nn.Sequential(*layers)


@dataclass(eq=False)
class DANN:
    """IRL-DANN estimator: ``fit(X, omega)``, ``predict(X)``, ``save(path)``, ``load(path)``."""

    config: DANNConfig = field(default_factory=DANNConfig)
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.net = build_mlp(self.config)
        self.x_mean = np.zeros(self.config.n_points)
        self.x_std = np.ones(self.config.n_points)
        self.fitted = False
        self.losses: list[float] = []

    def _bound(self, raw: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(raw) if self.config.output == "sigmoid" else raw

    def fit(self, X, omega=None, group=None) -> DANN:
        """Train on trajectories ``X (n, n_points)`` with labels ``omega (n,)`` (or a bank or
        dataset alone, :func:`irl.data.as_bank`); ``group`` is accepted for the one signature
        but not used."""
        bank = as_bank(X, omega, group)
        X, om = bank.X, bank.omega
        cfg = self.config
        if X.shape[1] != cfg.n_points:
            raise ValueError(f"X has {X.shape[1]} points, config.n_points = {cfg.n_points}")
        g = seed_all(cfg.seed)
        self.net = build_mlp(cfg)
        self.x_mean = X.mean(axis=0)
        self.x_std = np.maximum(X.std(axis=0), 1e-3)
        Xt = to_tensor((X - self.x_mean) / self.x_std)
        yt = to_tensor(om)
        opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        def cosine(step: int) -> float:
            frac = min(step / max(cfg.n_steps, 1), 1.0)
            return 0.1 + 0.9 * 0.5 * (1.0 + math.cos(math.pi * frac))

        sched = torch.optim.lr_scheduler.LambdaLR(opt, cosine)
        n = Xt.shape[0]
        B = min(cfg.batch_size, n)
        self.net.train()
        self.losses = []
        for _ in range(cfg.n_steps):
            idx = torch.randint(0, n, (B,), generator=g)
            pred = self._bound(self.net(Xt[idx]).squeeze(-1))
            loss = ((pred - yt[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            self.losses.append(loss.item())
        self.net.eval()
        self.fitted = True
        self.info = {**self.info, "n_train": int(n)}
        return self

    @torch.no_grad()
    def predict(self, X: np.ndarray) -> np.ndarray:
        """Estimated omega in [0, 1] of each trajectory ``X (n, n_points)``."""
        if not self.fitted:
            raise RuntimeError("DANN is not fitted; call fit() or DANN.load() first")
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[1] != self.config.n_points:
            raise ValueError(f"expected {self.config.n_points} points, got {X.shape[1]}")
        raw = self.net(to_tensor((X - self.x_mean) / self.x_std)).squeeze(-1)
        return self._bound(raw).clamp(0.0, 1.0).double().numpy()

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (state dict) and ``path.json`` (config, normalisation, info)."""
        if not self.fitted:
            raise RuntimeError("cannot save an unfitted DANN")
        return save_model(path, self.net, {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "config": asdict(self.config),
            "x_mean": self.x_mean.tolist(),
            "x_std": self.x_std.tolist(),
            "info": self.info,
        })

    @classmethod
    def load(cls, path: str | Path) -> DANN:
        """Load a model written by :meth:`save`; errors name the file."""
        return load_standardised_model(cls, DANNConfig, path, MODEL_FORMAT, MODEL_VERSION)


def weight_decay_by_cv(X: np.ndarray, omega: np.ndarray, group: np.ndarray | None,
                       config: DANNConfig, grid: tuple[float, ...], n_folds: int = 5
                       ) -> tuple[float, list[float]]:
    """The weight decay in ``grid`` with the lowest ``n_folds``-fold cross-validated MSE (folds
    of whole groups, stratified by omega, seeded by ``config.seed``), and each one's MSE.

    For small banks, where the unregularised MLP fits the path's noise: on 92 optimal rises
    it is what keeps IRL-DANN from using the rise duration as well as a straight line does.
    """
    if not grid:
        raise ValueError("weight_decay_by_cv: the grid is empty")
    X, omega = np.asarray(X, dtype=np.float64), np.asarray(omega, dtype=np.float64)
    folds = group_folds(omega, group, n_folds, np.random.default_rng(config.seed))
    mse = []
    for wd in grid:
        sq = 0.0
        for f in range(n_folds):
            held = folds == f
            model = DANN(replace(config, weight_decay=float(wd))).fit(X[~held], omega[~held])
            sq += float(np.sum((model.predict(X[held]) - omega[held]) ** 2))
        mse.append(sq / len(omega))
    return float(grid[int(np.argmin(mse))]), mse
