"""Omega estimates for recorded (or demo) subjects from COM CSV files (thesis section 5.9.5).

For each CSV file (schema: :mod:`comtraj.csvio`) every trial is preprocessed as in section 5.5
and its omega estimated with the chosen methods; per subject the estimates are summarised as mean
and sample std (ddof=1; 0 for one trial) over trials. Bad files are reported (one line each,
naming file, row/column and problem) and skipped; the others are still processed.

Beyond the thesis, every trial also gets, per method, a posterior over omega from the method's
distributional version (IRL-TM: :class:`irl.posterior.KernelPosterior`; IRL-DANN:
:class:`irl.posterior.NPE`) with its mean and 90 % credible interval, and a misspecification
test (:mod:`irl.misspecification`) against a bank of simulations (``--bank``, or the template
dataset's top-k episodes). **Rule for flagged trials**: a trial whose p-value is below alpha is
listed with its estimates and ``flagged=True`` but is left out of every subject summary (point
mean/std and the subject posterior); the summary says how many trials were flagged, and a
subject whose trials are all flagged has no omega (NaN, "all flagged" in the table). The subject
posterior is the product of its unflagged trials' posteriors (trials independent given omega,
uniform prior; :meth:`irl.posterior.OmegaPosterior.combine`).

Outputs in ``out``: ``omega_estimates.csv`` (subject, n_trials, method, omega_mean, omega_std,
n_flagged, posterior_mean, ci90_low, ci90_high[, omega_true]), ``omega_per_trial.csv`` (+ the
trial posterior, misspec_stat, misspec_p, flagged), ``omega_table.md`` (like Table 4), and
``human_<method>.png`` (each subject's trajectories over the template of its estimate, Figures 22
and 26). Without ``--model`` an IRL-DANN is trained on all templates (+ CNMP augmentation) and
saved as ``out/irl_dann.pt`` for reuse; without ``--npe`` the NPE is trained on the bank and
saved as ``out/npe.pt``.
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from comtraj import (
    DatasetError,
    SimulationBank,
    TemplateDataset,
    TrajectoryError,
    load_bank,
    load_dataset,
    read_csv,
    resample_x_of_y,
    rise_duration,
)
from irl import plots
from irl.dann import DANN, WEIGHT_DECAY_GRID, weight_decay_by_cv
from irl.misspecification import MisspecConfig, MisspecificationTest
from irl.posterior import NPE, KernelPosterior, NPEConfig, OmegaPosterior
from irl.study import StudyConfig, preset, train_final_dann
from irl.tm import TemplateMatcher
from plumbing.files import write_rows

METHOD_NAMES = {"tm": "IRL-TM", "dann": "IRL-DANN"}


class FatalError(RuntimeError):
    """A problem that stops the whole evaluation (templates or model unusable)."""


@dataclass
class HumanResult:
    """What :func:`evaluate_subjects` did."""

    failed: list[str] = field(default_factory=list)  # one message per bad file
    per_trial: list[dict] = field(default_factory=list)
    per_subject: list[dict] = field(default_factory=list)
    outputs: dict[str, Path] = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        return 1 if self.failed or not self.per_trial else 0


#: the tables a folder of subject files may hold beside the trials: the known omegas and the
#: subjects' bodies (``squatsim irl human --subjects``)
TABLE_FILES = ("truth.csv", "subjects.csv")


def trial_files(folder: str | Path) -> list[Path]:
    """The trial CSVs of a folder of subjects, sorted: every CSV but its tables."""
    return sorted((p for p in Path(folder).glob("*.csv") if p.name not in TABLE_FILES), key=str)


def read_truth(path: str | Path) -> dict[str, float]:
    """``subject,omega`` CSV of known true omegas (demo subjects)."""
    out = {}
    with Path(path).open(newline="") as fh:
        for i, row in enumerate(csv.DictReader(fh), start=2):
            try:
                out[row["subject"].strip()] = float(row["omega"])
            except (KeyError, TypeError, ValueError):
                raise FatalError(f"{path}: row {i}: need columns subject, omega") from None
    return out


def evaluate_subjects(
    files: Sequence[str | Path],
    templates_dir: str | Path,
    out: str | Path,
    *,
    model_path: str | Path | None = None,
    methods: Sequence[str] = ("tm", "dann"),
    units: str = "m",
    forward_sign: int = 1,
    truth: dict[str, float] | None = None,
    augment_K: int = 100,
    config: StudyConfig | None = None,
    seed: int = 0,
    bank_path: str | Path | Sequence[str | Path] | None = None,
    npe_path: str | Path | None = None,
    alpha: float = 0.01,
    timing: bool = False,
    duration_weight: float = 60.0,
    log: Callable[[str], None] = print,
    err: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> HumanResult:
    """Estimate omega for every trial and subject in ``files``; see the module docstring.

    With ``timing`` every method is also given each trial's rise duration (by
    :func:`comtraj.rise_duration` with the bank's :attr:`~comtraj.SimulationBank.rise_window`,
    the rule its simulations were timed by), as ``duration_weight * log(d)``
    appended to the path, and every estimator is fitted on ``bank_path`` (which must record
    durations): IRL-TM on its simulations labelled by their nearest template omega, IRL-DANN
    trained on it (no CNMP augmentation: CNMPs make paths without time)."""
    for m in methods:
        if m not in METHOD_NAMES:
            raise FatalError(f"unknown method {m!r}; choose from {sorted(METHOD_NAMES)}")
    out = Path(out)
    res = HumanResult()
    ds, data, synthetic = _load_templates(templates_dir, log)
    bank = _bank(ds, bank_path, log)
    if bank_path is not None:  # named in messages as the files it pools
        bank_path = " + ".join(str(p) for p in _bank_paths(bank_path))
    if timing and (bank_path is None or bank.duration is None):
        raise FatalError(f"{bank_path or templates_dir}: field duration: --timing needs a "
                         f"--bank that records rise durations (scripts/optimal_bank.py)")
    # recorded trials are timed by the rule the bank's simulations were timed by
    window = _bank_window(bank, bank_path) if timing else None
    trials = _read_trials(files, ds.n_points, units, forward_sign,
                          duration_weight if timing else None, res, err, window)
    if not trials:
        err("error: no usable trajectories; nothing to estimate")
        return res

    cfg = config or preset("quick")
    if timing:
        bank = bank.with_duration_feature(duration_weight)
        predictors = _timed_predictors(bank, ds.omegas, methods, cfg, seed, log)
    else:
        predictors = _predictors(data, ds, methods, cfg, model_path, augment_K, seed, out, res,
                                 log)
    posteriors = _posteriors(predictors, bank, npe_path, cfg, seed, out, res, log)
    mis = _misspecification_test(bank, alpha, bank_path or templates_dir, log)

    X = np.stack([t["x"] for t in trials])
    preds = {m: p(X) for m, p in predictors.items()}
    posts: dict[str, OmegaPosterior] = {m: p(X) for m, p in posteriors.items()}
    check = mis.test(X)
    res.per_trial = _trial_rows(trials, preds, posts, check, alpha, log)
    res.per_subject, plot_items = _subject_rows(trials, X[:, :ds.n_points], preds, posts, check,
                                                truth)
    _write_outputs(res, out, ds, plot_items, truth=truth, alpha=alpha, test=check.test,
                   synthetic=synthetic, log=log)
    return res


def _load_templates(templates_dir, log) -> tuple[TemplateDataset, SimulationBank, bool]:
    """The template dataset, its IRL data and whether it is synthetic (said in the log)."""
    try:
        ds = load_dataset(templates_dir)
        data = SimulationBank.from_dataset(ds, level="trial")
    except (DatasetError, ValueError) as exc:
        raise FatalError(str(exc)) from exc
    synthetic = bool(ds.manifest.get("config", {}).get("synthetic"))
    if synthetic:
        log("*** templates are SYNTHETIC (irl.synthetic): estimates are for demonstration only ***")
    return ds, data, synthetic


def _read_trials(files, n_points: int, units: str, forward_sign: int,
                 duration_weight: float | None, res: HumanResult, err,
                 window: tuple[float, float] | None = None) -> list[dict]:
    """Every trial of every file, resampled (plus ``duration_weight * log(rise duration)``
    unless that is None); a bad file is reported, recorded in ``res.failed`` and skipped."""
    trials: list[dict] = []
    for f in files:
        try:
            trajs = read_csv(f, units=units, forward_sign=forward_sign)
            rows = [(t, resample_x_of_y(t, n_points)) for t in trajs]
            if duration_weight is not None:
                rows = [(t, np.r_[x, duration_weight * np.log(_rise_duration(f, t, window))])
                        for t, x in rows]
        except TrajectoryError as exc:
            res.failed.append(str(exc))
            err(f"error: {exc}")
            continue
        for t, x in rows:
            trials.append({"file": str(f), "subject": t.subject, "trial": t.trial, "x": x})
    return trials


def _predictors(data: SimulationBank, ds: TemplateDataset, methods: Sequence[str], cfg: StudyConfig,
                model_path, augment_K: int, seed: int, out: Path, res: HumanResult,
                log) -> dict[str, Callable]:
    """IRL-TM fitted on the templates and IRL-DANN loaded or trained (thesis section 5.9.5)."""
    predictors = {}
    if "tm" in methods:
        tm = TemplateMatcher(cfg.tm).fit(data)
        log(f"IRL-TM: {len(ds.omegas)} templates, k={tm.k_:g} (cross-validated)")
        predictors["tm"] = tm.predict
    if "dann" in methods:
        predictors["dann"] = _dann(data, ds.n_points, model_path, cfg, augment_K, seed, out, res,
                                   log).predict
    return predictors


def _dann(data: SimulationBank, n_points: int, model_path, cfg: StudyConfig, augment_K: int,
          seed: int, out: Path, res: HumanResult, log) -> DANN:
    """Load the IRL-DANN from ``model_path`` or train it on the templates (saved as
    ``out/irl_dann.pt``)."""
    if model_path is not None:
        try:
            model = DANN.load(model_path)
        except (FileNotFoundError, ValueError) as exc:
            raise FatalError(str(exc)) from exc
        if model.config.n_points != n_points:
            raise FatalError(f"{model_path}: model expects {model.config.n_points} points, "
                             f"templates have {n_points}")
        log(f"IRL-DANN: loaded {model_path}")
        return model
    log(f"IRL-DANN: training on {len(data)} template trajectories + {augment_K} CNMP "
        "trajectories per omega ...")
    model = train_final_dann(data, cfg, augment_K, seed=seed)
    path = model.save(out / "irl_dann.pt")
    res.outputs["model"] = path
    log(f"IRL-DANN: saved {path} (reuse with --model)")
    return model


def _posteriors(predictors: dict, bank: SimulationBank, npe_path, cfg: StudyConfig, seed: int,
                out: Path, res: HumanResult, log) -> dict[str, Callable]:
    """Each method's distributional version: IRL-TM's kernel posterior, IRL-DANN's NPE."""
    posteriors = {}
    if "tm" in predictors:
        kp = KernelPosterior().fit(bank)
        log(f"IRL-TM kernel posterior: {kp.nodes_.size} templates from {len(bank)} simulations, "
            f"k={kp.k_:g} (held-out log score)")
        posteriors["tm"] = kp.posterior
    if "dann" in predictors:
        npe = _npe(bank, npe_path, cfg, seed, out, res, log)
        posteriors["dann"] = npe.posterior
    return posteriors


