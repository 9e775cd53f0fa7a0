"""What omega does to the optimum of the task, and whether the time limit matters.

Solves the 11-omega grid with the reference optimal-control solver under time limits of 8 s and
12 s, replays every solution in the simulator, and writes OUT/study.json (per omega: rise
duration, returns, normalised area, total torque, peak lean, path) with the Spearman
correlations with omega and the time-limit differences, printed at the end.

Example: python scripts/optimal_study.py --out results/optimal-study
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", choices=("well-posed", "thesis"), default="well-posed")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    from comtraj.dataset import atomic_file
    from squatsim.optimal import OptimalConfig
    from squatsim.reference import tradeoff_study

    if args.task == "thesis":
        result = tradeoff_study(task={}, config=OptimalConfig(support="thesis",
                                                              backward_push=False))
    else:
        result = tradeoff_study()
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_file(args.out / "study.json") as fh:
        json.dump(result, fh, indent=1)
    for key, value in result["summary"].items():
        print(f"{key}: {value:.3f}" if isinstance(value, float) else f"{key}: {value}")
    print(f"wrote {args.out / 'study.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
