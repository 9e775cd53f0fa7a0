"""The PPO policy whose mean action is about the body's holding torque (squatsim.ppo.policy)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from squatsim.envs.vec_env import make_vec_env
from squatsim.envs.versions import version_kwargs
from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.sim import BatchedSquatSim
from squatsim.ppo.policy import holding_torque
from squatsim.ppo.solver import SolverConfig, train_policy

OTHER_BODY = BodyModel.from_anthropometry(1.62, 55.0, "female")
NOISY = version_kwargs("squatsim/SquatToStand-v2")


def test_the_holding_torque_is_mujocos_bias_force_over_the_limits():
    n = 32
    sim = BatchedSquatSim(n, OTHER_BODY, perturbation_gain=0.0)
    rng = np.random.default_rng(3)
    q = rng.uniform([-0.3, 0, -0.4], [1.2, 2.7, 2.4], (n, 3))
    qd = rng.uniform(-3, 3, (n, 3))
    sim.set_state(slice(None), q, qd)
    sim.forward()
    obs = torch.tensor(np.hstack([q, qd]))
    expected = sim.data.qfrc_bias.reshape(n, 3) / np.array(OTHER_BODY.torque_limits)
    np.testing.assert_allclose(holding_torque(OTHER_BODY, obs).numpy(), expected, atol=1e-9)


def _model(config: SolverConfig, steps: int = 64, progress=None):
    config = SolverConfig(**{**config.__dict__, "total_steps": steps, "n_envs": 4, "n_steps": 16,
                             "batch_size": 64, "eval_episodes": 2})
    model, _ = train_policy(0.5, 0, config, progress=progress)
    return model


def test_the_mean_action_is_the_network_plus_the_holding_torque_and_survives_saving(tmp_path):
    from stable_baselines3 import PPO

    model = _model(SolverConfig(action_mean="holding", env_kwargs=NOISY))
    obs = make_vec_env(8, seed=1, **NOISY).reset()
    with torch.no_grad():
        t = torch.as_tensor(obs)
        latent_pi, _ = model.policy.mlp_extractor(model.policy.extract_features(t))
        mean = model.policy.action_net(latent_pi) + holding_torque(model.policy.body, t)
    action, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(action, np.clip(mean.numpy(), -1, 1), atol=1e-6)
    model.save(tmp_path / "policy.zip")
    again = PPO.load(tmp_path / "policy.zip", device="cpu")
    np.testing.assert_array_equal(again.predict(obs, deterministic=True)[0], action)
    assert again.policy.body == model.policy.body


def _steps_on_feet(action_fn, n: int = 64) -> np.ndarray:
    """Control steps until each squatting body's episode ends, under ``action_fn(obs)``."""
    vec = make_vec_env(n, seed=0, full_info=True, **NOISY)
    obs = vec.reset()
    length = np.zeros(n, dtype=int)
    alive = np.ones(n, dtype=bool)
    for k in range(400):
        obs, _, done, _ = vec.step(action_fn(obs))
        length[done & alive] = k + 1
        alive &= ~done
        if not alive.any():
            break
    return length


def test_a_zero_network_holds_the_squat_far_longer_about_the_holding_torque():
    """The mechanism R14 rests on: SB3's zero action is limp, and the squatting body drops onto
    its joint limits within a quarter second; zero about the holding torque keeps it up for
    more than a second (both under v2's motor noise)."""
    limp = _steps_on_feet(lambda obs: np.zeros((len(obs), 3)))
    held = _steps_on_feet(lambda obs: holding_torque(REFERENCE_BODY,
                                                     torch.as_tensor(obs)).numpy())
    assert np.median(limp) <= 15 < 50 <= np.median(held)


def test_a_bad_action_mean_is_refused_and_defaults_stay_out_of_records():
    with pytest.raises(ValueError, match="action_mean must be one of torque, holding"):
        SolverConfig(action_mean="limp")
    record = SolverConfig().to_dict()
    assert "action_mean" not in record and "use_sde" not in record  # records before them
    held = SolverConfig(action_mean="holding", use_sde=True)
    assert SolverConfig.from_dict(held.to_dict()) == held