def _misspecification_test(bank: SimulationBank, alpha: float, source, log) -> MisspecificationTest:
    """The misspecification test fitted on the bank (``source`` names it in errors)."""
    try:
        mis = MisspecificationTest(MisspecConfig(alpha=alpha)).fit(bank)
    except ValueError as exc:
        raise FatalError(f"{source}: {exc}; pass --bank FILE with more simulations") from None
    if mis.min_p >= alpha:
        log(f"warning: {len(bank)} simulations cannot give p < {alpha:g}; nothing can be flagged")
    return mis


def _trial_rows(trials: list[dict], preds: dict, posts: dict, check, alpha: float,
                log) -> list[dict]:
    """One row per (trial, method): estimate, posterior summary, misspecification; flagged
    trials are said in the log."""
    summ = {m: p.summary(0.9) for m, p in posts.items()}
    rows = []
    for i, t in enumerate(trials):
        if check.flagged[i]:
            log(f"flagged: {t['subject']} trial {t['trial']}: statistic={check.statistic[i]:.4g}, "
                f"p={check.p_value[i]:.3g} < {alpha:g} ({check.test}); left out of the summary")
        for m in preds:
            rows.append({
                "subject": t["subject"], "trial": t["trial"], "file": t["file"],
                "method": METHOD_NAMES[m], "omega": float(preds[m][i]),
                "posterior_mean": float(summ[m]["mean"][i]),
                "posterior_map": float(summ[m]["map"][i]),
                "ci90_low": float(summ[m]["lo"][i]), "ci90_high": float(summ[m]["hi"][i]),
                "misspec_stat": float(check.statistic[i]), "misspec_p": float(check.p_value[i]),
                "flagged": bool(check.flagged[i])})
    return rows


