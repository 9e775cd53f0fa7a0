"""Speed measurements, each against its baseline or target: ``bench env``, ``bench training``,
``bench optimal``, ``bench bank``, ``bench irl``, ``bench pong`` (the Pong measurements are
``squatsim_cli.bench_pong``)."""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from squatsim_cli import options

ENV = """\
Speed of the simulator (raw mj_step, single env, vector env) and of rendering.

The simulator side by side: raw mj_step, the single env, and the batched vector env; then the
cost of rendering, as frames/s at 480x480.

Raw physics = ``mj_step`` on the same single-body model with the same frame skip, no Python per
substep, no perturbation and no foot support; the target is vector env >= 80 % of it per env
step, printed for each ``--n-envs``. The vector env's model has no geoms (they are only drawn:
no mass, no contact), so the raw step of such a model is a second baseline beside it. The rows
are timed in interleaved rounds and each keeps its best (the machine drifts).

Rendering: the env's plain ``render()`` (MuJoCo's scene from the model's camera, no decoration)
is the baseline; against it the rollout renderer of ``squatsim.envs.render`` without and with the
overlay, two panels side by side (per picture), and the same plus H.264 encoding. The frames
replay a rise from the squat to standing with a push, so the COM trail grows as in an episode.
Example: squatsim bench env --steps 20000 --n-envs 64 256
"""


#: the vector env's speed target, a share of raw mj_step per env step
VECTOR_TARGET = 0.8


def _rate(fn, n_steps: int, repeats: int = 3) -> float:
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = max(best, n_steps / (time.perf_counter() - t0))
    return best


