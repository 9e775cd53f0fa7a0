"""Template generation at scale (thesis Algorithm 4): one PPO training per (omega, trial) unit.

Every unit trains, evaluates and is written atomically to the dataset folder (``comtraj``
format) before it counts as done; a re-run skips finished units, so an interrupted or crashed
run loses nothing finished. Units run in parallel on local cores (spawned processes) or as Ray
tasks on a cluster. This module plans the run, writes or checks its manifest and follows its
jobs; the presets and option checks are :mod:`squatsim.ppo.presets`, the jobs
:mod:`squatsim.ppo.jobs`,
the parallel runners :mod:`squatsim.ppo.runners`; :mod:`squatsim.ppo.algorithm4` is the same
algorithm
in one process, to read top to bottom.

Policy pool (per-omega solver, :mod:`squatsim.ppo.pool`): after every unit has trained, each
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
from pathlib import Path

from plumbing.seeding import SEEDING
from squatsim.ppo.presets import (  # noqa: F401  (PRESETS, SOLVERS: this module's API too)
    PRESETS,
    SOLVERS,
    OptionError,
    run_config,
    validate_options,
)
from squatsim.ppo.runners import job_steps, run_units
from squatsim.ppo.solver import SolverConfig
from squatsim.ppo.units import Unit, plan_units, policy_dir  # noqa: F401  (this module's API too)


def _logger(root: Path) -> logging.Logger:
    """The run's log, ``root/generate.log`` (appended to by every resumed run)."""
    log = logging.getLogger(f"squatsim.ppo.templates.{root}")
    log.setLevel(logging.INFO)
    if not log.handlers:
        handler = logging.FileHandler(root / "generate.log")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.addHandler(handler)
    return log


def _manifest_config(omegas, trials, solver: SolverConfig, seed: int, solver_kind: str,
                     pool_radius: float = 0.0) -> dict:
    """The manifest's record of a run: what a resumed run must match (``seeding``: the scheme
    of its derived seeds, :mod:`squatsim.seeds`)."""
    config = {"omegas": list(omegas), "trials": trials, "seed": seed, "solver": solver.to_dict(),
              "solver_kind": solver_kind, "top_k": 10, "n_points": 60, "seeding": SEEDING}
    if solver_kind == "per-omega":
        from squatsim.ppo.pool import POOL_MIN_SUCCESS

        config["pool_radius"] = float(pool_radius)
        config["pool_min_success"] = POOL_MIN_SUCCESS if pool_radius > 0 else None
    return config


def prepare_dataset(root: Path, omegas, trials, solver: SolverConfig, seed: int,
                    solver_kind: str = "per-omega", pool_radius: float = 0.0) -> str:
    """Write the manifest, or check that an existing one describes the same run (for resuming);
    returns the seeding scheme of the run: a manifest without ``seeding`` was made by
    :func:`plumbing.legacy_seeds.squatsim_seed`, and its run resumes with those seeds."""
    import json

    import mujoco

    from comtraj import recorded_seeding, write_manifest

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
        try:
            config["seeding"] = recorded_seeding(old, f"--out: {manifest}")
        except ValueError as err:
            raise OptionError(str(err)) from None
        config["omegas"] = sorted(set(old.get("omegas", [])) | set(omegas))
        config["trials"] = max(int(old.get("trials", 0)), trials)
    write_manifest(root, config, library_versions_extra={
        "mujoco": mujoco.__version__, **_training_versions()})
    return config["seeding"]


def _training_versions() -> dict[str, str]:
    """Versions of the training libraries, for the manifest."""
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
    action_mean: str | None = None,
    use_sde: bool | None = None,
    log_std_init: float | None = None,
    log_std_final: float | None = None,
    reference_starts: str | Path | None = None,
    reference_share: float | None = None,
    log_std_schedule: str | None = None,
    push_curriculum: float | None = None,
) -> dict:
    """Run every unfinished unit; returns a summary. Options are checked before any work.

    ``solver`` is ``"per-omega"`` (one training per unit, Algorithm 4) or ``"conditioned"``
    (one omega-conditioned training per trial, evaluated at every omega). ``pool_radius``
    (per-omega only; default the preset's) sets the policy pool; 0 turns it off. ``task``
    names the task trained in (:data:`squatsim.physics.task.TASKS`; ``None``: the env's defaults);
    ``action_mean``, ``use_sde``, ``log_std_init``, ``log_std_final``, ``reference_starts``,
    ``reference_share``, ``log_std_schedule`` and ``push_curriculum`` (``push_curriculum_start``)
    override the preset's :class:`SolverConfig` fields.
    """
    from tqdm import tqdm

    from comtraj import unit_exists

    root = Path(root)
    solver_kind = solver
    omegas, trials, solver_cfg, pool_radius = run_config(preset, omegas, trials, steps,
                                                         solver_kind, pool_radius, task,
                                                         action_mean, use_sde, log_std_init,
                                                         log_std_final, reference_starts,
                                                         reference_share, log_std_schedule,
                                                         push_curriculum)
    workers = max(1, os.cpu_count() or 1) if workers is None else workers
    validate_options(omegas, trials, workers, backend, root, solver_kind, pool_radius)
    seeding = prepare_dataset(root, omegas, trials, solver_cfg, seed, solver_kind, pool_radius)
    log = _logger(root)
    units = plan_units(omegas, trials, seed, solver_kind, seeding)
    pending = [u for u in units
               if not all(unit_exists(root, w, t) for w, t in u.outputs())]
    rounds = [pending]
    if pool_radius > 0 and solver_kind == "per-omega":
        from squatsim.ppo.pool import pool_stages, trained

        train, select = pool_stages(units, pool_radius)
        select = [u for u in select if not unit_exists(root, u.omega, u.trial)]
        needed = {(w, u.trial) for u in select for w in u.candidates}
        rounds = [[u for u in train if (u.omega, u.trial) in needed
                   and not trained(root, u.omega, u.trial)], select]
    n_jobs = sum(len(r) for r in rounds)
    log.info("run: preset=%s solver=%s pool_radius=%.2f trainings=%d pending=%d jobs=%d "
             "workers=%d backend=%s seeding=%s", preset, solver_kind, pool_radius, len(units),
             len(pending), n_jobs, workers, backend, seeding)
    summary = {"units": len(units), "skipped": len(units) - len(pending), "finished": [],
               "failed": [], "interrupted": False}
    if not pending:
        return summary
    bar = tqdm(total=sum(job_steps(u, solver_cfg) for r in rounds for u in r), unit="step",
               unit_scale=True, desc=f"templates 0/{n_jobs} jobs", disable=not show_progress,
               file=sys.stderr, smoothing=0.05)
    t0 = time.time()
    n = 0
    try:
        for jobs in rounds:
            if not jobs:
                continue
            for unit, outcome in run_units(str(root), jobs, solver_cfg, workers, bar, backend):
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
