"""The IRL commands as functions of keyword arguments: the study on a template dataset
(:func:`evaluate_irl`, ``squatsim irl study``), omega of recorded subjects on one bank
(:func:`evaluate_human`, ``squatsim irl human``) or on a bank per group of files
(:func:`evaluate_human_groups`, ``squatsim irl human --subjects``), parameter recovery
(:func:`evaluate_recovery`, ``squatsim irl recovery``) and recovery across solvers
(:func:`evaluate_cross_solver`, ``squatsim irl cross-solver``). Each prints what it did and
returns the command's exit status; their options are parsed in ``squatsim_cli.irl`` and
``squatsim_cli.human`` (``squatsim demo`` calls the first two directly)."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from plumbing.seeding import child_seed

#: the omegas of ``evaluate_recovery(synthetic=True)``'s test bank
SYNTHETIC_TEST_OMEGAS = (0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95)


def evaluate_irl(templates: Path, out: Path, *, preset_name: str = "quick",
                 repetitions: int | None = None, K: Sequence[int] | None = None, seed: int = 0,
                 workers: int = 1, level: str = "trial", final_model: bool = True,
                 split: str = "unit") -> int:
    """``squatsim irl study`` as a function: the study on ``templates``, its outputs in ``out``, the
    summary printed; returns the exit status (2: the dataset cannot be read)."""
    templates, out = Path(templates), Path(out)
    from comtraj import DatasetError, SimulationBank, load_dataset
    from irl._torch import single_thread
    from irl.report import summary_table, write_study_outputs
    from irl.study import preset, run_study, train_final_dann, trials_needed

    single_thread()
    try:
        ds = load_dataset(templates)
        data = SimulationBank.from_dataset(ds, level, group=split)
    except (DatasetError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    cfg = preset(preset_name, repetitions=repetitions, seed=seed,
                 K_grid=tuple(K) if K else None, level=level, split=split)
    if split == "trial" and np.unique(data.group).size < trials_needed(cfg):
        print(f"error: {templates}: --split trial needs at least {trials_needed(cfg)} trials, the "
              f"dataset has {np.unique(data.group).size}", file=sys.stderr)
        return 2
    synthetic = bool(ds.manifest.get("config", {}).get("synthetic"))
    if synthetic:
        print("*** SYNTHETIC template data (irl.synthetic): results demonstrate the code only ***")
    print(f"{len(data)} trajectories, {data.omegas.size} omegas, preset {preset_name}: "
          f"{cfg.repetitions} repetitions, K in {list(cfg.K_grid)}, split by {cfg.split}")
    t0 = time.perf_counter()
    result = run_study(data, cfg, workers=workers, progress=lambda s: print(s, flush=True),
                       checkpoint=out / "repetitions")
    extra = {"templates": str(templates), "preset": preset_name,
             "study_wall_s": time.perf_counter() - t0,
             "template_manifest_config": ds.manifest.get("config", {}),
             "excluded_units": [(u.omega, u.trial) for u in ds.excluded_units]}
    if final_model:
        model = train_final_dann(data, cfg, result.best_K, seed=seed)
        model.info.update({"templates": str(templates), "synthetic": synthetic})
        extra["final_model"] = str(model.save(out / "irl_dann.pt"))
    m = write_study_outputs(result, out, synthetic=synthetic, extra=extra,
                            templates=ds.templates(return_std=True))
    print(summary_table(m, synthetic=synthetic))
    print(f"\nwrote {out}/metrics.json, predictions.csv and {len(m['figures'])} figures"
          + (f"; model {extra['final_model']}" if "final_model" in extra else ""))
    return 0


def evaluate_human(files: Sequence[Path], templates: Path, out: Path, *,
                   model: Path | None = None, methods: Sequence[str] = ("tm", "dann"),
                   units: str = "m", forward_sign: int = 1, truth: Path | None = None,
                   augment: int = 100, preset_name: str = "quick", seed: int = 0,
                   bank: Path | Sequence[Path] | None = None, npe: Path | None = None,
                   alpha: float = 0.01,
                   timing: bool = False) -> int:
    """``squatsim irl human`` as a function: omega of the subjects in ``files``, the outputs in
    ``out``, a summary printed; returns the command's exit status."""
    from irl._torch import single_thread
    from irl.human import FatalError, evaluate_subjects, read_truth
    from irl.study import preset

    single_thread()
    try:
        known = read_truth(truth) if truth else None
        res = evaluate_subjects(
            [Path(f) for f in files], Path(templates), Path(out), model_path=model,
            methods=list(methods), units=units, forward_sign=forward_sign, truth=known,
            augment_K=augment, config=preset(preset_name), seed=seed, bank_path=bank,
            npe_path=npe, alpha=alpha, timing=timing,
        )
    except FatalError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return _summary(res)