def test_ppo_templates_train_the_noisy_task_about_the_holding_torque(tmp_path, monkeypatch):
    """``squatsim ppo templates --task noisy --action-mean holding --sde`` reaches the solver's
    config (v2's settings, the holding mean, gSDE); a bad mean is refused before any work."""
    import squatsim.ppo.templates as templates_module
    from squatsim.ppo.presets import OptionError, run_config
    from squatsim_cli.datasets import templates

    seen = {}

    def fake(out, **kw):
        seen.update(kw)
        return {"finished": [], "failed": [], "interrupted": False}

    monkeypatch.setattr(templates_module, "generate_templates", fake)
    assert templates(["--task", "noisy", "--action-mean", "holding", "--sde", "--quiet",
                      "--out", str(tmp_path / "t")]) == 0
    _, _, solver, _ = run_config("smoke", None, None, None, task=seen["task"],
                                 action_mean=seen["action_mean"], use_sde=seen["use_sde"])
    assert (solver.action_mean, solver.use_sde) == ("holding", True)
    assert all(solver.env_kwargs[k] == v for k, v in NOISY.items()
               if k in solver.env_kwargs and k.startswith("motor_noise"))
    assert solver.env_kwargs["motor_noise_signal"] == 0.02
    with pytest.raises(OptionError, match="--action-mean: must be one of torque, holding"):
        run_config("smoke", None, None, None, action_mean="limp")


def test_ppo_judge_meets_the_references_own_noise_draws(tmp_path):
    """The judge's closed loop is the one the grid was judged in: the grid's own controller
    played through it repeats the grid's record exactly, and a policy's judgement there is its
    env evaluation on the same seeds (``evaluate_policy``)."""
    import json
    from dataclasses import replace
    from pathlib import Path

    from squatsim.optimal.noisy_reference import ReferenceGrid
    from squatsim.optimal.stochastic import judge
    from squatsim.optimal.tracking import closed_loop_rollouts
    from squatsim.physics.task import TaskConfig
    from squatsim.ppo.solver import evaluate_policy
    from squatsim.studies.ppo_reference import judge_against_reference
    from squatsim_cli.datasets import judge as judge_command

    grid_path = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-grid"
    grid = ReferenceGrid.open(grid_path)
    i = grid.omegas.index(0.5)
    task = replace(TaskConfig(**grid.task), omega=0.5)
    s = grid.stochastic
    own = judge(closed_loop_rollouts(grid.controller(i), 0.5, s.start_noise,
                                     grid.manifest["eval_episodes"], grid.manifest["eval_seed"],
                                     body=grid.body, task=task, config=grid.config,
                                     motor_noise=s.motor_noise))
    record = json.loads((grid_path / "omega_0.50" / "record.json").read_text())["judged"]
    assert own == record
    model = _model(SolverConfig(action_mean="holding", env_kwargs=NOISY))
    model.save(tmp_path / "policy.zip")
    result = judge_against_reference({0.5: tmp_path / "policy.zip"}, grid_path)
    row = result["rows"][0]
    assert row["reference"] == record and result["episodes"] == 256
    episodes = evaluate_policy(model, 0.5, 256, seed=grid.manifest["eval_seed"],
                               env_kwargs=NOISY, deterministic=True)
    assert row["ppo"]["mean_return"] == pytest.approx(
        np.mean([e.episode_return for e in episodes]), abs=1e-9)
    assert row["return_ratio"] == pytest.approx(row["ppo"]["mean_return"] /
                                                record["mean_return"])
    assert all(np.isnan(v) for v in result["spearman"]["ppo"].values())  # one omega: no trend
    # where the effort goes: the squared command per joint, and the applied torque's, which at
    # the MTP the foot support can only cut (the knee's and hip's differ by the noise alone)
    assert (row["ppo_effort"]["command_sq"] is None) == (row["ppo"]["success_rate"] == 0)
    cmd, applied = (np.array(row["reference_effort"][k]) for k in ("command_sq", "applied_sq"))
    assert cmd.shape == applied.shape == (3,) and (cmd > 0).all()
    np.testing.assert_allclose(applied[1:], cmd[1:], rtol=0.05)
    assert applied[0] <= cmd[0] * 1.05
    ref_runs = closed_loop_rollouts(grid.controller(i), 0.5, s.start_noise, 256,
                                    grid.manifest["eval_seed"], body=grid.body, task=task,
                                    config=grid.config, motor_noise=s.motor_noise)
    ok = np.flatnonzero(ref_runs.success)
    assert len(ok) == 255  # the record's 0.996: the same draws
    assert cmd[1] == pytest.approx(
        np.mean([(ref_runs.command[k, :ref_runs.end_step[k], 1] ** 2).mean() for k in ok]))
    # another body's noise: the grid's own noise given explicitly repeats the record; noise the
    # size of PPO's exploration (SD 0.06 of the limits, white) fells most of the reference's rises
    from squatsim.physics.noise import MotorNoise

    same = judge_against_reference({0.5: tmp_path / "policy.zip"}, grid_path, s.motor_noise)
    assert same["rows"][0]["reference"] == record and same["rows"][0]["ppo"] == row["ppo"]
    loud = judge_against_reference({0.5: tmp_path / "policy.zip"}, grid_path,
                                   MotorNoise(0.02, 0.06, 0.0))
    assert loud["motor_noise"] == {"signal": 0.02, "floor": 0.06, "lowpass": 0.0}
    assert loud["rows"][0]["reference"]["success_rate"] < 0.5
    with pytest.raises(ValueError, match="no reference at omega 0.55"):
        judge_against_reference({0.55: tmp_path / "policy.zip"}, grid_path)
    assert judge_command(["--policy", "0.5", "--reference", str(grid_path),
                          "--out", str(tmp_path / "j.json")]) == 2


