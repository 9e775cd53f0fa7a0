"""Parameter recovery: does each method recover omega from simulations at omegas it never saw?

Inputs: a training bank (any omegas; a continuous bank, omega ~ U(0, 1), is what the posterior
methods are designed for) and a test bank of simulations at omegas off the training grid (e.g.
0.05, 0.15, ..., 0.95, several trajectories each). Every method is fitted once on the whole
training bank (or, with ``calibration_folds=0``, on the bank less a held-out share ``holdout``
of whole groups):

* ``tm``: IRL-TM point estimate (:class:`irl.tm.TemplateMatcher`; templates and ``k`` from the
  simulations' nearest template-grid omegas, as the kernel posterior);
* ``kernel``: IRL-TM kernel posterior (:class:`irl.posterior.KernelPosterior`);
* ``dann``: IRL-DANN point estimate trained on the bank (no CNMP augmentation: CNMPs are per
  grid omega, and a bank gives as many simulations as wanted), its weight decay chosen by
  cross-validation on the fitted simulations (``RecoveryConfig.dann_weight_decays``);
* ``npe``: the neural posterior estimator (:class:`irl.posterior.NPE`);
* ``tm_time``, ``kernel_time``, ``dann_time``, ``npe_time``: the same given the rise's timing
  as well, the path with ``duration_weight * log(rise duration)`` appended (banks that record
  durations only;
  the duration is measured by :func:`comtraj.rise_duration`, the rule used for recorded data).

On the test bank: estimate (posterior mean for posterior methods) vs truth, R^2, bias, RMSE,
per true omega bias / RMSE / mean 90 % interval width / coverage, and confusion matrices of true
omega vs the estimate rounded to the nearest test omega. The method-free identifiability view:
for every pair of test omegas, the leave-one-out 1-nearest-neighbour (eq-15) accuracy of telling
their trajectories apart (0.5 = indistinguishable, 1 = always told apart).

Calibration (:mod:`irl.calibration`) runs on training simulations, whose omegas come from the
training prior, not on the test bank (fixed omegas are not draws from the prior, so SBC does not
apply there; per-omega test coverage is reported instead): by default on every one of them,
cross-fitted (``calibration_folds`` folds of whole groups; each fold's posteriors from the
method fitted on the other folds), so that a coverage is judged on the whole bank rather than
on a fifth of it; with ``calibration_folds=0`` on the held-out share. It is skipped, with a
note, when the training bank is a grid (at most ``KernelConfig.max_nodes`` distinct omegas).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from comtraj import SimulationBank, pairwise_similarity
from irl.calibration import CalibrationResult, calibrate, check_coverage
from irl.dann import DANN, WEIGHT_DECAY_GRID, DANNConfig, weight_decay_by_cv
from irl.data import group_folds, holdout_mask
from irl.posterior import (
    NPE,
    KernelConfig,
    KernelPosterior,
    NPEConfig,
    OmegaPosterior,
    nearest_node,
)
from irl.tm import TemplateMatcher, TMConfig
from plumbing.files import write_json_atomic, write_rows

METHODS = {"tm": "IRL-TM", "kernel": "IRL-TM kernel posterior", "dann": "IRL-DANN",
           "npe": "NPE", "tm_time": "IRL-TM (path + duration)",
           "kernel_time": "IRL-TM kernel posterior (path + duration)",
           "dann_time": "IRL-DANN (path + duration)", "npe_time": "NPE (path + duration)"}
POSTERIOR_METHODS = ("kernel", "npe", "kernel_time", "npe_time")
# beyond the thesis: the methods also given log(rise duration), when both banks record durations
NEEDS_DURATION = ("tm_time", "kernel_time", "dann_time", "npe_time")
SYNTHETIC_BANNER = "*** SYNTHETIC banks (irl.synthetic): results demonstrate the code only ***"


@dataclass(frozen=True)
class RecoveryConfig:
    """Settings of the recovery study (estimator configs, held-out share, seeds)."""

    methods: tuple[str, ...] = tuple(METHODS)
    #: folds of the cross-fitted calibration (every method then fitted on the whole training
    #: bank); 0: calibrate on a held-out share ``holdout``, fitting on the rest
    calibration_folds: int = 5
    holdout: float = 0.2
    level: float = 0.9
    n_sbc_samples: int = 99
    tol: float = 0.05
    seed: int = 0
    tm: TMConfig = field(default_factory=TMConfig)
    kernel: KernelConfig = field(default_factory=KernelConfig)
    dann: DANNConfig = field(default_factory=lambda: DANNConfig(n_steps=1500))
    npe: NPEConfig = field(default_factory=NPEConfig)
    #: IRL-DANN's weight decay, chosen from these by 5-fold CV on the fitted simulations
    #: (:func:`irl.dann.weight_decay_by_cv`; empty: ``dann.weight_decay`` as given)
    dann_weight_decays: tuple[float, ...] = WEIGHT_DECAY_GRID
    #: scale of the appended log-duration: with IRL-TM's mean eq-15 distance, a 1 % longer
    #: rise then weighs as much as a shift of the whole path by 0.6 % of the rise (the neural
    #: methods standardise their inputs, so it does not matter to them)
    duration_weight: float = 60.0

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods:
            raise ValueError(f"unknown methods {bad}; choose from {sorted(METHODS)}")
        if not 0 < self.holdout < 0.5 or not 0 < self.level < 1:
            raise ValueError(f"invalid RecoveryConfig {self}")
        if self.calibration_folds == 1 or self.calibration_folds < 0:
            raise ValueError(f"calibration_folds must be 0 or >= 2, got "
                             f"{self.calibration_folds}")
        if self.n_sbc_samples < 9 or (self.n_sbc_samples + 1) % 10:
            raise ValueError(f"n_sbc_samples + 1 must be a positive multiple of 10 (10 rank "
                             f"bins), got {self.n_sbc_samples}")

    def to_dict(self) -> dict:
        return asdict(self)


PRESETS: dict[str, RecoveryConfig] = {
    # the budget of the recorded results (called "fast" before issue 28)
    "quick": RecoveryConfig(),
    # the quick preset without the choices made for small banks: IRL-DANN unregularised, the
    # NPE's head always 40 bins, calibration on a held-out fifth that is not fitted (to
    # measure what those choices do, side by side)
    "plain": RecoveryConfig(dann_weight_decays=(), npe=NPEConfig(bin_options=()),
                            calibration_folds=0),
    "smoke": RecoveryConfig(
        n_sbc_samples=19,
        dann_weight_decays=(0.0, 1e-2),
        dann=DANNConfig(n_steps=150, hidden=32),
        npe=NPEConfig(trunk=DANNConfig(n_steps=300, hidden=32), eval_every=25, patience=4),
    ),
}

#: preset names from before issue 28, read as their new names
RENAMED_PRESETS = {"fast": "quick"}


def recovery_preset(name: str) -> RecoveryConfig:
    """The preset ``name`` (a renamed one, ``fast``, read as its new name)."""
    name = RENAMED_PRESETS.get(name, name)
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")
    return PRESETS[name]


@dataclass(eq=False)
class RecoveryResult:
    """Everything :func:`run_recovery` measured (see :meth:`metrics` for the JSON form)."""

    config: RecoveryConfig
    test_omega: np.ndarray
    test_group: np.ndarray | None
    estimates: dict[str, dict[str, np.ndarray]]
    calibration: dict[str, CalibrationResult]
    calibration_note: str
    fitted: dict[str, dict]
    n_fit: int
    n_holdout: int
    synthetic: bool
    banks_meta: dict
    wall_s: dict[str, float]
    distinguishability: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def omegas(self) -> np.ndarray:
        return np.unique(self.test_omega)

    def summary(self) -> dict[str, dict]:
        """Per method: R^2, bias, MAE, RMSE, mean interval width, coverages (test and
        held-out)."""
        t = self.test_omega
        out = {}
        for m, e in self.estimates.items():
            err = e["mean"] - t
            spread = np.sum((t - t.mean()) ** 2)  # zero for one subject: R^2 undefined
            r2 = 1 - np.sum(err**2) / spread if spread > 0 else float("nan")
            row = {"name": METHODS[m], "r2": float(r2),
                   "bias": float(err.mean()), "mae": float(np.mean(np.abs(err))),
                   "rmse": float(np.sqrt(np.mean(err**2))), "mean_width90": float("nan"),
                   "test_coverage90": float("nan"), "coverage50": float("nan"),
                   "coverage90": float("nan")}
            if "lo" in e:
                row["mean_width90"] = float(np.mean(e["hi"] - e["lo"]))
                row["test_coverage90"] = float(np.mean((t >= e["lo"]) & (t <= e["hi"])))
            if m in self.calibration:
                c = self.calibration[m]
                row.update(coverage50=c.coverage_at(0.5), coverage90=c.coverage_at(0.9),
                           calibrated=check_coverage(c), sbc_chi2_p=c.rank_chi2_p,
                           pit_ks_p=c.pit_ks_p)
            out[m] = row
        return out

    def per_omega(self) -> list[dict]:
        """One row per (method, true test omega)."""
        rows = []
        for m, e in self.estimates.items():
            for w in self.omegas:
                s = self.test_omega == w
                err = e["mean"][s] - w
                r = {"method": METHODS[m], "omega_true": float(w), "n": int(s.sum()),
                     "mean_estimate": float(e["mean"][s].mean()), "bias": float(err.mean()),
                     "rmse": float(np.sqrt(np.mean(err**2))), "mean_width90": float("nan"),
                     "coverage90": float("nan")}
                if "lo" in e:
                    r["mean_width90"] = float(np.mean(e["hi"][s] - e["lo"][s]))
                    r["coverage90"] = float(np.mean((e["lo"][s] <= w) & (w <= e["hi"][s])))
                rows.append(r)
        return rows

    def confusion(self, method: str) -> np.ndarray:
        """Rows: true test omega; columns: estimate rounded to the nearest test omega; rows sum
        to 1."""
        om = self.omegas
        est = nearest_node(self.estimates[method]["mean"], om)
        M = np.zeros((om.size, om.size))
        for i, w in enumerate(om):
            s = self.test_omega == w
            M[i] = [(est[s] == v).mean() for v in om]
        return M

    def metrics(self) -> dict:
        """JSON-able record: config, summary, per-omega table, calibration, identifiability."""
        return {
            "synthetic": self.synthetic, "config": self.config.to_dict(),
            "n_fit": self.n_fit, "n_holdout": self.n_holdout, "n_test": int(self.test_omega.size),
            "test_omegas": self.omegas, "summary": self.summary(), "per_omega": self.per_omega(),
            "calibration_on": None if not self.calibration else (
                f"every training rise (one observation of each), "
                f"{self.config.calibration_folds}-fold cross-fitted"
                if self.config.calibration_folds else "held-out share of the training bank"),
            "calibration_note": self.calibration_note,
            "calibration": {m: c.to_dict() for m, c in self.calibration.items()},
            "confusion": {m: self.confusion(m) for m in self.estimates},
            "distinguishability": self.distinguishability, "fitted": self.fitted,
            "banks_meta": self.banks_meta, "wall_s": self.wall_s,
        }


def is_grid_bank(bank: SimulationBank, max_nodes: int) -> bool:
    """Whether the bank's omegas lie on a grid (at most ``max_nodes`` distinct values)."""
    return np.unique(bank.omega).size <= max_nodes


