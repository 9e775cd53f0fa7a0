"""Posteriors over omega: the container, IRL-TM's kernel posterior and a neural posterior estimator.

* :class:`OmegaPosterior`: the posteriors of ``n`` observations as piecewise-constant densities
  on ``n_cells`` equal cells of [0, 1] (default 200 cells, i.e. a grid of 201 points). Mean,
  MAP, equal-tailed credible intervals, CDF and sampling are exact for that density.
* :class:`KernelPosterior`: IRL-TM's softmax weights over the templates turned into a
  continuous density (hat kernels, below), its temperature chosen by the held-out log
  predictive density on cross-validation folds of the fitting simulations.
* :class:`NPE`: a neural posterior estimator: the IRL-DANN MLP trunk with a softmax head over
  ``n_bins`` equal bins of [0, 1], trained on simulated (omega, X) pairs by minimising
  ``-log q(omega | X)`` (a histogram density, normalised by construction).

sbi-like: build an estimator, ``fit(X, omega, group=None)`` (or ``fit(bank)``) on simulations,
query ``posterior(X)`` on observations. See docs/irl.md (posteriors) and docs/deviations.md.

Kernel posterior. With templates at nodes ``w_1 < ... < w_m`` and IRL-TM weights
``p_j = softmax(-k d)_j``, the density is ``sum_j p_j phi_j(omega)``, where ``phi_j`` is the hat
function of node ``j`` (1 at ``w_j``, 0 at its neighbours; the first and last hats are mirrored
outward), cut to [0, 1] and normalised to integrate to 1, so every template keeps exactly its
weight. Between interior nodes of an even grid this is the linear interpolation of the weights
(per unit length). Simulations whose omega is not on the template grid are assigned to their
nearest node to build the templates, but the log score is taken at their true omega.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from comtraj import SimulationBank, pairwise_similarity
from irl._torch import load_standardised_model, save_model, seed_all, to_tensor
from irl.dann import DANNConfig, build_mlp
from irl.data import as_bank, group_folds, holdout_mask
from irl.tm import build_templates, cv_template_distances, softmax_weights

N_CELLS = 200
NPE_FORMAT = "irl-npe"
NPE_VERSION = 1
THESIS_GRID = tuple(round(0.1 * i, 1) for i in range(11))
#: 1 ... 8192 in eighth-octaves: a step in k scales the posterior's width by about 4 %
#: (half-octaves, 19 %, left the log-score optimum between grid points, docs/deviations.md B5)
LOG_K_GRID = tuple(float(2.0 ** (i / 8)) for i in range(0, 105))


# ---------------------------------------------------------------------------------------------
# The container
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OmegaPosterior:
    """Posteriors of ``n`` observations: ``mass (n, n_cells)`` per equal cell of [0, 1].

    The density is constant within a cell (``mass / cell width``). Rows are normalised on
    construction; a 1-D ``mass`` is one observation.
    """

    mass: np.ndarray

    def __post_init__(self) -> None:
        m = np.array(self.mass, dtype=np.float64)
        if m.ndim == 1:
            m = m[None]
        if m.ndim != 2 or m.shape[1] < 2:
            raise ValueError(f"mass must be (n, n_cells) with n_cells >= 2, got {m.shape}")
        if not np.all(np.isfinite(m)) or (m < 0).any():
            raise ValueError("mass must be finite and non-negative")
        s = m.sum(axis=1, keepdims=True)
        if (s <= 0).any():
            raise ValueError(f"row {int(np.flatnonzero(s <= 0)[0])} of mass has zero total")
        m /= s
        m.setflags(write=False)
        object.__setattr__(self, "mass", m)

    @classmethod
    def from_density(cls, density_fn, n_cells: int = N_CELLS, n_sub: int = 8) -> OmegaPosterior:
        """Cell masses of ``density_fn(omega (k,)) -> (n, k)`` (midpoint rule, ``n_sub`` points a
        cell), normalised."""
        e = np.linspace(0.0, 1.0, n_cells + 1)
        u = (np.arange(n_sub) + 0.5) / n_sub
        pts = (e[:-1, None] + u[None] * (e[1] - e[0])).reshape(-1)
        d = np.atleast_2d(density_fn(pts))
        return cls(d.reshape(d.shape[0], n_cells, n_sub).mean(axis=2))

    def __len__(self) -> int:
        return int(self.mass.shape[0])

    def __getitem__(self, index) -> OmegaPosterior:
        return OmegaPosterior(self.mass[np.atleast_1d(np.arange(len(self))[index])])

    @property
    def n_cells(self) -> int:
        return int(self.mass.shape[1])

    @property
    def edges(self) -> np.ndarray:
        """Cell edges ``(n_cells + 1,)``: the omega grid."""
        return np.linspace(0.0, 1.0, self.n_cells + 1)

    @property
    def centres(self) -> np.ndarray:
        return (np.arange(self.n_cells) + 0.5) / self.n_cells

    @property
    def density(self) -> np.ndarray:
        """Density on each cell ``(n, n_cells)``; integrates to 1 over [0, 1]."""
        return self.mass * self.n_cells

    @property
    def mean(self) -> np.ndarray:
        return self.mass @ self.centres

    @property
    def std(self) -> np.ndarray:
        """Standard deviation (exact for the piecewise-constant density)."""
        second = self.mass @ (self.centres**2) + 1.0 / (12 * self.n_cells**2)
        return np.sqrt(np.maximum(second - self.mean**2, 0.0))

    @property
    def map(self) -> np.ndarray:
        """Centre of the cell of highest density (first one on ties)."""
        return self.centres[np.argmax(self.mass, axis=1)]

    def cdf(self, omega) -> np.ndarray:
        """``P(omega' <= omega)`` per observation; ``omega`` scalar or ``(n,)``."""
        w = np.broadcast_to(np.asarray(omega, dtype=np.float64), (len(self),))
        t = np.clip(w, 0.0, 1.0) * self.n_cells
        j = np.minimum(t.astype(np.int64), self.n_cells - 1)
        before = np.cumsum(self.mass, axis=1) - self.mass
        r = np.arange(len(self))
        return np.clip(before[r, j] + self.mass[r, j] * (t - j), 0.0, 1.0)

    def log_density(self, omega) -> np.ndarray:
        """``log p(omega)`` per observation (``omega`` scalar or ``(n,)``); -inf where 0."""
        w = np.broadcast_to(np.asarray(omega, dtype=np.float64), (len(self),))
        j = np.clip((w * self.n_cells).astype(np.int64), 0, self.n_cells - 1)
        with np.errstate(divide="ignore"):
            return np.log(self.density[np.arange(len(self)), j])

    def quantile(self, q) -> np.ndarray:
        """Inverse CDF: ``q`` scalar -> ``(n,)``; ``(m,)`` or ``(n, m)`` -> ``(n, m)``."""
        qa = np.asarray(q, dtype=np.float64)
        width = qa.shape[-1] if qa.ndim else 1
        Q = np.broadcast_to(qa.reshape(-1) if qa.ndim < 2 else qa, (len(self), width))
        C = np.cumsum(self.mass, axis=1)
        C[:, -1] = 1.0
        out = np.empty(Q.shape)
        for i in range(len(self)):  # searchsorted is per row; n is modest
            j = np.minimum(np.searchsorted(C[i], Q[i], side="left"), self.n_cells - 1)
            prev = np.where(j > 0, C[i][j - 1], 0.0)
            m = self.mass[i][j]
            frac = np.where(m > 0, (Q[i] - prev) / np.where(m > 0, m, 1.0), 0.0)
            out[i] = (j + np.clip(frac, 0.0, 1.0)) / self.n_cells
        return out[:, 0] if qa.ndim == 0 else out

    def interval(self, level: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """Equal-tailed credible interval ``(lo (n,), hi (n,))`` of probability ``level``."""
        if not 0 < level < 1:
            raise ValueError(f"level must be in (0, 1), got {level}")
        lo_hi = self.quantile([(1 - level) / 2, (1 + level) / 2])
        return lo_hi[:, 0], lo_hi[:, 1]

    def sample(self, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """``(n, n_samples)`` draws (inverse CDF of uniform draws)."""
        return self.quantile(rng.random((len(self), int(n_samples))))

    def combine(self, floor: float = 1e-12) -> OmegaPosterior:
        """The joint posterior of all rows' observations, assumed independent given omega under
        a uniform prior: the normalised product of the rows (cell masses floored at ``floor``
        times the uniform mass, so incompatible rows cannot give an all-zero product)."""
        logm = np.log(np.maximum(self.mass, floor / self.n_cells)).sum(axis=0)
        return OmegaPosterior(np.exp(logm - logm.max()))

    def summary(self, level: float = 0.9) -> dict[str, np.ndarray]:
        """``mean``, ``map``, ``lo``, ``hi`` (the ``level`` credible interval) per observation."""
        lo, hi = self.interval(level)
        return {"mean": self.mean, "map": self.map, "lo": lo, "hi": hi}


# ---------------------------------------------------------------------------------------------
# IRL-TM kernel posterior
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KernelConfig:
    """Kernel posterior settings.

    Attributes:
        k_grid: candidate softmax inverse temperatures, chosen by held-out log score.
        k: fixed ``k`` (no selection) when not None.
        template_grid: template omegas; None = the bank's distinct omegas when there are at
            most ``max_nodes`` of them (a grid bank), else the thesis grid 0, 0.1, ..., 1.
        max_nodes: see ``template_grid``.
        reduction: eq-15 distance reduction, as in :class:`irl.tm.TMConfig`.
        node_prior: ``"bank"`` weights each template by its share of the simulations (the
            prior the bank was drawn from, e.g. a uniform prior thinned by failed rollouts), so
            ``w_j ~ n_j exp(-k d_j)``; ``"uniform"`` is IRL-TM's plain softmax.
        n_folds: cross-validation folds (whole groups kept together).
        n_cells: cells of the output :class:`OmegaPosterior`.
        seed: fold assignment seed.
    """

    k_grid: tuple[float, ...] = LOG_K_GRID
    k: float | None = None
    template_grid: tuple[float, ...] | None = None
    max_nodes: int = 21
    reduction: str = "mean"
    node_prior: str = "bank"
    n_folds: int = 5
    n_cells: int = N_CELLS
    seed: int = 0

    def __post_init__(self) -> None:
        if self.node_prior not in ("bank", "uniform"):
            raise ValueError(f"node_prior must be 'bank' or 'uniform', got {self.node_prior!r}")
        if not self.k_grid or min(self.k_grid) <= 0 or (self.k is not None and self.k <= 0):
            raise ValueError(f"k_grid and k must be positive, got {self.k_grid}, {self.k}")
        if self.template_grid is not None:
            g = np.asarray(self.template_grid, dtype=np.float64)
            if g.size < 2 or g.min() < 0 or g.max() > 1 or np.unique(g).size != g.size:
                raise ValueError(f"template_grid needs >= 2 distinct omegas in [0, 1], got "
                                 f"{self.template_grid}")
        if self.reduction not in ("mean", "sum") or self.n_folds < 2 or self.n_cells < 2:
            raise ValueError(f"invalid KernelConfig {self}")


def nearest_node(omega: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Each omega replaced by its nearest node (lower node on exact ties)."""
    nodes = np.sort(np.asarray(nodes, dtype=np.float64))
    d = np.abs(np.asarray(omega, dtype=np.float64)[:, None] - nodes[None])
    return nodes[np.argmin(d, axis=1)]


def hat_basis(nodes: np.ndarray, n_cells: int = N_CELLS, n_sub: int = 16) -> np.ndarray:
    """``(m, n_cells)``: cell masses of each node's hat kernel, cut to [0, 1], each summing to 1."""
    nodes = np.asarray(nodes, dtype=np.float64)
    if nodes.size < 2 or np.any(np.diff(nodes) <= 0):
        raise ValueError(f"need >= 2 increasing nodes, got {nodes}")
    gaps = np.diff(nodes)
    left = np.r_[gaps[0], gaps]
    right = np.r_[gaps, gaps[-1]]
    u = (np.arange(n_sub) + 0.5) / n_sub
    pts = ((np.arange(n_cells)[:, None] + u[None]) / n_cells).reshape(-1)
    off = pts[None] - nodes[:, None]
    h = np.where(off < 0, left[:, None], right[:, None])
    phi = np.maximum(0.0, 1.0 - np.abs(off) / h).reshape(nodes.size, n_cells, n_sub).mean(axis=2)
    return phi / phi.sum(axis=1, keepdims=True)


@dataclass(eq=False)
class KernelPosterior:
    """IRL-TM as a posterior: ``fit(X, omega)`` on simulations, ``posterior(X)``."""

    config: KernelConfig = field(default_factory=KernelConfig)
    nodes_: np.ndarray | None = None
    templates_: np.ndarray | None = None
    k_: float | None = None
    cv_log_score_: np.ndarray | None = None  # mean held-out log density per k in k_grid
    prior_: np.ndarray | None = None  # weight of each template node before the data

    def _node_prior(self, labels: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        if self.config.node_prior == "uniform":
            return np.full(nodes.size, 1.0 / nodes.size)
        counts = np.array([(labels == w).sum() for w in nodes], dtype=np.float64)
        return counts / counts.sum()

    def grid_for(self, omega: np.ndarray) -> np.ndarray:
        """The template nodes used for simulations with these omegas (see ``template_grid``)."""
        if self.config.template_grid is not None:
            return np.sort(np.asarray(self.config.template_grid, dtype=np.float64))
        u = np.unique(omega)
        return u if 2 <= u.size <= self.config.max_nodes else np.asarray(THESIS_GRID)

    def fit(self, X, omega=None, group=None) -> KernelPosterior:
        """Templates from nearest-node labels; ``k`` by held-out log score unless fixed.
        ``X, omega[, group]`` or a bank alone (:func:`irl.data.as_bank`)."""
        bank = as_bank(X, omega, group)
        nodes = self.grid_for(bank.omega)
        labels = nearest_node(bank.omega, nodes)
        self.nodes_, self.templates_ = build_templates(bank.X, labels)
        if self.nodes_.size < 2:
            raise ValueError("the kernel posterior needs simulations near >= 2 template omegas")
        self.prior_ = self._node_prior(labels, self.nodes_)
        if self.config.k is not None:
            self.k_ = float(self.config.k)
        else:
            self.cv_log_score_ = self.cross_validate(bank, labels)
            self.k_ = float(self.config.k_grid[int(np.argmax(self.cv_log_score_))])
        return self

    def cross_validate(self, bank: SimulationBank, labels: np.ndarray) -> np.ndarray:
        """Mean held-out ``log p(true omega | X)`` for each ``k`` in ``k_grid`` (group folds)."""
        cfg = self.config
        folds = group_folds(bank.omega, bank.group, cfg.n_folds, np.random.default_rng(cfg.seed))
        ks = np.asarray(cfg.k_grid, dtype=np.float64)
        score = np.zeros((ks.size, len(bank)))
        cell = np.minimum((bank.omega * cfg.n_cells).astype(np.int64), cfg.n_cells - 1)
        for held, tw, D in cv_template_distances(bank.X, labels, folds, cfg.reduction):
            if tw.size < 2:
                score[:, held] = np.log(1.0)  # one template: the prior (uniform density)
                continue
            train = np.ones(len(bank), dtype=bool)
            train[held] = False
            B = hat_basis(tw, cfg.n_cells)[:, cell[held]].T  # (n_held, m)
            W = softmax_weights(D, ks) * self._node_prior(labels[train], tw)  # (K, n_held, m)
            W /= W.sum(axis=2, keepdims=True)
            dens = np.einsum("knm,nm->kn", W, B) * cfg.n_cells
            score[:, held] = np.log(np.maximum(dens, 1e-300))
        return score.mean(axis=1)

    def weights(self, X: np.ndarray) -> np.ndarray:
        """IRL-TM softmax weights over the templates ``(n, m)`` at the selected ``k``."""
        if self.templates_ is None:
            raise RuntimeError("KernelPosterior is not fitted; call fit() first")
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[1] != self.templates_.shape[1]:
            raise ValueError(f"expected {self.templates_.shape[1]} points, got {X.shape[1]}")
        D = pairwise_similarity(X, self.templates_, reduction=self.config.reduction)
        w = softmax_weights(D, self.k_) * self.prior_
        return w / w.sum(axis=1, keepdims=True)

    def posterior(self, X: np.ndarray) -> OmegaPosterior:
        """Kernel posterior of each trajectory ``X (n, n_points)``."""
        return OmegaPosterior(self.weights(X) @ hat_basis(self.nodes_, self.config.n_cells))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Posterior mean of each trajectory."""
        return self.posterior(X).mean

    def info(self) -> dict:
        """What was fitted (for reports)."""
        return {"k": self.k_, "nodes": self.nodes_, "prior": self.prior_,
                "k_grid": list(self.config.k_grid),
                "cv_log_score": self.cv_log_score_, "config": asdict(self.config)}


# ---------------------------------------------------------------------------------------------
# Neural posterior estimator
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NPEConfig:
    """Binned NPE settings.

    Attributes:
        trunk: the IRL-DANN MLP and optimiser (``n_steps`` = the most training steps, Adam at a
            constant ``lr``, 3e-4: early-stopped models were better than at 1e-3; the trunk's
            ``output`` and ``seed`` are not used).
        n_bins: bins of the softmax head over [0, 1]; must divide ``n_cells``.
        bin_options: bin counts to choose from; when given, ``fit`` trains one head per count
            on the same split and keeps the one whose early-stopped held-out ``-log q`` is
            lowest (a density per unit omega, so comparable across counts). A fine histogram
            on a small bank is overconfident from its first steps, and early stopping then
            keeps a nearly untrained net. Empty: ``n_bins`` only. The fitted model's
            ``config`` names the chosen count (and no options).
        n_cells: cells of the output :class:`OmegaPosterior`.
        val_fraction: share of the simulations (whole groups) held out for early stopping.
        eval_every: training steps between validation losses.
        patience: validations without improvement before stopping (the best model is kept).
        seed: seeds the split, the initial weights and the mini-batches.
    """

    trunk: DANNConfig = field(default_factory=lambda: DANNConfig(n_steps=4000, lr=3e-4))
    n_bins: int = 40
    bin_options: tuple[int, ...] = (10, 20, 40)
    n_cells: int = N_CELLS
    val_fraction: float = 0.15
    eval_every: int = 50
    patience: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.trunk, dict):
            object.__setattr__(self, "trunk", DANNConfig(**self.trunk))
        object.__setattr__(self, "bin_options", tuple(int(b) for b in self.bin_options))
        for name, b in [("n_bins", self.n_bins)] + [("bin_options", b) for b in self.bin_options]:
            if b < 2 or self.n_cells % b:
                where = "" if name == "n_bins" else "bin_options: "
                raise ValueError(f"{where}n_bins ({b}) must be >= 2 and divide n_cells "
                                 f"({self.n_cells})")
        if not 0 < self.val_fraction < 0.5 or self.eval_every < 1 or self.patience < 1:
            raise ValueError(f"invalid NPEConfig {self}")


@dataclass(eq=False)
class NPE:
    """Neural posterior estimator: ``fit(X, omega)``, ``posterior(X)``, ``save``, ``load``."""

    config: NPEConfig = field(default_factory=NPEConfig)
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.net = build_mlp(self.config.trunk, n_out=self.config.n_bins)
        self.x_mean = np.zeros(self.config.trunk.n_points)
        self.x_std = np.ones(self.config.trunk.n_points)
        self.fitted = False
        self.val_curve: list[tuple[int, float]] = []

    def _bins(self, omega: np.ndarray) -> np.ndarray:
        b = np.floor(np.asarray(omega) * self.config.n_bins + 1e-9).astype(np.int64)
        return np.clip(b, 0, self.config.n_bins - 1)

    def _nll(self, Xt: torch.Tensor, bt: torch.Tensor) -> torch.Tensor:
        """Mean ``-log q(omega | X)`` of the histogram density (cross-entropy - log n_bins)."""
        ce = torch.nn.functional.cross_entropy(self.net(Xt), bt)
        return ce - float(np.log(self.config.n_bins))

    def fit(self, X, omega=None, group=None) -> NPE:
        """Train on simulations ``X, omega[, group]`` or a bank alone (:func:`irl.data.as_bank`);
        early stopping on a held-out share of whole groups."""
        bank = as_bank(X, omega, group)
        cfg, tc = self.config, self.config.trunk
        if bank.n_points != tc.n_points:
            raise ValueError(f"X has {bank.n_points} points, config.trunk.n_points = "
                             f"{tc.n_points}")
        val = holdout_mask(bank.omega, bank.group, cfg.val_fraction,
                           np.random.default_rng(cfg.seed))
        if len(bank) < 4 or val.all() or not val.any():
            raise ValueError(f"the NPE needs more simulations than {len(bank)}")
        if cfg.bin_options:
            fits = {b: NPE(replace(cfg, n_bins=b, bin_options=()))._fit(bank, val)
                    for b in cfg.bin_options}
            best = min(fits, key=lambda b: fits[b].info["best_val_nll"])
            chosen = fits[best]
            self.config, self.net = chosen.config, chosen.net
            self.x_mean, self.x_std, self.val_curve = chosen.x_mean, chosen.x_std, chosen.val_curve
            self.fitted = True
            self.info = {**self.info, **chosen.info, "val_nll_by_bins": {
                str(b): f.info["best_val_nll"] for b, f in fits.items()}}
            return self
        return self._fit(bank, val)

    def _fit(self, bank: SimulationBank, val: np.ndarray) -> NPE:
        """Train one head of ``config.n_bins`` bins, early-stopped on the ``val`` rows."""
        cfg, tc = self.config, self.config.trunk
        g = seed_all(cfg.seed)
        self.net = build_mlp(tc, n_out=cfg.n_bins)
        Xtr = bank.X[~val]
        self.x_mean = Xtr.mean(axis=0)
        self.x_std = np.maximum(Xtr.std(axis=0), 1e-3)
        Xt = to_tensor((Xtr - self.x_mean) / self.x_std)
        bt = torch.as_tensor(self._bins(bank.omega[~val]))
        Xv = to_tensor((bank.X[val] - self.x_mean) / self.x_std)
        bv = torch.as_tensor(self._bins(bank.omega[val]))
        opt = torch.optim.Adam(self.net.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
        n, B = Xt.shape[0], min(tc.batch_size, Xt.shape[0])
        best, best_state, best_step, waited = np.inf, copy.deepcopy(self.net.state_dict()), 0, 0
        self.val_curve = []
        step = 0
        for step in range(1, tc.n_steps + 1):
            self.net.train()
            idx = torch.randint(0, n, (B,), generator=g)
            loss = self._nll(Xt[idx], bt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step % cfg.eval_every == 0 or step == tc.n_steps:
                self.net.eval()
                with torch.no_grad():
                    v = float(self._nll(Xv, bv))
                self.val_curve.append((step, v))
                if v < best - 1e-4:
                    best, best_state, best_step, waited = v, copy.deepcopy(
                        self.net.state_dict()), step, 0
                else:
                    waited += 1
                    if waited >= cfg.patience:
                        break
        self.net.load_state_dict(best_state)
        self.net.eval()
        self.fitted = True
        self.info = {**self.info, "n_train": int(n), "n_val": int(val.sum()),
                     "n_bins": cfg.n_bins, "best_step": int(best_step), "steps_run": int(step),
                     "best_val_nll": float(best)}
        return self

    @torch.no_grad()
    def bin_probabilities(self, X: np.ndarray) -> np.ndarray:
        """Softmax over the bins ``(n, n_bins)``."""
        if not self.fitted:
            raise RuntimeError("NPE is not fitted; call fit() or NPE.load() first")
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[1] != self.config.trunk.n_points:
            raise ValueError(f"expected {self.config.trunk.n_points} points, got {X.shape[1]}")
        logits = self.net(to_tensor((X - self.x_mean) / self.x_std))
        return torch.softmax(logits.double(), dim=1).numpy()

    def posterior(self, X: np.ndarray) -> OmegaPosterior:
        """``q(omega | X)`` of each trajectory (each bin's mass spread evenly over its cells)."""
        rep = self.config.n_cells // self.config.n_bins
        return OmegaPosterior(np.repeat(self.bin_probabilities(X) / rep, rep, axis=1))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Posterior mean of each trajectory."""
        return self.posterior(X).mean

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (state dict) and ``path.json`` (config, normalisation, info)."""
        if not self.fitted:
            raise RuntimeError("cannot save an unfitted NPE")
        return save_model(path, self.net, {
            "format": NPE_FORMAT, "version": NPE_VERSION, "config": asdict(self.config),
            "x_mean": self.x_mean.tolist(), "x_std": self.x_std.tolist(), "info": self.info})

    @classmethod
    def load(cls, path: str | Path) -> NPE:
        """Load a model written by :meth:`save`; errors name the file."""
        return load_standardised_model(cls, NPEConfig, path, NPE_FORMAT, NPE_VERSION)


def npe_config(n_steps: int | None = None, seed: int | None = None, **kw) -> NPEConfig:
    """An :class:`NPEConfig` with the trunk's ``n_steps`` and/or the seed overridden."""
    cfg = NPEConfig(**kw)
    if n_steps is not None:
        cfg = replace(cfg, trunk=replace(cfg.trunk, n_steps=int(n_steps)))
    return cfg if seed is None else replace(cfg, seed=int(seed))
