"""Write an MP4 of one EPD Pong episode: python scripts/render_pong.py --out pong.mp4."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pong.video import episode_frames, write_mp4


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="pong_episode.mp4", help="MP4 file to write")
    parser.add_argument(
        "--policy",
        default="follow",
        help="'follow' (scripted ball follower), 'random' or a saved SB3 .zip",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-frames", type=int, default=None, help="episode frame limit")
    parser.add_argument("--fps", type=int, default=30)
    args = parser.parse_args(argv)
    out = Path(args.out)
    if out.suffix.lower() != ".mp4":
        print(f"error: --out must end in .mp4, got {out}", file=sys.stderr)
        return 2
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        probe = out.parent / f".{out.name}.probe"
        probe.write_text("ok")
        probe.unlink()
    except OSError as err:
        print(f"error: cannot write to {out.parent}: {err.strerror}", file=sys.stderr)
        return 2
    try:
        frames = episode_frames(args.policy, seed=args.seed, max_frames=args.max_frames)
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    n = write_mp4(frames, out, fps=args.fps)
    print(f"wrote {n} frames to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
