"""Speed of the reference optimal-control solver on one core, against the issue's targets.

Prints the wall time of one optimal solution from a cold start (the step-count search
included), of the 11-omega grid solved in sequence (each warm-started from the last), and the
ratio to the targets (10 s and 2 min). Every solution is replayed in the simulator, so the
printout also says whether each one stands up and how far its replayed return is from the
solver's.

Example: python scripts/bench_optimal.py
"""

from __future__ import annotations

import argparse
import os
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--omega", type=float, default=0.5, help="omega of the single solve")
    parser.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from squatsim.optimal import OptimalConfig, OptimalSolver, replay
    from squatsim.reference import GRID
    from squatsim.task import WELL_POSED_PHYSICS, WELL_POSED_TASK, TaskConfig

    task, config = TaskConfig(**WELL_POSED_TASK), OptimalConfig(**WELL_POSED_PHYSICS)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    sol = OptimalSolver(task=task, config=config).solve(args.omega)
    single = time.perf_counter() - t0
    print(f"one solution (omega {args.omega}, cold start): {single:6.1f} s   target 10 s   "
          f"ratio {single / 10:.2f}x  ({sol.steps} steps, {sol.status})")

    solver = OptimalSolver(task=task, config=config)
    t0 = time.perf_counter()
    worst = 0.0
    for omega in GRID:
        s = solver.solve(omega)
        rep = replay(s, task=TaskConfig(omega=omega, **WELL_POSED_TASK), config=config)
        worst = max(worst, abs(rep.episode_return - s.predicted_return))
        print(f"  omega {omega:.1f}: {s.duration:.2f} s rise, return {s.predicted_return:.2f}, "
              f"replay {rep.termination_reason}")
    grid = time.perf_counter() - t0
    print(f"11-omega grid (warm starts, replays included): {grid:6.1f} s   target 120 s   "
          f"ratio {grid / 120:.2f}x; largest |replay - solver| return {worst:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