def evaluate_human_groups(groups: Sequence[tuple[str, Sequence[Path], Path]], templates: Path,
                          out: Path, *, failed: Sequence[str] = (),
                          methods: Sequence[str] = ("tm", "dann"), units: str = "m",
                          forward_sign: int = 1, truth: Path | None = None,
                          preset_name: str = "quick", seed: int = 0,
                          alpha: float = 0.01) -> int:
    """``squatsim irl human`` with a bank per group of files: each ``(label, files, bank)`` is
    evaluated as by :func:`evaluate_human` with ``--bank bank --timing`` (every estimator fitted
    on that group's bank), its outputs in ``out/label``; the rows of all groups go to
    ``out/omega_estimates.csv``, ``omega_per_trial.csv`` and ``omega_table.md``. ``failed``:
    messages of files the caller could not place (said again in the summary; exit status 1).
    A group whose bank or templates cannot be used is reported and skipped."""
    from irl._torch import single_thread
    from irl.human import (
        METHOD_NAMES,
        FatalError,
        HumanResult,
        evaluate_subjects,
        read_truth,
        write_tables,
    )
    from irl.study import preset

    single_thread()
    try:
        known = read_truth(truth) if truth else None
    except FatalError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    total = HumanResult(failed=list(failed))
    for label, files, bank in groups:
        print(f"== {label}: {len(files)} file(s), bank {bank}", flush=True)
        try:
            res = evaluate_subjects(
                [Path(f) for f in files], Path(templates), Path(out) / label,
                methods=list(methods), units=units, forward_sign=forward_sign, truth=known,
                config=preset(preset_name), seed=seed, bank_path=bank, alpha=alpha,
                timing=True)
        except FatalError as exc:
            print(f"error: {exc}", file=sys.stderr)
            total.failed.append(str(exc))
            continue
        total.failed += res.failed
        total.per_trial += res.per_trial
        total.per_subject += res.per_subject
    if total.per_subject:
        table = write_tables(total, Path(out), [METHOD_NAMES[m] for m in methods], truth=known,
                             alpha=alpha, synthetic=False,
                             test="of each subject's own bank, OUT/<subject>/omega_table.md",
                             note=" Each subject's estimators are fitted on the bank of its own "
                                  "body (given the rise duration too); its outputs are in "
                                  "OUT/<subject>.")
        print(f"\nall subjects:\n{table}")
    return _summary(total)


def _summary(res) -> int:
    """Print what ``squatsim irl human`` evaluated and wrote; returns its exit status."""
    n_ok = len({r["file"] for r in res.per_trial})
    print(f"{n_ok} file(s) evaluated, {len(res.failed)} failed")
    if res.outputs:
        print("wrote " + ", ".join(str(v) for v in res.outputs.values()))
    return res.exit_code


