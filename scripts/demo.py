"""The main job on small defaults: the whole chain from templates to omega estimates.

1. templates: the cached quick-preset set in data/templates-quick (or --templates DIR, or
   --fresh to train them now with the quick preset, about 20 min on 2 cores);
2. IRL-TM and IRL-DANN on them (fast preset), with figures and metrics.json;
3. omega estimates for the demo subjects (data/demo-subjects: simulated people at known omegas,
   100 Hz, measurement noise, other body sizes; with --fresh they are simulated anew);
4. the table of true vs estimated omega is printed (by evaluate_human).

Example: python scripts/demo.py --out runs/demo
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parent.parent
CACHED_TEMPLATES = ROOT / "data" / "templates-quick"
CACHED_SUBJECTS = ROOT / "data" / "demo-subjects"


def main(argv: list[str] | None = None) -> int:
    from irl.cli import evaluate_human_main, evaluate_irl_main

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("runs/demo"))
    parser.add_argument("--templates", type=Path, default=None,
                        help=f"template dataset (default: {CACHED_TEMPLATES.relative_to(ROOT)})")
    parser.add_argument("--subjects", type=Path, default=None,
                        help=f"subject CSV folder (default: {CACHED_SUBJECTS.relative_to(ROOT)})")
    parser.add_argument("--fresh", action="store_true",
                        help="train the quick-preset templates and simulate the subjects now")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out: Path = args.out
    templates, subjects = args.templates, args.subjects
    if args.fresh:
        from squatsim.subjects import simulate_subjects
        from squatsim.templates import OptionError, generate_templates

        templates = templates or out / "templates"
        try:
            summary = generate_templates(templates, preset="quick", workers=args.workers,
                                         seed=args.seed)
        except OptionError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        if summary["failed"] or summary["interrupted"]:
            print("error: template generation did not finish; re-run to resume", file=sys.stderr)
            return 1
        subjects = subjects or out / "subjects"
        simulate_subjects(templates, subjects, seed=args.seed)
    templates = templates or CACHED_TEMPLATES
    subjects = subjects or CACHED_SUBJECTS

    print(f"== IRL-TM and IRL-DANN on {templates}")
    irl_out = out / "irl"
    code = evaluate_irl_main(["--templates", str(templates), "--out", str(irl_out),
                              "--preset", "fast", "--workers", str(args.workers),
                              "--seed", str(args.seed)])
    if code:
        return code
    print(f"\n== omega of the demo subjects in {subjects}")
    csvs = sorted(str(p) for p in Path(subjects).glob("*.csv") if p.name != "truth.csv")
    human_out = out / "subjects"
    truth = Path(subjects) / "truth.csv"
    code = evaluate_human_main([*csvs, "--templates", str(templates), "--out", str(human_out),
                                "--model", str(irl_out / "irl_dann.pt"),
                                *(["--truth", str(truth)] if truth.exists() else [])])
    return code


if __name__ == "__main__":
    raise SystemExit(main())
