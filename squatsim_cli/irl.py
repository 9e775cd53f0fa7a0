"""Commands of the inverse RL of omega: ``irl study`` and ``irl recovery`` (``irl human`` is
``squatsim_cli.human``). Each parses its options and calls its function in ``irl.evaluate``."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from squatsim_cli import options

STUDY = """\
IRL-TM + CNMP + IRL-DANN study and comparison on a template dataset.

Algorithm 5 of the thesis and the comparison of IRL-TM with IRL-DANN: per repetition a split of
the template units, IRL-TM's temperature by cross-validation, a CNMP per omega to augment the
training units by K trajectories each, IRL-DANN trained per K; figures, metrics.json,
predictions.csv, the summary table and (unless --no-final-model) an IRL-DANN trained on all the
data (OUT/irl_dann.pt, what squatsim irl human reads).

Example: squatsim irl study --templates data/templates-optimal --out runs/irl --workers 2
"""


def study(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim irl study`` (``scripts/evaluate_irl.py``)."""
    p = options.parser(prog, STUDY)
    p.add_argument("--templates", type=Path, required=True, help="template dataset directory")
    options.add_out(p, required=True, what="output folder")
    options.add_preset(p, "quick", what="thesis: N=50, K=0..500 step 50; quick: a few minutes "
                                        "on 2 cores; smoke: seconds, for tests")
    p.add_argument("--repetitions", type=int, default=None, help="override the preset's N")
    p.add_argument("--K", type=int, nargs="+", default=None, help="override the K grid")
    options.add_seed(p)
    options.add_workers(p, 1, note="one torch thread each")
    p.add_argument("--level", choices=("trial", "episode"), default="trial",
                   help="trial: one mean trajectory per (omega, trial) as in the thesis; "
                        "episode: every top-k episode")
    p.add_argument("--no-final-model", action="store_true",
                   help="skip training the final IRL-DANN on all data (out/irl_dann.pt)")
    p.add_argument("--split", choices=("unit", "trial"), default="unit",
                   help="unit: each omega's test units drawn apart, as in the thesis; trial: "
                        "whole trials held out, every omega of about 10 %% of them (for a "
                        "solver whose trial is one training for all omegas; docs/deviations.md)")
    a = p.parse_args(argv)
    from irl.evaluate import evaluate_irl

    return evaluate_irl(a.templates, a.out, preset_name=a.preset, repetitions=a.repetitions,
                        K=a.K, seed=a.seed, workers=a.workers, level=a.level,
                        final_model=not a.no_final_model, split=a.split)


RECOVERY = """\
Parameter recovery: every method on simulations at omegas off the training grid.

Every method is fitted on the training bank and estimates omega on the test bank (or on subject
CSVs with their truth.csv); R², bias, coverage and SBC of the posteriors, per-omega tables and
figures go to OUT/recovery.json and the CSVs and figures beside it.

Example: squatsim irl recovery --train-bank runs/optimal-bank/train/bank.npz \\
             --test-bank runs/optimal-bank/test/bank.npz --out runs/recovery
"""

RECOVERY_PRESETS = ("smoke", "quick", "plain")
DEFAULT_METHODS = "tm,kernel,dann,npe,tm_time,kernel_time,dann_time,npe_time"


