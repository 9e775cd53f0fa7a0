"""Generate template COM trajectories (thesis Algorithm 4): PPO per (omega, trial), resumable.

Examples:
  python scripts/generate_templates.py --preset smoke --out runs/templates-smoke
  python scripts/generate_templates.py --preset quick --out runs/templates --workers 2
  python scripts/generate_templates.py --preset quick --solver conditioned --out runs/cond
  RAY_ADDRESS=auto python scripts/generate_templates.py --preset thesis --backend ray --out DIR
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _omegas(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of numbers: {text!r}") from err


def main(argv: list[str] | None = None) -> int:
    from squatsim.templates import PRESETS, SOLVERS, OptionError, generate_templates

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", default="quick", help=f"one of {', '.join(PRESETS)}")
    parser.add_argument("--omegas", type=_omegas, help="e.g. 0.0,0.5,1.0 (default: preset's)")
    parser.add_argument("--trials", type=int, help="trials per omega (default: preset's)")
    parser.add_argument("--steps", type=int, help="PPO steps per training (default: preset's)")
    parser.add_argument("--solver", default="per-omega",
                        help=f"{' or '.join(SOLVERS)}: one training per (omega, trial), or one "
                             "omega-conditioned training per trial")
    parser.add_argument("--pool-radius", type=float, dest="pool_radius",
                        help="per-omega solver: a unit may use the same trial's policy trained "
                             "at an omega this close if it earns more of the unit's own reward "
                             "(default: preset's, 0.1; 0 = each unit's own policy)")
    parser.add_argument("--workers", type=int, help="parallel trainings (default: all cores)")
    parser.add_argument("--backend", default="local", help="local (default) or ray")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/templates"))
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        summary = generate_templates(
            args.out, preset=args.preset, omegas=args.omegas, trials=args.trials,
            steps=args.steps, workers=args.workers, backend=args.backend, seed=args.seed,
            show_progress=not args.quiet, solver=args.solver, pool_radius=args.pool_radius)
    except OptionError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for unit in summary["failed"]:
        print(f"error: unit {unit['label']}: {unit['error']}", file=sys.stderr)
    done = summary["finished"]
    print(json.dumps({k: v for k, v in summary.items() if k != "finished"} |
                     {"finished": len(done)}, indent=None))
    for unit in done:
        src = unit.get("policy_omega")
        via = "" if src is None or src == unit["omega"] else f", policy of omega={src:.2f}"
        print(f"{unit['label']}: eval success {unit['success_rate']:.2f} "
              f"({unit['wall_time_s']:.0f} s{via})")
    if summary["interrupted"]:
        print("interrupted: finished units are on disk; re-run the same command to resume",
              file=sys.stderr)
        return 130
    return 1 if summary["failed"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
