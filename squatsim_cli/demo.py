"""``squatsim demo``: the main job on small defaults (``scripts/demo.py``)."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from squatsim_cli import options

ROOT = Path(__file__).resolve().parent.parent
CACHED_TEMPLATES = ROOT / "data" / "templates-quick"
CACHED_SUBJECTS = ROOT / "data" / "demo-subjects"

DEMO = """\
The main job on small defaults: the whole chain from templates to omega estimates.

1. templates: the cached quick-preset set in data/templates-quick (or --templates DIR, or
   --fresh to train them now with the quick preset, about 20 min on 2 cores);
2. IRL-TM and IRL-DANN on them (fast preset), with figures and metrics.json;
3. omega estimates for the demo subjects (data/demo-subjects: simulated people at known omegas,
   100 Hz, measurement noise, other body sizes; with --fresh they are simulated anew);
4. the table of true vs estimated omega is printed (by evaluate_human).

Example: squatsim demo --out runs/demo
"""


def run_demo(out: Path, *, templates: Path | None = None, subjects: Path | None = None,
             fresh: bool = False, workers: int = 2, seed: int = 0) -> int:
    """The demo's steps (see ``DEMO``); returns the exit status."""
    from irl.cli import evaluate_human, evaluate_irl

    if fresh:
        from squatsim.subjects import simulate_subjects
        from squatsim.templates import OptionError, generate_templates

        templates = templates or out / "templates"
        try:
            summary = generate_templates(templates, preset="quick", workers=workers, seed=seed)
        except OptionError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        if summary["failed"] or summary["interrupted"]:
            print("error: template generation did not finish; re-run to resume", file=sys.stderr)
            return 1
        subjects = subjects or out / "subjects"
        simulate_subjects(templates, subjects, seed=seed)
    templates = Path(templates or CACHED_TEMPLATES)
    subjects = Path(subjects or CACHED_SUBJECTS)

    print(f"== IRL-TM and IRL-DANN on {templates}")
    irl_out = out / "irl"
    code = evaluate_irl(templates, irl_out, preset_name="fast", workers=workers, seed=seed)
    if code:
        return code
    print(f"\n== omega of the demo subjects in {subjects}")
    csvs = sorted((p for p in subjects.glob("*.csv") if p.name != "truth.csv"), key=str)
    truth = subjects / "truth.csv"
    return evaluate_human(csvs, templates, out / "subjects", model=irl_out / "irl_dann.pt",
                          truth=truth if truth.exists() else None)


def main(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim demo`` (``scripts/demo.py``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = options.parser(prog, DEMO)
    options.add_out(parser, Path("runs/demo"))
    parser.add_argument("--templates", type=Path, default=None,
                        help=f"template dataset (default: {CACHED_TEMPLATES.relative_to(ROOT)})")
    parser.add_argument("--subjects", type=Path, default=None,
                        help=f"subject CSV folder (default: {CACHED_SUBJECTS.relative_to(ROOT)})")
    parser.add_argument("--fresh", action="store_true",
                        help="train the quick-preset templates and simulate the subjects now")
    options.add_workers(parser, 2)
    options.add_seed(parser)
    args = parser.parse_args(argv)
    return run_demo(args.out, templates=args.templates, subjects=args.subjects,
                    fresh=args.fresh, workers=args.workers, seed=args.seed)
