"""Simulate a bank of (omega, trajectory) pairs from omega-conditioned policies.

Examples:
  # 2000 rollouts with omega drawn uniformly from [0, 1] (training data for posteriors)
  python scripts/make_bank.py --templates runs/cond --prior 2000 --out runs/banks/train.npz
  # 40 rollouts at each off-grid omega (a parameter-recovery test set)
  python scripts/make_bank.py --templates runs/cond --omegas 0.05,0.15,0.25 --per-omega 40 \\
      --out runs/banks/test.npz
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from squatsim.bank import simulate_bank

    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--templates", type=Path, required=True,
                   help="a template dataset made with --solver conditioned (has the policies)")
    p.add_argument("--prior", type=int, help="number of omegas drawn uniformly from [0, 1]")
    p.add_argument("--omegas", help="comma list of omegas (instead of --prior)")
    p.add_argument("--per-omega", type=int, default=20, help="rollouts per --omegas value")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--deterministic", action="store_true", help="mean actions (default: sampled)")
    p.add_argument("--out", type=Path, required=True, help="bank file (.npz; meta in .npz.json)")
    a = p.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    if (a.prior is None) == (a.omegas is None):
        print("error: give exactly one of --prior N and --omegas LIST", file=sys.stderr)
        return 2
    if a.prior is not None:
        if a.prior < 1:
            print(f"error: --prior: must be >= 1, got {a.prior}", file=sys.stderr)
            return 2
        omegas = rng.uniform(0.0, 1.0, a.prior)
    else:
        try:
            values = [float(v) for v in a.omegas.split(",") if v.strip()]
        except ValueError:
            print(f"error: --omegas: not a comma list of numbers: {a.omegas!r}", file=sys.stderr)
            return 2
        outside = [v for v in values if not 0.0 <= v <= 1.0]
        if outside or not values:
            print(f"error: --omegas: {outside[0] if outside else a.omegas!r} is outside [0, 1]"
                  if outside else "error: --omegas: give one or more values", file=sys.stderr)
            return 2
        if a.per_omega < 1:
            print(f"error: --per-omega: must be >= 1, got {a.per_omega}", file=sys.stderr)
            return 2
        omegas = np.repeat(values, a.per_omega)
    try:
        bank = simulate_bank(a.templates, omegas, seed=a.seed, deterministic=a.deterministic)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    bank.meta["prior"] = "uniform(0, 1)" if a.prior is not None else f"grid {a.omegas}"
    path = bank.save(a.out)
    c = bank.meta["counts"]
    print(f"wrote {path}: {len(bank)} trajectories ({c['success']} of {c['episodes']} rollouts "
          f"succeeded, {c['usable']} usable)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
