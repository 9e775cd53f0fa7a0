"""The Gymnasium env: API checkers, registration, seeding, pickling, rewards, terminations."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import squatsim
from squatsim.envs.squat_to_stand import SquatToStandEnv
from squatsim.physics.body import REFERENCE_BODY
from squatsim.physics.model import standing_com_height
from squatsim.physics.task import (
    HEAD_LOW,
    JOINT_LIMIT,
    NONFINITE,
    RUNNING,
    SUCCESS,
    THESIS_TASK,
    TIME_LIMIT,
    SquatTask,
    TaskConfig,
)


def test_env_checkers_pass():
    gym_check_env(SquatToStandEnv(omega=0.3), skip_render_check=True)
    sb3_check_env(SquatToStandEnv(omega=0.3), warn=False)


def test_registered_and_omega_validated():
    env = gym.make(squatsim.ENV_ID, omega=0.3)
    assert env.unwrapped.omega == 0.3
    assert squatsim.ENV_ID == "squatsim/SquatToStand-v2"
    assert env.unwrapped.batch.motor_noise.signal == 0.02  # the default task is the noisy body
    for bad in (-0.1, 1.5, float("nan"), "0.5"):
        with pytest.raises(ValueError, match="omega"):
            SquatToStandEnv(omega=bad)


def test_making_the_default_task_warns_of_no_newer_version():
    """v3 and v4 are what-if variants of the default v2, not its upgrades: gym.make(ENV_ID) is
    quiet, while an older version still gets Gymnasium's out-of-date warning."""
    import subprocess
    import sys

    def make(env_id: str) -> subprocess.CompletedProcess:
        code = f"import gymnasium as gym, squatsim; gym.make({env_id!r})"
        return subprocess.run([sys.executable, "-W", "default", "-c", code],
                              capture_output=True, text=True, check=True)

    assert "is out of date" not in make(squatsim.ENV_ID).stderr
    assert "SquatToStand-v1 is out of date" in make("squatsim/SquatToStand-v1").stderr


def _rollout(env, seed, n=120):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-0.6, 0.6, 3).astype(np.float32))
        out.append(np.append(obs, r))
        if term:
            obs, _ = env.reset()
    return np.concatenate(out)


@pytest.mark.slow
def test_seeded_determinism():
    a, b = SquatToStandEnv(omega=0.4), SquatToStandEnv(omega=0.4)
    np.testing.assert_array_equal(_rollout(a, 7), _rollout(b, 7))
    assert not np.array_equal(_rollout(a, 7), _rollout(b, 8))


def test_pickled_env_continues_identically():
    env = SquatToStandEnv(omega=0.4)
    env.reset(seed=1)
    push = np.array([0.0, -0.2, -0.2], dtype=np.float32)  # extends knee and hip, feet stay down
    for _ in range(2):
        env.step(push)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(3):
        a = env.step(push)
        b = clone.step(push)
        assert not a[2]
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]


def test_start_pose_com_over_mtp():
    env = SquatToStandEnv(reset_noise_scale=0.0)
    _, info = env.reset(seed=0)
    assert abs(info["com"][0]) < 1e-3
    assert np.all(info["com_velocity"] == 0)
    env = SquatToStandEnv()  # with the default seeded noise, still close
    _, info = env.reset(seed=0)
    assert abs(info["com"][0]) < 0.02


def test_info_has_every_reward_term_and_they_sum_to_the_reward():
    env = SquatToStandEnv(omega=0.3)
    env.reset(seed=0)
    action = np.array([0.0, -0.5, -0.5], dtype=np.float32)
    _, reward, term, _, info = env.step(action)
    assert not term
    terms = ["reward_height", "reward_effort", "reward_safety", "reward_terminal"]
    assert reward == pytest.approx(sum(info[k] for k in terms))
    assert all(info[k] < 0 for k in terms[:3])  # the default (cost) task: no running term pays
    assert info["torque"] == pytest.approx(action * np.array(REFERENCE_BODY.torque_limits))
    for key in ("com", "com_velocity", "perturbation_force", "time"):
        assert key in info


# -- reward and termination on constructed states -------------------------------------------

