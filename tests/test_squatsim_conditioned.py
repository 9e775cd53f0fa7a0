"""The omega-conditioned task and solver: omega is drawn per episode, observed, and rewarded."""

import json

import numpy as np
import pytest

from comtraj import load_bank, load_dataset
from squatsim.envs.squat_to_stand import SquatToStandEnv
from squatsim.envs.vec_env import make_vec_env
from squatsim.physics.batch import SquatBatch
from squatsim.physics.task import TASKS, TaskConfig
from squatsim.ppo.bank import simulate_bank
from squatsim.ppo.solver import (
    SolverConfig,
    conditioned_env_kwargs,
    evaluate_policy,
    train_conditioned_policy,
)
from squatsim.ppo.templates import OptionError, generate_templates, prepare_dataset


def test_conditioned_env_draws_and_observes_omega():
    env = SquatToStandEnv(omega_range=(0.2, 0.6))
    assert env.observation_space.shape == (7,)
    drawn = []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        obs, _, _, _, info = env.step(np.zeros(3))
        assert obs[6] == pytest.approx(info["omega"], abs=1e-6)
        drawn.append(info["omega"])
    assert all(0.2 <= w <= 0.6 for w in drawn) and len(set(drawn)) == 6
    assert SquatToStandEnv().observation_space.shape == (6,)
    with pytest.raises(ValueError, match="omega_range"):
        SquatToStandEnv(omega_range=(0.5, 1.5))


