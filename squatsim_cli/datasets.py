"""Commands that make or read PPO template datasets and banks: ``ppo templates``,
``ppo analyse``, ``ppo compare``, ``ppo bank``; and ``sim subjects`` (simulated subjects)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from squatsim_cli import options

TEMPLATES = """\
Generate template COM trajectories (thesis Algorithm 4): PPO per (omega, trial).

Resumable: a re-run of the same command finishes what is missing. Progress with ETA on the
terminal, a log in OUT/generate.log.
Examples:
  squatsim ppo templates --preset smoke --out runs/templates-smoke
  squatsim ppo templates --preset quick --out runs/templates --workers 2
  squatsim ppo templates --preset quick --solver conditioned --out runs/cond
  squatsim ppo templates --preset thesis --backend ray --ray-address auto --out DIR
"""


def _omegas(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of numbers: {text!r}") from err


def templates(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim ppo templates`` (``scripts/generate_templates.py``)."""
    from squatsim.ppo.templates import SOLVERS, OptionError, generate_templates

    parser = options.parser(prog, TEMPLATES)
    options.add_preset(parser, "quick", what="the budget: omegas, trials and PPO steps")
    parser.add_argument("--omegas", type=_omegas, help="e.g. 0.0,0.5,1.0 (default: preset's)")
    parser.add_argument("--trials", type=int, help="trials per omega (default: preset's)")
    parser.add_argument("--steps", type=int, help="PPO steps per training (default: preset's)")
    parser.add_argument("--solver", default="per-omega",
                        help=f"{' or '.join(SOLVERS)}: one training per (omega, trial), or one "
                             "omega-conditioned training per trial")
    parser.add_argument("--pool-radius", type=float, dest="pool_radius",
                        help="per-omega solver: a unit may use the same trial's policy trained "
                             "at an omega this close if it earns more of the unit's own reward "
                             "(default: preset's, 0.1; 0 = each unit's own policy)")
    parser.add_argument("--task", default="well-posed",
                        choices=("well-posed", "thesis", "noisy", "noisy-rescaled",
                                 "noisy-delivered"),
                        help="the task trained in: the well-posed task (default; "
                             "docs/deviations.md S14-S17), the thesis's as printed, the "
                             "well-posed task on the noisy body (squatsim/SquatToStand-v2), "
                             "that with the terminal rewards x 0.1 (squatsim/SquatToStand-v3, "
                             "S24), or with the effort on the delivered torques (-v4, S25)")
    parser.add_argument("--action-mean", choices=("torque", "holding", "support"), default=None,
                        help="the policy's mean action: torques (SB3's, the preset's), "
                             "torques about the holding torque (docs/deviations.md R14), or an "
                             "MTP torque inside the foot support's bounds (R18)")
    parser.add_argument("--sde", action="store_true", default=None,
                        help="gSDE exploration (state-dependent noise) instead of SB3's")
    parser.add_argument("--log-std-init", type=float, default=None,
                        help="the policy's initial log standard deviation (default: the "
                             "preset's, -1)")
    parser.add_argument("--log-std-final", type=float, default=None,
                        help="cap the policy's log standard deviation on a line from its "
                             "initial value down to this at the end of training (default: no "
                             "cap, PPO's learned value)")
    parser.add_argument("--log-std-schedule", choices=("learned", "anneal", "fixed"),
                        default=None,
                        help="with --log-std-final: 'learned' (default) caps PPO's learned "
                             "log-std on a line over the training; 'anneal' learns it until the "
                             "curriculum reaches the full squat, then sets it on a line from "
                             "there to the final value, the learning rate scaled with the SD; "
                             "'fixed' is 'anneal' with the log-std never learned (docs R17)")
    parser.add_argument("--push-curriculum", type=float, default=None, metavar="SHARE",
                        help="a push curriculum: the push's gain starts at this share of the "
                             "task's and grows with the start curriculum's depth to the task's at "
                             "the full squat (default 1: the task's throughout; docs R19)")
    parser.add_argument("--reference-starts", type=Path, default=None, metavar="GRID",
                        help="demonstrations, an option: start a share of the training "
                             "episodes from the states of this noisy reference grid's rises "
                             "(squatsim optimal stochastic; reference-state initialisation)")
    parser.add_argument("--reference-share", type=float, default=None, metavar="P",
                        help="with --reference-starts: the share of the episodes started so "
                             "(default 0.5)")
    options.add_workers(parser, None)
    options.add_backend(parser)
    options.add_seed(parser)
    options.add_out(parser, Path("runs/templates"))
    options.add_quiet(parser)
    args = parser.parse_args(argv)
    if args.ray_address:
        os.environ["RAY_ADDRESS"] = args.ray_address  # what ray.init reads
    try:
        summary = generate_templates(
            args.out, preset=args.preset, omegas=args.omegas, trials=args.trials,
            steps=args.steps, workers=args.workers, backend=args.backend, seed=args.seed,
            show_progress=not args.quiet, solver=args.solver, pool_radius=args.pool_radius,
            task=args.task, action_mean=args.action_mean, use_sde=args.sde,
            log_std_init=args.log_std_init, log_std_final=args.log_std_final,
            reference_starts=args.reference_starts, reference_share=args.reference_share,
            log_std_schedule=args.log_std_schedule, push_curriculum=args.push_curriculum)
    except OptionError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for unit in summary["failed"]:
        print(f"error: unit {unit['label']}: {unit['error']}", file=sys.stderr)
    done = summary["finished"]
    print(json.dumps({k: v for k, v in summary.items() if k != "finished"} |
                     {"finished": len(done)}, indent=None))
    for unit in done:
        src = unit.get("policy_omega")
        via = "" if src is None or src == unit["omega"] else f", policy of omega={src:.2f}"
        print(f"{unit['label']}: eval success {unit['success_rate']:.2f} "
              f"({unit['wall_time_s']:.0f} s{via})")
    if summary["interrupted"]:
        print("interrupted: finished units are on disk; re-run the same command to resume",
              file=sys.stderr)
        return 130
    return 1 if summary["failed"] else 0