def _evaluate(task, *, q=(0.5, 1.5, 1.5), com=(0.05, 0.8), vel=(0.0, 0.2), head=1.2,
              action=(0.5, -0.5, 0.0), time=1.0):
    arr = lambda v: np.array([v], dtype=float)  # noqa: E731
    return task.evaluate(arr(q), np.zeros((1, 3)), arr(com), arr(vel), arr(head), arr(action),
                         arr(time))


def test_running_reward_is_height_minus_ecological_cost():
    task = SquatTask(TaskConfig(omega=0.3, **THESIS_TASK), REFERENCE_BODY)  # eq. 13-14 as printed
    reward, code, terms = _evaluate(task)
    h_hat = 0.8 / standing_com_height(REFERENCE_BODY) - 1
    effort = np.linalg.norm([0.5, -0.5, 0.0]) / np.sqrt(3)
    ec = 0.3 * effort - 0.7 * 0.05 / REFERENCE_BODY.foot_length
    assert code[0] == RUNNING
    assert reward[0] == pytest.approx(h_hat - ec)
    assert terms["reward_effort"][0] == pytest.approx(-0.3 * effort)
    # omega really trades the terms: at 1 only effort counts, at 0 only the lean
    r1 = _evaluate(SquatTask(TaskConfig(omega=1.0, **THESIS_TASK), REFERENCE_BODY))[2]
    r0 = _evaluate(SquatTask(TaskConfig(omega=0.0, **THESIS_TASK), REFERENCE_BODY))[2]
    assert r1["reward_safety"][0] == 0 and r1["reward_effort"][0] < 0
    assert r0["reward_effort"][0] == 0 and r0["reward_safety"][0] > 0


def test_cost_safety_term_is_the_lean_missing_to_a_target_in_each_bodys_foot_lengths():
    from squatsim.physics.body import BodyModel
    from squatsim.physics.task import SAFE_COM_X_FEET, WELL_POSED_TASK

    assert WELL_POSED_TASK["safe_com_x_feet"] == SAFE_COM_X_FEET == 1.5  # written into records
    small = BodyModel.from_anthropometry(1.60, 55.0, "female")
    for body in (REFERENCE_BODY, small):
        for config, target in ((TaskConfig(omega=0.2), 1.5 * body.foot_length),
                               (TaskConfig(omega=0.2, safe_com_x_feet=1.0), body.foot_length),
                               (TaskConfig(omega=0.2, safe_com_x=0.3), 0.3)):  # metres win
            task = SquatTask(config, body)
            assert task.safe_com_x == pytest.approx(target)
            terms = _evaluate(task, com=(0.05, 0.8))[2]
            assert terms["reward_safety"][0] == pytest.approx(
                -0.8 * (target - 0.05) / body.foot_length)
            assert _evaluate(task, com=(target + 0.01, 0.8))[2]["reward_safety"][0] == 0.0
    with pytest.raises(ValueError, match="safe_com_x_feet"):
        TaskConfig(safe_com_x_feet=-1.0)


def test_the_xcom_safety_term_is_the_extrapolated_com_s_heel_margin_missing_to_its_target():
    """safety="xcom_heel" charges max(0, target - (x + sqrt(h_stand / g) vx - heel_x)): a
    backward COM velocity costs as a backward lean would, a forward one pays it back, and at
    or beyond the target nothing is charged."""
    body = REFERENCE_BODY
    task = SquatTask(TaskConfig(omega=0.2, safety="xcom_heel"), body)
    tc = np.sqrt(standing_com_height(body) / 9.81)
    assert task.xcom_time == pytest.approx(tc) and task.safe_xcom_margin == body.foot_length
    for com, vel in (((0.05, 0.8), (0.0, 0.2)), ((0.05, 0.8), (-0.3, 0.2)),
                     ((-0.02, 0.7), (0.1, 0.0))):
        margin = com[0] + tc * vel[0] - body.heel_x
        terms = _evaluate(task, com=com, vel=vel)[2]
        assert terms["reward_safety"][0] == pytest.approx(
            -0.8 * max(0.0, body.foot_length - margin) / body.foot_length)
    backward = _evaluate(task, vel=(-0.3, 0.2))[2]["reward_safety"][0]
    assert backward < _evaluate(task, vel=(0.0, 0.2))[2]["reward_safety"][0]
    far = body.foot_length + body.heel_x + 0.01  # XCoM past the target: free
    assert _evaluate(task, com=(far, 0.8), vel=(0.0, 0.0))[2]["reward_safety"][0] == 0.0
    lean = SquatTask(TaskConfig(omega=0.2), body)  # the default ignores the velocity
    assert _evaluate(lean, vel=(-0.3, 0.2))[2]["reward_safety"][0] == pytest.approx(
        _evaluate(lean, vel=(0.3, 0.2))[2]["reward_safety"][0])
    env = SquatToStandEnv(safety="xcom_heel", safe_xcom_margin_feet=0.5)
    assert env.task_config.safety == "xcom_heel" and env.task_config.safe_xcom_margin_feet == 0.5
    with pytest.raises(ValueError, match="safety must be one of"):
        TaskConfig(safety="cop")
    with pytest.raises(ValueError, match="safe_xcom_margin_feet"):
        TaskConfig(safe_xcom_margin_feet=3.0)


