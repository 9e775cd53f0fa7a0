"""Algorithm 5 (the CNMP augmentation study of IRL-DANN), IRL-TM model selection, and the
IRL-TM vs IRL-DANN comparison of section 5.9.4, on the same test trajectories.

One repetition (seeded from ``(seed, repetition)``):

1. stratified 90/10 split of the simulated trajectories (per omega);
2. IRL-TM: templates from the training part, ``k`` chosen by cross-validation *within* the training
   part; test predictions for every ``k`` (Figure 14) and for the chosen ``k``;
3. one CNMP per omega trained on that omega's *training* trajectories only, generating
   ``max(K_grid)`` trajectories per omega;
4. for each ``K`` in ``K_grid``: IRL-DANN trained on the training trajectories plus the first ``K``
   generated trajectories of each omega (the generated ones are i.i.d., so this is a random choice
   of ``K``, nested across ``K``); test predictions.

Deviation from Algorithm 5 as printed (``for K: for trial: split``): the split and the CNMPs are
shared by all ``K`` inside a repetition (a paired design, 1/len(K_grid) of the CNMP cost). The
comparison uses, per repetition, IRL-TM with its chosen ``k`` and IRL-DANN with the ``K`` of lowest
mean test MSE over repetitions ("best K").
"""

from __future__ import annotations

import hashlib
import json
import pickle
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np
from scipy import stats

from comtraj import SimulationBank
from irl.cnmp import CNMPConfig, augment
from irl.dann import DANN, DANNConfig
from irl.data import holdout_mask, stratified_split
from irl.tm import TemplateMatcher, TMConfig
from plumbing import legacy_seeds
from plumbing.files import atomic_file, write_json_atomic
from plumbing.parallel import run_jobs, worker_init
from plumbing.seeding import SEEDING, SEEDINGS, derived_seed

THESIS_K_GRID = tuple(range(0, 501, 50))
#: how a repetition's test set is drawn (``StudyConfig.split``)
SPLITS = ("unit", "trial")


@dataclass(frozen=True)
class StudyConfig:
    """Settings of the whole evaluation (Algorithm 5 + IRL-TM + comparison)."""

    repetitions: int = 50
    K_grid: tuple[int, ...] = THESIS_K_GRID
    test_fraction: float = 0.1
    level: str = "trial"
    #: "unit": each omega's test units drawn apart (the thesis); "trial": whole trials held out
    #: (every omega of about ``test_fraction`` of the trials; docs/deviations.md)
    split: str = "unit"
    seed: int = 0
    tm: TMConfig = field(default_factory=TMConfig)
    cnmp: CNMPConfig = field(default_factory=CNMPConfig)
    dann: DANNConfig = field(default_factory=DANNConfig)

    def __post_init__(self) -> None:
        if self.repetitions < 1:
            raise ValueError(f"repetitions must be >= 1, got {self.repetitions}")
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {self.split!r}")
        if not self.K_grid or min(self.K_grid) < 0:
            raise ValueError(f"K_grid must be non-empty and >= 0, got {self.K_grid}")
        object.__setattr__(self, "K_grid", tuple(sorted(int(k) for k in self.K_grid)))

    def to_dict(self) -> dict:
        return asdict(self)


PRESETS: dict[str, StudyConfig] = {
    # The thesis: N = 50 repetitions, K in {0, 50, ..., 500}.
    "thesis": StudyConfig(),
    # A few minutes on 2 cores: 3 repetitions, 4 values of K, shorter training (called "fast"
    # before issue 28).
    "quick": StudyConfig(
        repetitions=3,
        K_grid=(0, 50, 200, 500),
        cnmp=CNMPConfig(n_steps=800),
        dann=DANNConfig(n_steps=1500),
    ),
    # Seconds: for tests and smoke runs only.
    "smoke": StudyConfig(
        repetitions=2,
        K_grid=(0, 20),
        tm=TMConfig(n_folds=3),
        cnmp=CNMPConfig(n_steps=60, hidden=32, batch_size=16),
        dann=DANNConfig(n_steps=150, hidden=32),
    ),
}


#: preset names from before issue 28, read as their new names
RENAMED_PRESETS = {"fast": "quick"}


def preset(name: str, **overrides) -> StudyConfig:
    """A preset with top-level fields overridden (``None`` values are ignored); a renamed one,
    ``fast``, is read as its new name."""
    name = RENAMED_PRESETS.get(name, name)
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {sorted(PRESETS)}")
    return replace(PRESETS[name], **{k: v for k, v in overrides.items() if v is not None})


def _seeds(seed: int, rep: int) -> tuple[np.random.Generator, int, int]:
    ss = np.random.SeedSequence([int(seed), int(rep)])
    a, b, c = ss.spawn(3)
    return np.random.default_rng(a), int(b.generate_state(1)[0]), int(c.generate_state(1)[0])