def _subject_rows(trials: list[dict], paths: np.ndarray, preds: dict, posts: dict, check,
                  truth: dict[str, float] | None) -> tuple[list[dict], dict[str, list[dict]]]:
    """Per (subject, method) over the unflagged trials: mean/std of the estimates and the
    product posterior; and per method the items of :func:`irl.plots.human_over_templates`
    (``paths``: the trials' resampled paths, without the timing feature)."""
    rows = []
    plot_items: dict[str, list[dict]] = {m: [] for m in preds}
    for s in dict.fromkeys(t["subject"] for t in trials):
        idx = np.asarray([i for i, t in enumerate(trials) if t["subject"] == s])
        keep = idx[~check.flagged[idx]]
        for m in preds:
            v = preds[m][keep]
            row = {"subject": s, "n_trials": len(idx), "method": METHOD_NAMES[m],
                   "omega_mean": float(v.mean()) if v.size else float("nan"),
                   "omega_std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
                   "n_flagged": int(idx.size - keep.size)}
            if keep.size:
                joint = posts[m][keep].combine().summary(0.9)
                row.update(posterior_mean=float(joint["mean"][0]),
                           ci90_low=float(joint["lo"][0]), ci90_high=float(joint["hi"][0]))
            else:
                row.update(posterior_mean=float("nan"), ci90_low=float("nan"),
                           ci90_high=float("nan"))
            if truth is not None:
                row["omega_true"] = truth.get(s, float("nan"))
            rows.append(row)
            plot_items[m].append({**row, "X": paths[keep] if keep.size else paths[idx]})
    return rows, plot_items


