"""Reference-state initialisation (demonstrations, an option of issue 30): a share of the
training episodes starts from the noisy reference's states, and plain PPO's draws are untouched."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from squatsim.envs.vec_env import make_vec_env
from squatsim.envs.versions import version_kwargs
from squatsim.optimal.noisy_reference import ReferenceGrid, reference_states
from squatsim.physics.batch import SquatBatch
from squatsim.ppo.presets import OptionError, run_config
from squatsim.ppo.solver import SolverConfig, train_conditioned_policy, train_only

GRID = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-grid"
V2 = version_kwargs("squatsim/SquatToStand-v2")


def test_reference_states_are_the_grids_rises_with_their_omegas():
    grid = ReferenceGrid.open(GRID)
    states, omegas = reference_states(GRID)
    rises = [grid.controller(i).reference for i in range(len(grid.omegas))]
    assert len(states) == sum(len(r) - 1 for r in rises)  # each rise without its standing end
    np.testing.assert_array_equal(states[: len(rises[0]) - 1], rises[0][:-1])
    assert sorted(set(omegas.tolist())) == grid.omegas
    one, at = reference_states(GRID, omega=0.47)  # the nearest grid omega's rise alone
    np.testing.assert_array_equal(one, grid.controller(grid.omegas.index(0.5)).reference[:-1])
    assert set(at.tolist()) == {0.5}
    middle, w = reference_states(GRID, omega_range=(0.25, 0.55))
    assert set(w.tolist()) == {0.3, 0.4, 0.5}
    with pytest.raises(ValueError, match="no reference rise with omega in"):
        reference_states(GRID, omega_range=(0.91, 0.99))


def test_reference_starts_set_the_start_state_and_omega_and_leave_plain_draws_alone():
    states, omegas = reference_states(GRID)
    kwargs = {**V2, "omega_range": (0.0, 1.0), "reset_noise_scale": 0.0}
    plain = make_vec_env(16, seed=3, **kwargs)
    obs_plain = plain.reset()
    unset = make_vec_env(16, seed=3, **kwargs)
    unset.batch.set_reference_starts(states, omegas, 0.0)  # share 0: as if never set
    np.testing.assert_array_equal(unset.reset(), obs_plain)
    every = make_vec_env(16, seed=3, **kwargs)
    every.batch.set_reference_starts(states, omegas, 1.0)
    obs = every.reset()
    # no start noise: each body's state is one of the reference's, with that state's omega
    for row in obs:
        match = np.flatnonzero(np.all(np.isclose(states, row[:6], atol=1e-6), axis=1))
        assert len(match) and np.isclose(omegas[match[0]], row[6])
    assert len({tuple(np.round(r, 6)) for r in obs}) > 8  # drawn, not one state
    some = make_vec_env(400, seed=0, **kwargs)
    some.batch.set_reference_starts(states, omegas, 0.3)
    some.reset()
    start = some.batch.start_pose
    from_reference = ~np.all(np.isclose(some.batch.sim.qpos, start, atol=1e-9), axis=1)
    assert 0.22 < from_reference.mean() < 0.38  # about the share


def test_reference_starts_refuse_bad_input():
    batch = make_vec_env(2, seed=0, **{**V2, "omega_range": (0.0, 1.0)}).batch
    with pytest.raises(ValueError, match=r"shape \(M, 6\)"):
        batch.set_reference_starts(np.zeros((4, 5)), np.zeros(4), 0.5)
    with pytest.raises(ValueError, match="share must be in"):
        batch.set_reference_starts(np.zeros((4, 6)), np.zeros(4), 1.5)
    with pytest.raises(ValueError, match="needs each state's omega"):
        batch.set_reference_starts(np.zeros((4, 6)), None, 0.5)
    with pytest.raises(OptionError, match="--reference-starts: .*nowhere"):
        run_config("smoke", None, None, None, reference_starts="nowhere")
    with pytest.raises(OptionError, match="--reference-share: give --reference-starts too"):
        run_config("smoke", None, None, None, reference_share=0.5)
    with pytest.raises(OptionError, match="--reference-share: must be in"):
        run_config("smoke", None, None, None, reference_starts=GRID, reference_share=0.0)


def test_a_training_with_reference_starts_runs_and_records_them(monkeypatch):
    _, _, solver, _ = run_config("smoke", None, None, 512, "conditioned", task="noisy",
                                 reference_starts=GRID, reference_share=0.25)
    assert (solver.reference_starts, solver.reference_share) == (str(GRID), 0.25)
    record = solver.to_dict()
    assert record["reference_starts"] == str(GRID) and SolverConfig.from_dict(record) == solver
    assert "reference_starts" not in SolverConfig().to_dict()  # older records still resume
    config = SolverConfig(**{**solver.__dict__, "n_envs": 4, "n_steps": 32, "batch_size": 64})
    model, curve, _ = train_conditioned_policy(0, config)
    assert model.num_timesteps >= 512 and curve
    # the per-omega solver starts from its nearest grid omega's rise alone
    seen = {}
    original = SquatBatch.set_reference_starts

    def spy(self, states, omegas, share):
        seen.update(states=states, omegas=omegas, share=share)
        return original(self, states, omegas, share)

    monkeypatch.setattr(SquatBatch, "set_reference_starts", spy)
    train_only(0.47, 0, replace(config, total_steps=128))
    np.testing.assert_array_equal(seen["states"], reference_states(GRID, omega=0.5)[0])
    assert seen["omegas"] is None and seen["share"] == 0.25
