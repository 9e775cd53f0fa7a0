"""Template generation at scale (thesis Algorithm 4): one PPO training per (omega, trial) unit.

Every unit trains, evaluates and is written atomically to the dataset folder (``comtraj``
format) before it counts as done; a re-run skips finished units, so an interrupted or crashed
run loses nothing finished. Units run in parallel on local cores (spawned processes) or as Ray
tasks on a cluster.

Policy pool (per-omega solver, :mod:`squatsim.pool`): after every unit has trained, each
(omega, trial) unit takes, from the policies of the same trial trained at omegas within
``pool_radius`` of its own (its own included), the one that earns the highest Algorithm-4 return
under *its own* omega on fresh seeded episodes among those that stand up in at least 90 % of
them, and is evaluated with it. Independent PPO trainings often stall in a thin, fast rise that
a neighbouring omega's policy beats on the unit's own reward; the pool keeps the best policy
found for each reward. ``pool_radius=0`` is plain Algorithm 4 (own policy only).

``solver="conditioned"`` is the cheaper alternative: per trial, one omega-conditioned policy
(omega drawn from [0, 1] in training, given as an input) is trained once and evaluated at every
omega, which writes the same (omega, trial) units, so everything downstream reads it unchanged.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from comtraj import omega_folder
from comtraj.files import unwritable_reason
from squatsim.solver import SolverConfig
from squatsim.task import TASKS
from squatsim.units import (  # noqa: F401  (Unit, plan_units, policy_dir: this module's API too)
    TRAINING_RECORD,
    Unit,
    evaluate_unit,
    has_training,
    plan_units,
    policy_dir,
    progress_reporter,
    save_training,
    write_evaluated_unit,
)

OMEGA_GRID = tuple(round(0.1 * k, 1) for k in range(11))
SOLVERS = ("per-omega", "conditioned")
DEFAULT_POOL_RADIUS = 0.1  # a unit may take the same trial's policy of an omega this close


@dataclass(frozen=True)
class Preset:
    """Budget of a template run; ``conditioned_steps`` is the budget of one omega-conditioned
    training (it replaces a whole row of per-omega trainings); ``pool_radius`` is the per-omega
    solver's policy pool (0: each unit keeps its own policy)."""

    omegas: tuple[float, ...]
    trials: int
    solver: SolverConfig
    conditioned_steps: int
    pool_radius: float = DEFAULT_POOL_RADIUS


PRESETS: dict[str, Preset] = {
    "smoke": Preset((0.0, 1.0), 1, SolverConfig(total_steps=8_192, n_envs=16, n_steps=256,
                                                 batch_size=1024, eval_episodes=4), 8_192),
    "quick": Preset(OMEGA_GRID, 2, SolverConfig(total_steps=1_200_000), 2_400_000),
    "thesis": Preset(OMEGA_GRID, 20, SolverConfig(total_steps=3_000_000), 6_000_000),
}


class OptionError(ValueError):
    """A bad command-line option, found before any work starts."""


def validate_options(omegas: Sequence[float], trials: int, workers: int, backend: str,
                     out: Path, solver: str = "per-omega", pool_radius: float = 0.0) -> None:
    """Raise :class:`OptionError` with a one-line message for any bad option."""
    if solver not in SOLVERS:
        raise OptionError(f"--solver: must be one of {', '.join(SOLVERS)}, got {solver!r}")
    if not (np.isfinite(pool_radius) and 0.0 <= pool_radius <= 1.0):
        raise OptionError(f"--pool-radius: must be in [0, 1], got {pool_radius!r}")
    for w in omegas:
        if not (isinstance(w, (int, float)) and np.isfinite(w) and 0.0 <= w <= 1.0):
            raise OptionError(f"--omegas: {w!r} is outside [0, 1]")
    if len({omega_folder(w) for w in omegas}) != len(omegas) or not omegas:
        raise OptionError("--omegas: give one or more values that differ by at least 1e-6")
    if trials < 1:
        raise OptionError(f"--trials: must be >= 1, got {trials}")
    if workers < 1:
        raise OptionError(f"--workers: must be >= 1, got {workers}")
    if backend not in ("local", "ray"):
        raise OptionError(f"--backend: must be 'local' or 'ray', got {backend!r}")
    reason = unwritable_reason(out)
    if reason:
        raise OptionError(f"--out: {out} is not writable ({reason})")


