"""Commands of the reference optimal-control solver: ``optimal templates``, ``optimal bank``,
``optimal merge``, ``optimal study``, ``optimal gap``, ``optimal robustness``. The task and solver
settings they are given are made by :func:`squatsim.optimal.options.task_and_config`."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from squatsim_cli import options

TEMPLATES = """\
Template dataset from the reference optimal-control solver (comtraj format).

Resumable. One optimal rise per (omega, trial): trial 1 from the env's noise-free squat, the
others from start poses perturbed by --start-noise rad (the spread IRL-DANN needs). Every
solution is replayed in the simulator and the replay is stored. squatsim irl study, squatsim
irl human and squatsim ppo analyse read the result unchanged.

With --noisy REF (a folder squatsim optimal stochastic wrote, e.g.
results/optimal-stochastic-grid), the set is made in the noisy task instead: per omega of that
reference, --trials (default 20) noisy executions of its feedback controller that stand up, on
its body with its motor noise and the env's noisy start, each its own noise draw; no solve, so
about 20 s for the 11 omegas. The body, task and solver are the reference's.

Example: squatsim optimal templates --omegas 0,0.5,1 --trials 2 --out runs/optimal
         squatsim optimal templates --noisy results/optimal-stochastic-grid --out runs/noisy
"""


def _unit_list(flag: str, low: float = 0.0, high: float = 1.0):
    """An argparse type: a comma list of numbers in [low, high] (errors name ``flag``)."""
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag}: not a comma-separated list of numbers: "
                                             f"{text!r}") from None
        if not values or not all(low <= v <= high for v in values):
            raise argparse.ArgumentTypeError(f"{flag}: values must lie in [{low:g}, {high:g}], "
                                             f"got {text!r}")
        return values
    return parse


_omegas = _unit_list("--omegas")
_noise_levels = _unit_list("--torque-noise")
_motor_levels = _unit_list("--motor-noise")
_kappas = _unit_list("--kappa-choices", 0.0, 10.0)


def _add_safe_com_x(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--safe-com-x", type=float, default=None, metavar="FEET",
                        help="the well-posed task's safety target, in foot lengths ahead of the "
                             "MTP (default 1.5, squatsim.physics.task.SAFE_COM_X_FEET; "
                             "the thesis gives "
                             "none, docs/deviations.md S14)")


def _add_bank_file(parser: argparse.ArgumentParser) -> None:
    """``--rise-onset`` and ``--bank-file``: how the bank times each rise, and where it goes."""
    parser.add_argument("--rise-onset", type=float, default=None,
                        help="share of the rise that marks its onset, for the rise duration "
                             "(default comtraj.RISE_ONSET, 0.05; recorded in the bank, and "
                             "recorded trials are timed by the same rule)")
    parser.add_argument("--bank-file", default="bank.npz",
                        help="name of the bank in OUT (default bank.npz)")


def _bank_window(parser: argparse.ArgumentParser, args: argparse.Namespace
                 ) -> tuple[float, float]:
    """The rise window of ``--rise-onset``, after checking it and ``--bank-file``."""
    from comtraj import RISE_END, RISE_ONSET

    onset = RISE_ONSET if args.rise_onset is None else args.rise_onset
    if not 0.0 < onset < 0.5:
        parser.error(f"--rise-onset must be in (0, 0.5), got {onset}")
    if Path(args.bank_file).name != args.bank_file or not args.bank_file.endswith(".npz"):
        parser.error(f"--bank-file must be a file name ending in .npz, got {args.bank_file!r}")
    return onset, RISE_END


def _add_search(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--search", choices=("parabola", "pattern"), default="parabola",
                        help="the solver's search over the step count (OptimalConfig.search, "
                             "docs/deviations.md O2; banks and template sets made before it "
                             "existed were made by 'pattern', and resume only with it)")


def _task_error(parser: argparse.ArgumentParser, err) -> None:
    """Stop with the one-line error of a bad task setting, under its option's name."""
    parser.error(f"--{err.option.replace('_', '-')}: {err.detail}")