def test_effort_breakdown_averages_each_successful_rises_steps():
    """The squared command and applied torque (normalised by the limits) per joint, averaged over
    each successful rise's own steps, then over the rises; a failed rise and the steps after a
    rise's end do not count."""
    from types import SimpleNamespace

    from squatsim.studies.ppo_reference import effort_breakdown

    command = np.zeros((3, 4, 3))
    torque = np.zeros((3, 4, 3))
    command[0, :2] = [[1.0, 0.5, 0.0], [1.0, 0.5, 0.2]]  # rise 0: 2 steps, MTP clipped to 0.25
    torque[0, :2] = [[100.0, 250.0, 0.0], [100.0, 250.0, 100.0]]
    command[1, :4] = 0.1  # rise 1: 4 steps, delivered as commanded
    torque[1, :4] = [40.0, 50.0, 50.0]
    command[2], torque[2] = 9.0, 9.0  # rise 2 fell: left out
    command[0, 2:], torque[0, 2:] = 7.0, 7.0  # after rise 0's end: left out
    runs = SimpleNamespace(success=np.array([True, True, False]), end_step=np.array([2, 4, 4]),
                           command=command, torque=torque)
    out = effort_breakdown(runs, (400.0, 500.0, 500.0))
    np.testing.assert_allclose(out["command_sq"], [(1.0 + 0.01) / 2, (0.25 + 0.01) / 2,
                                                   (0.02 + 0.01) / 2])
    np.testing.assert_allclose(out["applied_sq"], [(0.0625 + 0.01) / 2, (0.25 + 0.01) / 2,
                                                   (0.02 + 0.01) / 2])
    none = effort_breakdown(SimpleNamespace(success=np.array([False]), end_step=np.array([4]),
                                            command=command[:1], torque=torque[:1]), (1, 1, 1))
    assert none == {"command_sq": None, "applied_sq": None}


def test_the_judges_spearman_is_the_grids_own_summary():
    """``metric_spearman`` (what ``ppo judge`` reports per omega) on the committed grid's records
    repeats the grid's committed Spearman line."""
    import json
    from pathlib import Path

    from squatsim.optimal.noisy_reference import metric_spearman

    summary = json.loads((Path(__file__).resolve().parents[1] / "results" /
                          "optimal-stochastic-grid" / "summary.json").read_text())
    rows = summary["rows"]
    got = metric_spearman([r["omega"] for r in rows], [r["metrics"] for r in rows])
    assert got == pytest.approx(summary["spearman"], nan_ok=True)
    assert got["total_torque"] < -0.9  # the reference saves effort as omega weighs it