def run_config(preset: str, omegas, trials, steps, solver_kind: str = "per-omega",
               pool_radius: float | None = None, task: str | None = None
               ) -> tuple[tuple[float, ...], int, SolverConfig, float]:
    """Resolve a preset and overrides into (omegas, trials, solver config, pool radius); the
    policy pool belongs to the per-omega solver only (0 for the conditioned one). ``task`` (a
    key of :data:`squatsim.task.TASKS`) writes that task's env options into the solver config,
    so the dataset records them; ``None`` keeps the preset's (the env's defaults)."""
    if preset not in PRESETS:
        raise OptionError(f"--preset: unknown preset {preset!r} (choose from "
                          f"{', '.join(PRESETS)})")
    if task is not None and task not in TASKS:
        raise OptionError(f"--task: unknown task {task!r} (choose from {', '.join(TASKS)})")
    p = PRESETS[preset]
    if steps is not None and steps < 1:
        raise OptionError(f"--steps: must be >= 1, got {steps}")
    if steps is None and solver_kind == "conditioned":
        steps = p.conditioned_steps
    solver = p.solver if steps is None else replace(p.solver, total_steps=int(steps))
    if task is not None:
        solver = replace(solver, env_kwargs={**TASKS[task], **solver.env_kwargs})
    if solver_kind == "conditioned":
        pool_radius = 0.0
    elif pool_radius is None:
        pool_radius = p.pool_radius
    return (tuple(omegas) if omegas is not None else p.omegas,
            p.trials if trials is None else trials, solver, float(pool_radius))


def run_unit(root: str, unit: Unit, solver: SolverConfig, progress=None) -> dict:
    """Train, evaluate and write one unit; returns a summary. Safe to run in a worker process."""
    if unit.omega is None:
        return run_conditioned_unit(root, unit, solver, progress)
    if unit.stage:
        from squatsim import pool

        if unit.stage == 1:
            return pool.run_training_unit(root, unit, solver, progress)
        return pool.run_selection_unit(root, unit, solver)
    from squatsim.solver import train_policy, write_learning_curve

    root_path = Path(root)
    pdir = policy_dir(root_path, unit)
    _, result = train_policy(unit.omega, unit.seed, solver, save_path=pdir / "policy.zip",
                             progress=progress_reporter(progress, unit))
    write_learning_curve(pdir / "learning_curve.csv", result.learning_curve)
    write_evaluated_unit(root_path, unit.omega, unit, solver, result.episodes, pdir, {
        "wall_time_s": result.wall_time, "steps": result.steps,
        "other_mode_success_rate": result.other_mode_success_rate})
    return {"omega": unit.omega, "trial": unit.trial, "success_rate": result.success_rate,
            "wall_time_s": result.wall_time}


def run_conditioned_unit(root: str, unit: Unit, solver: SolverConfig, progress=None) -> dict:
    """Train one omega-conditioned policy (or load it when a previous run saved it) and write
    the (omega, trial) unit of every omega in ``unit.eval_omegas`` not yet on disk."""
    import json

    from stable_baselines3 import PPO

    from comtraj import unit_exists
    from squatsim.solver import conditioned_env_kwargs, train_conditioned_policy

    root_path = Path(root)
    pdir = policy_dir(root_path, unit)
    if has_training(pdir):
        model = PPO.load(pdir / "policy.zip", device="cpu")
        training = json.loads((pdir / TRAINING_RECORD).read_text())
    else:
        model, curve, wall = train_conditioned_policy(
            unit.seed, solver, save_path=pdir / "policy.tmp.zip",
            progress=progress_reporter(progress, unit))
        training = save_training(pdir, model, curve, wall, unit.seed)
    env_kwargs = conditioned_env_kwargs(solver)
    rates = {}
    for w in unit.eval_omegas:
        if unit_exists(root_path, w, unit.trial):
            continue
        episodes, other_rate = evaluate_unit(model, w, unit.seed + int(round(1000 * w)), solver,
                                         env_kwargs)
        write_evaluated_unit(root_path, w, unit, solver, episodes, pdir, {
            **training, "solver": "conditioned", "shared_training": True,
            "other_mode_success_rate": other_rate})
        rates[w] = float(np.mean([e.success for e in episodes]))
    return {"omega": None, "trial": unit.trial, "wall_time_s": training["wall_time_s"],
            "success_rate": float(np.mean(list(rates.values()))) if rates else float("nan"),
            "success_by_omega": rates}


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _die_with_parent()


