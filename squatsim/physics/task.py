"""The squat-to-stand task: reward (thesis eqs. 13-14) and termination, vectorised over bodies.

Kept apart from the physics (:mod:`squatsim.physics.sim`) and the learner, as in dm_control: the
task
reads the simulator's state and says what each step is worth and whether the episode ended.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from squatsim.physics.body import BodyModel
from squatsim.physics.model import standing_com_height
from squatsim.physics.noise import NOISY_BODY

# Why an episode ended; index 0 means it goes on.
TERMINATION_REASONS = ("", "success", "nonfinite", "joint_limit", "head_low", "time_limit",
                       "lost_footing")
RUNNING, SUCCESS, NONFINITE, JOINT_LIMIT, HEAD_LOW, TIME_LIMIT, LOST_FOOTING = range(7)
REWARD_FORMS = ("cost", "thesis")
#: Default safety target of the cost form, in foot lengths ahead of the MTP joint (deviation S14).
SAFE_COM_X_FEET = 1.5
#: what the cost form's safety term measures: the COM's lean ahead of the MTP (the thesis's
#: proxy), or the extrapolated COM's margin to the heel (Hof et al. 2005; deviation S23)
SAFETY_MEASURES = ("com_x", "xcom_heel")
#: what the effort term charges: the commanded torques, or the torques the joints deliver (the
#: MTP's after the foot support's clip; docs/deviations.md S25)
EFFORT_ON = ("command", "delivered")
GRAVITY = 9.81


@dataclass(frozen=True)
class TaskConfig:
    """Reward weights and termination thresholds: the well-posed task by default (S14-S16),
    the thesis's (section 5.2) with ``TaskConfig(**THESIS_TASK)``.

    ``fail_abs_height=True`` is the documented fix of eq. 14: the fail reward is
    ``fail_base - fail_height * |h_hat|`` so that failing lower costs more; ``False`` gives the
    thesis's literal ``fail_base - fail_height * h_hat`` (which pays a policy to fall).

    ``reward="thesis"`` is eq. 13-14 as printed, ``h_hat - omega * effort + (1 -
    omega) * COM_x / scale``, whose steps *pay* in a forward lean, so waiting can pay.
    ``reward="cost"`` (default) makes every running step cost something, so that waiting never pays:
    ``height_weight * min(h_hat, 0) - omega * effort - (1 - omega) * max(0, safe_com_x - COM_x)
    / scale``, the safety term being the forward lean *missing* to ``safe_com_x``.
    ``effort_power=2`` (default) squares the effort term. See docs/deviations.md S14-S16.
    """

    omega: float = 0.5
    reward: str = "cost"
    height_weight: float = 0.1  # weight of h_hat in the running reward (eq. 14: 1)
    safe_com_x_feet: float = SAFE_COM_X_FEET  # safety target, foot lengths ahead of the MTP
    safe_com_x: float | None = None  # the target in metres instead (overrides safe_com_x_feet)
    #: with "cost": "com_x" charges the lean missing to ``safe_com_x``; "xcom_heel" the
    #: extrapolated COM's margin to the heel missing to ``safe_xcom_margin_feet`` foot lengths
    safety: str = "com_x"
    safe_xcom_margin_feet: float = 1.0  # the XCoM's margin target: 1 foot length = the toe
    success_reward: float = 1000.0
    fail_base: float = -100.0
    fail_height: float = 400.0
    fail_abs_height: bool = True
    com_x_scale: float | None = None  # metres; None = the body's foot length (0.26 m)
    effort_scale: float = 1.0  # normalised torque norm (per joint, RMS) that costs 1 per step
    effort_power: float = 2.0  # 2: the square of eq. 13's norm (smooth, convex); 1: the norm
    effort_on: str = "command"  # "delivered": the torques after the support's clip (S25)
    #: the step that ends an episode pays its running cost too (a what-if: the thesis's eq. 14,
    #: the default, pays only the terminal reward there, so the last torque of a rise is free)
    charge_last_step: bool = False
    #: a what-if: the success test must pass on this many control steps in a row before
    #: the episode succeeds (steps before the last are running steps); 1 is the thesis's test
    success_steps: int = 1
    success_height: float = 0.99
    success_speed: float = 0.1
    head_fail_fraction: float = 0.5
    time_limit: float = 8.0

    def __post_init__(self) -> None:
        if not (isinstance(self.omega, (int, float)) and 0.0 <= float(self.omega) <= 1.0):
            raise ValueError(f"omega must be a number in [0, 1], got {self.omega!r}")
        if not self.time_limit > 0:
            raise ValueError(f"time_limit must be positive, got {self.time_limit}")
        if self.com_x_scale is not None and not self.com_x_scale > 0:
            raise ValueError(f"com_x_scale must be positive, got {self.com_x_scale}")
        if self.reward not in REWARD_FORMS:
            raise ValueError(f"reward must be one of {REWARD_FORMS}, got {self.reward!r}")
        if self.safe_com_x is not None and not np.isfinite(self.safe_com_x):
            raise ValueError(f"safe_com_x must be finite, got {self.safe_com_x}")
        if not (isinstance(self.safe_com_x_feet, (int, float))
                and 0.0 <= float(self.safe_com_x_feet) <= 4.0):
            raise ValueError(f"safe_com_x_feet must be a number in [0, 4] foot lengths, got "
                             f"{self.safe_com_x_feet!r}")
        if self.safety not in SAFETY_MEASURES:
            raise ValueError(f"safety must be one of {SAFETY_MEASURES}, got {self.safety!r}")
        if not (isinstance(self.safe_xcom_margin_feet, (int, float))
                and 0.0 <= float(self.safe_xcom_margin_feet) <= 2.0):
            raise ValueError(f"safe_xcom_margin_feet must be a number in [0, 2] foot lengths, "
                             f"got {self.safe_xcom_margin_feet!r}")
        if not (isinstance(self.height_weight, (int, float)) and self.height_weight >= 0):
            raise ValueError(f"height_weight must be a number >= 0, got {self.height_weight!r}")
        if self.effort_power not in (1.0, 2.0):
            raise ValueError(f"effort_power must be 1 or 2, got {self.effort_power}")
        if self.effort_on not in EFFORT_ON:
            raise ValueError(f"effort_on must be one of {EFFORT_ON}, got {self.effort_on!r}")
        if not self.effort_scale > 0:
            raise ValueError(f"effort_scale must be positive, got {self.effort_scale}")
        if not isinstance(self.charge_last_step, bool):
            raise ValueError(f"charge_last_step must be True or False, got "
                             f"{self.charge_last_step!r}")
        if not (isinstance(self.success_steps, int) and 1 <= self.success_steps <= 100):
            raise ValueError(f"success_steps must be an integer in [1, 100], got "
                             f"{self.success_steps!r}")


class SquatTask:
    """Evaluates reward terms and termination for arrays of body states."""

    def __init__(self, config: TaskConfig, body: BodyModel) -> None:
        self.config, self.body = config, body
        self.standing_height = standing_com_height(body)
        self.com_x_scale = config.com_x_scale or body.foot_length
        self.safe_com_x = (config.safe_com_x_feet * body.foot_length
                           if config.safe_com_x is None else config.safe_com_x)
        ranges = np.array(body.joint_ranges)
        self.q_low, self.q_high = ranges[:, 0], ranges[:, 1]
        #: the XCoM's time constant sqrt(h / g), on the standing COM height (Hof et al. 2005)
        self.xcom_time = float(np.sqrt(self.standing_height / GRAVITY))
        self.heel_x = body.heel_x
        self.safe_xcom_margin = config.safe_xcom_margin_feet * body.foot_length

    def safety_shortfall(self, com_x, com_vx=None):
        """What the cost form's safety term charges (m, >= 0 where the NLP's slack is): the
        lean missing to ``safe_com_x``, or the XCoM's margin to the heel missing to its target
        (``com_vx`` is needed only for that).
        Works on numpy arrays and on CasADi expressions (the caller takes the max with 0)."""
        if self.config.safety == "xcom_heel":
            return self.safe_xcom_margin - (com_x + self.xcom_time * com_vx - self.heel_x)
        return self.safe_com_x - com_x

    def evaluate(
        self,
        qpos: np.ndarray,
        qvel: np.ndarray,
        com: np.ndarray,
        com_velocity: np.ndarray,
        head_height: np.ndarray,
        action: np.ndarray,
        time: np.ndarray,
        omega: np.ndarray | None = None,
        lost_footing: np.ndarray | None = None,
        passed_before: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Reward, termination code (see ``TERMINATION_REASONS``) and reward terms per body.

        ``action`` is the normalised torque in [-1, 1]; ``time`` the elapsed episode time (s);
        ``omega`` a per-body weight (an omega-conditioned task), default ``config.omega``;
        ``lost_footing`` marks bodies whose foot left the floor or slid in this step: a failure.
        ``passed_before`` counts the steps in a row just before this one on which the success
        test passed (needed with ``success_steps > 1``); the returned terms' ``standing`` says
        whether it passes on this one.
        """
        c = self.config
        w = c.omega if omega is None else np.asarray(omega, dtype=float)
        finite = (np.isfinite(qpos).all(1) & np.isfinite(qvel).all(1) & np.isfinite(com).all(1)
                  & np.isfinite(com_velocity).all(1))
        com = np.where(finite[:, None], com, 0.0)
        h_hat = com[:, 1] / self.standing_height - 1.0
        effort = (np.linalg.norm(action, axis=1) / (np.sqrt(action.shape[1]) * c.effort_scale)
                  ) ** c.effort_power
        effort_term = -w * effort
        if c.reward == "cost":
            h_hat = np.minimum(h_hat, 0.0)
            vx = np.where(finite, com_velocity[:, 0], 0.0) if c.safety == "xcom_heel" else None
            safety_term = -(1.0 - w) * np.maximum(self.safety_shortfall(com[:, 0], vx), 0.0) \
                / self.com_x_scale
        else:
            safety_term = (1.0 - w) * com[:, 0] / self.com_x_scale

        code = np.full(len(h_hat), RUNNING)
        speed = np.linalg.norm(np.where(finite[:, None], com_velocity, 0.0), axis=1)
        code[time >= c.time_limit - 1e-9] = TIME_LIMIT
        standing = (com[:, 1] >= c.success_height * self.standing_height) \
            & (speed <= c.success_speed)
        in_a_row = 1 if passed_before is None else np.asarray(passed_before) + 1
        code[standing & (in_a_row >= c.success_steps)] = SUCCESS
        if lost_footing is not None:
            code[lost_footing] = LOST_FOOTING
        code[head_height < c.head_fail_fraction * self.body.height] = HEAD_LOW
        code[((qpos < self.q_low) | (qpos > self.q_high)).any(1)] = JOINT_LIMIT
        code[~finite] = NONFINITE

        fail_h = np.abs(h_hat) if c.fail_abs_height else h_hat
        terminal = np.where(code == SUCCESS, c.success_reward,
                            np.where(code > SUCCESS, c.fail_base - c.fail_height * fail_h, 0.0))
        running = code == RUNNING
        charged = np.ones_like(running) if c.charge_last_step else running
        terms = {
            "reward_height": np.where(charged, c.height_weight * h_hat, 0.0),
            "reward_effort": np.where(charged, effort_term, 0.0),
            "reward_safety": np.where(charged, safety_term, 0.0),
            "reward_terminal": terminal,
        }
        reward = (terms["reward_height"] + terms["reward_effort"] + terms["reward_safety"]
                  + terminal)
        return reward, code, {**terms, "standing": standing}


