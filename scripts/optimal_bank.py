"""A bank of optimal rises at omegas drawn from U(0, 1), for parameter recovery (resumable).

Each rise is the reference solver's optimum from its own perturbed start, replayed in the
simulator, observed at --rate Hz with --noise m of Gaussian noise, and stored as its x = f(y)
path with its rise duration (comtraj.rise_duration). Solutions go to OUT/solutions/ as they
finish; the bank is OUT/bank.npz. Several processes may share one bank with --shard I/N; the
last one to finish (or a plain re-run) writes bank.npz.

Example: python scripts/optimal_bank.py --n 200 --seed 1 --out runs/optimal-bank/train
         python scripts/recovery.py --train-bank runs/optimal-bank/train/bank.npz \\
             --test-bank runs/optimal-bank/test/bank.npz --out runs/recovery-optimal
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def _shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shard: expected I/N, got {text!r}") from None
    if not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"--shard: need 0 <= I < N, got {text!r}")
    return i, n


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=40, help="number of rises (omega ~ U(0, 1))")
    parser.add_argument("--seed", type=int, default=0, help="draws of omega, starts and noise")
    parser.add_argument("--start-noise", type=float, default=0.03,
                        help="uniform noise on the start angles (rad)")
    parser.add_argument("--rate", type=float, default=100.0, help="sampling rate (Hz)")
    parser.add_argument("--noise", type=float, default=0.002, help="marker noise (m)")
    parser.add_argument("--shard", type=_shard, default=(0, 1), help="I/N: this process's share")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.n < 1:
        parser.error(f"--n must be >= 1, got {args.n}")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from squatsim.reference import bank_from_solutions, solve_bank

    try:
        solve_bank(args.out, args.n, seed=args.seed, start_noise=args.start_noise,
                   shard=args.shard[0], shards=args.shard[1])
        done = len(list((args.out / "solutions").glob("*.json")))
        if done < args.n:
            print(f"{done} of {args.n} rises solved; bank.npz is written when all are")
            return 0
        bank = bank_from_solutions(args.out, rate=args.rate, noise=args.noise, seed=args.seed)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    bank.save(args.out / "bank.npz")
    print(f"wrote {args.out / 'bank.npz'}: {len(bank)} rises ({bank.meta['counts']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
