"""SimulationBank: validation, atomic save/load round trip, one-line errors (file, field)."""

import json

import numpy as np
import pytest

from comtraj import DatasetError, SimulationBank, load_bank, load_dataset


def _bank(n=6, group=True):
    rng = np.random.default_rng(0)
    return SimulationBank(rng.random(n), rng.normal(0, 0.1, (n, 60)),
                          np.arange(n) // 2 if group else None, {"source": "test", "seed": 3})


def test_round_trip_and_atomic(tmp_path):
    b = _bank()
    path = b.save(tmp_path / "bank.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bank.npz", "bank.npz.json"]
    c = load_bank(path)
    np.testing.assert_array_equal(c.X, b.X)
    np.testing.assert_array_equal(c.omega, b.omega)
    np.testing.assert_array_equal(c.group, b.group)
    assert c.meta == {"source": "test", "seed": 3} and len(c) == 6 and c.n_points == 60
    assert not c.X.flags.writeable and not c.synthetic
    nog = load_bank(_bank(group=False).save(tmp_path / "b2.npz"))
    assert nog.group is None
    assert len(b.take(b.omega > 0.5)) == int((b.omega > 0.5).sum())


@pytest.mark.parametrize("kw, match", [
    (dict(omega=[0.1, 1.2], X=np.zeros((2, 60))), "field 'omega': row 1 is 1.2, outside"),
    (dict(omega=[0.1], X=np.zeros((2, 60))), "field 'omega': shape"),
    (dict(omega=[0.1, 0.2], X=np.zeros(60)), "field 'X': expected shape"),
    (dict(omega=[0.1, np.nan], X=np.zeros((2, 60))), "field 'omega': non-finite value in row 1"),
    (dict(omega=[0.1, 0.2], X=np.r_[[np.zeros(60)], [np.full(60, np.inf)]]),
     "field 'X': non-finite value in row 1"),
    (dict(omega=[0.1, 0.2], X=np.zeros((2, 60)), group=[0.5, 1.0]), "field 'group': dtype"),
    (dict(omega=[0.1, 0.2], X=np.zeros((2, 60)), group=[1]), "field 'group': shape"),
])
def test_constructor_errors(kw, match):
    with pytest.raises(DatasetError, match=match):
        SimulationBank(**kw)


def test_load_errors_name_file_and_field(tmp_path):
    with pytest.raises(DatasetError, match="nope.npz: simulation bank not found"):
        load_bank(tmp_path / "nope.npz")
    path = _bank().save(tmp_path / "b.npz")
    meta = json.loads((tmp_path / "b.npz.json").read_text())
    (tmp_path / "b.npz.json").unlink()
    with pytest.raises(DatasetError, match=r"b.npz.json: missing"):
        load_bank(path)
    (tmp_path / "b.npz.json").write_text(json.dumps({**meta, "version": 9}))
    with pytest.raises(DatasetError, match="unsupported version 9"):
        load_bank(path)
    (tmp_path / "b.npz.json").write_text(json.dumps(meta))
    bad = {"omega": np.array([0.2, -0.1]), "X": np.zeros((2, 60)), "group": np.array([0, 1])}
    for name, arrays, match in [
        ("omega_range", bad, "field 'omega': row 1 is -0.1"),
        ("shape", {"omega": np.zeros(3), "X": np.zeros((2, 60)), "group": np.zeros(2, int)},
         "field 'omega': shape"),
        ("nan", {"omega": np.zeros(2), "X": np.full((2, 60), np.nan), "group": np.zeros(2, int)},
         "field 'X': non-finite"),
        ("missing", {"omega": np.zeros(2), "group": np.zeros(2, int)}, "field 'X' missing"),
    ]:
        p = tmp_path / f"{name}.npz"
        np.savez(p, **arrays)
        (tmp_path / f"{name}.npz.json").write_text(json.dumps(meta))
        with pytest.raises(DatasetError, match=match) as e:
            load_bank(p)
        assert str(p) in str(e.value) and "\n" not in str(e.value)
    (tmp_path / "junk.npz").write_text("not a zip")
    (tmp_path / "junk.npz.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="junk.npz: not a readable .npz"):
        load_bank(tmp_path / "junk.npz")


def test_from_template_dataset(synthetic_templates):
    ds = load_dataset(synthetic_templates(omegas=(0.0, 1.0), n_trials=2))
    ep = SimulationBank.from_dataset(ds)
    X, om, _ = ds.episode_trajectories()
    np.testing.assert_array_equal(ep.X, X)
    np.testing.assert_array_equal(ep.omega, om)
    assert np.unique(ep.group).size == 4 and ep.synthetic  # one group per (omega, trial) unit
    tr = SimulationBank.from_dataset(ds, level="trial")
    assert len(tr) == 4 and np.array_equal(tr.group, np.arange(4))
    X, om, _ = ds.trial_trajectories()  # the IRL estimators' unit of data
    np.testing.assert_array_equal(tr.X, X)
    np.testing.assert_array_equal(tr.omega, om)
    np.testing.assert_array_equal(tr.omegas, [0.0, 1.0])
    np.testing.assert_array_equal(tr.omegas, ds.omegas)


def test_durations_are_validated():
    X = np.zeros((2, 60))
    with pytest.raises(DatasetError, match="field 'duration': row 1 is -1"):
        SimulationBank(np.array([0.2, 0.4]), X, duration=np.array([1.0, -1.0]))
    with pytest.raises(DatasetError, match="field 'duration': shape"):
        SimulationBank(np.array([0.2, 0.4]), X, duration=np.array([1.0]))
    with pytest.raises(DatasetError, match="field 'duration' is missing"):
        SimulationBank(np.array([0.2, 0.4]), X).with_duration_feature()


def test_concat_pools_rows_keeps_groups_apart_and_refuses_mismatches():
    a, b = _bank(4), _bank(6)
    both = SimulationBank.concat([a, b], ["a", "b"])
    assert len(both) == 10 and np.array_equal(both.X, np.vstack([a.X, b.X]))
    assert list(both.group) == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]  # b's groups after a's
    assert [p["name"] for p in both.meta["parts"]] == ["a", "b"]
    ungrouped = SimulationBank.concat([_bank(3, group=False), a], ["u", "a"])
    assert list(ungrouped.group) == [0, 1, 2, 3, 3, 4, 4]
    short = SimulationBank(np.zeros(2), np.zeros((2, 30)))
    with pytest.raises(DatasetError, match="short: field 'X': 30 points, a has 60"):
        SimulationBank.concat([a, short], ["a", "short"])
    timed = SimulationBank(a.omega, a.X, a.group, {}, np.ones(4))
    with pytest.raises(DatasetError, match="field 'duration': recorded in one"):
        SimulationBank.concat([a, timed], ["a", "timed"])
    other = SimulationBank(a.omega, a.X, a.group, {"rise_window": [0.1, 0.9]}, np.ones(4))
    with pytest.raises(DatasetError, match="other: meta field 'rise_window'"):
        SimulationBank.concat([timed, other], ["timed", "other"])