#: The well-posed task of issue 11, the env's default (docs/deviations.md S14-S17): a cost per
#: step that never pays to wait, a squared effort, a weak height term; with the foot-support
#: physics :data:`WELL_POSED_PHYSICS`. The safety target is written out, so that every record of
#: the task names it (records made before it was, omit it: they used one foot length).
WELL_POSED_TASK = {"reward": "cost", "effort_power": 2.0, "height_weight": 0.1,
                   "safe_com_x_feet": SAFE_COM_X_FEET}
#: Simulator options of the well-posed task: a foot on the floor and a push that resists rising.
WELL_POSED_PHYSICS = {"support": "foot", "backward_push": True}
#: The thesis's task as printed (eqs. 12-14, a pinned MTP joint with a fixed torque limit).
THESIS_TASK = {"reward": "thesis", "effort_power": 1.0, "height_weight": 1.0}
THESIS_PHYSICS = {"support": "thesis", "backward_push": False}
#: The terminal rewards x 0.1 (docs/deviations.md S24): standing up pays 100 and a fall -10 -
#: 40 x the height missing, so the running costs (4-27 a rise) weigh ten times as much beside them.
RESCALED_TERMINAL = {"success_reward": 100.0, "fail_base": -10.0, "fail_height": 40.0}
#: The effort charged on the delivered torques (docs/deviations.md S25): a command the foot
#: cannot deliver moves nothing and costs nothing.
DELIVERED_EFFORT = {"effort_on": "delivered"}
#: Env keyword arguments of each named task (``--task`` of the commands that train or solve);
#: "noisy" is the well-posed task on the noisy body (``squatsim/SquatToStand-v2``),
#: "noisy-rescaled" the same with :data:`RESCALED_TERMINAL` (``squatsim/SquatToStand-v3``),
#: "noisy-delivered" with :data:`DELIVERED_EFFORT` (``squatsim/SquatToStand-v4``)
TASKS = {"well-posed": {**WELL_POSED_TASK, **WELL_POSED_PHYSICS},
         "thesis": {**THESIS_TASK, **THESIS_PHYSICS},
         "noisy": {**WELL_POSED_TASK, **WELL_POSED_PHYSICS, **NOISY_BODY},
         "noisy-rescaled": {**WELL_POSED_TASK, **WELL_POSED_PHYSICS, **NOISY_BODY,
                            **RESCALED_TERMINAL},
         "noisy-delivered": {**WELL_POSED_TASK, **WELL_POSED_PHYSICS, **NOISY_BODY,
                             **DELIVERED_EFFORT}}