def test_ppo_judge_refuses_templates_trained_with_other_rewards(tmp_path, capsys):
    """Templates trained in v3 (the terminal rewards x 0.1) are not judged in a v2 grid's task:
    a one-line error names the manifest, the field and the rewards that differ; v2's pass."""
    import json
    from pathlib import Path

    from squatsim.physics.task import TASKS
    from squatsim.studies.ppo_reference import check_trained_task
    from squatsim_cli.datasets import judge as judge_command

    grid_path = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-grid"
    check_trained_task(TASKS["noisy"], grid_path, "v2")  # the grid's own rewards
    # a manifest written before the terminal rewards were env options (they are the defaults)
    old = json.loads((grid_path.parent / "ppo-noisy-conditioned" / "torque" / "manifest.json")
                     .read_text())["config"]["solver"]["env_kwargs"]
    assert "success_reward" not in old
    check_trained_task(old, grid_path, "v2, older")
    root = tmp_path / "v3"
    root.mkdir()
    (root / "manifest.json").write_text(json.dumps(
        {"config": {"omegas": [0.5], "solver": {"env_kwargs": TASKS["noisy-rescaled"]}}}))
    assert judge_command(["--templates", str(root), "--reference", str(grid_path),
                          "--out", str(tmp_path / "j.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(root / "manifest.json") in err and "config.solver.env_kwargs" in err
    assert "success_reward 100.0 against 1000.0" in err and "fail_base -10.0" in err
    assert not (tmp_path / "j.json").exists()


def test_the_exploration_noise_cap_falls_to_its_final_value_and_is_recorded():
    """``log_std_final``: PPO's log-std is capped on a line from its initial value down to the
    final one; at the last rollout every component is at most the final value (PPO alone keeps
    it near the initial one over so few updates)."""
    free = _model(SolverConfig(log_std_init=-1.0), steps=256)
    calls = []
    capped = _model(SolverConfig(log_std_init=-1.0, log_std_final=-3.0), steps=256,
                    progress=lambda done, total: calls.append((done, total)))
    # the cap leaves the progress report where it was: once after every rollout of 64 steps
    assert calls == [(64 * k, 256) for k in range(1, 5)]
    assert free.policy.log_std.detach().numpy().min() > -1.5
    assert capped.policy.log_std.detach().numpy().max() <= -3.0 + 1e-6
    record = SolverConfig(log_std_final=-3.0).to_dict()
    assert record["log_std_final"] == -3.0 and "log_std_final" not in SolverConfig().to_dict()
    assert SolverConfig.from_dict(record) == SolverConfig(log_std_final=-3.0)
    with pytest.raises(ValueError, match="log_std_final must be in"):
        SolverConfig(log_std_init=-2.0, log_std_final=-1.0)
    with pytest.raises(ValueError, match="without use_sde"):
        SolverConfig(log_std_final=-3.0, use_sde=True)


def _schedule_run(schedule: str, curriculum_start: float):
    """A 256-step training with ``schedule`` from log-std -1 to -3: (model, curve)."""
    config = SolverConfig(log_std_init=-1.0, log_std_final=-3.0, log_std_schedule=schedule,
                          curriculum_start=curriculum_start, total_steps=256, n_envs=4,
                          n_steps=16, batch_size=64, eval_episodes=2)
    model, result = train_policy(0.5, 0, config)
    return model, result.learning_curve


@pytest.mark.parametrize("schedule", ["anneal", "fixed"])
def test_a_log_std_schedule_falls_on_its_line_from_the_full_squat_with_the_step_size(schedule):
    """From the full squat (here the first rollout) the log-std is set on a line down to the
    final value at the last step and no longer learned, and the learning rate falls with the SD."""
    model, curve = _schedule_run(schedule, curriculum_start=1.0)
    # rollouts start at 0, 64, 128, 192 of 256 steps: the line's values there
    assert [c["log_std"] for c in curve] == pytest.approx([-1.0, -1.5, -2.0, -2.5])
    np.testing.assert_allclose(model.policy.log_std.detach().numpy(), -3.0)  # at the end
    assert not model.policy.log_std.requires_grad
    # the last update ran at log-std -2.5: the step size is exp(-1.5) of the configured one
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4 * np.exp(-1.5))


def test_before_the_full_squat_anneal_learns_the_log_std_and_fixed_holds_it():
    learned, _ = _schedule_run("anneal", curriculum_start=0.3)  # never reaches the full squat
    held, _ = _schedule_run("fixed", curriculum_start=0.3)
    values = learned.policy.log_std.detach().numpy()
    assert learned.policy.log_std.requires_grad and not np.allclose(values, -1.0)
    assert values.min() > -1.5  # PPO's own updates, not the line
    np.testing.assert_array_equal(held.policy.log_std.detach().numpy(), -1.0)
    assert learned.policy.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4)


def test_a_log_std_schedule_needs_a_final_value_and_is_recorded():
    with pytest.raises(ValueError, match="'anneal' needs log_std_final"):
        SolverConfig(log_std_schedule="anneal")
    with pytest.raises(ValueError, match="log_std_schedule must be one of"):
        SolverConfig(log_std_final=-3.0, log_std_schedule="cosine")
    config = SolverConfig(log_std_final=-3.0, log_std_schedule="anneal")
    assert config.to_dict()["log_std_schedule"] == "anneal"
    assert "log_std_schedule" not in SolverConfig(log_std_final=-3.0).to_dict()
    assert SolverConfig.from_dict(config.to_dict()) == config


def test_the_policys_support_bounds_are_the_simulators():
    """support_bounds_torch, from the chain's equations, gives the simulator's clip bounds of
    the MTP torque for the same state, knee and hip torques and push (one substep)."""
    from squatsim.physics.model import squat_pose
    from squatsim.ppo.policy import support_bounds_torch

    n, rng = 32, np.random.default_rng(0)
    sim = BatchedSquatSim(n, frame_skip=1)
    q = squat_pose(REFERENCE_BODY, 1.6, 1.5) + rng.uniform(-0.2, 0.2, (n, 3))
    qd = rng.uniform(-1, 1, (n, 3))
    sim.set_state(slice(None), q, qd)
    sim.forward()
    action = rng.uniform(-0.5, 0.5, (n, 3))
    low, high = support_bounds_torch(REFERENCE_BODY, torch.tensor(np.hstack([q, qd])),
                                     torch.tensor(action[:, 1:]), 30.0, True)
    sim.step(action)
    limit = REFERENCE_BODY.torque_limits[0]  # the slack is N m left to each edge
    np.testing.assert_allclose(high.numpy(), action[:, 0] + sim.support_slack[:, 0] / limit,
                               atol=1e-12)
    np.testing.assert_allclose(low.numpy(), action[:, 0] - sim.support_slack[:, 1] / limit,
                               atol=1e-12)
    assert (high >= low).all() and (high > low).sum() > n // 2  # some states leave the floor


def test_the_support_mean_keeps_the_mtp_inside_the_bounds_and_survives_saving(tmp_path):
    from stable_baselines3 import PPO

    from squatsim.ppo.policy import SupportTorquePolicy, support_bounds_torch

    model = _model(SolverConfig(action_mean="support", env_kwargs=NOISY))
    assert isinstance(model.policy, SupportTorquePolicy)
    with torch.no_grad():  # a network whose raw MTP output is far outside the bounds
        model.policy.action_net.bias[0] = 5.0
    obs = make_vec_env(16, seed=2, **NOISY).reset()
    action, _ = model.predict(obs, deterministic=True)
    low, high = support_bounds_torch(REFERENCE_BODY, torch.as_tensor(obs, dtype=torch.float64),
                                     torch.as_tensor(action[:, 1:], dtype=torch.float64),
                                     30.0, True)
    assert (action[:, 0] <= high.numpy() + 1e-6).all() and (action[:, 0] > low.numpy()).all()
    assert np.allclose(action[:, 0], high.numpy(), atol=1e-3)  # tanh(5 + ...) is about 1
    model.save(tmp_path / "policy.zip")
    again = PPO.load(tmp_path / "policy.zip", device="cpu")
    np.testing.assert_array_equal(again.predict(obs, deterministic=True)[0], action)


def test_a_log_std_schedule_without_its_final_value_is_a_one_line_option_error(tmp_path, capsys):
    from squatsim_cli.datasets import templates

    code = templates(["--preset", "smoke", "--log-std-schedule", "anneal",
                      "--out", str(tmp_path / "t")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err == "error: --log-std-schedule: 'anneal' needs --log-std-final"
    assert not (tmp_path / "t").exists()