def env(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim bench env`` (``scripts/bench_env.py``)."""
    parser = options.parser(prog, ENV)
    parser.add_argument("--steps", type=int, default=20000, help="env steps per measurement")
    parser.add_argument("--frame-skip", type=int, default=10)
    parser.add_argument("--n-envs", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--env-id", default=None,
                        help="the env version stepped (default: squatsim.ENV_ID)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="interleaved rounds; each row's best is kept")
    parser.add_argument("--render-frames", type=int, default=100,
                        help="frames per rendering measurement (0: skip rendering)")
    parser.add_argument("--render-only", action="store_true", help="skip the physics rows")
    parser.add_argument("--baseline-xml", default=None,
                        help="also time a plain render of this MJCF, e.g. the model before the "
                             "rollout renderer: git show 7f651ba:models/squat_to_stand.xml")
    args = parser.parse_args(argv)
    if args.render_frames < 0:
        parser.error("--render-frames: must be >= 0")
    if args.repeats < 1 or args.steps < 10 or min(args.n_envs) < 1:
        parser.error("--repeats and --n-envs must be >= 1, --steps >= 10")
    from squatsim.envs.versions import ENV_VERSIONS, LATEST
    args.env_id = args.env_id or LATEST
    if args.env_id not in ENV_VERSIONS:
        parser.error(f"--env-id: unknown version {args.env_id!r}; known: {', '.join(ENV_VERSIONS)}")
    if not args.render_only:
        _bench_physics(args)
    if args.render_frames:
        _bench_render(args.render_frames, baseline_xml=args.baseline_xml)
    return 0


def _bench_physics(args: argparse.Namespace) -> None:
    """Env steps/s of raw MuJoCo, the single env and the vector env, measured in interleaved
    rounds (each row once a round, the best of ``--repeats`` kept: the machine's speed drifts)."""
    import mujoco
    import numpy as np

    from squatsim.envs.squat_to_stand import SquatToStandEnv
    from squatsim.envs.vec_env import make_vec_env
    from squatsim.envs.versions import version_kwargs
    from squatsim.physics.body import REFERENCE_BODY
    from squatsim.physics.model import build_model, squat_pose

    fs, n = args.frame_skip, args.steps
    kwargs = {**version_kwargs(args.env_id), "frame_skip": fs}
    rng = np.random.default_rng(0)

    q0 = squat_pose(REFERENCE_BODY, 2.0, 1.9)

    def raw_of(model):
        data = mujoco.MjData(model)

        def raw():
            data.qpos[:] = q0
            data.qvel[:] = 0
            for k in range(n):
                data.ctrl[:] = 0.3
                mujoco.mj_step(model, data, nstep=fs)
                if k % 50 == 0:
                    data.qpos[:] = q0
                    data.qvel[:] = 0
        return raw

    env = SquatToStandEnv(**kwargs)
    single_actions = rng.uniform(-1, 1, (max(1, n // 10), 3)).astype(np.float32)
    physics_only = "raw mj_step, no geoms (as the vector env's model)"
    rows = [(f"raw mj_step (1 body, frame skip {fs})", raw_of(build_model(REFERENCE_BODY)), n),
            (physics_only, raw_of(build_model(REFERENCE_BODY, visual=False)), n),
            ("single env (gymnasium step)", lambda: _single(env, single_actions),
             len(single_actions))]
    for n_envs in args.n_envs:
        for full_info in (True, False):
            vec = make_vec_env(n_envs, seed=0, full_info=full_info, **kwargs)
            vec.reset()
            iters = max(1, n // n_envs)
            acts = rng.uniform(-1, 1, (iters, n_envs, 3))

            def vector(vec=vec, acts=acts):
                for a in acts:
                    vec.step(a)

            label = f"vector env, {n_envs} envs" + ("" if full_info else " (lean infos)")
            rows.append((label, vector, iters * n_envs))
    best = {label: 0.0 for label, _, _ in rows}
    for _ in range(args.repeats):
        for label, fn, steps in rows:
            best[label] = max(best[label], _rate(fn, steps, repeats=1))
    raw_rate, bare_rate = best[rows[0][0]], best[physics_only]
    print(f"{args.env_id}, best of {args.repeats} interleaved rounds")
    print(f"{'what':48s} {'env steps/s':>12s} {'vs raw':>8s} {'vs no geoms':>12s}")
    for label, rate in best.items():
        print(f"{label:48s} {rate:12,.0f} {rate / raw_rate:8.2f} {rate / bare_rate:12.2f}")
    for n_envs in args.n_envs:
        rate = max(best[label] for label in best if label.startswith(f"vector env, {n_envs} "))
        verdict = "meets" if rate >= VECTOR_TARGET * raw_rate else "misses"
        print(f"target: vector env >= {VECTOR_TARGET:.2f} x raw per env step, {n_envs} envs -> "
              f"{rate / raw_rate:.2f} ({verdict}; {rate / bare_rate:.2f} x the raw step of a "
              f"model without geoms)")


def _single(env, actions) -> None:
    """The single env stepped through ``actions``, reset where an episode ends."""
    env.reset(seed=0)
    for a in actions:
        if env.step(a)[2]:
            env.reset()


def _bench_render(n_frames: int, size: int = 480, baseline_xml: str | None = None) -> None:
    """Frames/s of the plain render and of the rollout renderer, at ``size`` x ``size``."""
    import tempfile

    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    import numpy as np

    from plumbing.files import write_mp4
    from squatsim.envs.render import RolloutRenderer, side_by_side
    from squatsim.envs.squat_to_stand import SquatToStandEnv
    from squatsim.physics.body import REFERENCE_BODY
    from squatsim.physics.model import squat_pose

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


TRAINING = """\
Training throughput: this project's PPO solver vs SB3's defaults, one run each.

Same env and step budget. Baseline: ``PPO("MlpPolicy", DummyVecEnv([one SquatToStandEnv]))``
with SB3 defaults. Both are evaluated on the same full-squat episodes (deterministic and
stochastic policy).
Example: squatsim bench training --steps 500000 --omega 0.5
"""


def training(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim bench training`` (``scripts/bench_training.py``)."""
    parser = options.parser(prog, TRAINING)
    parser.add_argument("--steps", type=int, default=500_000)
    parser.add_argument("--omega", type=float, default=0.5)
    options.add_seed(parser)
    parser.add_argument("--eval-episodes", type=int, default=50)
    args = parser.parse_args(argv)
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from squatsim.envs.squat_to_stand import SquatToStandEnv
    from squatsim.ppo.solver import SolverConfig, evaluate_policy, train_policy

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


OPTIMAL = """\
Speed of the reference optimal-control solver on one core, against its targets.

Prints the wall and CPU time of one optimal solution from a cold start (the step-count search
included) and of the 11-omega grid (each solve warm-started from its neighbour's optimum: the
search from the middle omega out, the baseline from omega 0 up), with the ratio of the CPU time
(the one-core figure, also on a shared machine) to the targets (10 s and 2 min). Each is
measured for the solver's search over the step count (OptimalConfig.search "parabola") and,
side by side, for its baseline, the pattern search ("pattern"), with the optimum each reached.
The search's derivatives are compiled to C where a compiler is found (squatsim.optimal.nlp,
SQUATSIM_OPTIMAL_JIT), the baseline's interpreted as before; the CPU time counts the compiler's.
The search's single solution is timed twice, in a new process's state: first compiling into an
empty cache, as on a machine's first run, then with the libraries that run kept
(squatsim.optimal.compile_cache); the grid runs on the cache.
Every grid solution is replayed in the simulator, so the printout also says whether each one
stands up and how far its replayed return is from the solver's. Then the noisy body's reference
(squatsim.optimal.stochastic, the v2 body's noise): one omega from its deterministic optimum and
the 11-omega grid, CPU time against the targets (60 s and 10 min) and beside the deterministic
figures of the same run, with the Monte-Carlo success of the single omega (256 rollouts).

Example: squatsim bench optimal --omega 0.5
         squatsim bench optimal --first-guess-gains 0,10,20,30
"""


def _cpu_seconds() -> float:
    """CPU seconds of this process and of its finished children (the C compiler)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _first_guesses(omega: float, gains: list[float]) -> int:
    """The cold solve's CPU time from the fixed first guess and from the push's, per gain. Each
    is solved once untimed first, so that both are timed with the compiled code cached (the
    solver compiles per step count it meets) and only the search differs."""
    from squatsim.optimal.nlp import OptimalConfig, OptimalSolver, forget_built, push_lean_steps
    from squatsim.physics.task import WELL_POSED_PHYSICS, WELL_POSED_TASK, TaskConfig

    task = TaskConfig(**WELL_POSED_TASK)
    for gain in gains:
        cpu = {}
        guesses = (("fixed 90 (baseline)", 90),
                   ("push_lean_steps", push_lean_steps(perturbation_gain=gain)))
        configs = {name: OptimalConfig(**{**WELL_POSED_PHYSICS, "perturbation_gain": gain},
                                       initial_steps=first) for name, first in guesses}
        for config in configs.values():  # untimed: fills the compiler's cache
            OptimalSolver(task=task, config=config).solve(omega)
        for name, first in guesses:
            forget_built()
            c0 = _cpu_seconds()
            sol = OptimalSolver(task=task, config=configs[name]).solve(omega)
            cpu[name] = _cpu_seconds() - c0
            print(f"gain {gain:g}, omega {omega}: first guess {first} steps ({name}): "
                  f"{cpu[name]:6.1f} s CPU, {sol.steps} steps, return "
                  f"{sol.predicted_return:.4f}, {sol.status}")
        ratio = cpu["push_lean_steps"] / cpu["fixed 90 (baseline)"]
        print(f"gain {gain:g}: the push's first guess takes {ratio:.2f}x the fixed guess's CPU "
              f"time")
    return 0


def optimal(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim bench optimal`` (``scripts/bench_optimal.py``)."""
    parser = options.parser(prog, OPTIMAL)
    parser.add_argument("--omega", type=float, default=0.5, help="omega of the single solve")
    parser.add_argument("--no-baseline", action="store_true",
                        help="skip the pattern search's figures (about 7 min)")
    parser.add_argument("--no-stochastic", action="store_true",
                        help="skip the noisy body's reference (squatsim.optimal.stochastic; "
                             "about 6 min)")
    parser.add_argument("--kappa", type=float, default=3.0,
                        help="the noisy body's reference's back-off, standard deviations "
                             "(StochasticConfig.kappa; default %(default)s)")
    parser.add_argument("--effort-floor", type=float, default=None, metavar="W",
                        help="also solve the noisy body's grid with this effort floor "
                             "(OptimalConfig.effort_floor, deviation O13), beside the plain grid")
    parser.add_argument("--first-guess-gains", default=None, metavar="G[,G...]",
                        help="only this: at each push gain, the cold solve at --omega from the "
                             "fixed first guess of 90 steps and from the push's "
                             "(push_lean_steps), side by side")
    args = parser.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from squatsim.optimal.stochastic import StochasticConfig

    try:
        StochasticConfig(kappa=args.kappa)
    except ValueError as err:
        parser.error(f"--kappa: {err}")
    if args.effort_floor is not None:
        from squatsim.optimal.nlp import OptimalConfig

        try:
            OptimalConfig(effort_floor=args.effort_floor)
        except ValueError as err:
            parser.error(f"--effort-floor: {err}")
        if args.no_stochastic:
            parser.error("--effort-floor times the noisy body's grid, which --no-stochastic skips")
    if args.first_guess_gains is not None:
        try:
            gains = [float(g) for g in args.first_guess_gains.split(",")]
        except ValueError:
            parser.error(f"--first-guess-gains: not a comma list of numbers: "
                         f"{args.first_guess_gains!r}")
        return _first_guesses(args.omega, gains)
    from squatsim.optimal.nlp import OptimalConfig, OptimalSolver, forget_built, replay
    from squatsim.optimal.reference import GRID
    from squatsim.physics.task import WELL_POSED_PHYSICS, WELL_POSED_TASK, TaskConfig

    task, config = TaskConfig(**WELL_POSED_TASK), OptimalConfig(**WELL_POSED_PHYSICS)
    jit = os.environ.get("SQUATSIM_OPTIMAL_JIT", "1")  # the user's choice, for the solver
    searches = {"parabola": config}
    if not args.no_baseline:
        searches["pattern (baseline)"] = replace(config, search="pattern")
    singles, grids = {}, {}
    os.environ["SQUATSIM_JIT_CACHE"] = tempfile.mkdtemp(prefix="squatsim-bench-jit-")
    runs = [("parabola", "compiling", config), ("parabola", "compiled code cached", config)]
    runs += [(name, "", cfg) for name, cfg in searches.items() if name != "parabola"]
    for name, how, cfg in runs:
        # CPU seconds beside wall seconds: on a shared machine the CPU time is the one-core
        # figure; the baseline interprets the derivatives, as it did
        # (squatsim.optimal.nlp._compiled)
        os.environ["SQUATSIM_OPTIMAL_JIT"] = jit if cfg.search == "parabola" else "0"
        forget_built()  # as in a new process: built (and compiled) again
        t0, c0 = time.perf_counter(), _cpu_seconds()
        sol = OptimalSolver(task=task, config=cfg).solve(args.omega)
        wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
        singles[name] = cpu
        label = f"{name}, {how}" if how else name
        print(f"{label}: one solution (omega {args.omega}, cold start): {wall:6.1f} s wall, "
              f"{cpu:6.1f} s CPU   target 10 s   ratio {cpu / 10:.2f}x  ({sol.steps} steps, "
              f"return {sol.predicted_return:.4f}, {sol.status})")
    for name, cfg in searches.items():
        os.environ["SQUATSIM_OPTIMAL_JIT"] = jit if cfg.search == "parabola" else "0"
        solver = OptimalSolver(task=task, config=cfg)
        t0, c0 = time.perf_counter(), _cpu_seconds()
        # the parabola search solves the grid from its middle out (OptimalSolver.solve_grid);
        # the baseline as it was, from omega 0 up
        solutions = (solver.solve_grid(GRID) if cfg.search == "parabola"
                     else [solver.solve(omega) for omega in GRID])
        worst, total = 0.0, 0.0
        for omega, s in zip(GRID, solutions):
            rep = replay(s, task=TaskConfig(omega=omega, **WELL_POSED_TASK), config=cfg)
            worst = max(worst, abs(rep.episode_return - s.predicted_return))
            total += s.predicted_return
            print(f"  {name}: omega {omega:.1f}: {s.duration:.2f} s rise, return "
                  f"{s.predicted_return:.4f}, replay {rep.termination_reason}")
        wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
        grids[name] = cpu
        print(f"{name}: 11-omega grid (warm starts, replays included): {wall:6.1f} s wall, "
              f"{cpu:6.1f} s CPU   target 120 s   ratio {cpu / 120:.2f}x; sum of the returns "
              f"{total:.4f}, largest |replay - solver| return {worst:.3f}")
    if len(searches) == 2:
        (_, s1), (_, s2) = singles.items()
        (_, g1), (_, g2) = grids.items()
        print(f"speed-up over the baseline (the pattern search, grid from omega 0, derivatives "
              f"interpreted): one solution (compiled code cached) "
              f"{s2 / s1:.2f}x, grid {g2 / g1:.2f}x")
    if not args.no_stochastic:
        _stochastic_figures(args.omega, task, config, singles["parabola"],
                            grids["parabola"], args.effort_floor, args.kappa)
    shutil.rmtree(os.environ["SQUATSIM_JIT_CACHE"], ignore_errors=True)
    return 0


def _stochastic_figures(omega: float, task, config, single: float, grid: float,
                        effort_floor: float | None = None, kappa: float = 3.0) -> None:
    """The noisy body's reference (one omega from its deterministic optimum; the grid from its
    middle out), beside the deterministic solver's figures of this run; with ``effort_floor``
    the grid again with it, beside the plain grid."""
    from squatsim.optimal.reference import GRID
    from squatsim.optimal.stochastic import (
        StochasticConfig,
        evaluate,
        solve_grid,
        solve_stochastic,
    )

    stochastic = StochasticConfig(kappa=kappa)

    c0 = _cpu_seconds()
    sol = solve_stochastic(omega, task=task, config=config, stochastic=stochastic)
    cpu = _cpu_seconds() - c0
    judged = evaluate(sol.controller, omega, task=task, config=config)
    print(f"stochastic reference (kappa {kappa}): one omega ({omega}, from its deterministic "
          f"optimum): "
          f"{cpu:6.1f} s CPU   target 60 s   ratio {cpu / 60:.2f}x; the deterministic solve "
          f"above {single:.1f} s ({cpu / single:.1f}x it); Monte-Carlo success "
          f"{judged['success_rate']:.3f} of 256")
    plain = None
    for floor in (0.0,) if effort_floor is None else (0.0, effort_floor):
        cfg = replace(config, effort_floor=floor)
        c0 = _cpu_seconds()
        sols = solve_grid(GRID, task=task, config=cfg, stochastic=stochastic)
        cpu = _cpu_seconds() - c0
        worst = max(s.solve_seconds for s in sols)
        name = "11-omega grid" if floor == 0 else f"11-omega grid, effort floor {floor}"
        print(f"stochastic reference: {name}: {cpu:6.1f} s CPU   target 600 s   ratio "
              f"{cpu / 600:.2f}x; the slowest omega {worst:.1f} s CPU (target 60 s); the "
              f"deterministic grid above {grid:.1f} s ({cpu / grid:.1f}x it)")
        if effort_floor is None:
            continue
        lowest = min(range(len(GRID)), key=lambda i: GRID[i])  # what the floor changes
        at = sols[lowest]
        judged = evaluate(at.controller, GRID[lowest], task=task, config=cfg)
        print(f"  omega {GRID[lowest]}: {at.solve_seconds:6.1f} s CPU, {at.nominal.steps} steps, "
              f"Monte-Carlo success {judged['success_rate']:.3f} of 256, mean return "
              f"{judged['mean_return']:.1f}")
        if plain is None:
            plain = (cpu, at.solve_seconds)
        else:
            print(f"effort floor {floor} against none: grid {cpu / plain[0]:.2f}x the CPU, omega "
                  f"{GRID[lowest]} {at.solve_seconds / plain[1]:.2f}x")


PONG = """\
Benchmark the EPD Pong: game steps/s, VecEnv and PPO training throughput.

Each figure is printed beside its baseline, all on one thread (see squatsim_cli/bench_pong.py).
Example: squatsim bench pong --quick
"""


BANK = """\
Speed-up of a bank's rises on N workers against one (the project's one runner).

The same bank (--n rises of squatsim optimal bank --noisy --reference DIR, a noisy reference grid,
or without --noisy-reference the noise-free optima) is solved twice from scratch in temporary
folders: by one worker in this process (the baseline), then by --workers spawned processes
(squatsim.optimal.shards), each solving every N-th rise. Prints the wall seconds of each, the
speed-up and its ratio to the ideal N, and checks that both made the same rises.
Example: squatsim bench bank --n 8 --workers 2
"""


def bank(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim bench bank`` (``scripts/bench_bank.py``)."""
    parser = options.parser(prog, BANK)
    parser.add_argument("--n", type=int, default=8, help="rises in the bank (default 8)")
    options.add_workers(parser, 2, note="the run measured against one worker")
    parser.add_argument("--noisy-reference", type=Path, default=None,
                        help="a noisy reference grid (default: the shipped "
                             "results/optimal-stochastic-grid when in a checkout; 'none': the "
                             "noise-free optima)")
    options.add_seed(parser, 1, what="the bank's draws")
    args = parser.parse_args(argv)
    if args.n < 1 or args.workers < 2:
        parser.error("need --n >= 1 and --workers >= 2")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import json

    from squatsim.optimal.noisy_reference import solve_noisy_bank
    from squatsim.optimal.reference import solve_bank
    from squatsim.optimal.shards import solve_sharded
    from squatsim.physics.task import WELL_POSED_TASK

    grid = args.noisy_reference
    if grid is None:
        grid = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-grid"
    if str(grid) == "none":
        solve, kwargs, what = solve_bank, {}, "noise-free optima"
    else:
        solve, kwargs = solve_noisy_bank, {"reference": grid}
        what = f"noisy reference from {grid}"
    kwargs.update(seed=args.seed, task=dict(WELL_POSED_TASK))
    walls, rises, solver_cpu = {}, {}, {}
    for workers in (1, args.workers):
        folder = Path(tempfile.mkdtemp(prefix="squatsim-bench-bank-"))
        t0 = time.perf_counter()
        try:
            solve_sharded(solve, folder, args.n, workers=workers, log=None, **kwargs)
        except (ValueError, RuntimeError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        walls[workers] = time.perf_counter() - t0
        records = [json.loads(p.read_text()) for p in (folder / "solutions").glob("*.json")]
        rises[workers] = sorted((r["index"], r["steps"], r["success"]) for r in records)
        solver_cpu[workers] = sum(r["solve_seconds"] for r in records)
        shutil.rmtree(folder, ignore_errors=True)
        print(f"{workers} worker(s): {args.n} rises ({what}) in {walls[workers]:7.1f} s wall; "
              f"the rises' own solver time {solver_cpu[workers]:7.1f} s")
    n = args.workers
    speedup = walls[1] / walls[n]
    same = len(set(rises[1]) & set(rises[n]))
    print(f"speed-up on {n} workers against 1: {speedup:.2f}x (ideal {n}x; {speedup / n:.2f} of "
          f"it; worker start-up included); {same} of {args.n} rises the same (index, steps, "
          f"success) in both runs; solver time {solver_cpu[n] / solver_cpu[1]:.2f}x the one "
          f"worker's (each shard warm-starts a rise from its own previous one, further away in "
          f"omega)")
    return 0


def pong(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim bench pong`` (``scripts/bench_pong.py``)."""
    parser = options.parser(prog, PONG)
    parser.add_argument("--quick", action="store_true", help="shorter measurements")
    quick = parser.parse_args(argv).quick
    from squatsim_cli.bench_pong import run_benchmarks

    run_benchmarks(quick=quick)
    return 0


IRL = """\
Wall times: IRL-TM on 10,000 trajectories, one IRL-DANN repetition, one CNMP.

IRL-TM's prediction of --n noisy trajectories, one CNMP and one IRL-DANN trained at the thesis's
budget, one repetition of the study at one K, and from these the estimated wall time of the
thesis preset (50 repetitions x 11 K) on one worker; all on one torch thread.
Example: squatsim bench irl --n 10000
"""


def irl(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim bench irl`` (``scripts/bench_irl.py``)."""
    parser = options.parser(prog, IRL)
    parser.add_argument("--templates", type=Path, default=None,
                        help="template dataset (default: a SYNTHETIC one, 11 omegas x 20 trials)")
    parser.add_argument("--n", type=int, default=10_000,
                        help="trajectories IRL-TM predicts (default 10000)")
    args = parser.parse_args(argv)
    import numpy as np

    from comtraj import SimulationBank, load_dataset
    from irl._torch import single_thread
    from irl.cnmp import CNMP
    from irl.dann import DANN
    from irl.study import THESIS_K_GRID, StudyConfig, preset, run_repetition
    from irl.synthetic import make_synthetic_dataset
    from irl.tm import TemplateMatcher

    single_thread()
    if args.templates is None:
        tmp = tempfile.mkdtemp(prefix="bench_irl_")
        make_synthetic_dataset(tmp)
        args.templates = Path(tmp)
        print(f"(SYNTHETIC templates in {tmp})")
    data = SimulationBank.from_dataset(load_dataset(args.templates), level="trial")
    rng = np.random.default_rng(0)
    n = args.n
    Xq = data.X[rng.integers(0, len(data), n)] + rng.normal(0, 0.01, (n, data.n_points))
    tm = TemplateMatcher().fit(data)
    t = time.perf_counter()
    tm.predict(Xq)
    t_tm = time.perf_counter() - t

    cfg = preset("thesis")
    t = time.perf_counter()
    CNMP(cfg.cnmp).fit(data.X[data.omega == data.omegas[0]])
    t_cnmp = time.perf_counter() - t

    Xa = np.concatenate([data.X] + [data.X] * 25)[: len(data) + 500 * data.omegas.size]
    wa = np.concatenate([data.omega] * 26)[: Xa.shape[0]]
    t = time.perf_counter()
    DANN(cfg.dann).fit(Xa, wa)
    t_dann = time.perf_counter() - t

    one = StudyConfig(repetitions=1, K_grid=(500,), cnmp=cfg.cnmp, dann=cfg.dann)
    t = time.perf_counter()
    run_repetition(data.X, data.omega, one, 0)
    t_rep = time.perf_counter() - t

    print(f"{'item':<58}{'wall s':>9}{'target':>10}")
    print(f"{'IRL-TM predict, ' + str(n) + ' trajectories':<58}{t_tm:>9.3f}{'< 1 s':>10}")
    print(f"{'IRL-DANN training (one K, ' + str(Xa.shape[0]) + ' trajectories, thesis budget)':<58}"
          f"{t_dann:>9.2f}{'< 30 s':>10}")
    print(f"{'CNMP training, one omega (thesis budget)':<58}{t_cnmp:>9.2f}{'-':>10}")
    print(f"{'study repetition, one K (split+TM+11 CNMP+DANN)':<58}{t_rep:>9.2f}{'-':>10}")
    n_K = len(THESIS_K_GRID)
    est = 50 * (t_rep - t_dann + n_K * t_dann)
    print(f"estimated thesis preset (50 repetitions x {n_K} K, 1 worker): {est / 60:.0f} min")
    return 0
