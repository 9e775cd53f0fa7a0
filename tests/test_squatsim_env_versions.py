"""Each registered env version keeps its behaviour: its effective settings and a seeded rollout
are frozen here, so that a change to a version's defaults fails (a new behaviour is a new
version, squatsim/envs/versions.py)."""

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest

import squatsim
from squatsim.envs.versions import CLASS_DEFAULT, ENV_VERSIONS, LATEST, version_kwargs

_TASK_COMMON = {
    "omega": 0.5, "safe_com_x_feet": 1.5, "safe_com_x": None, "success_reward": 1000.0,
    "fail_base": -100.0, "fail_height": 400.0, "fail_abs_height": True, "com_x_scale": None,
    "effort_scale": 1.0, "charge_last_step": False, "success_steps": 1, "success_height": 0.99,
    "success_speed": 0.1, "head_fail_fraction": 0.5, "time_limit": 8.0,
    # the safety measure became a setting later; every version measures the COM's lean
    "safety": "com_x", "safe_xcom_margin_feet": 1.0,
    # what the effort charges became a setting later; v0-v3 charge the command
    "effort_on": "command",
}
_PHYSICS_COMMON = {"frame_skip": 10, "perturbation_gain": 30.0, "joint_damping": 0.0,
                   "friction": None, "omega_range": None, "start_depth": 1.0,
                   "start_noise": 0.01, "start_knee_deg": 115.0, "start_hip_deg": 110.0,
                   "motor_noise": (0.0, 0.0, 0.0)}

FROZEN = {
    "squatsim/SquatToStand-v0": {
        "task": {**_TASK_COMMON, "reward": "thesis", "height_weight": 1.0, "effort_power": 1.0},
        "physics": {**_PHYSICS_COMMON, "support": "thesis", "backward_push": False},
        # zero torques from reset(seed=0): steps until the end, return, end reason, final COM
        "zero_torque": (10, -305.8530382219823, "joint_limit", (0.34434792, 0.49093276)),
    },
    "squatsim/SquatToStand-v1": {
        "task": {**_TASK_COMMON, "reward": "cost", "height_weight": 0.1, "effort_power": 2.0},
        "physics": {**_PHYSICS_COMMON, "support": "foot", "backward_push": True},
        "zero_torque": (12, -322.3299229769272, "joint_limit", (0.01610097, 0.46631081)),
    },
    "squatsim/SquatToStand-v2": {
        "task": {**_TASK_COMMON, "reward": "cost", "height_weight": 0.1, "effort_power": 2.0},
        "physics": {**_PHYSICS_COMMON, "support": "foot", "backward_push": True,
                    "motor_noise": (0.02, 0.005, 0.04)},
        "zero_torque": (12, -321.7344391097101, "joint_limit", (0.01569706, 0.46780787)),
    },
    "squatsim/SquatToStand-v3": {
        "task": {**_TASK_COMMON, "reward": "cost", "height_weight": 0.1, "effort_power": 2.0,
                 "success_reward": 100.0, "fail_base": -10.0, "fail_height": 40.0},
        "physics": {**_PHYSICS_COMMON, "support": "foot", "backward_push": True,
                    "motor_noise": (0.02, 0.005, 0.04)},
        "zero_torque": (12, -39.87283379720765, "joint_limit", (0.01569706, 0.46780787)),
    },
    "squatsim/SquatToStand-v4": {
        "task": {**_TASK_COMMON, "reward": "cost", "height_weight": 0.1, "effort_power": 2.0,
                 "effort_on": "delivered"},
        "physics": {**_PHYSICS_COMMON, "support": "foot", "backward_push": True,
                    "motor_noise": (0.02, 0.005, 0.04)},
        "zero_torque": (12, -321.73452297916793, "joint_limit", (0.01569706, 0.46780787)),
    },
}


def _make(env_id: str):
    with warnings.catch_warnings():  # Gymnasium says an older version is out of date
        warnings.simplefilter("ignore")
        return gym.make(env_id).unwrapped


def _physics(env) -> dict:
    batch, sim = env.batch, env.batch.sim
    return {"frame_skip": sim.frame_skip, "perturbation_gain": sim.perturbation_gain,
            "joint_damping": float(sim.model.dof_damping[0]), "friction": sim.friction,
            "omega_range": batch.omega_range, "start_depth": batch.start.depth,
            "start_noise": batch.start.noise_scale,
            "start_knee_deg": round(float(np.degrees(batch.start.knee)), 9),
            "start_hip_deg": round(float(np.degrees(batch.start.hip)), 9),
            "support": sim.support, "backward_push": sim.backward_push,
            "motor_noise": (batch.motor_noise.signal, batch.motor_noise.floor,
                            batch.motor_noise.lowpass)}


def test_every_registered_version_is_frozen_here():
    assert set(ENV_VERSIONS) == set(FROZEN)
    assert squatsim.ENV_ID == LATEST == "squatsim/SquatToStand-v2"
    assert CLASS_DEFAULT == "squatsim/SquatToStand-v1"


