"""Misspecification test: held-out simulations pass, trajectories no simulation resembles fail."""

import numpy as np
import pytest

from comtraj import SimulationBank
from comtraj.preprocess import height_grid
from irl.misspecification import MisspecConfig, MisspecificationTest, knn_statistic


@pytest.fixture(scope="module")
def fitted(continuous_banks):
    train, held = continuous_banks(600, 300)
    return MisspecificationTest().fit(train), held


def test_held_out_simulations_not_flagged(fitted):
    mt, held = fitted
    r = mt.test(held.X)
    assert mt.min_p == pytest.approx(1 / 601)
    assert r.flagged.mean() <= 0.03  # about alpha = 1 % by construction
    assert np.median(r.p_value) > 0.2 and "kNN eq-15 distance (k=5" in r.test
    assert r.n_null == 600 and r.alpha == 0.01


def test_absurd_trajectories_flagged(fitted):
    mt, _ = fitted
    y = height_grid(60)
    backwards = -0.3 * np.sin(np.pi * y)  # COM moves backwards throughout
    zigzag = 0.3 * np.sign(np.sin(12 * np.pi * y)) * np.sin(np.pi * y)
    r = mt.test(np.stack([backwards, zigzag]))
    assert r.flagged.all() and (r.p_value == mt.min_p).all()
    assert (r.statistic > mt.null_.max()).all()


def test_groups_excluded_from_null_and_config():
    rng = np.random.default_rng(1)
    base = rng.normal(0, 1, (10, 60))
    X = np.repeat(base, 3, axis=0) + rng.normal(0, 1e-3, (30, 60))  # 3 near-copies per group
    g = np.repeat(np.arange(10), 3)
    with_g = MisspecificationTest(MisspecConfig(k_neighbours=1)).fit(X, np.full(30, 0.5), g)
    without = MisspecificationTest(MisspecConfig(k_neighbours=1)).fit(X, np.full(30, 0.5))
    assert with_g.null_.min() > 100 * without.null_.max()  # siblings never count as neighbours
    assert knn_statistic(np.array([[3.0, 1.0, 2.0]]), 2)[0] == 1.5
    with pytest.raises(ValueError, match="invalid MisspecConfig"):
        MisspecConfig(alpha=0)
    with pytest.raises(ValueError, match="more than 6 simulations"):
        MisspecificationTest().fit(SimulationBank(np.zeros(3), np.zeros((3, 60))))