def test_per_body_omega_gives_the_reward_of_that_omega():
    """A conditioned body with omega w earns exactly what a fixed-omega body with w earns."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (30, 3))
    for w in (0.0, 0.35, 1.0):
        fixed = SquatBatch(1, TaskConfig(omega=w))
        cond = SquatBatch(1, TaskConfig(omega=0.5), omega_range=(w, w))
        fixed.seed([3])
        cond.seed([3])
        fixed.reset([0])
        cond.reset([0])
        for a in actions:
            r1, c1, t1 = fixed.step(a)
            r2, c2, t2 = cond.step(a)
            np.testing.assert_allclose(r1, r2)
            np.testing.assert_allclose(t1["reward_effort"], t2["reward_effort"])
            np.testing.assert_allclose(t1["reward_safety"], t2["reward_safety"])
            if c1[0]:
                break
        assert cond.observation()[0, 6] == pytest.approx(w)


def test_vec_env_draws_a_distinct_omega_per_body():
    env = make_vec_env(8, seed=0, omega_range=(0.0, 1.0))
    obs = env.reset()
    assert obs.shape == (8, 7) and len(np.unique(obs[:, 6])) == 8


@pytest.mark.slow
def test_one_conditioned_policy_stands_up_at_both_ends_and_fills_a_bank(tmp_path, run_script):
    # the thesis's task (PPO does not yet learn the well-posed default at this budget); 5 s: at
    # omega 0 its forward-lean reward makes slow rises pay (gamma 1), so 3 s times out
    small = dict(n_envs=32, n_steps=128, batch_size=1024, curriculum_start=0.5,
                 env_kwargs={"start_depth": 0.5, "time_limit": 5.0, **TASKS["thesis"]})
    config = SolverConfig(total_steps=200_000, **small)
    root = tmp_path / "cond"
    prepare_dataset(root, (0.0, 1.0), 1, config, 0, "conditioned")
    model, curve, wall = train_conditioned_policy(
        0, config, save_path=root / "policies" / "conditioned" / "trial_001" / "policy.zip")
    assert wall > 0 and curve[-1]["start_depth"] == 1.0
    # this policy stands up in about 80 % of stochastic episodes at either end (0.7-0.9 over
    # five seeds of 20 episodes, so 20 episodes against 0.8 was a coin flip): 100 episodes,
    # standard error 0.04, against 0.65
    for w in (0.0, 1.0):
        episodes = evaluate_policy(model, w, 100, seed=7,
                                   env_kwargs=conditioned_env_kwargs(config), deterministic=False)
        assert np.mean([e.success for e in episodes]) >= 0.65, w
    # one omega per episode, from the saved policy, into a simulation bank
    omegas = np.linspace(0.0, 1.0, 24)
    bank = simulate_bank(root, omegas, seed=3)
    # failed rises are dropped: of 24 sampled episodes 14-21 stand up over bank seeds 3-5 (in
    # either seeding scheme), so the bar is below that spread
    assert 0.5 * len(omegas) <= len(bank) <= len(omegas)
    assert set(bank.omega) <= set(omegas) and bank.X.shape == (len(bank), 60)
    assert set(bank.meta["policy_trial"]) == {1} and len(set(bank.group)) == len(bank)
    assert bank.meta["counts"]["episodes"] == len(omegas)
    # observed like the lab: the same rises (the observation has its own random stream), each
    # three times with 2 mm of noise, the rows of one rise one group
    seen = simulate_bank(root, omegas, seed=3, observation=(100.0, 0.002), observations=3)
    assert seen.meta["counts"]["success"] == bank.meta["counts"]["success"]
    assert len(seen) == 3 * len(bank) and len(set(seen.group)) == len(bank)
    assert seen.meta["observation"] == {"rate_hz": 100.0, "noise_m": 0.002, "seed": 3,
                                        "per_rise": 3}
    own = np.searchsorted(np.unique(seen.group), seen.group)  # each row's rise in ``bank``
    for k in range(len(bank)):
        rows = own == k
        assert np.ptp(seen.omega[rows]) == 0 and seen.omega[rows][0] == bank.omega[k]
        assert np.ptp(seen.X[rows], axis=0).max() > 0  # each observation its own noise
    # an observation times its own rise (the median: where a rise creeps through its last
    # per cent, the noise can move the end by tenths of a second)
    assert np.median(np.abs(seen.duration - bank.duration[own])) < 0.02
    code, _, err = run_script("make_bank.py", "--templates", str(root), "--omegas",
                              "0.25,0.75", "--per-omega", "6", "--stochastic",
                              "--observations", "2", "--out",
                              str(tmp_path / "bank.npz"))  # the script, in process
    assert code == 0, err
    saved = load_bank(tmp_path / "bank.npz")
    assert set(saved.omega) <= {0.25, 0.75} and len(saved) >= 16
    assert saved.meta["observation"]["per_rise"] == 2 and len(saved) == 2 * len(set(saved.group))


def test_a_bank_needs_conditioned_templates(tmp_path):
    out = tmp_path / "per-omega"
    prepare_dataset(out, (0.5,), 1, SolverConfig(total_steps=10), 0)
    with pytest.raises(ValueError, match="field solver_kind: need 'conditioned'"):
        simulate_bank(out, np.array([0.5]))
    with pytest.raises(ValueError, match="more than one needs an observation"):
        simulate_bank(out, np.array([0.5]), observations=3)
    with pytest.raises(ValueError, match="need a rate > 0 Hz"):
        simulate_bank(out, np.array([0.5]), observation=(0.0, 0.002))


@pytest.mark.slow
def test_conditioned_templates_write_every_omega_and_resume_without_retraining(tmp_path):
    out = tmp_path / "cond"
    summary = generate_templates(out, preset="smoke", omegas=[0.0, 0.5, 1.0], workers=1,
                                 show_progress=False, solver="conditioned")
    assert len(summary["finished"]) == 1 and not summary["failed"]
    ds = load_dataset(out)
    assert sorted(u.omega for u in ds.units) == [0.0, 0.5, 1.0]
    assert json.loads((out / "manifest.json").read_text())["config"]["solver_kind"] == \
        "conditioned"
    assert {u.metadata["policy"] for u in ds.units} == {"policies/conditioned/trial_001/policy.zip"}
    record = out / "policies" / "conditioned" / "trial_001" / "training.json"
    before = record.read_text()
    # a lost unit is re-evaluated from the saved policy, not retrained
    for f in (out / "units" / "omega_0.50" / "trial_001").iterdir():
        f.unlink()
    (out / "units" / "omega_0.50" / "trial_001").rmdir()
    summary = generate_templates(out, preset="smoke", omegas=[0.0, 0.5, 1.0], workers=1,
                                 show_progress=False, solver="conditioned")
    assert list(summary["finished"][0]["success_by_omega"]) == [0.5]
    assert record.read_text() == before
    assert len(load_dataset(out).units) == 3
    with pytest.raises(OptionError, match="conditioned solver"):
        generate_templates(out, preset="smoke", show_progress=False)



def _fake_dataset(root, kind, trend, trials, wall, trend_episodes):
    """Template units with a known lean trend and training wall time (no training)."""
    from comtraj import write_manifest, write_unit

    write_manifest(root, {"solver_kind": kind, "solver": {"total_steps": 100}})
    rng = np.random.default_rng(len(kind))
    for trial in range(1, trials + 1):
        for w in np.round(np.linspace(0, 1, 5), 2):
            eps = trend_episodes(w, rng, n=10, lean_trend=trend, lean_noise=0.003,
                                 torque_slope=200)
            policy = (f"policies/conditioned/trial_{trial:03d}/policy.zip" if kind == "conditioned"
                      else f"policies/omega_{w:.2f}/trial_{trial:03d}/policy.zip")
            write_unit(root, float(w), trial, eps, metadata={"policy": policy,
                                                             "wall_time_s": wall})


@pytest.mark.slow
def test_compare_solvers_reports_trends_distances_and_the_wall_time_ratio(tmp_path,
                                                                          trend_episodes,
                                                                          run_script):
    _fake_dataset(tmp_path / "per", "per-omega", 1.0, 2, wall=100.0, trend_episodes=trend_episodes)
    _fake_dataset(tmp_path / "cond", "conditioned", 0.5, 1, wall=250.0,
                  trend_episodes=trend_episodes)
    code, out, err = run_script("compare_solvers.py", "--per-omega", str(tmp_path / "per"),
                                "--conditioned", str(tmp_path / "cond"), "--no-train", "--out",
                                str(tmp_path / "c"))  # the script, in process
    assert code == 0, err
    data = json.loads((tmp_path / "c" / "comparison.json").read_text())
    per, cond = data["solvers"]["per-omega"], data["solvers"]["conditioned"]
    assert per["trainings"] == 10 and per["training_wall_time_s"] == pytest.approx(1000.0)
    assert cond["trainings"] == 1 and cond["training_wall_time_s"] == pytest.approx(250.0)
    assert data["wall_time_ratio"] == pytest.approx(4.0)
    assert per["spearman"]["area"] == pytest.approx(-1.0)
    assert per["spearman"]["total_torque"] == pytest.approx(-1.0)
    rows = data["rows"]
    # the two solvers' templates differ by the lean difference (0.05 * (1 - omega) at the peak)
    assert rows[0]["template_distance"] > rows[-1]["template_distance"]
    assert rows[-1]["template_distance"] < 0.01
    assert "training wall-time ratio per-omega / conditioned: 4.00x" in out
    assert (tmp_path / "c" / "comparison.png").stat().st_size > 0


@pytest.mark.parametrize("args, message", [
    (["--omegas", "0.2,1.5"], "--omegas: 1.5 is outside [0, 1]"),
    (["--omegas", "0.2,abc"], "--omegas: not a comma list of numbers"),
    (["--prior", "0"], "--prior: must be >= 1"),
    ([], "give exactly one of --prior N and --omegas LIST"),
])
def test_make_bank_option_errors_are_one_line(tmp_path, args, message, run_script):
    code, _, err = run_script("make_bank.py", "--templates", str(tmp_path), "--out",
                              str(tmp_path / "b.npz"), *args)  # in process
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0]
    assert not (tmp_path / "b.npz").exists()
