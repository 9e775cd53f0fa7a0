"""``squatsim/SquatToStand``: stand up from a squat under a backward push (thesis 5.1-5.2).

The registered versions and their settings are in :mod:`squatsim.envs.versions`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from squatsim.physics.batch import SquatBatch, StartConfig
from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.noise import MotorNoise
from squatsim.physics.task import RUNNING, SAFE_COM_X_FEET, TaskConfig


class SquatToStandEnv(gym.Env):
    """A planar 3-segment body on its feet rises from a squat while a backward force proportional
    to its upward COM velocity pushes it (``F = -gain * m * dy_com/dt``, eq. 12).

    The class's keyword defaults are ``squatsim/SquatToStand-v1``, the well-posed task on a
    noise-free body (docs/deviations.md S14-S17), so that recorded keyword arguments that name no
    motor noise re-make their env; the default task, ``squatsim.ENV_ID``, is ``-v2``, the same
    task on the noisy body (``gym.make(squatsim.ENV_ID)``, or
    ``**squatsim.envs.versions.version_kwargs(squatsim.ENV_ID)``). Every running step costs,
    ``0.1 * min(h_hat, 0) - omega * |a|^2 / 3 - (1 - omega) * max(0, safe_com_x - COM_x) / scale``,
    the feet can only push on the floor (``support="foot"``) and the push resists rising only.
    The thesis's task as printed (eq. 14 with ``EC = omega |u| - (1 - omega) COM_x``, a pinned
    MTP joint, eq. 12's sign) is ``squatsim/SquatToStand-v0``.

    ## Observation (float32, shape (6,), or (7,) with ``omega_range``)
    | idx | quantity                                   | unit  |
    |-----|--------------------------------------------|-------|
    | 0   | MTP angle (shank tilt forward)             | rad   |
    | 1   | knee flexion                               | rad   |
    | 2   | hip flexion                                | rad   |
    | 3-5 | angular velocities of 0-2                  | rad/s |
    | 6   | this episode's omega (only with omega_range) | -   |

    ## Action (float32, shape (3,), in [-1, 1])
    Joint torques of MTP, knee, hip, normalised by the body's torque limits (N m) and clipped.

    ## Reward (every term is in ``info``)
    | case      | reward                                  | info key          |
    |-----------|-----------------------------------------|-------------------|
    | running   | ``height_weight * min(h_hat, 0)``       | reward_height     |
    |           | ``- omega * (|a|_2 / sqrt(3) / effort_scale) ** effort_power`` | reward_effort |
    |           | ``- (1 - omega) * max(0, safe_com_x - COM_x) / com_x_scale`` | reward_safety |
    | (xcom_heel) | ``- (1 - omega) * max(0, margin - XCoM_heel) / com_x_scale`` | reward_safety |
    | (thesis)  | ``h_hat``, the same effort, ``+ (1 - omega) * COM_x / com_x_scale`` | as above |
    | success   | ``success_reward`` (1000)               | reward_terminal   |
    | failure   | ``fail_base - fail_height * |h_hat|``   | reward_terminal   |

    ``h_hat = h / h_stand - 1`` with h the COM height and ``h_stand`` that of the standing pose;
    ``XCoM_heel = COM_x + sqrt(h_stand / g) dCOM_x/dt - heel_x``, the extrapolated COM's margin
    to the heel (Hof et al. 2005), and ``margin`` is ``safe_xcom_margin_feet`` foot lengths.
    Success: COM height >= 99 % of ``h_stand`` and COM speed <= 0.1 m/s. Failure: a joint outside
    its range, the head below 50 % of stature, a non-finite state, ``time_limit`` reached, or
    (``support="foot"``) the feet leaving the floor or sliding (``lost_footing``). The
    time limit is a failure with the fail reward (thesis), so it *terminates*; nothing truncates.

    ## Arguments
    | argument            | default          | meaning                                        |
    |---------------------|------------------|------------------------------------------------|
    | omega               | 0.5              | effort-safety weight in [0, 1]                 |
    | omega_range         | None             | (low, high): omega drawn per episode, observed |
    | perturbation_gain   | 30.0             | gain of the push (1/s); 0 turns it off          |
    | body                | reference body   | :class:`squatsim.physics.body.BodyModel`       |
    | frame_skip          | 10               | physics steps (2 ms) per control step          |
    | time_limit          | 8.0              | seconds before the episode fails               |
    | reset_noise_scale   | 0.01             | uniform noise on start angles and velocities   |
    | start_depth         | 1.0              | fraction of the full squat (curricula)         |
    | start_knee, start_hip | 115, 110 deg   | full-squat flexion (rad)                       |
    | com_x_scale         | foot length      | metres of COM_x worth 1 in the cost            |
    | effort_scale        | 1.0              | normalised torque norm worth 1 in the cost     |
    | success_reward, fail_base, fail_height, fail_abs_height | 1000, -100, 400, True | TaskConfig |
    | reward              | "cost"           | no step pays (S14); "thesis": eq. 14 as printed |
    | safe_com_x_feet     | 1.5              | with "cost": lean (feet) where safety costs 0 |
    | safe_com_x          | None             | that target in metres (overrides safe_com_x_feet) |
    | safety              | "com_x"          | "xcom_heel": the XCoM's heel margin (S23)      |
    | safe_xcom_margin_feet | 1.0            | with "xcom_heel": margin (feet) costing 0      |
    | effort_power        | 2                | 2: the square of eq. 13's norm (S15); 1: the norm |
    | height_weight       | 0.1              | weight of h_hat in the running reward (thesis: 1) |
    | support             | "foot"           | COP in the foot (S17); "thesis": pinned, +-limit |
    | friction            | None             | "foot" only: feet slide if abs(Fx) > friction*Fz |
    | backward_push       | True             | the push resists rising only (S16); False: eq. 12 |
    | joint_damping       | 0.0              | passive joint damping (N m s/rad)              |
    | charge_last_step    | False            | the ending step pays its running cost too (what-if) |
    | success_steps       | 1                | steps in a row the success test must pass (what-if) |
    | motor_noise_signal  | 0.0              | torque noise SD per unit of command (S21)      |
    | motor_noise_floor   | 0.0              | torque noise SD at zero command, of the limit  |
    | motor_noise_lowpass | 0.0              | the noise's activation low-pass (s); 0: white  |
    | render_mode         | None             | ``"rgb_array"`` for side-view frames            |
    | width, height       | 480, 480         | frame size in pixels                           |

    ## Info (every step)
    ``com`` (x forward, y up; m, relative to the MTP joint), ``com_velocity`` (m/s), ``torque``
    (N m), ``perturbation_force`` (N), ``time`` (s), ``omega``, the reward terms, ``standing``
    (whether the success test passes on this step); on the last step also ``success``,
    ``termination_reason`` and ``nonfinite``. No NaN ever leaves the env.

    ## Version History
    * v4: v2 with the effort charged on the delivered torques (``effort_on="delivered"``,
      docs/deviations.md S25): the MTP's after the foot support's clip, mean over the substeps.
    * v3: v2 with the terminal rewards x 0.1 (docs/deviations.md S24): standing up pays 100 and a
      fall ``-10 - 40 x`` the height missing, so the running costs weigh ten times as much.
    * v2: v1 on a noisy body (docs/deviations.md S21): each joint's torque gets Gaussian noise
      of SD ``0.02 |u| + 0.005`` of its limit, low-passed with 40 ms, seeded by the env's seed.
    * v1: the well-posed task (docs/deviations.md S14-S17): the feet can only push on the floor
      (``support="foot"``), the push resists rising only, every step costs (``reward="cost"``),
      squared effort, height weight 0.1, a safety target 1.5 foot lengths ahead of the MTP.
    * v0: the thesis's task as printed (eqs. 12-14): a pinned MTP joint with a fixed torque limit,
      eq. 12's push both ways, ``reward="thesis"``, the effort's norm, height weight 1; with the
      documented fixes (the fail reward grows with the distance from standing, normalised terms).

    Before the versions were registered, ``squatsim/SquatToStand-v0`` named whichever task was
    the default (the thesis's, then the well-posed task with a 1-foot, then a 1.5-foot safety
    target); records of those runs name their task settings (docs/history.md).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        omega: float = 0.5,
        omega_range: tuple[float, float] | None = None,
        perturbation_gain: float = 30.0,
        body: BodyModel = REFERENCE_BODY,
        frame_skip: int = 10,
        time_limit: float = 8.0,
        reset_noise_scale: float = 0.01,
        start_depth: float = 1.0,
        start_knee: float | None = None,
        start_hip: float | None = None,
        success_reward: float = 1000.0,
        fail_base: float = -100.0,
        fail_height: float = 400.0,
        fail_abs_height: bool = True,
        com_x_scale: float | None = None,
        effort_scale: float = 1.0,
        reward: str = "cost",
        safe_com_x_feet: float = SAFE_COM_X_FEET,
        safe_com_x: float | None = None,
        safety: str = "com_x",
        safe_xcom_margin_feet: float = 1.0,
        effort_power: float = 2.0,
        effort_on: str = "command",
        height_weight: float = 0.1,
        support: str = "foot",
        friction: float | None = None,
        backward_push: bool = True,
        joint_damping: float = 0.0,
        charge_last_step: bool = False,
        success_steps: int = 1,
        motor_noise_signal: float = 0.0,
        motor_noise_floor: float = 0.0,
        motor_noise_lowpass: float = 0.0,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not isinstance(body, BodyModel):
            raise TypeError(f"body must be a squatsim.physics.body.BodyModel (e.g. "
                            f"BodyModel.from_anthropometry(1.75, 75.0)), got "
                            f"{type(body).__name__}")
        self.task_config = TaskConfig(
            omega=omega, success_reward=success_reward, fail_base=fail_base,
            fail_height=fail_height, fail_abs_height=fail_abs_height, com_x_scale=com_x_scale,
            effort_scale=effort_scale, reward=reward, safe_com_x=safe_com_x,
            safe_com_x_feet=safe_com_x_feet, safety=safety,
            safe_xcom_margin_feet=safe_xcom_margin_feet,
            effort_power=effort_power, effort_on=effort_on, height_weight=height_weight,
            time_limit=time_limit, charge_last_step=charge_last_step,
            success_steps=success_steps,
        )
        start = StartConfig(depth=start_depth, noise_scale=reset_noise_scale,
                            **_given(knee=start_knee, hip=start_hip))
        self.batch = SquatBatch(1, self.task_config, start, body, frame_skip=frame_skip,
                                perturbation_gain=perturbation_gain, joint_damping=joint_damping,
                                omega_range=omega_range, support=support, friction=friction,
                                backward_push=backward_push,
                                motor_noise=MotorNoise(motor_noise_signal, motor_noise_floor,
                                                       motor_noise_lowpass))
        self.omega = float(omega)
        self.body = body
        self.render_mode, self.width, self.height = render_mode, width, height
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.batch.sim.dt))}
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.batch.observation_size,),
                                            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._renderer = None
        self._done = True
        self._reason: str | None = None

    @property
    def dt(self) -> float:
        return self.batch.sim.dt

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.batch.rngs[0] = self.np_random
        self.batch.reset([0])
        self._done, self._reason = False, None
        if self._renderer is not None:
            self._renderer.reset()
        sim = self.batch.sim
        info = {"com": sim.com[0], "com_velocity": sim.com_velocity[0], "time": 0.0}
        return self.batch.observation()[0], info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._done:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        a = np.asarray(action, dtype=float)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise ValueError(f"action must be 3 finite numbers (normalised MTP, knee, hip "
                             f"torques), got {action!r}")
        reward, code, info = self.batch.step(a[None])
        terminated = bool(code[0] != RUNNING)
        self._done = terminated
        step_info = SquatBatch.infos(info, code, [0])[0]
        self._reason = step_info.get("termination_reason")
        return self.batch.observation()[0], float(reward[0]), terminated, False, step_info

    def render(self) -> np.ndarray | None:
        """Side-view frame of :mod:`squatsim.envs.render`: body, push arrow, COM trail, overlay."""
        if self.render_mode != "rgb_array":
            return None
        from squatsim.envs.render import RolloutRenderer, outcome_text

        if self._renderer is None:
            self._renderer = RolloutRenderer(self.batch.sim, width=self.width,
                                             height=self.height)
        outcome = outcome_text(self._reason) if self._done and self._reason else None
        return self._renderer.frame(float(self.batch.time[0]), float(self.batch.omegas[0]),
                                    outcome=outcome)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


def _given(**kwargs: Any) -> dict[str, Any]:
    return {k: float(v) for k, v in kwargs.items() if v is not None}
