"""Speed of the simulator: raw mj_step, the single env, and the batched vector env, side by side;
then the cost of rendering, as frames/s at 480x480.

Raw physics = ``mj_step`` on the same single-body model with the same frame skip, no Python per
substep and no perturbation; the target is vector env >= 50 % of it per env step.

Rendering: the env's plain ``render()`` (MuJoCo's scene from the model's camera, no decoration)
is the baseline; against it the rollout renderer of ``squatsim.render`` without and with the
overlay, two panels side by side (per picture), and the same plus H.264 encoding. The frames
replay a rise from the squat to standing with a push, so the COM trail grows as in an episode.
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
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20000, help="env steps per measurement")
    parser.add_argument("--frame-skip", type=int, default=10)
    parser.add_argument("--n-envs", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--render-frames", type=int, default=100,
                        help="frames per rendering measurement (0: skip rendering)")
    parser.add_argument("--render-only", action="store_true", help="skip the physics rows")
    parser.add_argument("--baseline-xml", default=None,
                        help="also time a plain render of this MJCF, e.g. the model before the "
                             "rollout renderer: git show 7f651ba:models/squat_to_stand.xml")
    args = parser.parse_args(argv)
    if args.render_frames < 0:
        parser.error("--render-frames: must be >= 0")
    if not args.render_only:
        _bench_physics(args)
    if args.render_frames:
        _bench_render(args.render_frames, baseline_xml=args.baseline_xml)
    return 0


def _bench_physics(args: argparse.Namespace) -> None:
    """Env steps/s of raw MuJoCo, the single env and the vector env."""
    from squatsim.body import REFERENCE_BODY
    from squatsim.envs.squat_to_stand import SquatToStandEnv
    from squatsim.model import build_model, squat_pose
    from squatsim.vec_env import make_vec_env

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


def _bench_render(n_frames: int, size: int = 480, baseline_xml: str | None = None) -> None:
    """Frames/s of the plain render and of the rollout renderer, at ``size`` x ``size``."""
    import os
    import tempfile
    from pathlib import Path

    os.environ.setdefault("MUJOCO_GL", "egl")
    from squatsim.body import REFERENCE_BODY
    from squatsim.envs.squat_to_stand import SquatToStandEnv
    from squatsim.model import squat_pose
    from squatsim.render import RolloutRenderer, side_by_side
    from squatsim.rollout import write_mp4

    q0 = squat_pose(REFERENCE_BODY, 2.0, 1.9)
    poses = [q0 * (1 - k / (n_frames - 1)) for k in range(n_frames)]
    pushes = -2500 * np.sin(np.linspace(0, np.pi, n_frames))
    envs = [SquatToStandEnv(render_mode="rgb_array", width=size, height=size) for _ in range(2)]
    for env in envs:
        env.reset(seed=0)
    sims = [env.batch.sim for env in envs]

    def pose(k: int) -> None:
        for sim in sims:
            sim.qpos[0], sim.qvel[0] = poses[k], 0.0
            sim.forward()
            sim.perturbation[0] = pushes[k]

    def plain():
        for k in range(n_frames):
            pose(k)
            envs[0].render()

    renderers = [RolloutRenderer(sim, width=size, height=size) for sim in sims]
    bare = RolloutRenderer(sims[0], width=size, height=size, overlay=False)

    def decorated(renderer=renderers[0]):
        renderer.reset()
        for k in range(n_frames):
            pose(k)
            renderer.frame(0.02 * k, 0.5, "A")

    def pair():
        for r in renderers:
            r.reset()
        for k in range(n_frames):
            pose(k)
            yield side_by_side([r.frame(0.02 * k, 0.5, "A") for r in renderers])

    def consume(pictures) -> None:
        for _ in pictures:
            pass

    tmp = Path(tempfile.mkdtemp())
    rows = [("env.render() (plain render of this model)", _rate(plain, n_frames, 2))]
    if baseline_xml:
        old = mujoco.MjModel.from_xml_path(baseline_xml)
        data = mujoco.MjData(old)
        with mujoco.Renderer(old, height=size, width=size) as renderer:
            def old_plain():
                for k in range(n_frames):
                    data.qpos[:3] = poses[k]
                    mujoco.mj_forward(old, data)  # lights too: mj_kinematics alone leaves them off
                    renderer.update_scene(data, camera="side")
                    renderer.render()

            rows.insert(0, (f"plain render of {Path(baseline_xml).name}",
                            _rate(old_plain, n_frames, 2)))
    rows += [
        ("rollout renderer, no overlay", _rate(lambda: decorated(bare), n_frames, 2)),
        ("rollout renderer + overlay", _rate(decorated, n_frames, 2)),
        ("2 panels side by side (pictures/s)", _rate(lambda: consume(pair()), n_frames, 2)),
        ("2 panels + H.264 MP4 (pictures/s)",
         _rate(lambda: write_mp4(pair(), tmp / "b.mp4", 50), n_frames, 2)),
    ]
    for r in (*renderers, bare):
        r.close()
    for env in envs:
        env.close()
    base = rows[0][1]  # the first row is the baseline
    print(f"\nrendering at {size}x{size} ({n_frames} frames, best of 2; baseline: first row)")
    print(f"{'what':48s} {'frames/s':>12s} {'vs base':>8s}")
    for label, rate in rows:
        print(f"{label:48s} {rate:12.1f} {rate / base:8.2f}")


if __name__ == "__main__":
    raise SystemExit(main())
