"""Physics: the perturbation force, energy conservation, numerical health."""

import mujoco
import numpy as np
import pytest

from squatsim.envs.vec_env import make_vec_env
from squatsim.physics.body import REFERENCE_BODY
from squatsim.physics.model import squat_pose
from squatsim.physics.sim import BatchedSquatSim


def _moving_sim(gain=30.0, n=1):
    sim = BatchedSquatSim(n, perturbation_gain=gain, backward_push=False)  # eq. 12 as printed
    q = squat_pose(REFERENCE_BODY, 1.6, 1.4)
    sim.set_state(slice(None), q, np.array([0.3, -1.2, -0.8]))
    sim.forward()
    return sim


def test_perturbation_force_is_minus_gain_m_vy_at_the_com():
    sim = _moving_sim(gain=30.0)
    m, d = sim.model, sim.data
    vy = sim.com_velocity[0, 1]
    assert abs(vy) > 0.05  # the constructed state is moving vertically
    sim._apply_perturbation()
    forces = d.xfrc_applied[sim.body_ids[0]]
    total = forces[:, :3].sum(axis=0)
    np.testing.assert_allclose(total, [-30.0 * REFERENCE_BODY.mass * vy, 0, 0], rtol=1e-12)
    assert np.all(forces[:, 3:] == 0)
    # no moment about the whole-body COM
    com = d.subtree_com[sim.roots[0]]
    moment = np.cross(d.xipos[sim.body_ids[0]] - com, forces[:, :3]).sum(axis=0)
    np.testing.assert_allclose(moment, 0, atol=1e-9)
    # same generalised force as the resultant applied at the whole-body COM
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacSubtreeCom(m, d, jac, sim.roots[0])
    expected = jac.T @ total
    actual = np.zeros(m.nv)
    for b, f in zip(sim.body_ids[0], forces):
        mujoco.mj_applyFT(m, d, f[:3], np.zeros(3), d.xipos[b], b, actual)
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9)


def test_perturbation_is_recomputed_every_substep():
    sim = _moving_sim()
    seen = []
    original = sim._apply_perturbation

    def spy():
        original()
        seen.append(sim.perturbation[0])

    sim._apply_perturbation = spy
    sim.step(np.zeros((1, 3)))
    assert len(seen) == sim.frame_skip
    assert len(set(np.round(seen, 9))) == sim.frame_skip  # the force changes with the state


def test_perturbation_changes_the_motion_and_zero_gain_disables_it():
    a, b = _moving_sim(gain=30.0), _moving_sim(gain=0.0)
    for _ in range(5):
        a.step(np.zeros((1, 3)))
        b.step(np.zeros((1, 3)))
    assert np.all(b.data.xfrc_applied == 0)
    assert np.abs(a.qpos - b.qpos).max() > 1e-3


def test_mechanical_energy_is_conserved_without_torque_damping_or_push():
    sim = BatchedSquatSim(1, perturbation_gain=0.0, frame_skip=1, timestep=0.0005)
    sim.set_state(0, squat_pose(REFERENCE_BODY, 1.6, 1.4), np.zeros(3))
    sim.forward()
    e0 = sim.energy()
    # potential energy of the COM drop, as the scale of what moves
    scale = REFERENCE_BODY.mass * 9.81 * 0.3
    energies = []
    for _ in range(600):  # 0.3 s of free fall of the chain
        sim.step(np.zeros((1, 3)))
        energies.append(sim.energy())
    drift = np.max(np.abs(np.array(energies) - e0))
    assert np.abs(sim.qvel).max() > 1.0  # it really moved
    assert drift < 0.01 * scale


def test_no_mujoco_warnings_under_random_control():
    env = make_vec_env(16, seed=3, omega=0.5)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(250):  # 5 s
        env.step(rng.uniform(-1, 1, (16, 3)))
    counts = [w.number for w in env.batch.sim.data.warning]
    assert sum(counts) == 0 and env.batch.sim.diverged_steps == 0, counts


def _two_sims(n: int, culprits: list[int]):
    """Two copies of n moving bodies; in the first, ``culprits`` get a velocity that blows up."""
    rng = np.random.default_rng(0)
    q, qd = rng.uniform(-0.3, 0.3, (n, 3)), rng.uniform(-0.3, 0.3, (n, 3))
    sims = BatchedSquatSim(n), BatchedSquatSim(n)
    for sim in sims:
        for i in range(n):
            sim.set_state(i, q[i], qd[i] * (1e6 if sim is sims[0] and i in culprits else 1))
        sim.forward()
    return sims, rng.uniform(-1, 1, (n, 3))


@pytest.mark.parametrize("n, culprits", [(4, [2]), (64, [5, 40]), (7, [0, 6])])
def test_a_diverging_body_ends_only_itself_and_the_others_step_as_if_alone(n, culprits):
    (a, b), action = _two_sims(n, culprits)
    diverged = a.step(action)
    b.step(action)
    assert np.flatnonzero(diverged).tolist() == culprits
    others = [i for i in range(n) if i not in culprits]
    for _ in range(30):  # and go on exactly as the copies that never met a blow-up
        a.step(action)
        b.step(action)
    np.testing.assert_array_equal(a.qpos[others], b.qpos[others])
    np.testing.assert_array_equal(a.qvel[others], b.qvel[others])
    assert np.all(np.isfinite(a.qpos)) and a.diverged_steps == 1


def test_every_blow_up_is_detected_not_only_the_first():
    # MuJoCo clears its warning counts when it resets, so comparing counts missed later ones
    (sim, _), action = _two_sims(3, [1])
    for k in range(3):
        sim.set_state(1, sim.qpos[1], np.array([1e6, -1e6, 1e6]))
        sim.forward()
        assert sim.step(action).tolist() == [False, True, False], k
    assert sim.diverged_steps == 3


@pytest.mark.parametrize("bad", [np.inf, np.nan])
def test_nonfinite_state_is_a_flagged_failure_and_no_nan_leaves(bad):
    from squatsim.envs.squat_to_stand import SquatToStandEnv

    env = SquatToStandEnv(omega=0.5)
    env.reset(seed=0)
    env.batch.sim.qvel[0, 1] = bad
    obs, reward, terminated, truncated, info = env.step(np.zeros(3))
    assert terminated and not truncated
    assert info["nonfinite"] and info["termination_reason"] == "nonfinite"
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    assert all(np.all(np.isfinite(v)) for v in info.values() if not isinstance(v, str))



@pytest.mark.parametrize("support", ["foot", "thesis"])
def test_a_model_without_its_drawing_steps_exactly_as_the_drawn_one(support):
    """The geoms are only drawn (no mass, no contact): the physics-only model that a batched
    simulator of several bodies steps by default gives the drawn model's motion, bit for bit."""
    n = 16
    sims = [BatchedSquatSim(n, support=support, visual=visual) for visual in (True, False)]
    assert sims[0].model.ngeom > 0 and sims[1].model.ngeom == 0
    start = squat_pose(REFERENCE_BODY, 1.6, 1.5) + np.random.default_rng(5).uniform(-0.1, 0.1,
                                                                                  (n, 3))
    actions = np.random.default_rng(6).uniform(-0.6, 0.6, (40, n, 3))
    runs = []
    for sim in sims:
        sim.set_state(slice(None), start, 0.0)
        sim.forward()
        run = []
        for a in actions:
            sim.step(a)
            run.append(np.hstack([sim.qpos, sim.qvel, sim.com, sim.torque, sim.support_slack]))
        runs.append(run)
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))
    assert not BatchedSquatSim(4).visual and BatchedSquatSim(1).visual  # the defaults