def _omega_list(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(w) for w in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma list of numbers: {text!r}") from None


def recovery(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim irl recovery`` (``scripts/recovery.py``)."""
    from irl.evaluate import SYNTHETIC_TEST_OMEGAS

    p = options.parser(prog, RECOVERY)
    p.add_argument("--train-bank", type=Path, default=None, help="SimulationBank to fit on")
    p.add_argument("--test-bank", type=Path, default=None,
                   help="SimulationBank at omegas not on the training grid")
    p.add_argument("--test-subjects", type=Path, default=None,
                   help="instead of --test-bank: a folder of subject CSVs with truth.csv "
                        "(subject, omega), e.g. from squatsim sim subjects")
    p.add_argument("--synthetic", action="store_true",
                   help="make both banks with irl.synthetic instead (no simulator needed)")
    options.add_out(p, required=True)
    options.add_preset(p, "quick", names=RECOVERY_PRESETS,
                       what="training budgets (smoke: seconds, for tests; plain: quick without "
                            "IRL-DANN's weight decay and the NPE's choice of bins)")
    p.add_argument("--methods", default=DEFAULT_METHODS,
                   help="comma list of tm, kernel, dann, npe and tm_time, kernel_time, "
                        "dann_time, npe_time "
                        "(the same given the rise duration too; skipped for banks without "
                        "durations)")
    p.add_argument("--calibration-folds", type=int, default=None,
                   help="folds of the cross-fitted calibration on the whole training bank "
                        "(default 5; plain preset 0); 0: calibrate on the --holdout share, "
                        "fitting on the rest")
    p.add_argument("--holdout", type=float, default=0.2,
                   help="with --calibration-folds 0: share of the training bank held out for "
                        "calibration")
    options.add_seed(p)
    p.add_argument("--n-train", type=int, default=3000,
                   help="--synthetic: training simulations, omega ~ U(0, 1)")
    p.add_argument("--test-omegas", type=_omega_list, default=SYNTHETIC_TEST_OMEGAS,
                   help="--synthetic: omegas of the test bank (default "
                        + ",".join(f"{w:g}" for w in SYNTHETIC_TEST_OMEGAS) + ")")
    p.add_argument("--n-per-omega", type=int, default=30,
                   help="--synthetic: test trajectories per test omega")
    a = p.parse_args(argv)
    has_test = a.test_bank is not None or a.test_subjects is not None
    if a.synthetic == (a.train_bank is not None or has_test) or (
            not a.synthetic and (a.train_bank is None or not has_test)) or (
            a.test_bank is not None and a.test_subjects is not None):
        p.error("give --train-bank and --test-bank (or --test-subjects), or --synthetic")
    from irl.evaluate import evaluate_recovery

    return evaluate_recovery(
        a.out, train_bank=a.train_bank, test_bank=a.test_bank, test_subjects=a.test_subjects,
        synthetic=a.synthetic, preset_name=a.preset,
        methods=[m.strip() for m in a.methods.split(",") if m.strip()],
        calibration_folds=a.calibration_folds, holdout=a.holdout, seed=a.seed,
        n_train=a.n_train, test_omegas=a.test_omegas, n_per_omega=a.n_per_omega, argv=argv)


CROSS_SOLVER = """\
Recovery across solvers: fitted on one solver's bank, tested on another's.

Every method of irl recovery is fitted on each solver's training bank and tested on every
solver's test bank (the same solver's pair is the baseline). The bar is an MAE <= 0.1 on the
other solver's rises. Each pair goes to OUT/fit-A_test-B (reused on a re-run); the table to
OUT/cross_solver.json and .csv.

Example: squatsim irl cross-solver \\
             --solver reference data/bank-noisy/uniform-200-obs10.npz \\
                 results/noisy-bank-grid/test/bank-48.npz \\
             --solver ppo runs/banks/ppo-200-obs10.npz runs/banks/ppo-48.npz --out runs/cross
"""


def cross_solver(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim irl cross-solver`` (``scripts/cross_solver.py``)."""
    p = options.parser(prog, CROSS_SOLVER)
    p.add_argument("--solver", nargs=3, action="append", required=True,
                   metavar=("NAME", "TRAIN_BANK", "TEST_BANK"),
                   help="a solver's name, its training bank and its test bank (twice or more)")
    options.add_out(p, required=True)
    options.add_preset(p, "quick", names=RECOVERY_PRESETS, what="irl recovery's budgets")
    p.add_argument("--methods", default=DEFAULT_METHODS, help="as irl recovery's")
    options.add_seed(p)
    a = p.parse_args(argv)
    names = [name for name, _, _ in a.solver]
    if len(names) < 2 or len(set(names)) != len(names):
        p.error("--solver: give two or more, with different names")
    for name, *banks in a.solver:
        for bank in banks:
            if not Path(bank).is_file():
                p.error(f"--solver {name}: {bank}: no such bank file")
    from irl.evaluate import evaluate_cross_solver

    return evaluate_cross_solver(
        a.out, [(n, Path(tr), Path(te)) for n, tr, te in a.solver], preset_name=a.preset,
        methods=[m.strip() for m in a.methods.split(",") if m.strip()], seed=a.seed)