def test_recorded_tasks_read_their_safety_target_and_compare_by_what_they_pay():
    from squatsim.physics.task import THESIS_TASK, WELL_POSED_TASK, recorded_task, same_rewards

    old = recorded_task({"reward": "cost", "effort_power": 2.0, "height_weight": 0.1})
    assert old.safe_com_x_feet == 1.0  # written before the target was: one foot length
    now = recorded_task({**WELL_POSED_TASK, "support": "foot"})  # physics keys are ignored
    metres = recorded_task({"reward": "cost", "effort_power": 2.0, "height_weight": 0.1,
                            "safe_com_x": round(1.5 * REFERENCE_BODY.foot_length, 6)})
    assert same_rewards(now, metres, REFERENCE_BODY)
    assert not same_rewards(now, old, REFERENCE_BODY)
    assert not same_rewards(now, recorded_task({**WELL_POSED_TASK, "height_weight": 1.0}),
                            REFERENCE_BODY)
    thesis = recorded_task(THESIS_TASK)  # the thesis's reward has no target to compare
    assert same_rewards(thesis, recorded_task({**THESIS_TASK, "safe_com_x_feet": 3.0}),
                        REFERENCE_BODY)


def test_success_when_high_and_slow():
    task = SquatTask(TaskConfig(), REFERENCE_BODY)
    h = standing_com_height(REFERENCE_BODY)
    reward, code, _ = _evaluate(task, com=(0.0, 0.995 * h), vel=(0.05, 0.05))
    assert code[0] == SUCCESS and reward[0] == 1000
    _, code, _ = _evaluate(task, com=(0.0, 0.995 * h), vel=(0.0, 0.2))  # too fast
    assert code[0] == RUNNING
    _, code, _ = _evaluate(task, com=(0.0, 0.98 * h), vel=(0.0, 0.0))  # too low
    assert code[0] == RUNNING


def test_the_standing_step_is_free_unless_the_last_step_is_charged():
    """Eq. 14 pays the success reward in place of the running reward, so the torque of the step
    that stands up costs nothing; ``charge_last_step`` makes that step pay its running cost."""
    h = standing_com_height(REFERENCE_BODY)
    state = dict(com=(0.0, 0.995 * h), vel=(0.05, 0.05), action=(1.0, 1.0, -1.0))
    free, code, terms = _evaluate(SquatTask(TaskConfig(omega=0.8), REFERENCE_BODY), **state)
    assert code[0] == SUCCESS and free[0] == 1000 and terms["reward_effort"][0] == 0
    charged, code, terms = _evaluate(
        SquatTask(TaskConfig(omega=0.8, charge_last_step=True), REFERENCE_BODY), **state)
    assert code[0] == SUCCESS
    assert terms["reward_effort"][0] == pytest.approx(-0.8 * 1.0)  # squared norm / 3 = 1
    assert charged[0] == pytest.approx(1000 + sum(terms[k][0] for k in
                                                  ("reward_height", "reward_effort",
                                                   "reward_safety")))
    assert charged[0] < free[0]