def distinguishability(X: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(omegas, A)``: ``A[i, j]`` = leave-one-out 1-NN accuracy (eq-15 distance) of telling
    trajectories of ``omegas[i]`` from those of ``omegas[j]``; 0.5 on the diagonal."""
    om = np.unique(omega)
    D = pairwise_similarity(X, X, reduction="mean")
    np.fill_diagonal(D, np.inf)
    A = np.full((om.size, om.size), 0.5)
    for i in range(om.size):
        for j in range(i + 1, om.size):
            idx = np.flatnonzero((omega == om[i]) | (omega == om[j]))
            sub = D[np.ix_(idx, idx)]
            nn = idx[np.argmin(sub, axis=1)]
            A[i, j] = A[j, i] = float(np.mean(omega[nn] == omega[idx]))
    return om, A


def run_recovery(train: SimulationBank, test: SimulationBank,
                 config: RecoveryConfig | None = None, *, log=lambda s: None) -> RecoveryResult:
    """Fit every method on the training bank (less the held-out share) and measure recovery."""
    from irl._torch import single_thread

    single_thread()
    cfg = config or RecoveryConfig()
    if train.n_points != test.n_points:
        raise ValueError(f"banks differ in n_points: train {train.n_points}, test "
                         f"{test.n_points}")
    if cfg.calibration_folds:  # fitted on all, calibrated on all, cross-fitted
        fold = group_folds(train.omega, train.group, cfg.calibration_folds,
                           np.random.default_rng(cfg.seed))
        fit = hold = train
    else:
        held = holdout_mask(train.omega, train.group, cfg.holdout,
                            np.random.default_rng(cfg.seed))
        fit, hold = train.take(~held), train.take(held)
    grid = is_grid_bank(train, cfg.kernel.max_nodes)
    note = ("training bank omegas lie on a grid (a discrete prior): SBC and coverage need "
            "held-out omegas from a continuous prior; calibration skipped" if grid else "")
    estimates: dict[str, dict[str, np.ndarray]] = {}
    calib: dict[str, CalibrationResult] = {}
    fitted: dict[str, dict] = {}
    wall: dict[str, float] = {}
    timed = train.duration is not None and test.duration is not None
    for m in cfg.methods:
        if m in NEEDS_DURATION and not timed:
            log(f"{METHODS[m]}: skipped (the banks record no rise durations)")
            continue
        t0 = time.perf_counter()
        log(f"{METHODS[m]}: fitting on {len(fit)} simulations ...")
        f_, h_, t_ = ((b.with_duration_feature(cfg.duration_weight) for b in (fit, hold, test))
                      if m in NEEDS_DURATION else (fit, hold, test))
        if m in POSTERIOR_METHODS:
            def estimator(m=m, n_points=f_.n_points):
                if m in ("kernel", "kernel_time"):
                    return KernelPosterior(replace(cfg.kernel, seed=cfg.seed))
                return NPE(replace(cfg.npe, seed=cfg.seed,
                                   trunk=replace(cfg.npe.trunk, n_points=n_points)))

            est = estimator().fit(f_)
            fitted[m] = est.info() if isinstance(est, KernelPosterior) else dict(est.info)
            post = est.posterior(t_.X)
            lo, hi = post.interval(cfg.level)
            estimates[m] = {"mean": post.mean, "map": post.map, "lo": lo, "hi": hi}
            if not grid:
                if cfg.calibration_folds:
                    held_post = _cross_fitted(estimator, f_, fold)
                else:
                    held_post = est.posterior(h_.X)
                # the rank tests need independent draws: one observation of each rise
                first = first_of_groups(hold.group, len(hold))
                calib[m] = calibrate(held_post[first], hold.omega[first], method=METHODS[m],
                                     n_samples=cfg.n_sbc_samples, tol=cfg.tol,
                                     rng=np.random.default_rng(cfg.seed + 1))
        elif m in ("tm", "tm_time"):
            kp = KernelPosterior(cfg.kernel)
            labels = nearest_node(fit.omega, kp.grid_for(fit.omega))
            tm = TemplateMatcher(replace(cfg.tm, seed=cfg.seed)).fit(f_.X, labels)
            estimates[m] = {"mean": tm.predict(t_.X)}
            fitted[m] = {"k": tm.k_, "templates": tm.template_omegas_, "cv_mse": tm.cv_mse_}
        else:
            dcfg, cv = replace(cfg.dann, n_points=f_.n_points, seed=cfg.seed), {}
            if cfg.dann_weight_decays:
                wd, mse = weight_decay_by_cv(f_.X, f_.omega, f_.group, dcfg,
                                             cfg.dann_weight_decays)
                dcfg, cv = replace(dcfg, weight_decay=wd), {"cv_mse_by_weight_decay": dict(
                    zip(map(str, cfg.dann_weight_decays), mse))}
            dn = DANN(dcfg).fit(f_.X, f_.omega)
            estimates[m] = {"mean": dn.predict(t_.X)}
            fitted[m] = {"n_train": len(fit), "config": asdict(dn.config), **cv}
        wall[m] = time.perf_counter() - t0
    _, A = distinguishability(test.X, test.omega)
    return RecoveryResult(
        cfg, test.omega, test.group, estimates, calib, note, fitted, len(fit), len(hold),
        train.synthetic or test.synthetic, {"train": train.meta, "test": test.meta}, wall, A)


def first_of_groups(group: np.ndarray | None, n: int) -> np.ndarray:
    """Row indices of the first row of each group (all ``n`` rows without groups): a bank that
    observes each rise several times calibrates on one observation of each."""
    if group is None:
        return np.arange(n)
    return np.sort(np.unique(group, return_index=True)[1])


def _cross_fitted(estimator, bank: SimulationBank, fold: np.ndarray) -> OmegaPosterior:
    """Each simulation's posterior from ``estimator()`` fitted on the folds without it."""
    mass = None
    for k in np.unique(fold):
        out = fold == k
        post = estimator().fit(bank.take(~out)).posterior(bank.X[out])
        mass = np.zeros((len(bank), post.mass.shape[1])) if mass is None else mass
        mass[out] = post.mass
    return OmegaPosterior(mass)


def summary_table(result: RecoveryResult) -> str:
    """The printed summary: one line per method."""
    lines = [SYNTHETIC_BANNER] if result.synthetic else []
    k = result.config.calibration_folds
    calibrated = (f"all calibrated, {k}-fold cross-fitted" if k else
                  f"{result.n_holdout} held out for calibration")
    lines += [f"training simulations: {result.n_fit} fitted, {calibrated}; test: "
              f"{result.test_omega.size} at omegas "
              + ", ".join(f"{w:g}" for w in result.omegas), "",
              f"{'method':<26}{'R^2':>7}{'bias':>8}{'MAE':>7}{'RMSE':>7}{'width90':>9}{'cov50':>7}"
              f"{'cov90':>7}{'test cov90':>11}"]

    def f(v, spec):
        return "-" if v is None or np.isnan(v) else format(v, spec)

    for r in result.summary().values():
        lines.append(f"{r['name']:<26}{f(r['r2'], '.3f'):>7}{r['bias']:>+8.3f}{r['mae']:>7.3f}"
                     f"{r['rmse']:>7.3f}"
                     f"{f(r['mean_width90'], '.3f'):>9}{f(r['coverage50'], '.3f'):>7}"
                     f"{f(r['coverage90'], '.3f'):>7}{f(r['test_coverage90'], '.3f'):>11}")
    lines.append("")
    lines.append("cov50/cov90: coverage of the central 50/90 % intervals on training simulations "
                 "(prior draws) their posterior was not fitted on; test cov90: on the test bank")
    if result.calibration_note:
        lines.append("note: " + result.calibration_note)
    for m, c in result.calibration.items():
        ok = check_coverage(c)
        lines.append(f"{METHODS[m]}: SBC chi2 p={c.rank_chi2_p:.3g}, PIT KS p={c.pit_ks_p:.3g}, "
                     "within ±5 points: " + ", ".join(f"{int(100 * a)} % {'yes' if v else 'NO'}"
                                                     for a, v in ok.items()))
    return "\n".join(lines)


def write_recovery_outputs(result: RecoveryResult, out: str | Path) -> dict[str, Path]:
    """``recovery.json``, ``recovery_per_omega.csv``, ``recovery_predictions.csv`` and the
    figures (recovery, confusion, distinguishability, calibration) in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    label = "SYNTHETIC" if result.synthetic else "simulated"
    paths = {}
    rows = [{"data": label, **r} for r in result.per_omega()]
    paths["per_omega"] = write_rows(out / "recovery_per_omega.csv", rows, float_format="{:.6f}")
    pred = []
    for m, e in result.estimates.items():
        for i, w in enumerate(result.test_omega):
            pred.append({"data": label, "method": METHODS[m], "index": i,
                         "group": "" if result.test_group is None else int(result.test_group[i]),
                         "omega_true": float(w), "estimate": float(e["mean"][i]),
                         "ci90_low": float(e["lo"][i]) if "lo" in e else "",
                         "ci90_high": float(e["hi"][i]) if "hi" in e else ""})
    paths["predictions"] = write_rows(out / "recovery_predictions.csv", pred, float_format="{:.6f}")
    paths.update(_figures(result, out))
    m = result.metrics()
    m["figures"] = {k: p.name for k, p in paths.items() if p.suffix == ".png"}
    paths["json"] = write_json_atomic(out / "recovery.json", m, sort_keys=False,
                                      str_fallback=True)
    return paths


def _figures(result: RecoveryResult, out: Path) -> dict[str, Path]:
    from irl import plots

    syn = result.synthetic
    ms = list(result.estimates)
    summary = result.summary()
    figs = {
        "recovery": plots.recovery_estimates(
            result.test_omega, [result.estimates[m] for m in ms],
            [f"{METHODS[m]} (R²={summary[m]['r2']:.2f})" for m in ms], out / "recovery.png",
            synthetic=syn),
        "confusion": plots.confusion(result.omegas, [result.confusion(m) for m in ms],
                                     [METHODS[m] for m in ms], out / "confusion.png",
                                     synthetic=syn),
        "distinguishability": plots.distinguishability(
            result.omegas, result.distinguishability, out / "distinguishability.png",
            synthetic=syn),
    }
    if result.calibration:
        figs["calibration"] = plots.calibration(list(result.calibration.values()),
                                                out / "calibration.png", synthetic=syn)
    return figs
