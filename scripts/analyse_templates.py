"""Figures 12 and 13 of the thesis from a template dataset, the numbers behind them as CSV, and
the validation (area and total torque decrease with omega: Spearman <= -0.8 each).

Example: python scripts/analyse_templates.py --templates runs/templates --out runs/analysis
         [--videos] [--video-omegas 0.0,0.5,1.0]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main(argv: list[str] | None = None) -> int:
    from comtraj import DatasetError
    from squatsim.analysis import SPEARMAN_BAR, analyse, render_omega_videos

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--templates", type=Path, required=True)
    parser.add_argument("--out", type=Path, default=Path("runs/analysis"))
    parser.add_argument("--videos", action="store_true", help="an MP4 rollout per omega")
    parser.add_argument("--video-omegas", default=None, help="e.g. 0.0,1.0 (default: all)")
    args = parser.parse_args(argv)
    try:
        result = analyse(args.templates, args.out)
    except (DatasetError, ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{'omega':>6} {'trials':>6} {'success':>8} {'area':>16} {'total torque (N m s)':>24}")
    for s in result["summary"]:
        print(f"{s.omega:6.2f} {s.n_trials:6d} {s.success_rate:8.2f} "
              f"{s.area_mean:9.4f} ± {s.area_sem:<6.4f} "
              f"{s.torque_mean:14.1f} ± {s.torque_sem:<8.1f}")
    rho = result["spearman"]
    if any(v != v for v in rho.values()):  # NaN: fewer than 3 omegas
        verdict = "cannot be checked (needs 3 or more omegas)"
    else:
        verdict = "holds" if result["passes"] else "does NOT hold"
    print(f"Spearman(area, omega) = {rho['area']:.3f}; Spearman(total torque, omega) = "
          f"{rho['total_torque']:.3f}; validation (both <= {SPEARMAN_BAR}) {verdict}")
    if result["neighbour_policies"]:
        print(f"policy pool: {result['neighbour_policies']} of {result['units']} units use the "
              f"policy of a neighbouring omega, which earned more of their own reward "
              f"(column policy_omega of unit_metrics.csv)")
    if args.videos:
        omegas = [float(v) for v in args.video_omegas.split(",")] if args.video_omegas else None
        for path in render_omega_videos(args.templates, args.out, omegas):
            print(f"wrote {path}")
    print(f"wrote figures and CSVs to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