def templates(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal templates`` (``scripts/optimal_templates.py``)."""
    parser = options.parser(prog, TEMPLATES)
    parser.add_argument("--omegas", type=_omegas, default=None,
                        help="comma-separated omegas (default 0.0, 0.1, ..., 1.0)")
    parser.add_argument("--trials", type=int, default=None,
                        help="start poses per omega (default 3; with --noisy, noisy rises per "
                             "omega, default 20)")
    parser.add_argument("--noisy", type=Path, default=None, metavar="REF",
                        help="make the set in the noisy task from this reference grid's "
                             "controllers (see above)")
    parser.add_argument("--start-noise", type=float, default=0.03,
                        help="uniform noise on the start angles of trials 2.. (rad)")
    options.add_body(parser, what="the body that rises")
    parser.add_argument("--task", choices=("well-posed", "thesis"), default="well-posed",
                        help="the well-posed task (the env's default, docs/deviations.md "
                             "S14-S17) or the thesis's literal reward and pinned joint")
    _add_search(parser)
    parser.add_argument("--support-margin", type=float, default=None, metavar="F",
                        help="fraction of the heel and toe lever the solver leaves unused "
                             "(OptimalConfig.support_margin, default 0.2)")
    parser.add_argument("--min-load", type=float, default=None, metavar="F",
                        help="fraction of body weight the solver keeps on the feet "
                             "(OptimalConfig.min_load, default 0.2)")
    parser.add_argument("--charge-last-step", action="store_true",
                        help="a what-if task: the step that stands up pays its running cost "
                             "too (TaskConfig.charge_last_step; by default its torque is free)")
    parser.add_argument("--success-steps", type=int, default=1, metavar="N",
                        help="a what-if task: the success test must pass on N control steps in a "
                             "row (TaskConfig.success_steps; 1, the default, is the thesis's)")
    options.add_seed(parser)
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    if args.trials is not None and args.trials < 1:
        parser.error(f"--trials must be >= 1, got {args.trials}")
    if args.noisy is not None:
        return _noisy_templates(parser, args)
    args.trials = args.trials or 3
    if not 0.0 <= args.start_noise <= 0.2:
        parser.error(f"--start-noise must be in [0, 0.2] rad, got {args.start_noise}")
    from squatsim.optimal.options import TaskOptionError, task_and_config

    try:
        task, config = task_and_config(args.task, search=args.search,
                                       support_margin=args.support_margin,
                                       min_load=args.min_load,
                                       charge_last_step=args.charge_last_step,
                                       success_steps=args.success_steps)
    except TaskOptionError as err:
        _task_error(parser, err)
    from squatsim.optimal.reference import GRID, write_optimal_templates

    try:
        body = options.body(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    try:
        out = write_optimal_templates(args.out, args.omegas or GRID, body=body,
                                      trials=args.trials, start_noise=args.start_noise,
                                      seed=args.seed, task=task, config=config)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


def _noisy_templates(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``squatsim optimal templates --noisy REF``: the set in the noisy task."""
    given = [flag for flag, value, default in (
        ("--omegas", args.omegas, None), ("--task", args.task, "well-posed"),
        ("--support-margin", args.support_margin, None), ("--min-load", args.min_load, None),
        ("--charge-last-step", args.charge_last_step, False),
        ("--success-steps", args.success_steps, 1), ("--height", args.height, None),
        ("--mass", args.mass, None), ("--sex", args.sex, "male"),
        ("--start-noise", args.start_noise, 0.03), ("--search", args.search, "parabola"))
        if value != default]
    if given:
        parser.error(f"--noisy: the omegas, body, task and solver are the reference's; drop "
                     f"{', '.join(given)}")
    from squatsim.optimal.noisy_templates import write_noisy_templates

    try:
        out = write_noisy_templates(args.out, args.noisy, trials=args.trials or 20,
                                    seed=args.seed)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


BANK = """\
A bank of optimal rises at omegas drawn from U(0, 1), for parameter recovery.

Resumable. Each rise is the reference solver's optimum from its own perturbed start, replayed in
the simulator, observed at --rate Hz with --noise-mm mm of Gaussian noise, and stored as its
x = f(y) path with its rise duration (comtraj.rise_duration). Solutions go to OUT/solutions/ as
they finish; the bank is OUT/bank.npz. --workers N solves it in N parallel processes (--backend
ray: as Ray tasks, on a cluster); several separate processes may instead share one bank with
--shard I/N, and the last one to finish (or a plain re-run) writes bank.npz.

With --noisy, each rise is instead the noisy body's reference at its omega (squatsim optimal
stochastic, the v2 body's noise), executed once on that body from the env's noisy start with
its own noise draw; --start-noise does not apply. With --reference DIR (a folder squatsim
optimal stochastic wrote, e.g. results/optimal-stochastic-grid), each rise's reference is one
solve with the back-off interpolated between that grid's omegas, instead of its own back-off
iteration (several times faster).

Example: squatsim optimal bank --n 200 --seed 1 --out runs/optimal-bank/train
         squatsim optimal bank --noisy --reference results/optimal-stochastic-grid --n 400 \
             --seed 1 --workers 2 --out runs/noisy-bank/train
         squatsim irl recovery --train-bank runs/optimal-bank/train/bank.npz \\
             --test-bank runs/optimal-bank/test/bank.npz --out runs/recovery-optimal
"""


def _shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shard: expected I/N, got {text!r}") from None
    if not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"--shard: need 0 <= I < N, got {text!r}")
    return i, n