def _die_with_parent() -> None:
    """On Linux, end this worker when the parent run dies (no orphaned trainings)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except OSError:
            pass


def _logger(root: Path) -> logging.Logger:
    log = logging.getLogger(f"squatsim.templates.{root}")
    log.setLevel(logging.INFO)
    if not log.handlers:
        handler = logging.FileHandler(root / "generate.log")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.addHandler(handler)
    return log


def _manifest_config(omegas, trials, solver: SolverConfig, seed: int, solver_kind: str,
                     pool_radius: float = 0.0) -> dict:
    config = {"omegas": list(omegas), "trials": trials, "seed": seed, "solver": solver.to_dict(),
              "solver_kind": solver_kind, "top_k": 10, "n_points": 60}
    if solver_kind == "per-omega":
        from squatsim.pool import POOL_MIN_SUCCESS

        config["pool_radius"] = float(pool_radius)
        config["pool_min_success"] = POOL_MIN_SUCCESS if pool_radius > 0 else None
    return config


def prepare_dataset(root: Path, omegas, trials, solver: SolverConfig, seed: int,
                    solver_kind: str = "per-omega", pool_radius: float = 0.0) -> None:
    """Write the manifest, or check that an existing one describes the same run (for resuming)."""
    import json

    import mujoco

    from comtraj import write_manifest

    config = _manifest_config(omegas, trials, solver, seed, solver_kind, pool_radius)
    manifest = root / "manifest.json"
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())["config"]
        except (ValueError, KeyError) as err:
            raise OptionError(f"--out: {manifest} is not a template manifest ({err})") from err
        if old.get("solver_kind", "per-omega") != solver_kind:
            raise OptionError(f"--out: {root} holds templates of the "
                              f"{old.get('solver_kind', 'per-omega')} solver; choose another "
                              f"--out")
        if old.get("solver") != config["solver"] or old.get("seed") != seed:
            key = next((k for k in config["solver"]
                        if old.get("solver", {}).get(k) != config["solver"][k]), "seed")
            raise OptionError(f"--out: {root} holds templates made with another configuration "
                              f"(solver field {key!r} differs); choose another --out")
        if solver_kind == "per-omega" and old.get("pool_radius", 0.0) != pool_radius:
            raise OptionError(f"--out: {root} holds templates made with --pool-radius "
                              f"{old.get('pool_radius', 0.0)}; choose another --out or that "
                              f"radius")
        config["omegas"] = sorted(set(old.get("omegas", [])) | set(omegas))
        config["trials"] = max(int(old.get("trials", 0)), trials)
    write_manifest(root, config, library_versions_extra={
        "mujoco": mujoco.__version__, **_training_versions()})


def _training_versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    return {"torch": torch.__version__, "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__}


def generate_templates(
    root: str | Path,
    *,
    preset: str = "quick",
    omegas: Sequence[float] | None = None,
    trials: int | None = None,
    steps: int | None = None,
    workers: int | None = None,
    backend: str = "local",
    seed: int = 0,
    show_progress: bool = True,
    solver: str = "per-omega",
    pool_radius: float | None = None,
    task: str | None = "well-posed",
) -> dict:
    """Run every unfinished unit; returns a summary. Options are checked before any work.

    ``solver`` is ``"per-omega"`` (one training per unit, Algorithm 4) or ``"conditioned"``
    (one omega-conditioned training per trial, evaluated at every omega). ``pool_radius``
    (per-omega only; default the preset's) sets the policy pool; 0 turns it off. ``task``
    names the task trained in (:data:`squatsim.task.TASKS`; ``None``: the env's defaults).
    """
    from tqdm import tqdm

    from comtraj import unit_exists

    root = Path(root)
    solver_kind = solver
    omegas, trials, solver_cfg, pool_radius = run_config(preset, omegas, trials, steps,
                                                         solver_kind, pool_radius, task)
    workers = max(1, os.cpu_count() or 1) if workers is None else workers
    validate_options(omegas, trials, workers, backend, root, solver_kind, pool_radius)
    prepare_dataset(root, omegas, trials, solver_cfg, seed, solver_kind, pool_radius)
    log = _logger(root)
    units = plan_units(omegas, trials, seed, solver_kind)
    pending = [u for u in units
               if not all(unit_exists(root, w, t) for w, t in u.outputs())]
    rounds = [pending]
    if pool_radius > 0 and solver_kind == "per-omega":
        from squatsim.pool import pool_stages, trained

        train, select = pool_stages(units, pool_radius)
        select = [u for u in select if not unit_exists(root, u.omega, u.trial)]
        needed = {(w, u.trial) for u in select for w in u.candidates}
        rounds = [[u for u in train if (u.omega, u.trial) in needed
                   and not trained(root, u.omega, u.trial)], select]
    n_jobs = sum(len(r) for r in rounds)
    log.info("run: preset=%s solver=%s pool_radius=%.2f trainings=%d pending=%d jobs=%d "
             "workers=%d backend=%s", preset, solver_kind, pool_radius, len(units),
             len(pending), n_jobs, workers, backend)
    summary = {"units": len(units), "skipped": len(units) - len(pending), "finished": [],
               "failed": [], "interrupted": False}
    if not pending:
        return summary
    bar = tqdm(total=sum(_steps(u, solver_cfg) for r in rounds for u in r), unit="step",
               unit_scale=True, desc=f"templates 0/{n_jobs} jobs", disable=not show_progress,
               file=sys.stderr, smoothing=0.05)
    t0 = time.time()
    runner = _run_ray if backend == "ray" else _run_local
    n = 0
    try:
        for jobs in rounds:
            if not jobs:
                continue
            for unit, outcome in runner(str(root), jobs, solver_cfg, workers, bar):
                n += 1
                if isinstance(outcome, BaseException):
                    summary["failed"].append({"omega": unit.omega, "trial": unit.trial,
                                              "label": unit.label,
                                              "error": f"{type(outcome).__name__}: {outcome}"})
                    log.error("unit %s failed: %r", unit.label, outcome)
                else:
                    if unit.stage != 1:
                        summary["finished"].append({**outcome, "label": unit.label})
                    src = outcome.get("policy_omega")
                    log.info("unit %s done: success %.2f in %.0f s%s", unit.label,
                             outcome["success_rate"], outcome["wall_time_s"],
                             "" if src is None else f" (policy trained at omega={src:.2f})")
                bar.set_description(f"templates {n}/{n_jobs} jobs")
    except KeyboardInterrupt:
        summary["interrupted"] = True
        log.warning("interrupted: finished units are on disk; re-run to resume")
    finally:
        bar.close()
    summary["wall_time_s"] = time.time() - t0
    log.info("end: %d finished, %d failed in %.0f s", len(summary["finished"]),
             len(summary["failed"]), summary["wall_time_s"])
    return summary


def _steps(unit: Unit, solver: SolverConfig) -> int:
    """Training steps of one job (none for a selection job)."""
    return 0 if unit.stage == 2 else solver.total_steps


def _run_local(root: str, units: list[Unit], solver: SolverConfig, workers: int, bar):
    ctx = get_context("spawn")
    with ctx.Manager() as manager:
        progress = manager.dict()
        pool = ProcessPoolExecutor(max_workers=min(workers, len(units)), mp_context=ctx,
                                   initializer=_worker_init)
        try:
            futures = {pool.submit(run_unit, root, u, solver, progress): u for u in units}
            done_steps = 0
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
                for f in finished:
                    done_steps += _steps(futures[f], solver)
                    progress.pop((futures[f].omega, futures[f].trial), None)
                    try:
                        yield futures[f], f.result()
                    except Exception as err:  # a crashed or killed worker
                        yield futures[f], err
                running = sum(progress.values())
                bar.n = min(bar.total, done_steps + running)
                bar.refresh()
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


def _run_ray(root: str, units: list[Unit], solver: SolverConfig, workers: int, bar):
    try:
        import ray
    except ImportError as err:
        raise OptionError("--backend ray: ray is not installed (pip install '.[cluster]')") from err
    if not ray.is_initialized():
        # RAY_ADDRESS (the usual setting) selects a cluster; without it a local instance starts
        ray.init(num_cpus=None if os.environ.get("RAY_ADDRESS") else workers,
                 ignore_reinit_error=True, log_to_driver=False)

    @ray.remote(num_cpus=1)
    def remote_unit(unit: Unit) -> dict:
        _worker_init()
        return run_unit(root, unit, solver)

    refs = {remote_unit.remote(u): u for u in units}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            try:
                yield refs[ref], ray.get(ref)
            except Exception as err:
                yield refs[ref], err
            bar.update(_steps(refs[ref], solver))