@pytest.mark.parametrize("env_id", sorted(FROZEN))
def test_a_versions_settings_are_its_frozen_ones(env_id):
    env = _make(env_id)
    assert dataclasses.asdict(env.task_config) == FROZEN[env_id]["task"]
    assert _physics(env) == FROZEN[env_id]["physics"]
    assert env.body == squatsim.REFERENCE_BODY


@pytest.mark.parametrize("env_id", sorted(FROZEN))
def test_a_versions_seeded_rollout_is_its_frozen_one(env_id):
    env = _make(env_id)
    env.reset(seed=0)
    total, steps = 0.0, 0
    terminated = False
    while not terminated:
        _, reward, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        total, steps = total + reward, steps + 1
    n, ret, reason, com = FROZEN[env_id]["zero_torque"]
    assert (steps, info["termination_reason"]) == (n, reason)
    assert total == pytest.approx(ret, rel=1e-9)
    assert info["com"] == pytest.approx(com, abs=1e-7)


def test_v3_pays_v2s_running_rewards_and_a_tenth_of_its_terminal_one():
    """The same seeded rollout (a random torque each step) on v2 and v3: every running term is
    equal, the terminal reward is scaled by exactly 0.1, the motion is the same."""
    runs = {}
    for env_id in ("squatsim/SquatToStand-v2", "squatsim/SquatToStand-v3"):
        env, rng = _make(env_id), np.random.default_rng(3)
        env.reset(seed=7)
        rows, terminated = [], False
        while not terminated:
            _, reward, terminated, _, info = env.step(rng.uniform(-0.3, 0.3, 3).astype(np.float32))
            rows.append((reward - info["reward_terminal"], info["reward_terminal"], *info["com"]))
        runs[env_id] = np.array(rows)
    v2, v3 = runs["squatsim/SquatToStand-v2"], runs["squatsim/SquatToStand-v3"]
    assert v2.shape == v3.shape
    np.testing.assert_allclose(v3[:, 0], v2[:, 0], rtol=1e-12, atol=1e-12)  # running
    np.testing.assert_allclose(v3[:, 2:], v2[:, 2:], rtol=0, atol=0)  # the same motion
    assert v2[-1, 1] != 0.0
    np.testing.assert_allclose(v3[:, 1], 0.1 * v2[:, 1], rtol=1e-12)  # terminal


def test_v4_charges_the_delivered_torques_and_moves_as_v2():
    """The same seeded rollout on v2 and v4, with an MTP command beyond what the foot can
    deliver: the motion is the same; v4's effort is the delivered torques' (the MTP's clipped),
    so it is smaller than v2's, and its other terms are v2's."""
    runs = {}
    for env_id in ("squatsim/SquatToStand-v2", "squatsim/SquatToStand-v4"):
        env = _make(env_id)
        env.reset(seed=11)
        rows, delivered, terminated = [], [], False
        while not terminated:  # the full MTP command, the knee and hip limp: 12 steps
            _, reward, terminated, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
            rows.append((info["reward_effort"], info["reward_safety"], info["reward_height"],
                         *info["com"]))
            delivered.append(env.batch.sim.delivered[0].copy())
        runs[env_id] = np.array(rows), np.array(delivered)
    (v2, _), (v4, d4) = runs["squatsim/SquatToStand-v2"], runs["squatsim/SquatToStand-v4"]
    np.testing.assert_array_equal(v4[:, 1:], v2[:, 1:])  # the same motion and other terms
    assert len(v4) == 12 and (d4[:, 0] < 0.2).all()  # the foot delivered a fifth at most
    charged = slice(0, -1)  # the step that ends the episode pays no running reward
    np.testing.assert_allclose(v4[charged, 0], -0.5 * (d4[charged] ** 2).mean(axis=1),
                               rtol=1e-12)  # omega 0.5 x the mean squared delivered torque
    np.testing.assert_allclose(v2[charged, 0], -0.5 / 3, rtol=1e-12)  # v2: the full command
    assert (v4[charged, 0] > -0.5 * 0.2 ** 2).all()


def test_the_class_default_is_the_noise_free_version_and_kwargs_override_a_version():
    """The class's keyword defaults make v1 (noise-free), so that recorded env kwargs naming no
    motor noise re-make their env; the default task (ENV_ID, v2) differs from it in the body's
    noise only."""
    env = squatsim.SquatToStandEnv()
    assert dataclasses.asdict(env.task_config) == FROZEN[CLASS_DEFAULT]["task"]
    assert _physics(env) == FROZEN[CLASS_DEFAULT]["physics"]
    differ = {k for k, v in FROZEN[LATEST]["physics"].items()
              if FROZEN[CLASS_DEFAULT]["physics"][k] != v}
    assert differ == {"motor_noise"}
    assert FROZEN[LATEST]["task"] == FROZEN[CLASS_DEFAULT]["task"]
    env = _make_with(version_kwargs("squatsim/SquatToStand-v0"), omega=0.2)
    assert env.task_config.reward == "thesis" and env.task_config.omega == 0.2
    with pytest.raises(ValueError, match="unknown env version 'squatsim/SquatToStand-v9'"):
        version_kwargs("squatsim/SquatToStand-v9")


def _make_with(kwargs: dict, **override):
    return squatsim.SquatToStandEnv(**{**kwargs, **override})
