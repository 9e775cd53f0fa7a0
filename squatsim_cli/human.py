"""``squatsim irl human``: omega of recorded subjects, from banks of each subject's own body when a
subjects table is given (``scripts/evaluate_human.py`` calls the same function).

Without ``--subjects`` this is :func:`irl.evaluate.evaluate_human`. With it, the subjects'
bodies come from the table (:func:`squatsim.studies.body_banks.read_subjects`), each body's bank
of optimal rises is built or read from the cache (:func:`squatsim.studies.body_banks.body_bank`),
and every group of files of one body is evaluated on its bank with the rise duration
(:func:`irl.evaluate.evaluate_human_groups`).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from squatsim_cli import options

HUMAN = """\
Estimate omega per trial and per subject from COM CSV files.

IRL-TM and IRL-DANN (and, with --bank, the posteriors and the misspecification test) on each
trial of the subject CSVs; per-trial and per-subject tables and figures in OUT.

Example: squatsim irl human my_trials.csv --out runs/me
         squatsim irl human data/demo-subjects/subject0*.csv --templates data/templates-optimal \\
             --model runs/irl/irl_dann.pt --out runs/subjects
"""

#: the push gain of the env and of every bank unless the experiment says otherwise (eq. 12)
DEFAULT_GAIN = 30.0

SUBJECTS_HELP = """\
subjects' own bodies (--subjects):
  The table is a CSV with columns subject, height_m, mass_kg, sex (male/female). Each body's
  bank of optimal rises (squatsim optimal bank on that body) is built once and kept in
  --bank-cache under a key of the body, task, solver and bank settings; a second run reads it.
  Every estimator of a subject is then fitted on its own body's bank, given the rise duration
  too (--timing is implied; --bank, --npe and --model do not apply). --templates still gives
  the omega grid and the figures' templates.

Example: squatsim irl human data/demo-subjects/subject0*.csv --templates data/templates-optimal \\
             --subjects data/demo-subjects/subjects.csv --bank-cache runs/body-banks \\
             --truth data/demo-subjects/truth.csv --out runs/subjects-own-body

the experiment (--perturbation-gain, --motor-noise):
  The banks are made for the lab's push gain (default 30, the env's) and, with --motor-noise,
  for a body with that motor noise (each rise the noisy body's reference, executed once with
  its own noise; slower to build). Both are part of each bank's cache key and are recorded in
  OUT/experiment.json. Without --subjects, giving either builds one such bank for the
  reference body and evaluates every file on it.
