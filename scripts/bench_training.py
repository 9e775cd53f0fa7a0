"""Training throughput: this project's solver vs SB3's defaults, same env and step budget, one run.

Baseline: ``PPO("MlpPolicy", DummyVecEnv([one SquatToStandEnv]))`` with SB3 defaults. Both are
evaluated on the same full-squat episodes (deterministic and stochastic policy).
Example: python scripts/bench_training.py --steps 500000 --omega 0.5
"""

from __future__ import annotations

import argparse
import time


def main(argv: list[str] | None = None) -> int:
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from squatsim.envs.squat_to_stand import SquatToStandEnv
    from squatsim.solver import SolverConfig, evaluate_policy, train_policy

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=500_000)
    parser.add_argument("--omega", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=50)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    def success(model) -> tuple[float, float]:
        rates = []
        for det in (True, False):
            eps = evaluate_policy(model, args.omega, args.eval_episodes, seed=777,
                                  deterministic=det)
            rates.append(float(np.mean([e.success for e in eps])))
        return rates[0], rates[1]

    t0 = time.perf_counter()
    ours, result = train_policy(args.omega, args.seed, SolverConfig(total_steps=args.steps))
    ours_time = time.perf_counter() - t0
    ours_rate = result.steps / ours_time

    env = DummyVecEnv([lambda: SquatToStandEnv(omega=args.omega)])
    base = PPO("MlpPolicy", env, seed=args.seed, device="cpu", verbose=0)
    t0 = time.perf_counter()
    base.learn(args.steps)
    base_time = time.perf_counter() - t0
    base_rate = args.steps / base_time

    s_ours, s_base = success(ours), success(base)
    print(f"{'solver':32s} {'steps':>9s} {'wall s':>8s} {'steps/s':>9s} {'success det/stoch':>18s}")
    print(f"{'this project (batched, PPO)':32s} {result.steps:9d} {ours_time:8.1f} "
          f"{ours_rate:9.0f} {s_ours[0]:8.2f} / {s_ours[1]:.2f}")
    print(f"{'SB3 defaults (1 env)':32s} {args.steps:9d} {base_time:8.1f} {base_rate:9.0f} "
          f"{s_base[0]:8.2f} / {s_base[1]:.2f}")
    ratio = ours_rate / base_rate
    ok = ratio >= 5 and max(s_ours) >= max(s_base)
    print(f"throughput ratio {ratio:.1f}x (target >= 5x with no loss of success): "
          f"{'met' if ok else 'not met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