def evaluate_recovery(out: Path, *, train_bank: Path | None = None,
                      test_bank: Path | None = None, test_subjects: Path | None = None,
                      synthetic: bool = False, preset_name: str = "quick",
                      methods: Sequence[str] | None = None,
                      calibration_folds: int | None = None, holdout: float = 0.2,
                      seed: int = 0, n_train: int = 3000,
                      test_omegas: Sequence[float] = SYNTHETIC_TEST_OMEGAS,
                      n_per_omega: int = 30, argv: Sequence[str] | None = None) -> int:
    """``squatsim irl recovery`` as a function: every method fitted on ``train_bank`` and
    tested on ``test_bank`` (or on the subject CSVs of ``test_subjects`` with their
    ``truth.csv``), or with ``synthetic`` on banks of :mod:`irl.synthetic` (``n_train`` draws of
    omega ~ U(0, 1); ``n_per_omega`` at each of ``test_omegas``). ``methods``: default the
    preset's; ``calibration_folds``: default the preset's. The outputs go to ``out``, the
    summary is printed, ``argv`` (the command line) is recorded; returns the exit status (2: an
    input cannot be used)."""
    from comtraj import DatasetError, TrajectoryError, load_bank
    from irl.human import FatalError
    from irl.recovery import recovery_preset, run_recovery, summary_table, write_recovery_outputs
    from irl.synthetic import synthetic_bank

    out = Path(out)
    has_test = test_bank is not None or test_subjects is not None
    if synthetic == (train_bank is not None or has_test) or (
            not synthetic and (train_bank is None or not has_test)) or (
            test_bank is not None and test_subjects is not None):
        raise ValueError("give train_bank and test_bank (or test_subjects), or synthetic")
    try:
        preset = recovery_preset(preset_name)
        folds = preset.calibration_folds if calibration_folds is None else calibration_folds
        cfg = replace(preset, seed=seed, holdout=holdout, calibration_folds=folds,
                      methods=preset.methods if methods is None else tuple(methods))
        if synthetic:
            test_om = np.repeat([float(w) for w in test_omegas], n_per_omega)
            # the training omegas from the seed, each bank's paths from a child seed of it
            rng = np.random.default_rng(seed)
            train = synthetic_bank(rng.random(n_train), seed=child_seed(seed, 1))
            test = synthetic_bank(test_om, seed=child_seed(seed, 2))
            out.mkdir(parents=True, exist_ok=True)
            train.save(out / "train_bank.npz")
            test.save(out / "test_bank.npz")
        elif test_subjects is not None:
            from comtraj import SimulationBank
            from irl.human import read_truth, trial_files

            test_subjects = Path(test_subjects)
            train = load_bank(train_bank)
            if not (test_subjects / "truth.csv").is_file():
                raise DatasetError(f"{test_subjects}: truth.csv not found (subject, omega of "
                                   f"every subject)")
            files = trial_files(test_subjects)
            test = SimulationBank.from_csv(files, read_truth(test_subjects / "truth.csv"),
                                           train.n_points, train.rise_window)
        else:
            train, test = load_bank(train_bank), load_bank(test_bank)
        if train.synthetic or test.synthetic:
            print("*** SYNTHETIC banks (irl.synthetic): results demonstrate the code only ***")
        t0 = time.perf_counter()
        result = run_recovery(train, test, cfg, log=lambda s: print(s, flush=True))
    except (DatasetError, ValueError, TrajectoryError, FatalError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result.wall_s["total"] = time.perf_counter() - t0
    result.banks_meta.update(train_path=str(train_bank or out / "train_bank.npz"),
                             test_path=str(test_bank or test_subjects
                                           or out / "test_bank.npz"),
                             argv=list(sys.argv[1:] if argv is None else argv))
    paths = write_recovery_outputs(result, out)
    print(summary_table(result))
    print(f"\nwrote {', '.join(p.name for p in paths.values())} in {out}")
    return 0


#: the MAE a method must reach on another solver's rises (issue 30, section 4)
CROSS_SOLVER_MAE = 0.1


def evaluate_cross_solver(out: Path, solvers: Sequence[tuple[str, Path, Path]], *,
                          preset_name: str = "quick", methods: Sequence[str] | None = None,
                          seed: int = 0) -> int:
    """Every method fitted on each solver's training bank and tested on every solver's test
    bank: whether an estimator learned omega or one solver's quirks. ``solvers`` are
    ``(name, train_bank, test_bank)``; each (fit, test) pair is one :func:`evaluate_recovery` in
    ``out/fit-A_test-B`` (the same solver's pair is the baseline), reused on a re-run when its
    banks and options are unchanged. Writes ``out/cross_solver.json`` and ``.csv`` (MAE, bias,
    R² per method and pair, against :data:`CROSS_SOLVER_MAE`) and prints the table; returns the
    exit status."""
    import csv
    import json

    out = Path(out)
    names = [name for name, _, _ in solvers]
    if len(solvers) < 2 or len(set(names)) != len(names):
        raise ValueError("cross-solver: give two or more solvers with different names")
    rows, pairs = [], []
    for fit_name, train, _ in solvers:
        for test_name, _, test in solvers:
            folder = out / f"fit-{fit_name}_test-{test_name}"
            key = {"train_bank": str(train), "test_bank": str(test), "preset": preset_name,
                   "methods": None if methods is None else list(methods), "seed": seed}
            done = folder / "cross_solver_pair.json"
            if not (done.is_file() and json.loads(done.read_text()) == key):
                print(f"== fitted on {fit_name} ({train}), tested on {test_name} ({test})",
                      flush=True)
                code = evaluate_recovery(folder, train_bank=Path(train), test_bank=Path(test),
                                         preset_name=preset_name, methods=methods, seed=seed,
                                         argv=[])
                if code:
                    return code
                done.write_text(json.dumps(key, indent=1))
            summary = json.loads((folder / "recovery.json").read_text())["summary"]
            pairs.append({"fit": fit_name, "test": test_name, "folder": folder.name, **key})
            for method, r in summary.items():
                rows.append({"fit": fit_name, "test": test_name, "method": method,
                             "name": r["name"], "mae": r["mae"], "bias": r["bias"],
                             "r2": r["r2"], "cross": fit_name != test_name,
                             "meets_bar": bool(r["mae"] <= CROSS_SOLVER_MAE)})
    with open(out / "cross_solver.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "cross_solver.json").write_text(json.dumps(
        {"mae_bar": CROSS_SOLVER_MAE, "pairs": pairs, "rows": rows}, indent=1))
    print(f"\n{'method':<42}{'fitted on':>12}{'tested on':>12}{'MAE':>7}{'bias':>8}{'R^2':>7}")
    order = list(dict.fromkeys(r["method"] for r in rows))  # irl recovery's order
    for r in sorted(rows, key=lambda r: (order.index(r["method"]), not r["cross"], r["fit"])):
        mark = "" if not r["cross"] else (" meets" if r["meets_bar"] else " misses")
        print(f"{r['name']:<42}{r['fit']:>12}{r['test']:>12}{r['mae']:>7.3f}{r['bias']:>+8.3f}"
              f"{r['r2']:>7.3f}{mark}")
    print(f"\ncross-solver bar: MAE <= {CROSS_SOLVER_MAE} (rows marked meets / misses); "
          f"wrote cross_solver.json, cross_solver.csv in {out}")
    return 0
