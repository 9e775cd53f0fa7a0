"""Run the EPD Pong experiment (thesis section 4.7): python scripts/run_epd.py --preset smoke.

--analyse-only rebuilds the figures and tables of OUT/results/ from the run records in OUT/runs/
(no training); --results-dir writes them elsewhere. --agents, --repetitions and
--stage-episode-fractions change the preset's configuration (recorded in OUT/config.json).
"""

from __future__ import annotations

import argparse
import sys

from pong.experiment import PRESETS, ExperimentError, customise_config, run_experiment


def _fractions(text: str) -> list[float]:
    if text == "thesis":
        from pong.staging import THESIS_STAGE_EPISODE_FRACTIONS

        return list(THESIS_STAGE_EPISODE_FRACTIONS)
    try:
        return [float(x) for x in text.split(",")]
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"expected 'thesis' or three fractions, got {text!r}"
        ) from err


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="smoke", help=f"one of {', '.join(PRESETS)}")
    parser.add_argument("--out", default=None, help="output folder (default runs/epd_<preset>)")
    parser.add_argument("--workers", default="2", help="parallel runs (default 2)")
    parser.add_argument("--backend", default="local", help="local (processes) or ray")
    parser.add_argument("--ray-address", default=None, help="Ray cluster (default RAY_ADDRESS)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument(
        "--agents", default=None, help="comma-separated subset of AC,PDAC,NAC,NPDAC (default all)"
    )
    parser.add_argument("--repetitions", type=int, default=None, help="override the preset's")
    parser.add_argument(
        "--stage-episode-fractions",
        type=_fractions,
        default=None,
        metavar="F1,F2,F3|thesis",
        help="switch stages at these fractions of the episode budget instead of at the preset's "
        "frame counts ('thesis' = Table 2's 0.123,0.188,0.227)",
    )
    parser.add_argument(
        "--analyse-only",
        action="store_true",
        help="only rebuild the figures and tables from OUT's run records (no training)",
    )
    parser.add_argument(
        "--results-dir", default=None, help="with --analyse-only: write there (default OUT/results)"
    )
    args = parser.parse_args(argv)
    out = args.out or f"runs/epd_{args.preset}"
    if args.analyse_only:
        from pong.analysis import analyse_experiment

        try:
            result = analyse_experiment(out, folder=args.results_dir)
        except (OSError, ValueError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        print(f"results rebuilt from the run records in {out}: {result['folder']}")
        return 0
    if args.results_dir is not None:
        print("error: --results-dir needs --analyse-only", file=sys.stderr)
        return 2
    try:
        workers = int(args.workers)
    except ValueError:
        print(f"error: --workers must be a positive integer, got {args.workers!r}", file=sys.stderr)
        return 2
    agents = args.agents.split(",") if args.agents else None
    try:
        # checked once before any work; the hook then applies the same options
        customise_config(
            {"episodes": 1},
            agents=agents,
            repetitions=args.repetitions,
            stage_episode_fractions=args.stage_episode_fractions,
        )
        summary = run_experiment(
            args.preset,
            out,
            workers=workers,
            backend=args.backend,
            seed=args.seed,
            ray_address=args.ray_address,
            progress=not args.no_progress,
            config_hook=lambda c: customise_config(
                c,
                agents=agents,
                repetitions=args.repetitions,
                stage_episode_fractions=args.stage_episode_fractions,
            ),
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
