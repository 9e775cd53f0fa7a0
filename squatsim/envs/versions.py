"""The registered versions of the squat-to-stand env, each with every behaviour-setting written out.

A version's keyword arguments are frozen: a change of an env's behaviour is a new version (the
Gymnasium convention), and ``tests/test_squatsim_env_versions.py`` fails when a version's
effective settings change. :data:`LATEST` is the default task, ``squatsim.ENV_ID``: the noisy body
(v2) since PPO and the templates are made on it. The keyword defaults of
:class:`~squatsim.envs.squat_to_stand.SquatToStandEnv` and ``squatsim.make_vec_env`` stay v1's
(:data:`CLASS_DEFAULT`, a noise-free body), so that env keyword arguments recorded before the noisy
body existed, which name no motor noise, re-make the env they were run in.

- ``squatsim/SquatToStand-v0``: the thesis's task as printed (eqs. 12-14, a pinned MTP joint,
  eq. 12's push), with the documented fixes: the fail reward grows with the distance from
  standing, and the effort and COM terms are normalised (docs/deviations.md).
- ``squatsim/SquatToStand-v1``: the well-posed task: foot support, no step pays to wait, squared
  effort, a safety target 1.5 foot lengths ahead of the MTP, a push that resists rising only
  (docs/deviations.md S14-S17).
- ``squatsim/SquatToStand-v2``: v1 on a noisy body: every joint's torque carries Gaussian motor
  noise of SD 2 % of the command plus 0.5 % of the limit, low-passed with 40 ms
  (:class:`~squatsim.physics.noise.MotorNoise`; docs/deviations.md S21).
- ``squatsim/SquatToStand-v3``: v2 with the terminal rewards x 0.1 (success 100, a fall -10 - 40 x
  the height missing), so that omega's running costs weigh ten times as much beside standing up
  (docs/deviations.md S24).
- ``squatsim/SquatToStand-v4``: v2 with the effort charged on the torques the joints deliver:
  the MTP's after the foot support's clip, so that a command the foot cannot deliver costs
  nothing (docs/deviations.md S25).
"""

from __future__ import annotations

from typing import Any

from squatsim.physics.noise import NOISY_BODY
from squatsim.physics.task import (
    DELIVERED_EFFORT,
    RESCALED_TERMINAL,
    THESIS_PHYSICS,
    THESIS_TASK,
    WELL_POSED_PHYSICS,
    WELL_POSED_TASK,
)

ENTRY_POINT = "squatsim.envs.squat_to_stand:SquatToStandEnv"

#: settings every version shares (thesis 5.1-5.2 and the documented fixes)
_COMMON: dict[str, Any] = {
    "perturbation_gain": 30.0, "frame_skip": 10, "time_limit": 8.0, "reset_noise_scale": 0.01,
    "start_depth": 1.0, "success_reward": 1000.0, "fail_base": -100.0, "fail_height": 400.0,
    "fail_abs_height": True, "effort_scale": 1.0, "joint_damping": 0.0,
    "charge_last_step": False, "success_steps": 1, "effort_on": "command",
    "motor_noise_signal": 0.0, "motor_noise_floor": 0.0, "motor_noise_lowpass": 0.0,
}

#: env id -> the keyword arguments that make that version (never edit one: add a version)
ENV_VERSIONS: dict[str, dict[str, Any]] = {
    "squatsim/SquatToStand-v0": {**_COMMON, **THESIS_TASK, **THESIS_PHYSICS},
    "squatsim/SquatToStand-v1": {**_COMMON, **WELL_POSED_TASK, **WELL_POSED_PHYSICS},
    "squatsim/SquatToStand-v2": {**_COMMON, **WELL_POSED_TASK, **WELL_POSED_PHYSICS,
                                 **NOISY_BODY},
    "squatsim/SquatToStand-v3": {**_COMMON, **WELL_POSED_TASK, **WELL_POSED_PHYSICS,
                                 **NOISY_BODY, **RESCALED_TERMINAL},
    "squatsim/SquatToStand-v4": {**_COMMON, **WELL_POSED_TASK, **WELL_POSED_PHYSICS,
                                 **NOISY_BODY, **DELIVERED_EFFORT},
}
#: the default task (``squatsim.ENV_ID``): the well-posed task on the noisy body
LATEST = "squatsim/SquatToStand-v2"
#: the version the env class's keyword defaults make (noise-free: records that name no noise)
CLASS_DEFAULT = "squatsim/SquatToStand-v1"


def version_kwargs(env_id: str) -> dict[str, Any]:
    """The keyword arguments of a registered version (a copy); a clear error for an unknown id."""
    if env_id not in ENV_VERSIONS:
        raise ValueError(f"unknown env version {env_id!r}; known: {', '.join(ENV_VERSIONS)}")
    return dict(ENV_VERSIONS[env_id])


def register_versions() -> None:
    """Register every version with Gymnasium (once)."""
    from gymnasium.envs.registration import register, registry

    for env_id, kwargs in ENV_VERSIONS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs))
