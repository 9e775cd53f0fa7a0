"""Budgets of a template run (presets) and the checks of its options, all made before any
work starts so that a bad option costs nothing."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from comtraj import omega_folder
from plumbing.files import unwritable_reason
from squatsim.physics.task import TASKS
from squatsim.ppo.solver import SolverConfig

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


#: what PPO needs to stand up on the noisy body (docs/results.md, "PPO on the noisy body"): one
#: omega-conditioned policy per trial, 3M steps from an initial log-std of -2, the noisy task;
#: ``generate_templates(root, preset=..., **NOISY_RECIPE)``, or the same as ``squatsim ppo
#: templates`` options (``--solver conditioned --task noisy --steps 3000000 --log-std-init -2``)
NOISY_RECIPE = {"solver": "conditioned", "task": "noisy", "steps": 3_000_000,
                "log_std_init": -2.0}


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


def _replaced(solver: SolverConfig, option: str, **changes) -> SolverConfig:
    """``solver`` with ``changes``; SolverConfig's own check of them becomes a one-line
    :class:`OptionError` that names ``option``."""
    try:
        return replace(solver, **changes)
    except ValueError as err:
        message = str(err).removeprefix("solver: ")
        for field in changes:
            message = message.removeprefix(f"{field} ")
        raise OptionError(f"{option}: {message}") from err


def run_config(preset: str, omegas: Sequence[float] | None, trials: int | None,
               steps: int | None, solver_kind: str = "per-omega",
               pool_radius: float | None = None, task: str | None = None,
               action_mean: str | None = None, use_sde: bool | None = None,
               log_std_init: float | None = None, log_std_final: float | None = None,
               reference_starts: str | Path | None = None,
               reference_share: float | None = None,
               log_std_schedule: str | None = None,
               push_curriculum: float | None = None,
               ) -> tuple[tuple[float, ...], int, SolverConfig, float]:
    """Resolve a preset and overrides into (omegas, trials, solver config, pool radius); the
    policy pool belongs to the per-omega solver only (0 for the conditioned one). ``task`` (a
    key of :data:`squatsim.physics.task.TASKS`) writes that task's env options into the solver
    config,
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
    if action_mean is not None:
        solver = _replaced(solver, "--action-mean", action_mean=action_mean)
    if use_sde is not None:
        solver = replace(solver, use_sde=bool(use_sde))
    if log_std_init is not None:
        if not (np.isfinite(log_std_init) and -10 <= log_std_init <= 2):
            raise OptionError(f"--log-std-init: must be in [-10, 2], got {log_std_init!r}")
        solver = replace(solver, log_std_init=float(log_std_init))
    if log_std_final is not None:
        solver = _replaced(solver, "--log-std-final", log_std_final=float(log_std_final))
    if log_std_schedule is not None:
        if log_std_schedule != "learned" and solver.log_std_final is None:
            raise OptionError(f"--log-std-schedule: {log_std_schedule!r} needs --log-std-final")
        solver = _replaced(solver, "--log-std-schedule", log_std_schedule=log_std_schedule)
    if push_curriculum is not None:
        solver = _replaced(solver, "--push-curriculum", push_curriculum_start=push_curriculum)
    if reference_share is not None and reference_starts is None:
        raise OptionError("--reference-share: give --reference-starts too")
    if reference_starts is not None:
        from squatsim.optimal.noisy_reference import reference_states

        try:
            reference_states(reference_starts)  # a readable grid, before any work
        except (ValueError, FileNotFoundError, OSError) as err:
            raise OptionError(f"--reference-starts: {err}") from err
        share = solver.reference_share if reference_share is None else float(reference_share)
        solver = _replaced(solver, "--reference-share", reference_starts=str(reference_starts),
                           reference_share=share)
    if solver_kind == "conditioned":
        pool_radius = 0.0
    elif pool_radius is None:
        pool_radius = p.pool_radius
    return (tuple(omegas) if omegas is not None else p.omegas,
            p.trials if trials is None else trials, solver, float(pool_radius))
