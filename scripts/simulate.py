"""Run N headless squat-to-stand episodes and write their COM trajectories to CSV.

The CSV has the schema the IRL tools read (``time``, ``com_x``, ``com_y`` in s and m, plus
``trial``); a summary line per episode is printed.
Example: python scripts/simulate.py --episodes 5 --policy random --out runs/sim.csv
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from comtraj import write_csv
    from squatsim.rollout import load_policy, simulate, to_trajectories

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--policy", default="zero",
                        help="'zero' (default), 'random', or an SB3 PPO .zip file")
    parser.add_argument("--omega", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=8.0)
    parser.add_argument("--perturbation-gain", type=float, default=30.0)
    parser.add_argument("--out", type=Path, default=Path("runs/simulated_com.csv"))
    args = parser.parse_args(argv)
    try:
        policy = load_policy(args.policy, seed=args.seed)
        env_kwargs = dict(omega=args.omega, time_limit=args.time_limit,
                          perturbation_gain=args.perturbation_gain)
        records = simulate(args.episodes, policy, env_kwargs, seed=args.seed)
        path = write_csv(args.out, to_trajectories(records, subject="simulated"))
    except (ValueError, FileNotFoundError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for k, r in enumerate(records, start=1):
        print(f"trial {k}: seed={r.seed} steps={len(r.time) - 1} outcome={r.termination_reason} "
              f"return={r.episode_return:.1f}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