def _write_outputs(res: HumanResult, out: Path, ds: TemplateDataset,
                   plot_items: dict[str, list[dict]], *, truth, alpha: float, test: str,
                   synthetic: bool, log) -> None:
    """``omega_estimates.csv``, ``omega_per_trial.csv``, ``omega_table.md`` (also logged) and
    ``human_<method>.png`` in ``out``, recorded in ``res.outputs``."""
    table = write_tables(res, out, [METHOD_NAMES[m] for m in plot_items], truth=truth,
                         alpha=alpha, test=test, synthetic=synthetic)
    om, T, S = ds.templates(return_std=True)
    for m, items in plot_items.items():
        res.outputs[f"plot_{m}"] = plots.human_over_templates(
            items, om, T, S, out / f"human_{m}.png", method=METHOD_NAMES[m],
            synthetic_templates=synthetic)
    log(table)


def write_tables(res: HumanResult, out: Path, methods: list[str], *, truth, alpha: float,
                 test: str, synthetic: bool, note: str = "") -> str:
    """``omega_estimates.csv``, ``omega_per_trial.csv`` and ``omega_table.md`` of ``res``'s rows
    in ``out`` (recorded in ``res.outputs``); returns the table (``methods``: display names)."""
    out.mkdir(parents=True, exist_ok=True)
    cols = ["subject", "n_trials", "method", "omega_mean", "omega_std", "n_flagged",
            "posterior_mean", "ci90_low", "ci90_high"]
    if truth is not None:
        cols.append("omega_true")
    res.outputs["estimates"] = write_rows(out / "omega_estimates.csv", res.per_subject, cols,
                                          float_format="{:.6f}")
    res.outputs["per_trial"] = write_rows(
        out / "omega_per_trial.csv", res.per_trial,
        ["subject", "trial", "file", "method", "omega", "posterior_mean", "posterior_map",
         "ci90_low", "ci90_high", "misspec_stat", "misspec_p", "flagged"], float_format="{:.6f}")
    table = markdown_table(res.per_subject, methods, truth=truth)
    table += (f"\n\nPosterior: mean [90 % credible interval] of the product of the unflagged "
              f"trials' posteriors (IRL-TM: kernel posterior; IRL-DANN: NPE). Flagged: trials "
              f"with p < {alpha:g} in the test '{test}'; they are left out of the subject's "
              f"estimates (see omega_per_trial.csv).{note}")
    if synthetic:
        table = "_Templates: SYNTHETIC data (irl.synthetic)._\n\n" + table
    (out / "omega_table.md").write_text(table + "\n")
    res.outputs["table"] = out / "omega_table.md"
    return table


