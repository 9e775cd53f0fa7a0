"""The main job on small built-in defaults: simulate a few headless squat-to-stand episodes,
write their COM trajectories to CSV and one episode as MP4.

Example: python scripts/demo.py --out runs/demo
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main(argv: list[str] | None = None) -> int:
    from comtraj import write_csv
    from squatsim.rollout import load_policy, render_episode, simulate, to_trajectories

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("runs/demo"))
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--omega", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        policy = load_policy("random", seed=args.seed)
        records = simulate(args.episodes, policy, {"omega": args.omega}, seed=args.seed)
        csv_path = write_csv(args.out / "com.csv", to_trajectories(records, subject="demo"))
        mp4, record, n_frames = render_episode({"omega": args.omega}, policy,
                                               args.out / "episode.mp4", seed=args.seed)
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for k, r in enumerate(records, 1):
        print(f"episode {k}: {len(r.time) - 1} steps, {r.termination_reason}, "
              f"return {r.episode_return:.1f}")
    print(f"wrote {csv_path} and {mp4} ({n_frames} frames)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
