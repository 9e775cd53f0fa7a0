"""Template dataset from the reference optimal-control solver (comtraj format), resumable.

One optimal rise per (omega, trial): trial 1 from the env's noise-free squat, the others from
start poses perturbed by --start-noise rad (the spread IRL-DANN needs). Every solution is
replayed in the simulator and the replay is stored. evaluate_irl.py, evaluate_human.py and
analyse_templates.py read the result unchanged.

Example: python scripts/optimal_templates.py --omegas 0,0.5,1 --trials 2 --out runs/optimal
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _omegas(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--omegas: not a comma-separated list of numbers: "
                                         f"{text!r}") from None
    if not values or not all(0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"--omegas: values must lie in [0, 1], got {text!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--omegas", type=_omegas, default=None,
                        help="comma-separated omegas (default 0.0, 0.1, ..., 1.0)")
    parser.add_argument("--trials", type=int, default=3, help="start poses per omega")
    parser.add_argument("--start-noise", type=float, default=0.03,
                        help="uniform noise on the start angles of trials 2.. (rad)")
    parser.add_argument("--body-height", type=float, default=None, help="stature (m)")
    parser.add_argument("--body-mass", type=float, default=None, help="mass (kg)")
    parser.add_argument("--sex", choices=("male", "female"), default="male")
    parser.add_argument("--task", choices=("well-posed", "thesis"), default="well-posed",
                        help="the candidate well-posed task (docs/deviations.md S14-S17) or "
                             "the thesis's literal reward and pinned joint")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error(f"--trials must be >= 1, got {args.trials}")
    if not 0.0 <= args.start_noise <= 0.2:
        parser.error(f"--start-noise must be in [0, 0.2] rad, got {args.start_noise}")

    from squatsim.body import REFERENCE_BODY, REFERENCE_HEIGHT, REFERENCE_MASS, BodyModel
    from squatsim.optimal import OptimalConfig
    from squatsim.reference import GRID, write_optimal_templates
    from squatsim.task import WELL_POSED_PHYSICS, WELL_POSED_TASK

    try:
        body = REFERENCE_BODY if (args.body_height, args.body_mass, args.sex) == (
            None, None, "male") else BodyModel.from_anthropometry(
            args.body_height or REFERENCE_HEIGHT, args.body_mass or REFERENCE_MASS, args.sex)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.task == "thesis":
        task, config = {}, OptimalConfig(support="thesis", backward_push=False)
    else:
        task, config = dict(WELL_POSED_TASK), OptimalConfig(**WELL_POSED_PHYSICS)
    out = write_optimal_templates(args.out, args.omegas or GRID, body=body, trials=args.trials,
                                  start_noise=args.start_noise, seed=args.seed, task=task,
                                  config=config)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