def markdown_table(rows: list[dict], methods: list[str], *, truth=None) -> str:
    """Table 4 style: one row per subject, ``mean ± std`` per method and the posterior mean
    [90 % interval] over unflagged trials (+ flagged trial count, true omega if known)."""
    head = ["Subject", "trials", "flagged"]
    for m in methods:
        head += [f"ω {m}", f"ω {m} posterior [90 % CI]"]
    if truth is not None:
        head.append("true ω")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    subjects = list(dict.fromkeys(r["subject"] for r in rows))
    for s in subjects:
        rs = {r["method"]: r for r in rows if r["subject"] == s}
        first = next(iter(rs.values()))
        nf = first.get("n_flagged", 0)
        cells = [str(s), str(first["n_trials"]),
                 f"{nf} (all)" if nf and nf == first["n_trials"] else str(nf)]
        for m in methods:
            r = rs[m]
            if np.isnan(r["omega_mean"]):
                cells += ["all flagged", "-"]
                continue
            cells.append(f"{r['omega_mean']:.2f} ± {r['omega_std']:.2f}")
            pm = r.get("posterior_mean", float("nan"))
            cells.append("-" if np.isnan(pm) else
                         f"{pm:.2f} [{r['ci90_low']:.2f}, {r['ci90_high']:.2f}]")
        if truth is not None:
            t = truth.get(s)
            cells.append("?" if t is None else f"{t:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _bank(ds, bank_path, log) -> SimulationBank:
    """The simulations behind the posteriors and the misspecification test."""
    if bank_path is None:
        bank = SimulationBank.from_dataset(ds, level="episode")
        log(f"simulation bank: the {len(bank)} top-k episodes of the template dataset "
            "(pass --bank FILE for a SimulationBank)")
    else:
        paths = _bank_paths(bank_path)
        try:
            parts = [load_bank(p) for p in paths]
            bank = parts[0] if len(parts) == 1 else SimulationBank.concat(
                parts, [str(p) for p in paths])
        except DatasetError as exc:
            raise FatalError(str(exc)) from exc
        log(f"simulation bank: {paths[0]} ({len(bank)} simulations)" if len(paths) == 1 else
            f"simulation bank: {len(bank)} simulations of "
            + " + ".join(f"{p} ({len(b)})" for p, b in zip(paths, parts, strict=True)))
    if bank.n_points != ds.n_points and not (bank.duration is not None
                                             and bank.n_points == ds.n_points + 1):
        raise FatalError(f"{' + '.join(map(str, _bank_paths(bank_path)))}: bank has "
                         f"{bank.n_points} points, templates have "
                         f"{ds.n_points}")
    return bank


def _bank_paths(bank_path) -> list[Path]:
    """``bank_path``: one bank file or several, whose simulations are pooled."""
    if isinstance(bank_path, (str, Path)):
        return [Path(bank_path)]
    return [Path(p) for p in bank_path]


def _bank_window(bank: SimulationBank, bank_path) -> tuple[float, float]:
    try:
        return bank.rise_window
    except DatasetError as exc:
        raise FatalError(f"{bank_path}: {exc}") from exc


def _rise_duration(path: str | Path, traj, window: tuple[float, float] | None) -> float:
    try:
        return rise_duration(traj.time, traj.com_x, traj.com_y, *(window or ()))
    except TrajectoryError as exc:
        raise TrajectoryError(f"{path}: trial {traj.trial}: {exc}") from None


def _timed_predictors(bank: SimulationBank, grid: np.ndarray, methods: Sequence[str],
                      cfg: StudyConfig, seed: int, log) -> dict[str, Callable]:
    """IRL-TM and IRL-DANN fitted on a bank whose rows end with the timing feature."""
    from irl.posterior import nearest_node

    predictors = {}
    if "tm" in methods:
        tm = TemplateMatcher(cfg.tm).fit(bank.X, nearest_node(bank.omega, np.asarray(grid)))
        log(f"IRL-TM (path + duration): {len(bank)} simulations at {len(grid)} template omegas, "
            f"k={tm.k_:g} (cross-validated)")
        predictors["tm"] = tm.predict
    if "dann" in methods:
        dcfg = replace(cfg.dann, n_points=bank.n_points, seed=seed)
        wd, _ = weight_decay_by_cv(bank.X, bank.omega, bank.group, dcfg, WEIGHT_DECAY_GRID)
        model = DANN(replace(dcfg, weight_decay=wd)).fit(bank.X, bank.omega)
        log(f"IRL-DANN (path + duration): trained on {len(bank)} simulations, weight decay "
            f"{wd:g} (cross-validated)")
        predictors["dann"] = model.predict
    return predictors


def _npe(bank, npe_path, cfg: StudyConfig, seed: int, out: Path, res: HumanResult, log) -> NPE:
    """Load the NPE from ``npe_path`` or train it on the bank (saved as ``out/npe.pt``)."""
    if npe_path is not None:
        try:
            npe = NPE.load(npe_path)
        except (FileNotFoundError, ValueError) as exc:
            raise FatalError(str(exc)) from exc
        if npe.config.trunk.n_points != bank.n_points:
            raise FatalError(f"{npe_path}: NPE expects {npe.config.trunk.n_points} points, the "
                             f"bank has {bank.n_points}")
        log(f"NPE: loaded {npe_path}")
        return npe
    trunk = replace(cfg.dann, n_points=bank.n_points, n_steps=2 * cfg.dann.n_steps)
    npe = NPE(NPEConfig(trunk=trunk, seed=seed)).fit(bank)
    res.outputs["npe"] = npe.save(out / "npe.pt")
    log(f"NPE: trained on {len(bank)} simulations (best step {npe.info['best_step']}), saved "
        f"{res.outputs['npe']} (reuse with --npe)")
    return npe


