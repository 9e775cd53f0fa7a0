"""Per-omega solver vs one omega-conditioned solver: train what is missing, then compare.

Runs (or resumes) both template datasets with the same preset, then prints per omega the success
rates, areas, total torques and the distance between the two solvers' templates, the Spearman
trends of each, and the total training wall time of each with their ratio.

Example:
  python scripts/compare_solvers.py --per-omega runs/templates-quick \\
      --conditioned runs/templates-cond --preset quick --out runs/compare
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from comtraj import DatasetError
    from squatsim.compare import compare_solvers
    from squatsim.templates import OptionError, generate_templates

    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--per-omega", type=Path, required=True, help="per-omega template dataset")
    p.add_argument("--conditioned", type=Path, required=True, help="conditioned template dataset")
    p.add_argument("--preset", default="quick", help="budget of any training still missing")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--no-train", action="store_true", help="compare the datasets as they are")
    p.add_argument("--out", type=Path, default=Path("runs/compare"))
    a = p.parse_args(argv)
    try:
        if not a.no_train:
            for root, kind in ((a.per_omega, "per-omega"), (a.conditioned, "conditioned")):
                s = generate_templates(root, preset=a.preset, workers=a.workers, solver=kind)
                if s["failed"]:
                    print(f"error: {kind}: {len(s['failed'])} training(s) failed; see "
                          f"{root}/generate.log", file=sys.stderr)
                    return 1
        result = compare_solvers(a.per_omega, a.conditioned, a.out)
    except (OptionError, DatasetError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print("success over all trials; area and torque over the trials with a template (n)")
    print(f"{'omega':>5} | {'success':^13} | {'area (n)':^19} | {'total torque':^15} | "
          f"{'template dist':>13} {'(trial-trial)':>13}")
    print(f"{'':>5} | {'per-ω':>6} {'cond':>6} | {'per-ω':>9} {'cond':>9} | "
          f"{'per-ω':>7} {'cond':>7} |")
    for r in result["rows"]:
        print(f"{r['omega']:5.2f} | {r['success_per_omega']:6.2f} {r['success_conditioned']:6.2f}"
              f" | {r['area_per_omega']:6.3f} ({r['trials_per_omega']}) "
              f"{r['area_conditioned']:6.3f} ({r['trials_conditioned']}) | "
              f"{r['torque_per_omega']:7.0f} {r['torque_conditioned']:7.0f} | "
              f"{r['template_distance']:13.3f} {r['per_omega_trial_distance']:13.3f}")
    for kind, s in result["solvers"].items():
        rho = s["spearman"]
        print(f"{kind}: {s['trainings']} trainings x {s['steps_per_training']} steps, "
              f"training wall time {s['training_wall_time_s']:.0f} s; Spearman area "
              f"{rho['area']:.2f}, total torque {rho['total_torque']:.2f}; min success "
              f"{s['min_success']:.2f}")
    print(f"training wall-time ratio per-omega / conditioned: {result['wall_time_ratio']:.2f}x")
    print(f"wrote {a.out}/comparison.csv, comparison.json, comparison.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
