"""PPO's policies against the noisy body's reference, on the same noise draws (issue 30, section 1).

A trained policy acts with its mean action (the noise is the body's, not the learner's) in the
reference grid's own closed loop: :func:`~squatsim.optimal.tracking.closed_loop_rollouts` with the
grid's body, task, solver settings and motor noise, bodies seeded ``eval_seed + i`` exactly as the
grid's judgement (``record.json``'s ``judged``) was, so both meet the same start poses and the same
torque-noise draws. Per omega: both judgements (success rate with its 95 % Wilson interval, mean
return with its 95 % interval) and execution metrics (rise duration, area, lean, margins, total
torque: :func:`~squatsim.optimal.noisy_reference.execution_metrics`), the ratio of the mean
returns and the two bars: success >= 0.95 and a mean return within 5 % of the reference's. A
policy above the reference says the reference is not optimal. Where each one's effort goes
(:func:`effort_breakdown`: the squared command and applied torque per joint) comes from the
reference's controller replayed on the same draws.
"""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from comtraj import omega_folder
from squatsim.envs.rollout import Policy, load_policy, observes_omega
from squatsim.optimal.noisy_reference import ReferenceGrid, execution_metrics, metric_spearman
from squatsim.optimal.stochastic import judge
from squatsim.optimal.tracking import closed_loop_rollouts
from squatsim.physics.noise import MotorNoise
from squatsim.physics.task import RESOLVED_PER_BODY, TaskConfig, recorded_task, same_rewards

#: the bars of issue 30, section 1
MIN_SUCCESS, RETURN_SHARE = 0.95, 0.95


def policy_controller(policy: Policy, omega: float | None = None):
    """A policy (:func:`~squatsim.envs.rollout.load_policy`'s, acting on the env's observation) as
    a closed-loop controller ``(step, state) -> torques``, with ``omega`` as the observation's last
    column for an omega-conditioned policy."""
    def controller(step: np.ndarray, state: np.ndarray) -> np.ndarray:
        obs = state if omega is None else np.column_stack([state, np.full(len(state), omega)])
        obs = np.nan_to_num(obs.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        return np.asarray(policy(obs), dtype=float)

    return controller


def effort_breakdown(runs, torque_limits) -> dict:
    """Where a controller's effort goes, over its successful rises: per joint (MTP, knee, hip)
    the mean over the steps of the squared normalised command and of the squared normalised
    torque the body applied (at each step's last substep: after the noise and, at the MTP, the
    foot support's clip). A command well above the applied torque moves nothing, and v0-v3's
    effort term charges it all the same."""
    command, applied = [], []
    for e in np.flatnonzero(runs.success):
        steps = int(runs.end_step[e])
        command.append((runs.command[e, :steps] ** 2).mean(axis=0))
        applied.append(((runs.torque[e, :steps] / np.asarray(torque_limits)) ** 2).mean(axis=0))
    if not command:
        return {"command_sq": None, "applied_sq": None}
    return {"command_sq": np.mean(command, axis=0).tolist(),
            "applied_sq": np.mean(applied, axis=0).tolist()}


def check_trained_task(env_kwargs: dict, reference: str | Path, where: str) -> None:
    """Refuse policies trained with other rewards than the reference grid's task: the judgement
    runs them in the grid's task, so its returns would not be the ones they were trained for."""
    grid = ReferenceGrid.open(reference)
    trained, ref = recorded_task(env_kwargs), TaskConfig(**grid.task)
    if not same_rewards(trained, ref, grid.body):
        differ = [f"{k} {getattr(trained, k)!r} against {getattr(ref, k)!r}"
                  for k in TaskConfig.__dataclass_fields__
                  if k not in RESOLVED_PER_BODY and getattr(trained, k) != getattr(ref, k)]
        raise ValueError(f"{where}: field 'config.solver.env_kwargs' trains in other rewards than "
                         f"the reference {grid.path}: {'; '.join(differ) or 'the safety target'}")


def judge_against_reference(policies: dict[float, str | Path], reference: str | Path,
                            motor_noise: MotorNoise | None = None) -> dict:
    """Per omega of ``policies`` (omega -> a PPO ``.zip``, per-omega or omega-conditioned; each
    omega must be one of the grid's), the policy's and the reference's judgement on the grid's
    evaluation seeds. With ``motor_noise`` both are judged on a body with that noise instead of
    the grid's (the reference's controller replayed; its record then does not apply)."""
    grid = ReferenceGrid.open(reference)
    manifest = grid.manifest
    episodes, seed = int(manifest["eval_episodes"]), int(manifest["eval_seed"])
    stochastic = grid.stochastic
    noise = stochastic.motor_noise if motor_noise is None else motor_noise
    rows = []
    for omega, path in sorted(policies.items()):
        if not any(abs(omega - w) < 1e-9 for w in grid.omegas):
            raise ValueError(f"{grid.path}: no reference at omega {omega} (the grid has "
                             f"{', '.join(f'{w:g}' for w in grid.omegas)})")
        i = grid.nearest(omega)
        record = json.loads((grid.path / omega_folder(grid.omegas[i]) / "record.json")
                            .read_text())
        policy = load_policy(path)  # the mean action
        observed = getattr(policy, "observation_size", 6)
        if observed not in (6, 7):
            raise ValueError(f"{path}: a policy of the state (q, qd), and omega if it is "
                             f"omega-conditioned, is needed; this one observes {observed} numbers")
        task = replace(TaskConfig(**grid.task), omega=float(grid.omegas[i]))
        controller = policy_controller(policy, task.omega if observes_omega(policy) else None)
        runs = closed_loop_rollouts(controller, task.omega,
                                    stochastic.start_noise, episodes, seed, body=grid.body,
                                    task=task, config=grid.config,
                                    motor_noise=noise)
        reference_runs = closed_loop_rollouts(grid.controller(i), task.omega,
                                              stochastic.start_noise, episodes, seed,
                                              body=grid.body, task=task, config=grid.config,
                                              motor_noise=noise)
        ppo = judge(runs)
        ref = record["judged"] if motor_noise is None else judge(reference_runs)
        ref_metrics = record["metrics"] if motor_noise is None else execution_metrics(
            reference_runs)
        ratio = ppo["mean_return"] / ref["mean_return"]
        rows.append({"omega": task.omega, "policy": str(path), "ppo": ppo, "reference": ref,
                     "ppo_metrics": execution_metrics(runs), "reference_metrics": ref_metrics,
                     "ppo_effort": effort_breakdown(runs, grid.body.torque_limits),
                     "reference_effort": effort_breakdown(reference_runs,
                                                          grid.body.torque_limits),
                     "return_ratio": ratio,
                     "success_bar": ppo["success_rate"] >= MIN_SUCCESS,
                     "return_bar": ratio >= RETURN_SHARE,
                     "beats_reference": ppo["mean_return_interval"][0]
                     > ref["mean_return_interval"][1]})
    w = [r["omega"] for r in rows]
    spearman = {"ppo": metric_spearman(w, [r["ppo_metrics"] for r in rows]),
                "reference": metric_spearman(w, [r["reference_metrics"] for r in rows])}
    return {"reference": str(grid.path), "episodes": episodes, "eval_seed": seed,
            "motor_noise": asdict(noise),
            "bars": {"success": MIN_SUCCESS, "return_share": RETURN_SHARE}, "rows": rows,
            "spearman": spearman}