"""


def human(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim irl human`` (``scripts/evaluate_human.py``)."""
    p = options.parser(prog, HUMAN, epilog=SUBJECTS_HELP)
    p.add_argument("files", nargs="+", type=Path, help="subject CSV files")
    p.add_argument("--templates", type=Path, default=None,
                   help="template dataset directory (default: the shipped "
                        "data/templates-optimal, the noisy body's reference's rises, with the "
                        "banks of data/bank-noisy unless --bank is given)")
    options.add_out(p, required=True)
    p.add_argument("--model", type=Path, default=None,
                   help="trained IRL-DANN (.pt, from squatsim irl study); default: train one")
    p.add_argument("--methods", default="tm,dann", help="comma list of tm, dann")
    p.add_argument("--units", choices=("m", "mm"), default="m", help="unit of com_x/com_y")
    p.add_argument("--forward-sign", type=int, choices=(1, -1), default=1,
                   help="-1 if the files' +x points backward")
    p.add_argument("--truth", type=Path, default=None,
                   help="CSV subject,omega of known omegas (demo subjects)")
    p.add_argument("--augment", type=int, default=100,
                   help="CNMP trajectories per omega when training IRL-DANN here")
    options.add_preset(p, "quick", what="training budgets when training IRL-DANN here")
    options.add_seed(p)
    p.add_argument("--bank", type=Path, default=None, action="append",
                   help="SimulationBank (.npz) for the posteriors and the misspecification "
                        "test (repeat it to pool several banks' simulations); default: the "
                        "shipped banks with the shipped templates, else the template "
                        "dataset's top-k episodes")
    p.add_argument("--npe", type=Path, default=None,
                   help="trained NPE (.pt, from a previous run's out/npe.pt); default: train one")
    p.add_argument("--alpha", type=float, default=0.01,
                   help="misspecification test level: trials with p < alpha are flagged")
    p.add_argument("--timing", action="store_true",
                   help="give every method the trial's rise duration too (movement onset to "
                        "95 %% of the rise); needs a --bank with durations, e.g. from "
                        "squatsim optimal bank")
    g = p.add_argument_group("subjects' own bodies")
    g.add_argument("--subjects", type=Path, default=None,
                   help="subjects table (CSV subject, height_m, mass_kg, sex): fit each "
                        "subject's estimators on a bank of its own body")
    g.add_argument("--bank-cache", type=Path, default=None,
                   help="folder of the cached body banks (default SQUATSIM_BODY_BANKS, else "
                        "~/.cache/squatsim/body-banks)")
    g.add_argument("--bank-size", type=int, default=64, help="rises per body bank (default 64)")
    g.add_argument("--bank-observations", type=int, default=10,
                   help="observations of each rise, each with noise of its own (default 10)")
    g.add_argument("--bank-seed", type=int, default=1,
                   help="seed of the banks' draws of omega, starts and noise (default 1)")
    g.add_argument("--search", choices=("parabola", "pattern"), default="parabola",
                   help="the solver's search over the step count (docs/deviations.md O2)")
    options.add_workers(g, 1, note="processes each body bank is solved in")
    options.add_backend(g)
    e = p.add_argument_group("the experiment (its banks are built and cached as for own bodies)")
    e.add_argument("--perturbation-gain", type=float, default=DEFAULT_GAIN,
                   help="the lab's push gain (eq. 12; default %(default)s)")
    e.add_argument("--motor-noise", type=float, default=0.0, metavar="C",
                   help="the body's torque noise SD per unit of command (default 0: the "
                        "noise-free optima; the v2 env's is 0.02)")
    e.add_argument("--motor-noise-floor", type=float, default=0.0, metavar="SD",
                   help="torque noise SD at zero command, of the limit (default 0; v2: 0.005)")
    e.add_argument("--motor-noise-lowpass", type=float, default=0.04, metavar="SECONDS",
                   help="the noise's activation low-pass (default %(default)s s)")
    a = p.parse_args(argv)
    if a.templates is None:
        from squatsim.resources import data_path, default_banks

        a.templates = data_path("templates-optimal")
        experiment_given = (a.perturbation_gain != DEFAULT_GAIN or a.motor_noise > 0
                            or a.motor_noise_floor > 0)
        if a.bank is None and a.subjects is None and not experiment_given:
            a.bank = default_banks()  # the shipped templates' task: its banks (data/bank-noisy)
    if not 0 < a.alpha < 1:
        p.error(f"--alpha must be in (0, 1), got {a.alpha}")
    methods = [m.strip() for m in a.methods.split(",") if m.strip()]
    if not 0 <= a.perturbation_gain <= 100:
        p.error(f"--perturbation-gain must be in [0, 100], got {a.perturbation_gain}")
    for name in ("motor_noise", "motor_noise_floor"):
        if not 0 <= getattr(a, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be in [0, 1), got {getattr(a, name)}")
    experiment = (a.perturbation_gain != DEFAULT_GAIN or a.motor_noise > 0
                  or a.motor_noise_floor > 0)
    if a.subjects is None and experiment and a.bank is not None:
        p.error("--bank: give either a bank or the experiment's --perturbation-gain / "
                "--motor-noise, which build one for the reference body")
    if a.subjects is None and not experiment:
        from irl.evaluate import evaluate_human

        return evaluate_human(files=a.files, templates=a.templates, out=a.out, model=a.model,
                              methods=methods, units=a.units, forward_sign=a.forward_sign,
                              truth=a.truth, augment=a.augment, preset_name=a.preset,
                              seed=a.seed, bank=a.bank, npe=a.npe, alpha=a.alpha,
                              timing=a.timing)
    for name in ("bank", "npe", "model"):
        if getattr(a, name) is not None:
            p.error(f"--{name} does not apply with --subjects (each body has a bank of its own)")
    if a.bank_size < 1 or a.bank_observations < 1:
        p.error("--bank-size and --bank-observations must be >= 1")
    if a.workers < 1:
        p.error(f"--workers must be >= 1, got {a.workers}")
    if a.backend not in ("local", "ray"):
        p.error(f"--backend must be local or ray, got {a.backend!r}")
    try:
        from squatsim.physics.noise import MotorNoise

        a.noise = (MotorNoise(a.motor_noise, a.motor_noise_floor, a.motor_noise_lowpass)
                   if a.motor_noise > 0 or a.motor_noise_floor > 0 else None)
    except ValueError as err:
        p.error(f"--motor-noise: {err}")
    from irl.human import METHOD_NAMES

    unknown = [m for m in methods if m not in METHOD_NAMES]
    if unknown:
        p.error(f"--methods: unknown {', '.join(unknown)}; choose from {', '.join(METHOD_NAMES)}")
    return own_bodies(a, methods)


def own_bodies(a: argparse.Namespace, methods: list[str]) -> int:
    """``squatsim irl human --subjects`` (or with the experiment's settings alone): the banks of
    the table's bodies (or of the reference body) for the experiment, then the evaluation."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from irl.evaluate import evaluate_human_groups
    from plumbing.files import write_json_atomic
    from squatsim.optimal.options import named_task
    from squatsim.physics.body import REFERENCE_BODY
    from squatsim.studies.body_banks import (
        BankSpec,
        SubjectsTableError,
        body_bank,
        group_by_body,
        read_subjects,
    )

    if a.subjects is None:  # the experiment's bank on the reference body, for every file
        groups, failed = [([REFERENCE_BODY], list(a.files))], []
    else:
        try:
            table = read_subjects(a.subjects)
        except SubjectsTableError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        groups, failed = group_by_body(a.files, table, table=a.subjects, units=a.units,
                                       forward_sign=a.forward_sign)
    for msg in failed:
        print(f"error: {msg}", file=sys.stderr)
    solver = replace(named_task("well-posed", a.search)[1],
                     perturbation_gain=a.perturbation_gain)
    spec = BankSpec(n=a.bank_size, seed=a.bank_seed, observations=a.bank_observations,
                    solver=solver, motor_noise=a.noise)
    banks = []
    for who, files in groups:
        label = "+".join(getattr(s, "subject", "reference-body") for s in who)
        try:
            banks.append((label, files, body_bank(
                who[0], spec, a.bank_cache, log=lambda m: print(m, flush=True),
                workers=a.workers, backend=a.backend, ray_address=a.ray_address)))
        except (ValueError, RuntimeError) as exc:
            msg = f"{label}: body bank: {exc}"
            print(f"error: {msg}", file=sys.stderr)
            failed.append(msg)
    if not banks:
        print("error: no subject could be evaluated", file=sys.stderr)
        return 2
    Path(a.out).mkdir(parents=True, exist_ok=True)
    write_json_atomic(Path(a.out) / "experiment.json", {
        **spec.experiment(), "banks": {label: str(bank) for label, _, bank in banks},
        "bank": {"n": spec.n, "seed": spec.seed, "observations": spec.observations}})
    return evaluate_human_groups(banks, a.templates, a.out, failed=failed,
                                 methods=methods, units=a.units,
                                 forward_sign=a.forward_sign, truth=a.truth,
                                 preset_name=a.preset, seed=a.seed, alpha=a.alpha)

