"""``squatsim demo``: the main job on small defaults (``scripts/demo.py``)."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from squatsim.resources import DEFAULT_BANKS, data_path, default_banks
from squatsim_cli import options

CACHED_TEMPLATES = data_path("templates-optimal")
CACHED_SUBJECTS = data_path("demo-subjects")
CACHED_BANKS = default_banks()
#: the draws of each of DEFAULT_BANKS, as data/bank-noisy/README.md made them
FRESH_BANK_DRAWS = (["--n", "200", "--seed", "1"], ["--n", "40", "--at", "0,1", "--seed", "3"])
#: the same draws for the PPO policies' banks (squatsim ppo bank)
PPO_BANK_DRAWS = (["--prior", "200", "--seed", "1"],
                  ["--omegas", "0,1", "--per-omega", "20", "--seed", "3"])

DEMO = """\
The main job on small defaults: the whole chain from templates to omega estimates.

1. templates: the cached set in data/templates-optimal, noisy rises of the noisy body's reference
   (squatsim/SquatToStand-v2's motor noise, docs/deviations.md S21-S22) at omega 0, 0.1, ..., 1,
   20 standing rises each, each its own noise draw (or --templates DIR, or --fresh to solve the
   reference and make them, the subjects and the banks now, about 35 min on 2 cores; --fresh
   --ppo trains PPO instead: two omega-conditioned policies on the noisy body, 3M steps each,
   about 15-25 min on 2 cores, whose rises make the templates, play the subjects and fill the
   banks);
2. IRL-TM and IRL-DANN on them (quick preset), with figures and metrics.json;
3. omega estimates for the demo subjects (data/demo-subjects: simulated people at known omegas,
   each the noisy reference for its own body, executed with its own noise, 100 Hz, measurement
   noise; with --fresh they are simulated anew);
4. the table of true vs estimated omega is printed (by squatsim irl human): the posteriors and
   the misspecification test (a trial unlike every simulated rise is flagged, p < 0.01) are
   fitted on the cached banks of data/bank-noisy, the same reference's rises at omegas drawn
   from U(0, 1) and at the endpoints 0 and 1, observed like the lab (with --fresh they are
   solved anew too; with --templates DIR, the templates' own rises stand in for them).

The noise-free sets that were the default before are data/templates-optimal-v1 and
data/demo-subjects-v1 (squatsim demo --templates data/templates-optimal-v1 --subjects
data/demo-subjects-v1).

Example: squatsim demo --out runs/demo
"""


def run_demo(out: Path, *, templates: Path | None = None, subjects: Path | None = None,
             fresh: bool = False, ppo: bool = False, workers: int = 2, seed: int = 0) -> int:
    """The demo's steps (see ``DEMO``); returns the exit status."""
    from irl.evaluate import evaluate_human, evaluate_irl
    from irl.human import trial_files

    if fresh and not ppo:
        from squatsim.optimal.nlp import OptimalConfig
        from squatsim.optimal.noisy_reference import write_noisy_reference
        from squatsim.optimal.noisy_templates import write_noisy_templates
        from squatsim.optimal.reference import GRID
        from squatsim.physics.task import WELL_POSED_PHYSICS, WELL_POSED_TASK
        from squatsim.studies.subjects import simulate_noisy_subjects
        from squatsim_cli.optimal import bank

        reference = out / "reference"
        write_noisy_reference(reference, GRID, task=dict(WELL_POSED_TASK),
                              config=OptimalConfig(**WELL_POSED_PHYSICS))  # as optimal stochastic
        templates = templates or out / "templates"
        write_noisy_templates(templates, reference, seed=seed)
        subjects = subjects or out / "subjects"
        simulate_noisy_subjects(subjects, reference, seed=seed)
        banks = []
        for name, draws in zip(DEFAULT_BANKS, FRESH_BANK_DRAWS, strict=True):
            folder = out / "banks" / Path(name).stem
            code = bank(["--noisy", "--reference", str(reference), *draws, "--observations",
                         "10", "--workers", str(workers), "--bank-file", Path(name).name,
                         "--out", str(folder)])
            if code:
                return code
            banks.append(folder / Path(name).name)
    elif fresh:
        from squatsim.ppo.presets import NOISY_RECIPE
        from squatsim.ppo.templates import OptionError, generate_templates
        from squatsim.studies.subjects import simulate_subjects
        from squatsim_cli.datasets import bank

        templates = templates or out / "templates"
        try:
            summary = generate_templates(templates, preset="quick", workers=workers, seed=seed,
                                         **NOISY_RECIPE)
        except OptionError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        if summary["failed"] or summary["interrupted"]:
            print("error: template generation did not finish; re-run to resume", file=sys.stderr)
            return 1
        subjects = subjects or out / "subjects"
        simulate_subjects(templates, subjects, seed=seed)
        banks = []
        for name, draws in zip(DEFAULT_BANKS, PPO_BANK_DRAWS, strict=True):
            path = out / "banks" / Path(name).name
            code = bank(["--templates", str(templates), *draws, "--observations", "10",
                         "--out", str(path)])
            if code:
                return code
            banks.append(path)
    if not fresh:
        banks = CACHED_BANKS if templates is None else None
    templates = Path(templates or CACHED_TEMPLATES)
    subjects = Path(subjects or CACHED_SUBJECTS)

    print(f"== IRL-TM and IRL-DANN on {templates}")
    irl_out = out / "irl"
    code = evaluate_irl(templates, irl_out, preset_name="quick", workers=workers, seed=seed)
    if code:
        return code
    print(f"\n== omega of the demo subjects in {subjects}")
    csvs = trial_files(subjects)
    truth = subjects / "truth.csv"
    return evaluate_human(csvs, templates, out / "subjects", model=irl_out / "irl_dann.pt",
                          truth=truth if truth.exists() else None, bank=banks)


def main(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim demo`` (``scripts/demo.py``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = options.parser(prog, DEMO)
    options.add_out(parser, Path("runs/demo"))
    parser.add_argument("--templates", type=Path, default=None,
                        help="template dataset (default: the shipped data/templates-optimal)")
    parser.add_argument("--subjects", type=Path, default=None,
                        help="subject CSV folder (default: the shipped data/demo-subjects)")
    parser.add_argument("--fresh", action="store_true",
                        help="solve the templates and simulate the subjects now")
    parser.add_argument("--ppo", action="store_true",
                        help="with --fresh: train PPO on the noisy body instead and let its "
                             "policies make the templates, the subjects and the banks")
    options.add_workers(parser, 2)
    options.add_seed(parser)
    args = parser.parse_args(argv)
    if args.ppo and not args.fresh:
        parser.error("--ppo: only with --fresh (the cached templates are the solver's)")
    return run_demo(args.out, templates=args.templates, subjects=args.subjects,
                    fresh=args.fresh, ppo=args.ppo, workers=args.workers, seed=args.seed)