def bank(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal bank`` (``scripts/optimal_bank.py``)."""
    parser = options.parser(prog, BANK)
    parser.add_argument("--n", type=int, default=40, help="number of rises (omega ~ U(0, 1))")
    options.add_seed(parser, what="draws of omega, starts and noise")
    parser.add_argument("--start-noise", type=float, default=0.03,
                        help="uniform noise on the start angles (rad)")
    parser.add_argument("--rate", type=float, default=100.0, help="sampling rate (Hz)")
    options.add_noise_mm(parser, 2.0, what="marker noise")
    parser.add_argument("--observations", type=int, default=1,
                        help="observations of each rise in the bank, each with its own noise "
                             "(rows of one group; default 1)")
    parser.add_argument("--shard", type=_shard, default=(0, 1), help="I/N: this process's share")
    options.add_workers(parser, 1, note="each solves every N-th rise")
    options.add_backend(parser)
    parser.add_argument("--noisy", action="store_true",
                        help="rises of the noisy body's reference, each executed once with its "
                             "own noise (squatsim.optimal.noisy_reference.solve_noisy_bank)")
    parser.add_argument("--at", type=_unit_list("--at"), default=(), metavar="W,...",
                        help="with --noisy: the rises at these omegas in turn instead of "
                             "U(0, 1), e.g. 0,1 for the endpoints")
    parser.add_argument("--reference", type=Path, default=None,
                        help="with --noisy: a noisy reference grid (squatsim optimal stochastic's "
                             "OUT) whose back-offs each rise interpolates")
    options.add_body(parser, what="the body that rises")
    _add_safe_com_x(parser)
    _add_search(parser)
    _add_bank_file(parser)
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    if args.reference is not None and not args.noisy:
        parser.error("--reference applies only with --noisy")
    if args.at and not args.noisy:
        parser.error("--at applies only with --noisy")
    if args.n < 1:
        parser.error(f"--n must be >= 1, got {args.n}")
    if args.observations < 1:
        parser.error(f"--observations must be >= 1, got {args.observations}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.backend not in ("local", "ray"):
        parser.error(f"--backend must be local or ray, got {args.backend!r}")
    if args.shard != (0, 1) and (args.workers > 1 or args.backend != "local"):
        parser.error("--shard: give either --shard or --workers/--backend, not both")
    window = _bank_window(parser, args)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from squatsim.optimal.options import TaskOptionError, task_and_config
    from squatsim.optimal.reference import bank_from_solutions, solution_files, solve_bank
    from squatsim.optimal.shards import solve_sharded

    try:
        body = options.body(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    try:
        task, config = task_and_config("well-posed", search=args.search,
                                       safe_com_x=args.safe_com_x, body=body)
    except TaskOptionError as err:
        _task_error(parser, err)
    try:
        kwargs = {"seed": args.seed, "body": body, "task": task, "config": config}
        if args.noisy:
            from squatsim.optimal.noisy_reference import solve_noisy_bank as solve

            kwargs["reference"], kwargs["at"] = args.reference, args.at
            if args.reference is not None:  # the grid's task, solver and noise (and body)
                kwargs.update(_grid_settings(parser, args, body))
        else:
            solve, kwargs["start_noise"] = solve_bank, args.start_noise
        if args.shard != (0, 1):
            solve(args.out, args.n, shard=args.shard[0], shards=args.shard[1], **kwargs)
        else:
            solve_sharded(solve, args.out, args.n, workers=args.workers, backend=args.backend,
                          ray_address=args.ray_address, **kwargs)
        done = len(solution_files(args.out, args.n))
        if done < args.n:
            print(f"{done} of {args.n} rises solved; {args.bank_file} is written when all are")
            return 0
        result = bank_from_solutions(args.out, rate=args.rate, noise=args.noise_mm / 1000,
                                     seed=args.seed, rise_window=window, n=args.n,
                                     observations=args.observations)
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    result.save(args.out / args.bank_file)
    per = "" if args.observations == 1 else f" observations of {result.meta['counts']['success']}"
    print(f"wrote {args.out / args.bank_file}: {len(result)}{per} rises "
          f"({result.meta['counts']})")
    return 0


def _grid_settings(parser: argparse.ArgumentParser, args: argparse.Namespace, body) -> dict:
    """A noisy bank's settings from its ``--reference`` grid: the grid's task, solver and
    motor noise (one back-off iterate a rise, as without a grid), and its body unless a body
    is given (which the grid must then have been solved for)."""
    from dataclasses import replace

    from squatsim.optimal.noisy_reference import ReferenceGrid

    if args.safe_com_x is not None or args.search != "parabola":
        parser.error("--reference: the task and solver are the grid's; drop --safe-com-x and "
                     "--search")
    grid = ReferenceGrid.open(args.reference)
    given = args.height is not None or args.mass is not None or args.sex != "male"
    return {"body": body if given else grid.body, "task": grid.task, "config": grid.config,
            "stochastic": replace(grid.stochastic, iterations=1)}


MERGE = """\
The best solution of each draw over banks of the same draws (a multi-start bank).

Banks made by squatsim optimal bank with the same --seed, --start-noise and task hold the same
draws (omega and start) under the same index, whatever search solved them. This keeps, for each
draw, the rise that stood up, converged and reached the highest solver return, notes which bank
it came from, and writes OUT/solutions, OUT/config.json and OUT/bank.npz (observed at --rate Hz
with --noise-mm mm, from the banks' seed unless --seed says otherwise).

Example: squatsim optimal merge --banks runs/bank-a/train runs/bank-b/train \\
             --out runs/bank-best/train
"""


def merge(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal merge`` (``scripts/optimal_merge.py``)."""
    parser = options.parser(prog, MERGE)
    parser.add_argument("--banks", type=Path, nargs="+", required=True,
                        help="bank folders (each with config.json and solutions/)")
    options.add_seed(parser, None, what="of the observation noise",
                     shown="the banks' own seed, as squatsim optimal bank uses")
    parser.add_argument("--rate", type=float, default=100.0, help="sampling rate (Hz)")
    options.add_noise_mm(parser, 2.0, what="marker noise")
    _add_bank_file(parser)
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    window = _bank_window(parser, args)
    from squatsim.optimal.reference import bank_from_solutions, merge_banks

    try:
        merge_banks(args.banks, args.out)
        seed = args.seed
        if seed is None:
            seed = int(json.loads((args.out / "config.json").read_text())["seed"])
        result = bank_from_solutions(args.out, rate=args.rate, noise=args.noise_mm / 1000,
                                     seed=seed, rise_window=window)
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    result.save(args.out / args.bank_file)
    kept = json.loads((args.out / "config.json").read_text())["merged"]
    print(", ".join(f"{m['bank']}: {m['kept']} kept" for m in kept))
    print(f"wrote {args.out / args.bank_file}: {len(result)} rises "
          f"({result.meta['counts']})")
    return 0


STUDY = """\
What omega does to the optimum of the task, and whether the time limit matters.

Solves the 11-omega grid with the reference optimal-control solver under time limits of 8 s and
12 s, replays every solution in the simulator, and writes OUT/study.json (per omega: rise
duration, returns, normalised area, total torque, peak lean, path) with the Spearman
correlations with omega and the time-limit differences, printed at the end. With --lean-caps it
solves omegas 0, 0.5 and 1 with the COM's forward lean capped instead (OUT/lean.json): what the
lean is worth to each omega.

Example: squatsim optimal study --out results/optimal-study
         squatsim optimal study --lean-caps 0.4,0.3,0.2 --out results/optimal-study
"""


def study(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal study`` (``scripts/optimal_study.py``)."""
    parser = options.parser(prog, STUDY)
    parser.add_argument("--task", choices=("well-posed", "thesis"), default="well-posed")
    parser.add_argument("--lean-caps", default=None,
                        help="comma list of caps on the COM's lean ahead of the MTP (m): run "
                             "the lean study only (well-posed task)")
    _add_safe_com_x(parser)
    _add_search(parser)
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    if args.safe_com_x is not None and (args.task == "thesis" or args.lean_caps is not None):
        parser.error("--safe-com-x: only for the grid study of the well-posed task")
    from squatsim.optimal.options import TaskOptionError, task_and_config

    try:
        task, config = task_and_config(args.task, search=args.search,
                                       safe_com_x=args.safe_com_x)
    except TaskOptionError as err:
        _task_error(parser, err)
    from comtraj.dataset import atomic_file
    from squatsim.optimal.reference import lean_study, tradeoff_study

    if args.lean_caps is not None:
        try:
            caps = tuple(float(v) for v in args.lean_caps.split(","))
        except ValueError:
            parser.error(f"--lean-caps: not a comma list of numbers: {args.lean_caps!r}")
        rows = lean_study(caps=caps)
        args.out.mkdir(parents=True, exist_ok=True)
        with atomic_file(args.out / "lean.json") as fh:
            json.dump(rows, fh, indent=1)
        print(f"wrote {args.out / 'lean.json'}")
        return 0

    result = tradeoff_study(task=task, config=config)
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_file(args.out / "study.json") as fh:
        json.dump(result, fh, indent=1)
    for key, value in result["summary"].items():
        print(f"{key}: {value:.3f}" if isinstance(value, float) else f"{key}: {value}")
    print(f"wrote {args.out / 'study.json'}")
    return 0


GAP = """\
A template dataset's top-10 returns against the optimum of the task, per omega.

Each unit's top-10 episodes are replayed open loop (their recorded torques, from their own
seeded start) in the env of --task; the table gives, per omega, the mean recorded return,
the mean replayed return and success, and the optimum's return from --study (the output of
squatsim optimal study on the same task). Replayed in the task they were recorded in, the
returns repeat the recorded ones.
Example: squatsim optimal gap --templates data/templates-thesis-quick --study
         results/optimal-study/study.json --out results/ppo-gap/old-templates.json
"""


def gap(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal gap`` (``scripts/ppo_gap.py``)."""
    parser = options.parser(prog, GAP)
    parser.add_argument("--templates", type=Path, required=True, help="template dataset")
    parser.add_argument("--study", type=Path, required=True,
                        help="study.json of squatsim optimal study (the optimum per omega)")
    parser.add_argument("--task", choices=("well-posed", "thesis"), default="well-posed",
                        help="the task the episodes are replayed in")
    parser.add_argument("--time-limit", default="8", help="which of the study's time limits")
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    from comtraj import DatasetError, load_dataset
    from plumbing.files import atomic_file
    from squatsim.physics.body import REFERENCE_BODY
    from squatsim.physics.task import TASKS, recorded_task, same_rewards
    from squatsim.studies.analysis import gap_table, replay_top_episodes

    try:
        ds = load_dataset(args.templates)
        study = json.loads(args.study.read_text())
    except (DatasetError, OSError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    rows_by_limit = study.get("rows") if isinstance(study, dict) else None
    if not isinstance(rows_by_limit, dict) or args.time_limit not in rows_by_limit:
        have = sorted(rows_by_limit) if isinstance(rows_by_limit, dict) else "none"
        print(f"error: {args.study}: field 'rows' has no time limit {args.time_limit!r} "
              f"(it has {have}); is it a squatsim optimal study output?", file=sys.stderr)
        return 2
    task = TASKS[args.task]
    try:
        same = same_rewards(recorded_task(study.get("task", {})), recorded_task(task),
                            REFERENCE_BODY)
    except (TypeError, ValueError, AttributeError):
        same = False
    if not same:
        print(f"error: {args.study}: field 'task' is {study.get('task')}, not the --task "
              f"{args.task!r} the episodes are replayed in", file=sys.stderr)
        return 2
    try:
        optimum = {round(float(r["omega"]), 6): float(r["env_return"])
                   for r in rows_by_limit[args.time_limit]}
    except (KeyError, TypeError, ValueError) as err:
        print(f"error: {args.study}: a row of rows[{args.time_limit!r}] lacks a numeric "
              f"omega or env_return ({err!r})", file=sys.stderr)
        return 2
    rows = replay_top_episodes(ds, task)
    table = gap_table(rows, optimum)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(args.out) as fh:
        json.dump({"templates": str(args.templates), "study": str(args.study),
                   "task": args.task, "env_kwargs": TASKS[args.task], "table": table,
                   "units": rows}, fh, indent=1)
    print("| omega | recorded top-10 return | replayed in task | replayed success | "
          "steps replayed | optimum |")
    print("|---|---|---|---|---|---|")
    for t in table:
        print(f"| {t['omega']:.1f} | {t['recorded_return']:.1f} | {t['replayed_return']:.1f} | "
              f"{t['replayed_success']:.2f} | {t['replayed_steps']:.1f} | "
              f"{t['optimal_return']:.2f} |")
    print(f"wrote {args.out}")
    return 0


ROBUSTNESS = """\
How much torque noise the optimal rises of a template set tolerate.

Each omega's rise (trial 1 of an optimal template set: squatsim optimal templates) is tracked
by a time-varying LQR on the env's own dynamics, linearised along the rise, and played from
seeded starts (U(-s, s) noise on angles and velocities, as the env's reset) with N(0, sigma)
added to every normalised torque, for each sigma of --torque-noise. PPO explores with such
noise (log-std -1 is sigma 0.37), so a rise whose neighbourhood falls at a small sigma is one
PPO cannot find. With --motor-noise the body's own noise acts instead (squatsim.physics.noise:
SD = c |u| + floor of the limit, drawn in the simulator), one row per coefficient c.
Example: squatsim optimal robustness --templates data/templates-optimal-v1 --omegas 0,0.5,1
         --out results/optimal-robustness/robustness.json
         squatsim optimal robustness --templates data/templates-optimal-v1 --torque-noise 0
         --motor-noise 0.02,0.05,0.1 --motor-noise-floor 0.005 --out runs/motor-noise.json
"""


def robustness(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal robustness`` (``scripts/optimal_robustness.py``)."""
    parser = options.parser(prog, ROBUSTNESS)
    parser.add_argument("--templates", type=Path, required=True,
                        help="optimal template set (its solutions/ and manifest.json)")
    parser.add_argument("--omegas", type=_omegas, default=None,
                        help="comma list (default: the set's omegas)")
    parser.add_argument("--torque-noise", type=_noise_levels,
                        default=(0.0, 0.01, 0.02, 0.05, 0.1),
                        metavar="SIGMAS",
                        help="comma list of torque-noise SDs, in units of the torque limits")
    parser.add_argument("--motor-noise", type=_motor_levels, default=(), metavar="COEFFICIENTS",
                        help="comma list of the body's signal-dependent noise coefficients "
                             "(SD per unit of commanded torque); each gives a row")
    parser.add_argument("--motor-noise-floor", type=float, default=0.0, metavar="SD",
                        help="with --motor-noise: the SD at zero command, of the limit "
                             "(default 0)")
    parser.add_argument("--motor-noise-lowpass", type=float, default=0.0, metavar="SECONDS",
                        help="with --motor-noise: the time constant of the noise's activation "
                             "low-pass (default 0: white)")
    parser.add_argument("--start-noise", type=float, default=0.01,
                        help="start noise (rad, rad/s; the env's reset_noise_scale)")
    parser.add_argument("--first-hold", action="store_true",
                        help="after the rise, hold the last torque and gain (the first "
                             "trackers' rule) instead of holding the body at rest upright "
                             "(docs/deviations.md O9)")
    parser.add_argument("--episodes", type=int, default=32)
    options.add_seed(parser, what="the starts and the torque noise")
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if not args.start_noise >= 0:
        parser.error(f"--start-noise must be >= 0, got {args.start_noise}")
    if not 0 <= args.motor_noise_floor < 1:
        parser.error(f"--motor-noise-floor: must be in [0, 1), got {args.motor_noise_floor}")
    if not 0 <= args.motor_noise_lowpass <= 1:
        parser.error(f"--motor-noise-lowpass: must be in [0, 1] s, got "
                     f"{args.motor_noise_lowpass}")
    from plumbing.files import write_json_atomic
    from squatsim.optimal.tracking import dataset_robustness
    from squatsim.physics.noise import MotorNoise

    try:
        motor = [MotorNoise(c, args.motor_noise_floor, args.motor_noise_lowpass)
                 for c in args.motor_noise]
        result = dataset_robustness(args.templates, args.omegas, args.torque_noise,
                                    args.start_noise, args.episodes, args.seed,
                                    motor_noise=motor, hold=not args.first_hold)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    write_json_atomic(args.out, result)
    print("| omega | optimum | torque noise | motor noise (c, floor) | success | "
          "mean return of successes | failures in the last 3 steps / before |")
    print("|---|---|---|---|---|---|---|")
    for r in result["rows"]:
        ret, m = r["mean_return_of_successes"], r["motor_noise"]
        print(f"| {r['omega']:.1f} | {r['optimal_return']:.2f} | {r['torque_noise']:g} | "
              f"{m['signal']:g}, {m['floor']:g} | {r['success_rate']:.2f} | "
              f"{'-' if ret is None else f'{ret:.2f}'} | "
              f"{r['failures_at_the_end']} / {r['failures_before']} |")
    print(f"wrote {args.out}")
    return 0


STOCHASTIC = """\
The reference on the noisy body: a nominal rise and its feedback per omega.

Resumable (one folder per omega, written when done). At each omega the deterministic optimum
(or the neighbouring omega's rise) is re-solved with its limits backed off by --kappa standard
deviations of the closed loop's spread, measured by --episodes noisy rollouts, --iterations
times (squatsim.optimal.stochastic). The result is judged on --eval-episodes other seeds:
success rate and mean return, each with a 95 % interval. With --baselines, the deterministic
optimum tracked by the LQR and the best margin-tightened optimum are judged on the same noise.
The body's noise defaults to squatsim/SquatToStand-v2's (docs/deviations.md S21).
With --kappa-choices each omega is solved once per kappa and the one with the best mean return
on the solver's own rollouts is kept (docs/deviations.md O11); --pick-from makes that choice
from reference sets already solved with one kappa each, without solving.
Example: squatsim optimal stochastic --omegas 0,0.5,1 --out runs/stochastic
         squatsim optimal stochastic --baselines --out results/optimal-stochastic
         squatsim optimal stochastic --pick-from runs/kappa3 runs/kappa45 --out runs/picked
"""


def stochastic(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal stochastic`` (``scripts/optimal_stochastic.py``)."""
    from squatsim.physics.noise import NOISY_BODY

    parser = options.parser(prog, STOCHASTIC)
    parser.add_argument("--omegas", type=_omegas, default=None,
                        help="comma-separated omegas (default 0.0, 0.1, ..., 1.0)")
    options.add_body(parser, what="the body that rises")
    g = parser.add_argument_group("the noisy body and the push (default: the v2 env's)")
    g.add_argument("--motor-noise", type=float, default=NOISY_BODY["motor_noise_signal"],
                   metavar="C", help="torque noise SD per unit of command (default %(default)s)")
    g.add_argument("--motor-noise-floor", type=float, default=NOISY_BODY["motor_noise_floor"],
                   metavar="SD", help="torque noise SD at zero command, of the limit "
                                      "(default %(default)s)")
    g.add_argument("--motor-noise-lowpass", type=float,
                   default=NOISY_BODY["motor_noise_lowpass"], metavar="SECONDS",
                   help="the noise's activation low-pass (default %(default)s s)")
    g.add_argument("--perturbation-gain", type=float, default=30.0,
                   help="the push's gain (eq. 12; default %(default)s)")
    g.add_argument("--initial-steps", default="90", metavar="N|auto",
                   help="the cold solve's first guess of the step count: a number, or 'auto', "
                        "from the push gain and the body (squatsim.optimal.nlp.push_lean_steps; "
                        "default %(default)s, which fits a gain of 30)")
    g.add_argument("--effort-floor", type=float, default=0.0, metavar="W",
                   help="the least weight the solver puts on the effort: omegas below W are "
                        "charged as if they were W (deviation O13: at omega 0 the problem is "
                        "flat in the torques and slow to solve); the returns reported are the "
                        "task's own (default 0: none, as every committed set)")
    g.add_argument("--task", choices=("noisy", "noisy-rescaled", "noisy-delivered"),
                   default="noisy",
                   help="the rewards: v2's (default), v3's terminal rewards x 0.1 "
                        "(squatsim/SquatToStand-v3, docs/deviations.md S24), or v4's effort on "
                        "the delivered torques (-v4, S25)")
    g.add_argument("--safety", choices=("com_x", "xcom_heel"), default="com_x",
                   help="what the safety term charges: the lean missing to 1.5 foot lengths "
                        "ahead of the MTP (default), or the extrapolated COM's margin to the heel "
                        "missing to --safe-xcom-margin (docs/deviations.md S23)")
    g.add_argument("--safe-xcom-margin", type=float, default=1.0, metavar="FEET",
                   help="with --safety xcom_heel: the margin target, foot lengths from the heel "
                        "(default %(default)s: the toe)")
    s = parser.add_argument_group("the back-off iteration")
    s.add_argument("--kappa", type=float, default=3.0,
                   help="standard deviations each limit is backed off by (default %(default)s)")
    s.add_argument("--kappa-choices", type=_kappas, default=(), metavar="K[,K...]",
                   help="other kappas solved at each omega beside --kappa; the best on the "
                        "solver's own rollouts is kept (default: --kappa alone)")
    s.add_argument("--pick-from", type=Path, nargs="+", default=None, metavar="DIR",
                   help="solve nothing: per omega, the best of these reference sets (each "
                        "solved with one kappa, on the same body, task and seeds) on the "
                        "solver's own rollouts")
    s.add_argument("--iterations", type=int, default=3,
                   help="re-solves after the first (default %(default)s)")
    s.add_argument("--episodes", type=int, default=64,
                   help="Monte-Carlo rollouts per iterate (default %(default)s)")
    s.add_argument("--resolve", choices=("search", "fail-fast", "fixed"), default="search",
                   help="a backed-off re-solve searches the step count again (default), the same "
                        "but gives up when its first count fails (fail-fast), or keeps the last "
                        "iterate's (fixed) (StochasticConfig.resolve)")
    s.add_argument("--limits", default="support,torque,joints,finish",
                   help="comma list of the limits backed off, of support, torque, joints, "
                        "finish (default all)")
    parser.add_argument("--eval-episodes", type=int, default=256,
                        help="rollouts that judge each omega's result (default %(default)s)")
    parser.add_argument("--baselines", action="store_true",
                        help="judge the deterministic optimum tracked by the LQR and the best "
                             "margin-tightened optimum on the same noise (slower)")
    options.add_seed(parser, what="the solver's rollouts (the judgement's are 1000000 on)")
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    if args.eval_episodes < 2:
        parser.error(f"--eval-episodes must be >= 2, got {args.eval_episodes}")
    if not 0 <= args.perturbation_gain <= 100:
        parser.error(f"--perturbation-gain must be in [0, 100], got {args.perturbation_gain}")
    if args.pick_from is not None:
        given = [flag for flag, value in (("--omegas", args.omegas), ("--kappa-choices",
                                          args.kappa_choices), ("--baselines", args.baselines),
                                         ("--effort-floor", args.effort_floor))
                 if value]
        if given:
            parser.error(f"--pick-from solves nothing, so {', '.join(given)} would be ignored: "
                         f"drop it, or solve the sets with it")
        from squatsim.optimal.noisy_reference import pick_noisy_reference

        return _write_reference(lambda: pick_noisy_reference(args.pick_from, args.out), args.out)
    from squatsim.optimal.noisy_reference import write_noisy_reference
    from squatsim.optimal.reference import GRID
    from squatsim.optimal.stochastic import StochasticConfig
    from squatsim.physics.noise import MotorNoise
    from squatsim.physics.task import TASKS, WELL_POSED_PHYSICS, TaskConfig

    try:
        noise = MotorNoise(args.motor_noise, args.motor_noise_floor, args.motor_noise_lowpass)
        config = StochasticConfig(motor_noise=noise, kappa=args.kappa,
                                  kappa_choices=tuple(args.kappa_choices),
                                  iterations=args.iterations, episodes=args.episodes,
                                  seed=args.seed, resolve=args.resolve, limits=tuple(
                                      v.strip() for v in args.limits.split(",") if v.strip()))
        body = options.body(args)
    except ValueError as err:
        parser.error(str(err))
    from squatsim.optimal.nlp import OptimalConfig, push_lean_steps

    if args.initial_steps == "auto":
        initial_steps = push_lean_steps(body, args.perturbation_gain)
    else:
        try:
            initial_steps = int(args.initial_steps)
            OptimalConfig(initial_steps=initial_steps)
        except ValueError as err:
            parser.error(f"--initial-steps: a number in [10, 1000] or 'auto', got "
                         f"{args.initial_steps!r} ({err})")
    try:
        solver = OptimalConfig(**WELL_POSED_PHYSICS, perturbation_gain=args.perturbation_gain,
                               initial_steps=initial_steps, effort_floor=args.effort_floor)
    except ValueError as err:
        parser.error(f"--effort-floor: {err}")
    task = {k: v for k, v in TASKS[args.task].items() if k in TaskConfig.__dataclass_fields__}
    if args.safety != "com_x":
        task.update(safety=args.safety, safe_xcom_margin_feet=args.safe_xcom_margin)
    try:
        TaskConfig(**task)
    except ValueError as err:
        parser.error(f"--safe-xcom-margin: {err}")
    return _write_reference(lambda: write_noisy_reference(
        args.out, args.omegas or GRID, body=body, task=task, config=solver, stochastic=config,
        eval_episodes=args.eval_episodes, baselines=args.baselines), args.out)


def _write_reference(write, out) -> int:
    """Run ``write()`` (a noisy reference set's summary), print its table; a ``ValueError`` is
    one line and exit code 2."""
    try:
        summary = write()
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(stochastic_table(summary))
    print(f"wrote {out}")
    return 0


def stochastic_table(summary: dict) -> str:
    """The per-omega rows of a noisy reference set and the Spearman line, as markdown."""
    lines = ["| omega | steps | success [95 %] | mean return [95 %] | duration (s) | area | "
             "peak lean (m) | heel / toe margin (m) | total torque (N m s) | CPU (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        j, m = r["judged"], r["metrics"]
        lines.append(
            f"| {r['omega']:.1f} | {r['steps']} | {j['success_rate']:.3f} "
            f"[{j['success_interval'][0]:.3f}, {j['success_interval'][1]:.3f}] | "
            f"{j['mean_return']:.1f} [{j['mean_return_interval'][0]:.1f}, "
            f"{j['mean_return_interval'][1]:.1f}] | {m['duration']:.2f} | {m['area']:.3f} | "
            f"{m['peak_lean']:.3f} | {m['heel_margin']:.3f} / {m['toe_margin']:.3f} | "
            f"{m['total_torque']:.0f} | {r['solve_cpu_seconds']:.1f} |")
    sp = summary["spearman"]
    lines.append("Spearman with omega: " + ", ".join(f"{k} {v:+.2f}" for k, v in sp.items()))
    base = [r for r in summary["rows"] if "baselines" in r]
    if base:
        lines += ["", "| omega | controller | success [95 %] | mean return | reference minus "
                      "it [95 %] |", "|---|---|---|---|---|"]
        for r in base:
            for name, b in r["baselines"].items():
                d = b["reference_minus_this"]
                lines.append(f"| {r['omega']:.1f} | {name} | {b['success_rate']:.3f} "
                             f"[{b['success_interval'][0]:.3f}, {b['success_interval'][1]:.3f}] "
                             f"| {b['mean_return']:.1f} | {d['mean']:+.1f} "
                             f"[{d['interval'][0]:+.1f}, {d['interval'][1]:+.1f}] |")
    return "\n".join(lines)
