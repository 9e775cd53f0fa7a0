"""Simulate demo "subjects" at known omegas into COM CSVs (100 Hz, measurement noise, each with
a body of its own size), plus truth.csv: from a template dataset's policies (--templates), or by
default from the reference optimal-control solver for each subject's own body, in the
well-posed task (docs/deviations.md S14-S17).

Examples: python scripts/make_demo_subjects.py --out runs/subjects
          python scripts/make_demo_subjects.py --templates runs/templates-quick --out runs/subjects
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from comtraj import DatasetError
    from squatsim.subjects import simulate_optimal_subjects, simulate_subjects

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--templates", type=Path, default=None,
                        help="template dataset whose policies play the subjects (default: the "
                             "optimal-control solver)")
    parser.add_argument("--out", type=Path, default=Path("runs/demo-subjects"))
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--rate", type=float, default=100.0, help="sampling rate (Hz)")
    parser.add_argument("--noise-mm", type=float, default=2.0, help="measurement noise SD (mm)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        if args.templates is None:
            summary = simulate_optimal_subjects(args.out, trials=args.trials, rate_hz=args.rate,
                                                noise_mm=args.noise_mm, seed=args.seed)
        else:
            summary = simulate_subjects(args.templates, args.out, trials=args.trials,
                                        rate_hz=args.rate, noise_mm=args.noise_mm,
                                        seed=args.seed)
    except (DatasetError, ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for s in summary:
        print(f"{s['subject']}: omega={s['omega']} {s['sex']} {s['height']} m {s['mass']} kg, "
              f"{s['trials']} trials ({s['attempts']} attempts)")
    print(f"wrote {args.out}")
    return 0 if all(s["trials"] for s in summary) else 1


if __name__ == "__main__":
    raise SystemExit(main())
