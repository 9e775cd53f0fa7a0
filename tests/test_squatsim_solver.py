"""The PPO solver learns (real training on a small budget) and records what it did."""

from dataclasses import replace

import numpy as np
import pytest
from stable_baselines3 import PPO

from squatsim.envs.vec_env import make_vec_env
from squatsim.physics.task import TASKS
from squatsim.ppo.solver import SolverConfig, evaluate_policy, train_policy, write_learning_curve

# half the full squat: the COM starts at 94.5 % of standing height, so standing needs a real rise.
# The thesis's task (pinned MTP joint): PPO at this budget does not yet learn the well-posed
# default task, whose feet leave the floor under its exploration noise (docs/results.md, issue 12)
SMALL = dict(n_envs=32, n_steps=128, batch_size=1024, curriculum_start=0.5, eval_episodes=20,
             eval_deterministic=False,
             env_kwargs={"start_depth": 0.5, "time_limit": 5.0, **TASKS["thesis"]})


@pytest.mark.slow
def test_ppo_learns_to_stand_from_a_shallow_squat(tmp_path):
    config = SolverConfig(total_steps=200_000, **SMALL)
    # evaluated on the untrained policy's starts below (seeds 10_000 + i), trained and untrained
    # side by side
    model, result = train_policy(0.5, 0, config, save_path=tmp_path / "policy.zip",
                                 eval_seed=10_000)
    untrained = PPO("MlpPolicy", make_vec_env(2, seed=0, omega=0.5, **TASKS["thesis"]), seed=0,
                    device="cpu",
                    policy_kwargs=dict(log_std_init=-1.0))
    base = evaluate_policy(untrained, 0.5, 20, seed=10_000, env_kwargs=config.env_kwargs)
    base_rate = np.mean([e.success for e in base])
    assert base_rate <= 0.2  # the untrained policy falls
    assert result.success_rate >= 0.8
    assert result.learning_curve[-1]["start_depth"] == 1.0  # the curriculum reached the full start
    assert (tmp_path / "policy.zip").exists()
    # evaluation episodes are full records from the start pose to the end
    ep = result.episodes[0]
    assert ep.time[0] == 0 and len(ep.time) == len(ep.com_x) == len(ep.torque)
    assert ep.success == (ep.termination_reason == "success")
    path = write_learning_curve(tmp_path / "curve.csv", result.learning_curve)
    assert path.read_text().splitlines()[0].startswith("steps,wall_time,episodes")


@pytest.mark.slow
def test_curriculum_advances_the_start_depth():
    config = SolverConfig(total_steps=4096, n_envs=16, n_steps=128, batch_size=512,
                          curriculum_start=0.1, curriculum_threshold=0.0, eval_episodes=2)
    _, result = train_policy(0.5, 0, config)
    depths = [c["start_depth"] for c in result.learning_curve]
    assert depths[0] == pytest.approx(0.1) and depths[-1] > depths[0]


def test_evaluation_is_seeded_and_matches_the_single_env():
    from squatsim.envs.squat_to_stand import SquatToStandEnv

    model = PPO("MlpPolicy", make_vec_env(2, seed=0, omega=0.3), seed=1, device="cpu")
    a = evaluate_policy(model, 0.3, 3, seed=5)
    b = evaluate_policy(model, 0.3, 3, seed=5)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.com_x, y.com_x)
    env = SquatToStandEnv(omega=0.3)
    obs, _ = env.reset(seed=6)
    xs, done = [], False
    while not done:
        obs, _, done, _, info = env.step(model.predict(obs, deterministic=True)[0])
        xs.append(info["com"][0])
    np.testing.assert_allclose(a[1].com_x[1:], xs, atol=1e-6)


def test_bad_solver_options():
    with pytest.raises(ValueError, match="omega to train_policy"):
        SolverConfig(env_kwargs={"omega": 0.2})
    with pytest.raises(ValueError, match="curriculum_start"):
        SolverConfig(curriculum_start=0.0)


def test_a_push_curriculum_grows_the_push_with_the_start_depth():
    """``push_curriculum_start`` (R19): the training env's push gain is that share of the env's
    at the first depth and grows linearly with the depth to the env's own at the full squat; the
    learning curve records it."""
    from squatsim.ppo.solver import _Curriculum

    config = SolverConfig(total_steps=4096, n_envs=16, n_steps=128, batch_size=512,
                          curriculum_start=0.2, curriculum_step=0.2, curriculum_threshold=0.0,
                          eval_episodes=2, push_curriculum_start=0.25)
    env = make_vec_env(4, seed=0, omega=0.5)
    curriculum = _Curriculum(env, config)
    gains = [env.batch.sim.perturbation_gain]
    for _ in range(5):
        curriculum.update(1.0)
        gains.append(env.batch.sim.perturbation_gain)
    assert gains == pytest.approx([7.5, 13.125, 18.75, 24.375, 30.0, 30.0])
    assert SolverConfig().to_dict().get("push_curriculum_start") is None  # records as before
    with pytest.raises(ValueError, match="push_curriculum_start must be in"):
        SolverConfig(push_curriculum_start=1.5)
    _, result = train_policy(0.5, 0, config)
    curve = result.learning_curve
    assert curve[0]["push_gain"] == pytest.approx(7.5) and curve[-1]["push_gain"] > 7.5
    # the support mean's bounds are the task's push, which the policy is judged and saved with,
    # not the curriculum's weaker one at the start of training
    model, _ = train_policy(0.5, 0, replace(config, action_mean="support", total_steps=2048))
    assert model.policy.perturbation_gain == 30.0


def test_a_push_curriculum_out_of_range_is_a_one_line_option_error(tmp_path, capsys):
    from squatsim_cli.datasets import templates

    code = templates(["--preset", "smoke", "--push-curriculum", "2", "--out",
                      str(tmp_path / "t")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err == "error: --push-curriculum: must be in [0, 1], got 2.0"
    assert not (tmp_path / "t").exists()
