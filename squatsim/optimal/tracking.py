"""How much torque noise an optimal rise tolerates: a time-varying LQR that tracks it.

PPO explores with Gaussian noise on the normalised torques, so it can only find a rise whose
neighbourhood survives that noise. This module measures the neighbourhood of the reference
solver's optimum (:mod:`squatsim.optimal.nlp`): the env's dynamics are linearised about the optimal
rise at each control step (central differences in :class:`~squatsim.physics.batch.SquatBatch`, the
env's own physics), a discrete time-varying LQR is solved backwards along it, and the tracked
rise is played from noisy starts with i.i.d. Gaussian noise added to every torque by the tracker
(``torque_noise``, a constant SD), or with the body's own motor noise
(:class:`~squatsim.physics.noise.MotorNoise`, signal-dependent, drawn in the simulator).

From the noise-free start without torque noise the tracker repeats the optimum (its feedback is
zero on the optimal path); after the last optimal step it holds the last torque and the last
gain towards the final state, as :func:`squatsim.optimal.nlp.replay` does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from squatsim.optimal.nlp import CONTROL_DT, OptimalConfig, OptimalSolution
from squatsim.physics.batch import SquatBatch, StartConfig
from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.noise import MotorNoise
from squatsim.physics.task import RUNNING, SUCCESS, TERMINATION_REASONS, TaskConfig

_EPS = 1e-5  # central-difference step on states (rad, rad/s) and normalised torques


@dataclass(frozen=True)
class TrackingController:
    """``u = u*_k - K_k (x - x*_k)`` along an optimal rise; ``k`` is the control step.

    After the rise's last step: with ``hold_state`` given, ``u = u_h - K_h (x - x_h)``, the LQR
    that holds the body at rest in its final pose (:func:`standing_hold`); without it, the last
    torque and gain towards the final state (the first trackers' rule, which repeats the brake)."""

    reference: np.ndarray  # (K+1, 6) optimal states [q, qd]
    action: np.ndarray  # (K, 3) optimal normalised torques
    gains: np.ndarray  # (K, 3, 6)
    hold_state: np.ndarray | None = None  # (6,) the final pose at rest
    hold_action: np.ndarray | None = None  # (3,) the torques that hold it
    hold_gain: np.ndarray | None = None  # (3, 6)

    def __post_init__(self) -> None:
        k = len(self.action)
        if self.reference.shape != (k + 1, 6) or self.gains.shape != (k, 3, 6):
            raise ValueError(f"tracking: shapes {self.reference.shape}, {self.action.shape}, "
                             f"{self.gains.shape} do not describe one rise of {k} steps")
        if (self.hold_state is None) != (self.hold_gain is None) or (
                self.hold_state is None) != (self.hold_action is None):
            raise ValueError("tracking: give the hold's state, torque and gain together")

    def __call__(self, step: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Normalised torques (n, 3) for bodies at control steps ``step`` (n,) in ``state``."""
        k = len(self.action)
        j = np.minimum(step, k - 1)
        error = state - self.reference[np.minimum(step, k)]
        u = self.action[j] - np.einsum("nij,nj->ni", self.gains[j], error)
        if self.hold_state is not None:
            done = np.asarray(step) >= k
            if done.any():
                u[done] = self.hold_action - (state[done] - self.hold_state) @ self.hold_gain.T
        return np.clip(u, -1, 1)


def _batch(n: int, task: TaskConfig, body: BodyModel, config: OptimalConfig,
           start_noise: float = 0.0, motor_noise: MotorNoise = MotorNoise()) -> SquatBatch:
    return SquatBatch(n, task, StartConfig(noise_scale=start_noise), body,
                      motor_noise=motor_noise, **config.env_kwargs())


def _jacobians(batch: SquatBatch, state: np.ndarray, action: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The env's next state from ``state``, ``action`` and its Jacobians A (6, 6), B (6, 3) by
    central differences (``batch`` holds 19 bodies)."""
    x = np.tile(state, (19, 1))
    u = np.tile(action, (19, 1))
    for i in range(6):
        x[1 + 2 * i, i] += _EPS
        x[2 + 2 * i, i] -= _EPS
    for i in range(3):
        u[13 + 2 * i, i] += _EPS
        u[14 + 2 * i, i] -= _EPS
    for b in range(19):
        batch.sim.set_state(b, x[b, :3], x[b, 3:])
    batch.sim.forward()
    batch.step(u)
    y = np.hstack([batch.sim.qpos, batch.sim.qvel])
    a = np.stack([(y[1 + 2 * i] - y[2 + 2 * i]) / (2 * _EPS) for i in range(6)], 1)
    b = np.stack([(y[13 + 2 * i] - y[14 + 2 * i]) / (2 * _EPS) for i in range(3)], 1)
    return y[0], a, b


def linearise(solution: OptimalSolution, body: BodyModel = REFERENCE_BODY,
              task: TaskConfig | None = None, config: OptimalConfig = OptimalConfig()
              ) -> tuple[np.ndarray, np.ndarray]:
    """The env's one-step Jacobians along the rise: A (K, 6, 6) in the state, B (K, 6, 3) in the
    normalised torque."""
    task = task or TaskConfig(omega=solution.omega)
    batch = _batch(1 + 12 + 6, task, body, config)
    states = np.hstack([solution.q, solution.qd])
    pairs = [_jacobians(batch, states[k], solution.action[k])[1:]
             for k in range(solution.steps)]
    return np.array([a for a, _ in pairs]), np.array([b for _, b in pairs])


def _lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The stationary discrete LQR gain of (a, b), by the Riccati recursion to convergence."""
    p = q.copy()
    for _ in range(2000):
        gain = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p_next = q + a.T @ p @ (a - b @ gain)
        if np.allclose(p_next, p, rtol=1e-10, atol=1e-10):
            break
        p = p_next
    return gain


def standing_pose(pose: np.ndarray, body: BodyModel = REFERENCE_BODY) -> np.ndarray:
    """The pose between ``pose`` and upright (all joints 0) whose COM is over the middle of
    the foot: a pose the body can hold at rest (a rise's last pose may lean past the toe)."""
    batch = SquatBatch(1, TaskConfig(), StartConfig(noise_scale=0.0), body)
    middle = 0.5 * (body.heel_x + body.toe_x)

    def com_x(share: float) -> float:
        batch.sim.set_state(0, (1 - share) * np.asarray(pose, dtype=float), np.zeros(3))
        batch.sim.forward()
        return float(batch.sim.com[0, 0])

    low, high = 0.0, 1.0  # COM x falls from the rise's lean to upright's (behind the MTP)
    if com_x(low) <= middle:
        return np.asarray(pose, dtype=float).copy()
    for _ in range(40):
        share = 0.5 * (low + high)
        low, high = (share, high) if com_x(share) > middle else (low, share)
    return (1 - high) * np.asarray(pose, dtype=float)


def standing_hold(pose: np.ndarray, body: BodyModel = REFERENCE_BODY,
                  task: TaskConfig | None = None, config: OptimalConfig = OptimalConfig(),
                  q: np.ndarray | None = None, r: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The state at rest in :func:`standing_pose` of ``pose`` (3,), the torques that hold it
    there (Newton from none) and the stationary LQR gain about it."""
    batch = _batch(19, task or TaskConfig(), body, config)
    state = np.concatenate([standing_pose(pose, body), np.zeros(3)])
    u = np.zeros(3)
    for _ in range(4):  # the torque whose step leaves the state where it is
        nxt, a, b = _jacobians(batch, state, u)
        u = np.clip(u - np.linalg.lstsq(b, nxt - state, rcond=None)[0], -1, 1)
    _, a, b = _jacobians(batch, state, u)
    q = np.diag([100.0] * 3 + [1.0] * 3) if q is None else q
    r = np.eye(3) if r is None else r
    return state, u, _lqr_gain(a, b, q, r)


def tracking_controller(solution: OptimalSolution, body: BodyModel = REFERENCE_BODY,
                        task: TaskConfig | None = None, config: OptimalConfig = OptimalConfig(),
                        *, angle_weight: float = 100.0, velocity_weight: float = 1.0,
                        torque_weight: float = 1.0, hold: bool = True) -> TrackingController:
    """The time-varying LQR of ``solution`` (state cost diag(angle, velocity weights), torque
    cost ``torque_weight`` per normalised torque; the final state weighted ten times); with
    ``hold``, after the rise the LQR that holds the final pose at rest (:func:`standing_hold`),
    else the last torque and gain (the first trackers' rule)."""
    a, b = linearise(solution, body, task, config)
    q = np.diag([angle_weight] * 3 + [velocity_weight] * 3)
    r = torque_weight * np.eye(3)
    p = 10.0 * q
    gains = np.zeros((solution.steps, 3, 6))
    for k in reversed(range(solution.steps)):
        gains[k] = np.linalg.solve(r + b[k].T @ p @ b[k], b[k].T @ p @ a[k])
        p = q + a[k].T @ p @ (a[k] - b[k] @ gains[k])
    held = standing_hold(solution.q[-1], body, task, config, q, r) \
        if hold else (None, None, None)
    return TrackingController(np.hstack([solution.q, solution.qd]), solution.action.copy(),
                              gains, *held)


@dataclass(frozen=True)
class Rollouts:
    """Noisy executions of one controller: what each body did at each control step.

    Arrays run over episodes (E) and control steps (T); entries after an episode ended are NaN.
    """

    state: np.ndarray  # (E, T + 1, 6) [q, qd] at the start and after each step
    command: np.ndarray  # (E, T, 3) the controller's normalised torques (before the noise)
    support_slack: np.ndarray  # (E, T, 3) heel, toe (N m), load (N): least over the substeps
    com: np.ndarray  # (E, T + 1, 2) the COM at the start and after each step (m; x forward
    # of the MTP, y up)
    com_speed: np.ndarray  # (E, T) its speed (m/s)
    torque: np.ndarray  # (E, T, 3) the torques the body applied (N m, after noise and support)
    returns: np.ndarray  # (E,) the env's return
    code: np.ndarray  # (E,) termination code (RUNNING: not ended within the steps)
    end_step: np.ndarray  # (E,) steps taken

    @property
    def success(self) -> np.ndarray:
        return self.code == SUCCESS

    def path(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Episode ``i``'s times (s) and COM (T + 1, 2) at the start and after each step taken."""
        steps = int(self.end_step[i])
        return np.arange(steps + 1) * CONTROL_DT, self.com[i, :steps + 1]


def closed_loop_rollouts(controller, omega: float, start_noise: float, episodes: int,
                         seed: int, *, body: BodyModel = REFERENCE_BODY,
                         task: TaskConfig | None = None, config: OptimalConfig = OptimalConfig(),
                         max_steps: int = 400, motor_noise: MotorNoise = MotorNoise(),
                         torque_noise: float = 0.0) -> Rollouts:
    """Play ``controller(step, state) -> torques`` ``episodes`` times in the env's physics
    (start noise U(-s, s) as in the env, body ``i`` seeded ``seed + i``), the body's
    ``motor_noise`` drawn in the simulator and N(0, ``torque_noise``) added by the tracker."""
    task = task or TaskConfig(omega=omega)
    batch = _batch(episodes, task, body, config, start_noise, motor_noise)
    batch.seed([seed + i for i in range(episodes)])
    batch.reset(range(episodes))
    rng = np.random.default_rng(seed)
    alive = np.ones(episodes, dtype=bool)
    code_end = np.zeros(episodes, dtype=int)
    step_end = np.zeros(episodes, dtype=int)
    returns = np.zeros(episodes)
    states = np.full((episodes, max_steps + 1, 6), np.nan)
    commands = np.full((episodes, max_steps, 3), np.nan)
    slack = np.full((episodes, max_steps, 3), np.nan)
    com = np.full((episodes, max_steps + 1, 2), np.nan)
    speed = np.full((episodes, max_steps), np.nan)
    torque = np.full((episodes, max_steps, 3), np.nan)
    states[:, 0] = np.hstack([batch.sim.qpos, batch.sim.qvel])
    com[:, 0] = batch.sim.com
    taken = 0
    for step in range(max_steps):
        state = np.hstack([batch.sim.qpos, batch.sim.qvel])
        action = controller(np.full(episodes, step), state)
        commands[alive, step] = action[alive]
        action = action + torque_noise * rng.standard_normal(action.shape)
        reward, code, info = batch.step(np.where(alive[:, None], action, 0.0))
        returns += np.where(alive, reward, 0.0)
        states[alive, step + 1] = np.hstack([batch.sim.qpos, batch.sim.qvel])[alive]
        slack[alive, step] = batch.sim.support_slack[alive]
        com[alive, step + 1] = info["com"][alive]
        speed[alive, step] = np.linalg.norm(info["com_velocity"][alive], axis=1)
        torque[alive, step] = info["torque"][alive]
        taken = step + 1
        ended = alive & (code != RUNNING)
        code_end[ended], step_end[ended] = code[ended], step + 1
        alive &= code == RUNNING
        if not alive.any():
            break
        if ended.any():  # park finished bodies at the start so none can blow up the model
            batch.reset(np.flatnonzero(ended))
    step_end[alive] = taken
    return Rollouts(states[:, :taken + 1], commands[:, :taken], slack[:, :taken],
                    com[:, :taken + 1], speed[:, :taken], torque[:, :taken], returns, code_end,
                    step_end)


def noisy_rises(controller: TrackingController, omega: float, torque_noise: float,
                start_noise: float, episodes: int, seed: int, *,
                body: BodyModel = REFERENCE_BODY, task: TaskConfig | None = None,
                config: OptimalConfig = OptimalConfig(), max_steps: int = 400,
                motor_noise: MotorNoise = MotorNoise()) -> dict:
    """Play the tracked rise ``episodes`` times (:func:`closed_loop_rollouts`); summarise."""
    runs = closed_loop_rollouts(controller, omega, start_noise, episodes, seed, body=body,
                                task=task, config=config, max_steps=max_steps,
                                motor_noise=motor_noise, torque_noise=torque_noise)
    won = runs.success
    failed = ~won & (runs.code != RUNNING)
    steps = len(controller.action)
    return {
        "torque_noise": float(torque_noise), "start_noise": float(start_noise),
        "motor_noise": motor_noise.record(),
        "episodes": int(episodes), "success_rate": float(won.mean()),
        "mean_return_of_successes": float(runs.returns[won].mean()) if won.any() else None,
        "mean_return": float(runs.returns.mean()),
        "return_sd": float(runs.returns.std(ddof=1)) if episodes > 1 else 0.0,
        "optimal_steps": int(steps),
        # failures counted by when they happen: in the last 3 steps of the optimal rise or later
        # (its final braking), or before
        "failures_at_the_end": int((failed & (runs.end_step >= steps - 2)).sum()),
        "failures_before": int((failed & (runs.end_step < steps - 2)).sum()),
        "reasons": {TERMINATION_REASONS[c]: int((runs.code == c).sum())
                    for c in np.unique(runs.code) if c != RUNNING},
    }


def robustness(solution: OptimalSolution, torque_noise: Sequence[float], start_noise: float,
               episodes: int = 32, seed: int = 0, *, body: BodyModel = REFERENCE_BODY,
               task: TaskConfig | None = None, config: OptimalConfig = OptimalConfig(),
               motor_noise: Sequence[MotorNoise] = (), hold: bool = True) -> list[dict]:
    """:func:`noisy_rises` of the tracked ``solution`` at each torque-noise level, then with
    each of the body's ``motor_noise`` settings (and no tracker noise); ``hold`` as in
    :func:`tracking_controller`."""
    controller = tracking_controller(solution, body, task, config, hold=hold)
    levels = [(float(s), MotorNoise()) for s in torque_noise] + [(0.0, m) for m in motor_noise]
    return [noisy_rises(controller, solution.omega, s, start_noise, episodes, seed, body=body,
                        task=task, config=config, motor_noise=m) for s, m in levels]


def dataset_robustness(root, omegas: Sequence[float] | None, torque_noise: Sequence[float],
                       start_noise: float, episodes: int = 32, seed: int = 0,
                       trial: int = 1, motor_noise: Sequence[MotorNoise] = (),
                       hold: bool = True) -> dict:
    """:func:`robustness` of the rises of an optimal template set (``squatsim optimal
    templates``: its ``solutions/`` and the body, task and solver settings of its manifest), one
    trial's rise per omega (trial 1 starts from the noise-free squat)."""
    import json
    from pathlib import Path

    from comtraj import omega_folder
    from squatsim.optimal.nlp import load_solution
    from squatsim.physics.task import recorded_task

    root = Path(root)
    manifest = root / "manifest.json"
    try:
        config = json.loads(manifest.read_text())["config"]
        body_record, task_record = config["body"], config["task"]
        solver = OptimalConfig(**config["optimal"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{manifest}: not the manifest of an optimal template set ({err!r})"
                         ) from None
    body = BodyModel.from_anthropometry(body_record["height"], body_record["mass"],
                                        body_record["sex"])
    rows = []
    for omega in (config["omegas"] if omegas is None else omegas):
        path = root / "solutions" / f"{omega_folder(float(omega))}_trial_{trial:03d}.npz"
        if not path.exists():
            raise ValueError(f"{path}: no solution for omega {omega} and trial {trial}")
        solution = load_solution(path)
        task = recorded_task({**task_record, "omega": float(omega)})
        for row in robustness(solution, torque_noise, start_noise, episodes, seed, body=body,
                              task=task, config=solver, motor_noise=motor_noise,
                              hold=hold):
            rows.append({"omega": float(omega), "optimal_return": solution.predicted_return,
                         **row})
    return {"templates": str(root), "trial": trial, "seed": seed, "episodes": episodes,
            "after_the_rise": "standing hold" if hold else "last torque and gain",
            "start_noise": start_noise, "torque_noise": list(torque_noise),
            "motor_noise": [m.record() for m in motor_noise],
            "rows": rows}