def trials_needed(cfg: StudyConfig) -> int:
    """The fewest trials ``split="trial"`` can hold out whole: one fold of
    :func:`irl.data.holdout_mask`'s ``round(1 / test_fraction)`` (with fewer groups than folds it
    would deal out single trajectories instead)."""
    return max(2, int(round(1 / cfg.test_fraction)))


def repetition_split(omega: np.ndarray, group: np.ndarray | None, cfg: StudyConfig,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A repetition's sorted ``(train, test)`` indices: per omega (``split="unit"``), or whole
    groups, the trials, held out (``split="trial"``; :func:`irl.data.holdout_mask`)."""
    if cfg.split == "unit":
        return stratified_split(omega, cfg.test_fraction, rng)
    n_trials = 0 if group is None else np.unique(group).size
    if n_trials < trials_needed(cfg):
        raise ValueError(f"split 'trial' needs the trial of every trajectory and at least "
                         f"{trials_needed(cfg)} trials at test fraction {cfg.test_fraction}, "
                         f"got {n_trials}")
    test = holdout_mask(omega, group, cfg.test_fraction, rng)
    return np.flatnonzero(~test), np.flatnonzero(test)


def run_repetition(X: np.ndarray, omega: np.ndarray, cfg: StudyConfig, rep: int,
                   group: np.ndarray | None = None) -> dict:
    """One repetition of the study (``group``: each trajectory's trial, for ``split="trial"``);
    returns plain arrays (picklable)."""
    from irl._torch import single_thread

    single_thread()
    t0 = time.perf_counter()
    rng, cnmp_seed, dann_seed = _seeds(cfg.seed, rep)
    tr, te = repetition_split(omega, group, cfg, rng)
    Xtr, wtr, Xte, wte = X[tr], omega[tr], X[te], omega[te]

    tm = TemplateMatcher(replace(cfg.tm, seed=int(rng.integers(2**31)))).fit(Xtr, wtr)
    tm_grid = tm.predict_k_grid(Xte)
    tm_pred = tm.predict(Xte)
    t_tm = time.perf_counter() - t0

    n_gen = max(cfg.K_grid)
    Xg, wg, models = augment(Xtr, wtr, n_gen, cfg.cnmp, seed=cnmp_seed)
    t_cnmp = time.perf_counter() - t0 - t_tm

    dann_pred = np.zeros((len(cfg.K_grid), te.size))
    om = np.unique(wtr)
    by_w = {w: np.flatnonzero(wg == w) for w in om}
    for j, K in enumerate(cfg.K_grid):
        sel = np.concatenate([by_w[w][:K] for w in om]) if K else np.zeros(0, dtype=int)
        Xk = np.concatenate([Xtr, Xg[sel]])
        wk = np.concatenate([wtr, wg[sel]])
        model = DANN(replace(cfg.dann, n_points=X.shape[1], seed=dann_seed)).fit(Xk, wk)
        dann_pred[j] = model.predict(Xte)
    t_dann = time.perf_counter() - t0 - t_tm - t_cnmp

    out = {
        "rep": rep,
        "test_index": te,
        "omega_true": wte,
        "tm_pred_grid": tm_grid,
        "tm_cv_mse": tm.cv_mse_,
        "tm_k": tm.k_,
        "tm_pred": tm_pred,
        "dann_pred": dann_pred,
        "baseline_pred": np.full(te.size, wtr.mean()),
        "time_s": {"tm": t_tm, "cnmp": t_cnmp, "dann": t_dann},
    }
    if rep == 0:  # CNMP validation material (Figures 16 and 23)
        out["cnmp_validation"] = {
            float(w): {
                "inputs": Xtr[wtr == w],
                "generated": Xg[wg == w][: min(n_gen, 200)],
                "middle_index": m.middle_range()[0] if n_gen else None,
            }
            for w, m in models.items()
        }
    return out


@dataclass(eq=False)
class StudyResult:
    """Aggregated results of :func:`run_study` (arrays; see :meth:`metrics`)."""

    config: StudyConfig
    data: SimulationBank
    reps: list[dict]

    # ---- IRL-TM -------------------------------------------------------------------------
    @property
    def k_grid(self) -> np.ndarray:
        return np.asarray(self.config.tm.k_grid, dtype=np.float64)

    def tm_test_mse_per_k(self) -> np.ndarray:
        """(repetitions, n_k) test MSE of IRL-TM for every k."""
        return np.stack([((r["tm_pred_grid"] - r["omega_true"]) ** 2).mean(1) for r in self.reps])

    def tm_cv_mse_per_k(self) -> np.ndarray:
        return np.stack([r["tm_cv_mse"] for r in self.reps])

    def tm_mse(self) -> np.ndarray:
        """(repetitions,) test MSE of IRL-TM with the k chosen in each repetition."""
        return np.asarray([((r["tm_pred"] - r["omega_true"]) ** 2).mean() for r in self.reps])

    # ---- IRL-DANN -----------------------------------------------------------------------
    def dann_mse_per_K(self) -> np.ndarray:
        """(repetitions, n_K) test MSE of IRL-DANN for every K."""
        return np.stack([((r["dann_pred"] - r["omega_true"]) ** 2).mean(1) for r in self.reps])

    @property
    def best_K_index(self) -> int:
        return int(np.argmin(self.dann_mse_per_K().mean(0)))

    @property
    def best_K(self) -> int:
        return int(self.config.K_grid[self.best_K_index])

    def dann_mse(self) -> np.ndarray:
        return self.dann_mse_per_K()[:, self.best_K_index]

    # ---- pooled test predictions ----------------------------------------------------------
    def pooled(self) -> dict[str, np.ndarray]:
        """Test predictions of all repetitions, concatenated (DANN at the best K)."""
        j = self.best_K_index
        return {
            "rep": np.concatenate([np.full(r["omega_true"].size, r["rep"]) for r in self.reps]),
            "test_index": np.concatenate([r["test_index"] for r in self.reps]),
            "omega_true": np.concatenate([r["omega_true"] for r in self.reps]),
            "tm": np.concatenate([r["tm_pred"] for r in self.reps]),
            "dann": np.concatenate([r["dann_pred"][j] for r in self.reps]),
            "baseline": np.concatenate([r["baseline_pred"] for r in self.reps]),
        }

    def per_omega(self) -> dict[str, np.ndarray]:
        """Per-omega MSE and SEM of the squared errors, both methods (Figure 19)."""
        p = self.pooled()
        om = np.unique(p["omega_true"])
        out: dict[str, np.ndarray] = {"omega": om, "n": np.zeros(om.size, dtype=int)}
        for m in ("tm", "dann"):
            se = (p[m] - p["omega_true"]) ** 2
            out[f"{m}_mse"] = np.asarray([se[p["omega_true"] == w].mean() for w in om])
            out[f"{m}_sem"] = np.asarray([stats.sem(se[p["omega_true"] == w]) if
                                          (p["omega_true"] == w).sum() > 1 else 0.0 for w in om])
        out["n"] = np.asarray([(p["omega_true"] == w).sum() for w in om])
        return out

    def welch(self) -> dict[str, dict[str, float]]:
        """Welch's unequal-variance t-test, IRL-TM vs IRL-DANN, on (a) the squared errors of all
        test trajectories pooled over repetitions, and (b) the per-repetition test MSEs."""
        p = self.pooled()
        a = (p["tm"] - p["omega_true"]) ** 2
        b = (p["dann"] - p["omega_true"]) ** 2
        out = {"squared_errors": _welch(a, b)}
        out["repetition_mse"] = _welch(self.tm_mse(), self.dann_mse())
        return out

    def timings(self) -> dict[str, float]:
        keys = self.reps[0]["time_s"].keys()
        return {k: float(np.mean([r["time_s"][k] for r in self.reps])) for k in keys}

    def metrics(self) -> dict:
        """Everything for ``metrics.json`` (JSON-able)."""
        tmk, dk = self.tm_test_mse_per_k(), self.dann_mse_per_K()
        p = self.pooled()
        ks = [r["tm_k"] for r in self.reps]
        vals, counts = np.unique(ks, return_counts=True)
        return {
            "n_trajectories": len(self.data),
            "n_points": self.data.n_points,
            "omegas": self.data.omegas.tolist(),
            "repetitions": len(self.reps),
            "tm": {
                "k_grid": self.k_grid.tolist(),
                "test_mse_mean_per_k": tmk.mean(0).tolist(),
                "test_mse_std_per_k": tmk.std(0).tolist(),
                "cv_mse_mean_per_k": self.tm_cv_mse_per_k().mean(0).tolist(),
                "chosen_k_per_repetition": [float(k) for k in ks],
                "chosen_k": float(vals[np.argmax(counts)]),
                "mse_mean": float(self.tm_mse().mean()),
                "mse_std": float(self.tm_mse().std()),
            },
            "dann": {
                "K_grid": list(self.config.K_grid),
                "mse_mean_per_K": dk.mean(0).tolist(),
                "mse_std_per_K": dk.std(0).tolist(),
                "best_K": self.best_K,
                "mse_mean": float(self.dann_mse().mean()),
                "mse_std": float(self.dann_mse().std()),
            },
            "baseline_mean_predictor_mse": float(((p["baseline"] - p["omega_true"]) ** 2).mean()),
            "per_omega": {k: v.tolist() for k, v in self.per_omega().items()},
            "welch": self.welch(),
            "mean_time_per_repetition_s": self.timings(),
        }


def _welch(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    if a.size < 2 or b.size < 2:
        return {"t": float("nan"), "df": float("nan"), "p": float("nan"), "n_a": int(a.size),
                "n_b": int(b.size)}
    r = stats.ttest_ind(a, b, equal_var=False)
    return {"t": float(r.statistic), "df": float(r.df), "p": float(r.pvalue),
            "n_a": int(a.size), "n_b": int(b.size)}


def _study_key(data: SimulationBank, config: StudyConfig) -> dict:
    """What a saved repetition depends on: the config and a digest of the data (the groups
    count only where the split holds them out)."""
    digest = hashlib.sha256(np.ascontiguousarray(data.X, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(data.omega, dtype=np.float64).tobytes())
    if config.split == "trial" and data.group is not None:
        digest.update(np.ascontiguousarray(data.group, dtype=np.int64).tobytes())
    return json.loads(json.dumps({"config": config.to_dict(), "data": digest.hexdigest()}))


def _saved_repetitions(folder: Path, key: dict) -> dict[int, dict]:
    """The repetitions already in ``folder`` for this key (none when the key differs)."""
    key_file = folder / "key.json"
    if not (key_file.is_file() and json.loads(key_file.read_text()) == key):
        return {}
    reps = {}
    for f in sorted(folder.glob("rep-*.pkl")):
        with open(f, "rb") as fh:
            rep = pickle.load(fh)  # written by this function's caller into its own folder
        reps[int(rep["rep"])] = rep
    return reps


def run_study(
    data: SimulationBank,
    config: StudyConfig,
    *,
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
    checkpoint: Path | None = None,
) -> StudyResult:
    """Run all repetitions (in ``workers`` processes, one torch thread each). With
    ``checkpoint`` (a folder) each finished repetition is saved there at once, and a re-run with
    the same data and config runs only the missing ones."""
    X, om = data.X, data.omega
    if np.unique(om).size < 2:
        raise ValueError("the study needs at least two distinct omegas")
    say = progress or (lambda s: None)
    done: dict[int, dict] = {}
    if checkpoint is not None:
        checkpoint = Path(checkpoint)
        key = _study_key(data, config)
        done = _saved_repetitions(checkpoint, key)
        if not done:
            shutil.rmtree(checkpoint, ignore_errors=True)
            checkpoint.mkdir(parents=True)
            write_json_atomic(checkpoint / "key.json", key)
        elif len(done) < config.repetitions:
            say(f"resuming: {len(done)} of {config.repetitions} repetitions in {checkpoint}")
    todo = [r for r in range(config.repetitions) if r not in done]
    jobs = run_jobs(partial(run_repetition, X, om, config, group=data.group), todo,
                    workers=workers, initializer=worker_init, in_process=workers <= 1)
    for _, rep in jobs:
        if isinstance(rep, BaseException):
            raise rep
        if checkpoint is not None:
            with atomic_file(checkpoint / f"rep-{rep['rep']:04d}.pkl", "wb") as fh:
                pickle.dump(rep, fh)
        done[int(rep["rep"])] = rep
        say(f"repetition {len(done)}/{config.repetitions} done")
    reps = [done[r] for r in range(config.repetitions)]
    return StudyResult(config, data, reps)


#: the key of :func:`train_final_dann`'s CNMP seed: ``child_seed(seed, AUGMENT_KEY)``
AUGMENT_KEY = 1


def train_final_dann(
    data: SimulationBank, config: StudyConfig, K: int, *, seed: int | None = None,
    seeding: str = SEEDING,
) -> DANN:
    """IRL-DANN trained on *all* trajectories plus ``K`` CNMP trajectories per omega (for
    evaluating new subjects without retraining). The DANN is seeded with ``seed`` (default the
    config's), the CNMPs with ``child_seed(seed, AUGMENT_KEY)`` (``seeding="legacy"``:
    :func:`plumbing.legacy_seeds.irl_seed`); the model's ``info`` records
    ``seeding``."""
    from irl._torch import single_thread

    single_thread()
    s = config.seed if seed is None else seed
    if seeding not in SEEDINGS:
        raise ValueError(f"seeding: unknown scheme {seeding!r}")
    cnmp_seed = derived_seed({"augment": AUGMENT_KEY}, legacy_seeds.irl_seed, "augment", s,
                             seeding=seeding)
    Xg, wg, _ = augment(data.X, data.omega, K, config.cnmp, seed=cnmp_seed)
    X = np.concatenate([data.X, Xg])
    w = np.concatenate([data.omega, wg])
    model = DANN(replace(config.dann, n_points=data.n_points, seed=s),
                 info={"K": int(K), "n_simulated": len(data), "n_cnmp": int(wg.size),
                       "seeding": seeding})
    return model.fit(X, w)