def test_with_success_steps_the_test_must_pass_that_many_steps_in_a_row():
    from squatsim.physics.batch import SquatBatch, StartConfig

    h = standing_com_height(REFERENCE_BODY)
    state = dict(com=(0.0, 0.995 * h), vel=(0.05, 0.05))
    task = SquatTask(TaskConfig(success_steps=3), REFERENCE_BODY)
    arr = np.array
    for before, expected in ((None, RUNNING), (arr([1]), RUNNING), (arr([2]), SUCCESS)):
        reward, code, terms = task.evaluate(
            arr([(0.5, 1.5, 1.5)]), np.zeros((1, 3)), arr([state["com"]]), arr([state["vel"]]),
            arr([1.2]), arr([(0.5, -0.5, 0.0)]), arr([1.0]), passed_before=before)
        assert terms["standing"][0] and code[0] == expected
    assert reward[0] == 1000
    # in the batch: let go upright and at rest, the body passes the test on its first step
    # only (then it falls too fast); one step stands up, two in a row never come
    runs = {}
    for steps in (1, 2):
        batch = SquatBatch(1, TaskConfig(success_steps=steps), StartConfig(noise_scale=0.0))
        batch.sim.set_state(0, np.zeros(3), np.zeros(3))
        batch.sim.forward()
        runs[steps] = []
        for _ in range(2):
            _, code, info = batch.step(np.zeros((1, 3)))
            runs[steps].append((int(code[0]), bool(info["standing"][0]), int(batch.passed[0])))
    assert runs[1][0] == (SUCCESS, True, 1)
    assert runs[2] == [(RUNNING, True, 1), (RUNNING, False, 0)]


@pytest.mark.parametrize(
    "kwargs, expected",
    [
        (dict(q=(0.5, 2.9, 1.5)), JOINT_LIMIT),
        (dict(q=(0.5, 1.5, -0.7)), JOINT_LIMIT),
        (dict(head=0.8), HEAD_LOW),
        (dict(time=8.0), TIME_LIMIT),
        (dict(com=(np.nan, 0.8)), NONFINITE),
    ],
)
def test_failures_get_the_fail_reward(kwargs, expected):
    task = SquatTask(TaskConfig(), REFERENCE_BODY)
    reward, code, terms = _evaluate(task, **kwargs)
    assert code[0] == expected
    com_y = 0.0 if expected == NONFINITE else 0.8
    h_hat = com_y / standing_com_height(REFERENCE_BODY) - 1
    assert reward[0] == pytest.approx(-100 - 400 * abs(h_hat))
    assert terms["reward_terminal"][0] == reward[0]
    assert np.isfinite(reward[0])


def test_fail_reward_grows_with_distance_and_thesis_literal_option():
    fixed = SquatTask(TaskConfig(), REFERENCE_BODY)
    literal = SquatTask(TaskConfig(fail_abs_height=False), REFERENCE_BODY)
    low = _evaluate(fixed, head=0.5, com=(0, 0.4))[0][0]
    high = _evaluate(fixed, head=0.5, com=(0, 0.8))[0][0]
    assert low < high < -100  # failing lower costs more
    assert _evaluate(literal, head=0.5, com=(0, 0.4))[0][0] > -100  # eq. 14 as printed


