"""Run the EPD Pong experiment (thesis section 4.7): python scripts/run_epd.py --preset smoke."""

from __future__ import annotations

import argparse
import sys

from pong.experiment import PRESETS, ExperimentError, run_experiment


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="smoke", help=f"one of {', '.join(PRESETS)}")
    parser.add_argument("--out", default=None, help="output folder (default runs/epd_<preset>)")
    parser.add_argument("--workers", default="2", help="parallel runs (default 2)")
    parser.add_argument("--backend", default="local", help="local (processes) or ray")
    parser.add_argument("--ray-address", default=None, help="Ray cluster (default RAY_ADDRESS)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = parser.parse_args(argv)
    try:
        workers = int(args.workers)
    except ValueError:
        print(f"error: --workers must be a positive integer, got {args.workers!r}", file=sys.stderr)
        return 2
    out = args.out or f"runs/epd_{args.preset}"
    try:
        summary = run_experiment(
            args.preset,
            out,
            workers=workers,
            backend=args.backend,
            seed=args.seed,
            ray_address=args.ray_address,
            progress=not args.no_progress,
        )
    except ExperimentError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(
        f"{summary['ran']} of {summary['runs']} runs trained in {summary['wall_s']:.1f} s; "
        f"results in {summary['analysis']['folder']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
