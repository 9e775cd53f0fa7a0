"""Write an MP4 of one squat-to-stand episode (headless), with the whole-body COM drawn in red.

Example: MUJOCO_GL=egl python scripts/render_rollout.py --policy runs/policy.zip --omega 0.3
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main(argv: list[str] | None = None) -> int:
    from squatsim.rollout import load_policy, render_episode

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--policy", default="zero",
                        help="'zero' (default), 'random', or an SB3 PPO .zip file")
    parser.add_argument("--omega", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=8.0)
    parser.add_argument("--perturbation-gain", type=float, default=30.0)
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--out", type=Path, default=Path("runs/rollout.mp4"))
    args = parser.parse_args(argv)
    try:
        policy = load_policy(args.policy, seed=args.seed)
        env_kwargs = dict(omega=args.omega, time_limit=args.time_limit,
                          perturbation_gain=args.perturbation_gain)
        path, record, n_frames = render_episode(env_kwargs, policy, args.out, seed=args.seed,
                                                width=args.width, height=args.height)
    except (ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {path}: frames={n_frames} steps={len(record.time) - 1} "
          f"outcome={record.termination_reason} return={record.episode_return:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