def test_time_limit_terminates_with_fail_reward():
    env = SquatToStandEnv(time_limit=0.2)
    env.reset(seed=0)
    for _ in range(10):
        _, reward, term, trunc, info = env.step(np.zeros(3, dtype=np.float32))
        if term:
            break
    if info["termination_reason"] == "time_limit":
        assert reward < -100 and not trunc
    assert term and info["time"] == pytest.approx(0.2)


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(perturbation_gain=float("nan")), ValueError, "perturbation_gain must be finite"),
    (dict(body="tall"), TypeError, "body must be a squatsim.physics.body.BodyModel"),
    (dict(omega=2.0), ValueError, "omega must be a number in [0, 1]"),
    (dict(omega_range=(0.5, 0.2)), ValueError, "omega_range must satisfy"),
    (dict(reward="x"), ValueError, "reward must be one of"),
    (dict(support="x"), ValueError, "support must be one of"),
    (dict(support="foot", friction=-1.0), ValueError, "friction must be positive"),
    (dict(time_limit=-1.0), ValueError, "time_limit must be positive"),
    (dict(effort_power=3.0), ValueError, "effort_power must be 1 or 2"),
    (dict(charge_last_step="yes"), ValueError, "charge_last_step must be True or False"),
    (dict(success_steps=0), ValueError, "success_steps must be an integer in [1, 100]"),
    (dict(frame_skip=0), ValueError, "frame_skip must be >= 1"),
    (dict(reset_noise_scale=float("nan")), ValueError, "reset_noise_scale must be >= 0"),
    (dict(render_mode="human"), ValueError, "render_mode must be None or 'rgb_array'"),
])
def test_bad_constructor_arguments_are_one_clear_error(kwargs, error, message):
    with pytest.raises(error) as info:
        SquatToStandEnv(**kwargs)
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("action", [np.array([np.nan, 0.0, 0.0]), np.array([0.0, np.inf, 0.0]),
                                    np.zeros(2), np.zeros((1, 3))])
def test_a_bad_action_is_an_error_not_passed_on(action):
    env = SquatToStandEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 3 finite numbers"):
        env.step(action)


@pytest.mark.parametrize("script, args, message", [
    ("simulate.py", ["--omega", "2"], "omega must be a number in [0, 1]"),
    ("simulate.py", ["--perturbation-gain", "nan"], "perturbation_gain must be finite"),
    ("simulate.py", ["--episodes", "0"], "n_episodes must be >= 1"),
    ("simulate.py", ["--policy", "nosuch.zip"], "nosuch.zip: policy file not found"),
    ("make_bank.py", ["--templates", "x", "--prior", "0", "--out", "b.npz"], "--prior"),
    ("optimal_bank.py", ["--n", "0", "--out", "b"], "--n must be >= 1"),
    ("optimal_bank.py", ["--shard", "3/2", "--out", "b"], "--shard: need 0 <= I < N"),
    ("optimal_templates.py", ["--omegas", "0,2", "--out", "t"], "--omegas"),
])
def test_bad_command_line_input_is_one_line_and_exit_2(tmp_path, monkeypatch, run_script,
                                                       script, args, message):
    monkeypatch.chdir(tmp_path)  # the scripts' own function, in this process (conftest)
    code, _, err = run_script(script, *args)
    assert code == 2, err
    last = err.strip().splitlines()[-1]
    assert "error:" in last and message in last
    assert list(tmp_path.iterdir()) == []  # nothing written before the error


@pytest.mark.slow
def test_the_installed_command_gives_a_bad_option_one_line_and_exit_2(tmp_path):
    """The cases above in process; here the installed ``squatsim`` script in a process of its
    own, as a shell sees it: exit status 2, one line on stderr, nothing written."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    exe = shutil.which("squatsim", path=str(Path(sys.executable).parent))  # this venv's
    command = [exe] if exe else [sys.executable, "-m", "squatsim_cli"]
    proc = subprocess.run([*command, "sim", "run", "--omega", "2", "--out", "sim.csv"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [
        "error: omega must be a number in [0, 1], got 2.0"]
    assert list(tmp_path.iterdir()) == []


def test_the_defaults_everywhere_are_the_well_posed_task():
    """TaskConfig, the env, the batch and the simulator each spell the default task out; they
    must agree with squatsim.physics.task.TASKS["well-posed"]."""
    import inspect

    from squatsim.physics.batch import SquatBatch
    from squatsim.physics.sim import BatchedSquatSim
    from squatsim.physics.task import TASKS, WELL_POSED_PHYSICS, WELL_POSED_TASK

    config = TaskConfig()
    assert {k: getattr(config, k) for k in WELL_POSED_TASK} == WELL_POSED_TASK
    for cls, keys in ((SquatToStandEnv, TASKS["well-posed"]), (SquatBatch, WELL_POSED_PHYSICS),
                      (BatchedSquatSim, WELL_POSED_PHYSICS)):
        params = inspect.signature(cls).parameters
        assert {k: params[k].default for k in keys} == {k: TASKS["well-posed"][k]
                                                        for k in keys}, cls.__name__
