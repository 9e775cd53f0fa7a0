"""Speed of the simulator: raw mj_step, the single env, and the batched vector env, side by side.

Raw physics = ``mj_step`` on the same single-body model with the same frame skip, no Python per
substep and no perturbation; the target is vector env >= 50 % of it per env step.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np


def _rate(fn, n_steps: int, repeats: int = 3) -> float:
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = max(best, n_steps / (time.perf_counter() - t0))
    return best


def main(argv: list[str] | None = None) -> int:
    from squatsim.body import REFERENCE_BODY
    from squatsim.envs.squat_to_stand import SquatToStandEnv
    from squatsim.model import build_model, squat_pose
    from squatsim.vec_env import make_vec_env

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20000, help="env steps per measurement")
    parser.add_argument("--frame-skip", type=int, default=10)
    parser.add_argument("--n-envs", type=int, nargs="+", default=[64, 256])
    args = parser.parse_args(argv)
    fs, n = args.frame_skip, args.steps
    rng = np.random.default_rng(0)

    model = build_model(REFERENCE_BODY)
    data = mujoco.MjData(model)
    q0 = squat_pose(REFERENCE_BODY, 2.0, 1.9)

    def raw():
        data.qpos[:] = q0
        data.qvel[:] = 0
        for k in range(n):
            data.ctrl[:] = 0.3
            mujoco.mj_step(model, data, nstep=fs)
            if k % 50 == 0:
                data.qpos[:] = q0
                data.qvel[:] = 0

    raw_rate = _rate(raw, n)
    env = SquatToStandEnv(frame_skip=fs)
    actions = rng.uniform(-1, 1, (n, 3)).astype(np.float32)

    def single():
        env.reset(seed=0)
        for a in actions:
            if env.step(a)[2]:
                env.reset()

    rows = [(f"raw mj_step (1 body, frame skip {fs})", raw_rate),
            ("single env (gymnasium step)", _rate(single, n))]
    for n_envs in args.n_envs:
        for full_info in (True, False):
            vec = make_vec_env(n_envs, seed=0, full_info=full_info, frame_skip=fs)
            vec.reset()
            iters = max(1, n // n_envs)
            acts = rng.uniform(-1, 1, (iters, n_envs, 3))

            def vector(vec=vec, acts=acts):
                for a in acts:
                    vec.step(a)

            label = f"vector env, {n_envs} envs" + ("" if full_info else " (lean infos)")
            rows.append((label, _rate(vector, iters * n_envs)))

    print(f"{'what':48s} {'env steps/s':>12s} {'vs raw':>8s}")
    for label, rate in rows:
        print(f"{label:48s} {rate:12,.0f} {rate / raw_rate:8.2f}")
    best_vec = max(rate for label, rate in rows if label.startswith("vector"))
    verdict = "meets" if best_vec >= 0.5 * raw_rate else "misses"
    print(f"target: vector env >= 0.50 x raw per env step -> {best_vec / raw_rate:.2f} ({verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