def recorded_task(record: dict) -> TaskConfig:
    """The :class:`TaskConfig` that a record's ``task`` dict (or env keyword arguments) describes.

    Keys that are not reward or termination settings (physics, body) are ignored. A record of the
    cost form that names no safety target was made when the default target was one foot length.
    """
    fields = {k: v for k, v in record.items() if k in TaskConfig.__dataclass_fields__}
    if (fields.get("reward", "cost") == "cost"
            and "safe_com_x" not in fields and "safe_com_x_feet" not in fields):
        fields["safe_com_x_feet"] = 1.0
    return TaskConfig(**fields)


#: settings :func:`same_rewards` does not compare as given: omega and the time limit (a study
#: has rows for several), the scales and target it compares as the body resolves them
RESOLVED_PER_BODY = ("omega", "time_limit", "com_x_scale", "safe_com_x", "safe_com_x_feet")


def same_rewards(a: TaskConfig, b: TaskConfig, body: BodyModel) -> bool:
    """Whether two task configs pay every step of ``body`` alike (omega aside; the safety target
    compared in metres, to 1e-6 m, and only where the cost form uses it)."""
    keys = [f.name for f in fields(TaskConfig) if f.name not in RESOLVED_PER_BODY]
    ta, tb = SquatTask(a, body), SquatTask(b, body)
    return (all(getattr(a, k) == getattr(b, k) for k in keys)
            and abs(ta.com_x_scale - tb.com_x_scale) < 1e-9
            and (a.reward != "cost" or a.safety != "com_x"
                 or abs(ta.safe_com_x - tb.safe_com_x) < 1e-6))
