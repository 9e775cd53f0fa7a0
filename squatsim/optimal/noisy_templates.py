"""Template datasets in the noisy task: the noisy body's reference, executed in the simulator.

The comtraj template format of :mod:`squatsim.optimal.reference`, one rise per (omega, trial)
unit, but each rise is a noisy execution: the feedback controller of a reference grid
(:func:`~squatsim.optimal.noisy_reference.write_noisy_reference`) at that omega, played on the
grid's body with the body's motor noise and the env's noisy start, each trial its own noise
draw. Only rises that stand up are stored (a fall is no template of how someone stands up); the
draws tried and the falls are recorded per omega. The spread IRL-DANN needs comes from the noise
itself, so no start pose is perturbed by hand. Rollouts are cheap (no solve), so a set has many
more rises than the noise-free one: enough for the misspecification test's p-values to reach
below 0.01 (:mod:`irl.misspecification`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from comtraj import Episode, unit_exists, write_manifest, write_unit
from squatsim.optimal.noisy_reference import ReferenceGrid
from squatsim.optimal.reference import _refuse_other_settings
from squatsim.optimal.tracking import Rollouts, closed_loop_rollouts
from squatsim.physics.task import TERMINATION_REASONS, TaskConfig
from squatsim.seeds import derived_seed

#: draws tried per trial wanted, at most (a reference standing up in 0.95 needs ~1.05)
ATTEMPTS_PER_TRIAL = 3


def rollout_episode(runs: Rollouts, i: int, seed: int) -> Episode:
    """Rollout ``i`` of ``runs`` as a comtraj episode (COM after each control step)."""
    time, com = runs.path(i)
    torque = runs.torque[i, :len(time) - 1]
    return Episode(time=time, com_x=com[:, 0], com_y=com[:, 1],
                   torque=np.vstack([torque, torque[-1:]]),  # one row per COM sample
                   episode_return=float(runs.returns[i]), success=bool(runs.success[i]),
                   seed=seed, termination_reason=TERMINATION_REASONS[int(runs.code[i])])


def write_noisy_templates(out: str | Path, reference: str | Path, *, trials: int = 20,
                          seed: int = 0, log=print) -> Path:
    """``trials`` standing noisy rises at each of ``reference``'s omegas into the dataset
    ``out`` (finished omegas are kept: a re-run resumes); returns ``out``."""
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    grid = ReferenceGrid.open(reference)
    body, stochastic = grid.body, grid.stochastic
    env_kwargs = {**grid.task, **grid.config.env_kwargs(), "body_height": body.height,
                  "body_mass": body.mass, "body_sex": body.sex,
                  **stochastic.motor_noise.env_kwargs(),
                  "reset_noise_scale": stochastic.start_noise}
    record = json.loads(json.dumps({
        "solver_kind": "noisy-reference", "omegas": grid.omegas, "trials": trials,
        "seed": seed,
        "spread": {"how": "the body's motor noise and the env's start noise",
                   "seeds": "squatsim.seeds.derived_seed('noisy_template', seed, omega=omega) "
                            "+ draw index"},
        "body": {"height": body.height, "mass": body.mass, "sex": body.sex},
        "task": grid.task, "stochastic": stochastic.record(),
        "reference": {k: v for k, v in grid.record().items() if k != "path"},
        "reference_path": str(reference),
        "solver": {"kind": "noisy-reference", "env_kwargs": env_kwargs}}))
    out = Path(out)
    manifest = out / "manifest.json"
    if manifest.exists():  # a resumed dataset must be the one it was begun as
        _refuse_other_settings(manifest, json.loads(manifest.read_text()).get("config", {}),
                               record, tuple(k for k in record if k != "reference_path"),
                               "config.")
    else:
        write_manifest(out, record)
    for index, omega in enumerate(grid.omegas):
        if all(unit_exists(out, omega, trial) for trial in range(1, trials + 1)):
            continue
        first = derived_seed("noisy_template", seed, omega=omega)
        runs = closed_loop_rollouts(grid.controller(index), omega, stochastic.start_noise,
                                    ATTEMPTS_PER_TRIAL * trials, first, body=body,
                                    task=TaskConfig(**{**grid.task, "omega": omega}),
                                    config=grid.config, motor_noise=stochastic.motor_noise)
        stood = np.flatnonzero(runs.success)
        if stood.size < trials:
            raise ValueError(f"{reference}: omega {omega:g}: only {stood.size} of "
                             f"{len(runs.success)} noisy rises stood up, {trials} wanted")
        used = int(stood[trials - 1]) + 1  # draws tried until the last stored one stood up
        for trial, i in enumerate(stood[:trials], start=1):
            write_unit(out, omega, trial, [rollout_episode(runs, int(i), first + int(i))],
                       top_k=1, seed=first + int(i), overwrite=unit_exists(out, omega, trial),
                       metadata={"draw": int(i), "draws_tried": used,
                                 "falls": int(used - trials)})
        if log:
            log(f"omega {omega:.2f}: {trials} rises stood up of {used} drawn")
    return out