ANALYSE = """\
Figures 12 and 13 of a template dataset, their CSVs and the Spearman validation.

Figures 12 and 13 of the thesis from a template dataset, the numbers behind them as CSV, and
the validation (area and total torque decrease with omega: Spearman <= -0.8 each).
Example: squatsim ppo analyse --templates runs/templates --out runs/analysis
         [--videos] [--video-omegas 0.0,0.5,1.0]
"""


def analyse(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim ppo analyse`` (``scripts/analyse_templates.py``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = options.parser(prog, ANALYSE)
    parser.add_argument("--templates", type=Path, required=True)
    options.add_out(parser, Path("runs/analysis"))
    parser.add_argument("--videos", action="store_true", help="an MP4 rollout per omega")
    parser.add_argument("--video-omegas", default=None, help="e.g. 0.0,1.0 (default: all)")
    args = parser.parse_args(argv)
    from comtraj import DatasetError
    from squatsim.studies.analysis import SPEARMAN_BAR, render_omega_videos
    from squatsim.studies.analysis import analyse as analyse_dataset

    try:
        result = analyse_dataset(args.templates, args.out)
    except (DatasetError, ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{'omega':>6} {'trials':>6} {'success':>8} {'area':>16} {'total torque (N m s)':>24}"
          f" {'rise (s)':>14}")
    for s in result["summary"]:
        print(f"{s.omega:6.2f} {s.n_trials:6d} {s.success_rate:8.2f} "
              f"{s.area_mean:9.4f} ± {s.area_sem:<6.4f} "
              f"{s.torque_mean:14.1f} ± {s.torque_sem:<8.1f} "
              f"{s.duration_mean:6.2f} ± {s.duration_sem:<5.2f}")
    rho = result["spearman"]
    if rho["area"] != rho["area"] or rho["total_torque"] != rho["total_torque"]:  # < 3 omegas
        verdict = "cannot be checked (needs 3 or more omegas)"
    else:
        verdict = "holds" if result["passes"] else "does NOT hold"
    print(f"Spearman(area, omega) = {rho['area']:.3f}; Spearman(total torque, omega) = "
          f"{rho['total_torque']:.3f}; validation (both <= {SPEARMAN_BAR}) {verdict}; "
          f"Spearman(rise duration, omega) = {rho['duration']:.3f}")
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


COMPARE_SOLVERS = """\
Per-omega solver vs one omega-conditioned solver: train what is missing, compare.

Runs (or resumes) both template datasets with the same preset, then prints per omega the success
rates, areas, total torques and the distance between the two solvers' templates, the Spearman
trends of each, and the total training wall time of each with their ratio.

Example:
  squatsim ppo compare --per-omega runs/templates-quick \\
      --conditioned runs/templates-cond --preset quick --out runs/compare
"""


def compare_solvers(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim ppo compare`` (``scripts/compare_solvers.py``)."""
    p = options.parser(prog, COMPARE_SOLVERS)
    p.add_argument("--per-omega", type=Path, required=True, help="per-omega template dataset")
    p.add_argument("--conditioned", type=Path, required=True, help="conditioned template dataset")
    options.add_preset(p, "quick", what="budget of any training still missing")
    options.add_workers(p, None)
    p.add_argument("--no-train", action="store_true", help="compare the datasets as they are")
    options.add_out(p, Path("runs/compare"))
    a = p.parse_args(argv)
    from comtraj import DatasetError
    from squatsim.ppo.templates import OptionError, generate_templates
    from squatsim.studies.compare import compare_solvers as run_comparison

    try:
        if not a.no_train:
            for root, kind in ((a.per_omega, "per-omega"), (a.conditioned, "conditioned")):
                s = generate_templates(root, preset=a.preset, workers=a.workers, solver=kind)
                if s["failed"]:
                    print(f"error: {kind}: {len(s['failed'])} training(s) failed; see "
                          f"{root}/generate.log", file=sys.stderr)
                    return 1
        result = run_comparison(a.per_omega, a.conditioned, a.out)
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


BANK = """\
Simulate a bank of (omega, trajectory) pairs from omega-conditioned policies.

The policies take their mean actions unless --stochastic (the sampled actions PPO learned, as
the templates' evaluation uses; the default before issue 28). With --observations N each rise
is observed N times as a lab records it (--rate Hz, --noise-mm of marker noise), as squatsim
optimal bank observes the reference's rises, so that banks of the two solvers compare; without
it the simulator's own path is stored once.
Examples:
  # 2000 rollouts with omega drawn uniformly from [0, 1] (training data for posteriors)
  squatsim ppo bank --templates runs/cond --prior 2000 --stochastic --out runs/banks/train.npz
  # 40 rollouts at each off-grid omega (a parameter-recovery test set)
  squatsim ppo bank --templates runs/cond --omegas 0.05,0.15,0.25 --per-omega 40 \\
      --stochastic --out runs/banks/test.npz
  # the noisy body's rises observed like the reference's bank (data/bank-noisy)
  squatsim ppo bank --templates runs/cond --prior 200 --observations 10 --seed 1 \\
      --out runs/banks/ppo-200-obs10.npz
"""


def bank(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim ppo bank`` (``scripts/make_bank.py``)."""
    p = options.parser(prog, BANK)
    p.add_argument("--templates", type=Path, required=True,
                   help="a template dataset made with --solver conditioned (has the policies)")
    p.add_argument("--prior", type=int, help="number of omegas drawn uniformly from [0, 1]")
    p.add_argument("--omegas", help="comma list of omegas (instead of --prior)")
    p.add_argument("--per-omega", type=int, default=20, help="rollouts per --omegas value")
    options.add_seed(p, what="omega draws, starts and action noise")
    options.add_stochastic(p, what="sample the policies' actions")
    p.add_argument("--observations", type=int, default=0,
                   help="observations of each rise, each with its own marker noise (rows of "
                        "one group); 0: the simulator's own path, once (default)")
    p.add_argument("--rate", type=float, default=100.0,
                   help="with --observations: sampling rate (Hz)")
    options.add_noise_mm(p, 2.0, what="with --observations: marker noise")
    options.add_out(p, required=True, what="bank file (.npz; meta in .npz.json)")
    a = p.parse_args(argv)
    if a.observations < 0:
        p.error(f"--observations: must be >= 0, got {a.observations}")
    if a.observations and not (a.rate > 0 and a.noise_mm >= 0):
        p.error(f"--rate / --noise-mm: need a rate > 0 and a noise >= 0, got {a.rate}, "
                f"{a.noise_mm}")
    import numpy as np

    from squatsim.ppo.bank import simulate_bank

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
        observed = {"observation": (a.rate, a.noise_mm / 1000),
                    "observations": a.observations} if a.observations else {}
        result = simulate_bank(a.templates, omegas, seed=a.seed, deterministic=not a.stochastic,
                               **observed)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    result.meta["prior"] = "uniform(0, 1)" if a.prior is not None else f"grid {a.omegas}"
    path = result.save(a.out)
    c = result.meta["counts"]
    per = (f" ({a.observations} observation{'s' if a.observations > 1 else ''} a rise)"
           if a.observations else "")
    print(f"wrote {path}: {len(result)} trajectories{per} ({c['success']} of {c['episodes']} "
          f"rollouts succeeded, {c['usable']} usable)")
    return 0


DEMO_SUBJECTS = """\
Simulate demo subjects at known omegas into COM CSVs, plus truth.csv.

Each subject is sampled at 100 Hz with measurement noise and has a body of its own size. They
are played by a template dataset's policies (--templates), or by default by the reference
optimal-control solver for each subject's own body, in the well-posed task
(docs/deviations.md S14-S17). With --noisy REF (a folder squatsim optimal stochastic wrote, e.g.
results/optimal-stochastic-grid) they are made in the noisy task: each subject's own body's
reference in REF's task, solver and noise, and its trials noisy executions of it (the shipped
data/demo-subjects; a few minutes).
Examples: squatsim sim subjects --out runs/subjects
          squatsim sim subjects --noisy results/optimal-stochastic-grid --out runs/subjects
          squatsim sim subjects --templates runs/templates-quick --out runs/subjects
"""


def demo_subjects(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim sim subjects`` (``scripts/make_demo_subjects.py``)."""
    parser = options.parser(prog, DEMO_SUBJECTS)
    parser.add_argument("--templates", type=Path, default=None,
                        help="template dataset whose policies play the subjects (default: the "
                             "optimal-control solver)")
    parser.add_argument("--noisy", type=Path, default=None, metavar="REF",
                        help="the noisy task: each subject's own reference in this reference "
                             "grid's settings (see above)")
    options.add_out(parser, Path("runs/demo-subjects"))
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--rate", type=float, default=100.0, help="sampling rate (Hz)")
    options.add_noise_mm(parser, 2.0, what="measurement noise")
    options.add_seed(parser)
    args = parser.parse_args(argv)
    from comtraj import DatasetError
    from squatsim.studies.subjects import (
        simulate_noisy_subjects,
        simulate_optimal_subjects,
        simulate_subjects,
    )

    if args.noisy is not None and args.templates is not None:
        parser.error("--noisy: the subjects play their own reference, not --templates")
    try:
        if args.noisy is not None:
            summary = simulate_noisy_subjects(args.out, args.noisy, trials=args.trials,
                                              rate_hz=args.rate, noise_mm=args.noise_mm,
                                              seed=args.seed)
        elif args.templates is None:
            summary = simulate_optimal_subjects(args.out, trials=args.trials, rate_hz=args.rate,
                                                noise_mm=args.noise_mm, seed=args.seed)
        else:
            summary = simulate_subjects(args.templates, args.out, trials=args.trials,
                                        rate_hz=args.rate, noise_mm=args.noise_mm,
                                        seed=args.seed)
    except (DatasetError, ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for s in summary:
        print(f"{s['subject']}: omega={s['omega']} {s['sex']} {s['height']} m {s['mass']} kg, "
              f"{s['trials']} trials ({s['attempts']} attempts)")
    print(f"wrote {args.out}")
    return 0 if all(s["trials"] for s in summary) else 1


JUDGE = """\
PPO's policies against the noisy body's reference, on the same noise draws.

Each policy acts with its mean action in the reference grid's closed loop (the grid's body,
task, solver settings and motor noise), its bodies seeded as the grid's own judgement was
(``eval_seed + i``, ``eval_episodes`` rises), so both meet the same starts and torque noise.
Per omega: success rate and mean return with 95 % intervals, beside the reference's, their
ratio, and the bars (success >= 0.95, mean return within 5 % of the reference's).
Example: squatsim ppo judge --templates runs/ppo-noisy --reference
         results/optimal-stochastic-grid --out runs/ppo-noisy/judged.json
"""


def judge(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim ppo judge`` (``scripts/judge_ppo.py``)."""
    parser = options.parser(prog, JUDGE)
    parser.add_argument("--templates", type=Path, action="append", default=[],
                        help="a template dataset (squatsim ppo templates): each omega's first "
                             "trial's policy, or the conditioned solver's first (repeat)")
    parser.add_argument("--policy", action="append", default=[], metavar="OMEGA=ZIP",
                        help="a policy and the omega it was trained for (repeat)")
    parser.add_argument("--reference", type=Path, required=True,
                        help="a noisy reference grid (squatsim optimal stochastic)")
    parser.add_argument("--motor-noise", type=float, nargs=3, default=None,
                        metavar=("C", "SD", "SECONDS"),
                        help="judge both on a body with this torque noise instead of the grid's: "
                             "SD per unit of command, SD at zero command (of the limit), low-pass "
                             "(s); e.g. 0.02 0.06 0 for noise the size of PPO's exploration")
    options.add_out(parser, Path("runs/ppo-judged.json"), what="JSON file")
    args = parser.parse_args(argv)
    from plumbing.files import write_json_atomic
    from squatsim.physics.noise import MotorNoise
    from squatsim.studies.ppo_reference import judge_against_reference

    try:
        noise = None if args.motor_noise is None else MotorNoise(*args.motor_noise)
    except ValueError as err:
        parser.error(f"--motor-noise: {err}")

    try:
        policies = _judged_policies(args.templates, args.policy, args.reference)
        result = judge_against_reference(policies, args.reference, noise)
    except (ValueError, FileNotFoundError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    write_json_atomic(args.out, result)
    for row in result["rows"]:
        p, r = row["ppo"], row["reference"]
        pm, rm = row["ppo_metrics"], row["reference_metrics"]
        print(f"omega {row['omega']:.2f}: PPO success {p['success_rate']:.3f}, mean return "
              f"{p['mean_return']:.1f}, rise {pm['duration']:.2f} s, torque "
              f"{pm['total_torque']:.0f} N m s; reference {r['success_rate']:.3f}, "
              f"{r['mean_return']:.1f}, {rm['duration']:.2f} s, {rm['total_torque']:.0f} N m s; "
              f"return ratio {row['return_ratio']:.3f}")
        pe, re_ = row["ppo_effort"], row["reference_effort"]
        if pe["command_sq"] and re_["command_sq"]:
            print("  mean squared command / applied torque (MTP, knee, hip): PPO "
                  + " ".join(f"{c:.3f}/{a:.3f}" for c, a in zip(pe["command_sq"],
                                                              pe["applied_sq"]))
                  + "; reference " + " ".join(f"{c:.3f}/{a:.3f}" for c, a in
                                              zip(re_["command_sq"], re_["applied_sq"])))
    for who, sp in result["spearman"].items():
        print(f"Spearman with omega, {who}: "
              + ", ".join(f"{k} {v:+.2f}" for k, v in sp.items()))
    print(f"wrote {args.out}")
    return 0


def _judged_policies(datasets: list[Path], specs: list[str], reference: Path
                     ) -> dict[float, Path]:
    """omega -> policy file from ``--templates`` folders (each trained with the ``reference``
    grid's rewards) and ``--policy OMEGA=ZIP`` values."""
    import json

    from squatsim.ppo.units import Unit, policy_dir
    from squatsim.studies.ppo_reference import check_trained_task

    policies: dict[float, Path] = {}
    for root in datasets:
        manifest = root / "manifest.json"
        if not manifest.is_file():
            raise ValueError(f"{manifest}: no template dataset here (squatsim ppo templates)")
        config = json.loads(manifest.read_text()).get("config", {})
        check_trained_task(config.get("solver", {}).get("env_kwargs", {}), reference,
                           str(manifest))
        conditioned = config.get("solver_kind", "per-omega") == "conditioned"
        for omega in config.get("omegas", []):
            unit = Unit(None if conditioned else float(omega), 1, 0)
            path = policy_dir(root, unit) / "policy.zip"
            if path.is_file():
                policies[float(omega)] = path
    for spec in specs:
        omega, sep, path = spec.partition("=")
        try:
            policies[float(omega)] = Path(path)
        except ValueError:
            sep = ""
        if not sep or not path:
            raise ValueError(f"--policy: {spec!r} is not OMEGA=ZIP")
    if not policies:
        raise ValueError("give --templates with trained policies or --policy OMEGA=ZIP")
    return policies
