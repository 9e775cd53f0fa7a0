"""Algorithm 5 study, comparison outputs and the evaluate_irl script (tiny budgets, SYNTHETIC)."""

import json

import numpy as np
import pytest
import torch

from comtraj import SimulationBank, load_dataset
from irl.report import summary_table
from irl.study import PRESETS, preset, run_repetition, run_study

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def root(synthetic_templates):
    return synthetic_templates(omegas=(0.0, 0.25, 0.5, 0.75, 1.0), seed=2)


def test_presets():
    assert PRESETS["thesis"].repetitions == 50
    assert PRESETS["thesis"].K_grid == tuple(range(0, 501, 50))
    assert preset("quick", repetitions=7).repetitions == 7
    with pytest.raises(ValueError, match="unknown preset"):
        preset("nope")


@pytest.mark.slow
def test_repetition_shares_test_set_and_is_seeded(root):
    d = SimulationBank.from_dataset(load_dataset(root), level="trial")
    cfg = preset("smoke")
    r1 = run_repetition(d.X, d.omega, cfg, 0)
    r2 = run_repetition(d.X, d.omega, cfg, 0)
    np.testing.assert_array_equal(r1["dann_pred"], r2["dann_pred"])
    np.testing.assert_array_equal(r1["tm_pred"], r2["tm_pred"])
    assert r1["dann_pred"].shape == (len(cfg.K_grid), r1["test_index"].size)
    assert set(d.omega[r1["test_index"]]) == set(d.omegas)
    r3 = run_repetition(d.X, d.omega, cfg, 1)
    assert not np.array_equal(r1["test_index"], r3["test_index"])


@pytest.mark.slow
def test_study_metrics(root):
    d = SimulationBank.from_dataset(load_dataset(root), level="trial")
    res = run_study(d, preset("smoke"))
    m = res.metrics()
    assert m["dann"]["best_K"] in preset("smoke").K_grid
    assert len(m["tm"]["test_mse_mean_per_k"]) == 9
    assert set(m["welch"]) == {"squared_errors", "repetition_mse"}
    w = m["welch"]["squared_errors"]
    assert 0 <= w["p"] <= 1 and w["df"] > 0
    po = m["per_omega"]
    assert po["omega"] == list(d.omegas) and sum(po["n"]) == len(res.pooled()["omega_true"])
    assert m["tm"]["mse_mean"] < m["baseline_mean_predictor_mse"]
    assert "IRL-DANN" in summary_table(m)


@pytest.mark.slow
def test_evaluate_irl_script(root, tmp_path, run_script, synthetic_templates):
    out = tmp_path / "out"
    code, stdout, stderr = run_script("evaluate_irl.py", "--templates", str(root), "--out",
                                      str(out), "--preset", "smoke", "--repetitions", "2",
                                      "--seed", "3")  # in process
    assert code == 0, stderr
    assert "SYNTHETIC" in stdout and "Welch" in stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["repetitions"] == 2 and m["synthetic"] is True and m["config"]["seed"] == 3
    for key in ("tm", "dann", "per_omega", "welch", "baseline_mean_predictor_mse"):
        assert key in m
    assert m["tm"]["chosen_k"] in m["tm"]["k_grid"]
    for f in m["figures"].values():
        assert (out / f).stat().st_size > 1000
    assert {"fig14_tm_mse_vs_k", "fig17_dann_mse_vs_K", "fig19_per_omega_mse",
            "fig25_error_distribution", "fig21_tm_heatmap", "fig24_dann_heatmap",
            "fig15_tm_predictions", "fig18_dann_predictions"} <= set(m["figures"])
    assert (out / "irl_dann.pt").is_file() and (out / "predictions.csv").is_file()
    assert m["config"]["split"] == "unit"
    ten = synthetic_templates(omegas=(0.0, 0.5, 1.0), n_trials=10, seed=2)  # one fold of 10
    code, stdout, stderr = run_script("evaluate_irl.py", "--templates", str(ten), "--out",
                                      str(tmp_path / "by-trial"), "--preset", "smoke",
                                      "--repetitions", "1", "--split", "trial",
                                      "--no-final-model")
    assert code == 0, stderr
    m = json.loads((tmp_path / "by-trial" / "metrics.json").read_text())
    assert m["config"]["split"] == "trial" and "split by trial" in stdout
    code, _, stderr = run_script("evaluate_irl.py", "--templates", str(root), "--out",
                                 str(tmp_path / "too-few"), "--preset", "smoke", "--split",
                                 "trial")  # the default test fraction 0.1: 10 trials needed
    assert code == 2 and stderr.strip().count("\n") == 0
    assert f"error: {root}: --split trial needs at least 10 trials, the dataset has 6" in stderr


def test_evaluate_irl_bad_templates(tmp_path, run_script):
    code, _, err = run_script("evaluate_irl.py", "--templates", str(tmp_path), "--out",
                              str(tmp_path / "o"))  # in process
    assert code == 2 and "manifest.json: missing" in err


def test_final_dann_seeds_its_cnmps_from_a_child_seed(root, monkeypatch):
    """child_seed(seed, AUGMENT_KEY); seeding="legacy" repeats the old seed + 7919."""
    import irl.study as study
    from plumbing.seeding import child_seed

    seen = []

    def fake_augment(X, omega, K, config, *, seed):
        seen.append(seed)
        return np.zeros((0, X.shape[1])), np.zeros(0), {}

    monkeypatch.setattr(study, "augment", fake_augment)
    d = SimulationBank.from_dataset(load_dataset(root), level="trial")
    new = study.train_final_dann(d, preset("smoke"), 0, seed=4)
    old = study.train_final_dann(d, preset("smoke"), 0, seed=4, seeding="legacy")
    assert seen == [child_seed(4, study.AUGMENT_KEY), 4 + 7919]
    assert (new.info["seeding"], old.info["seeding"]) == ("seedsequence", "legacy")
    with pytest.raises(ValueError, match="unknown scheme"):
        study.train_final_dann(d, preset("smoke"), 0, seeding="random")


@pytest.mark.slow
def test_study_checkpoint_resumes_only_missing_repetitions(root, tmp_path, monkeypatch):
    """Each repetition is saved as it finishes; a re-run runs only the missing ones, and a
    changed config starts afresh."""
    import irl.study as study

    d = SimulationBank.from_dataset(load_dataset(root), level="trial")
    cfg = preset("smoke", repetitions=3)
    calls: list[int] = []
    real = study.run_repetition

    def counted(X, omega, config, rep, group=None):
        calls.append(rep)
        return real(X, omega, config, rep, group)

    monkeypatch.setattr(study, "run_repetition", counted)
    first = run_study(d, cfg, checkpoint=tmp_path / "reps")
    assert sorted(calls) == [0, 1, 2]
    assert sorted(p.name for p in (tmp_path / "reps").glob("rep-*.pkl")) == [
        "rep-0000.pkl", "rep-0001.pkl", "rep-0002.pkl"]
    (tmp_path / "reps" / "rep-0001.pkl").unlink()
    calls.clear()
    again = run_study(d, cfg, checkpoint=tmp_path / "reps")
    assert calls == [1]
    np.testing.assert_array_equal(again.tm_mse(), first.tm_mse())
    np.testing.assert_array_equal(again.dann_mse_per_K(), first.dann_mse_per_K())
    calls.clear()
    run_study(d, preset("smoke", repetitions=3, seed=5), checkpoint=tmp_path / "reps")
    assert sorted(calls) == [0, 1, 2]


def test_trial_split_holds_out_whole_trials(root):
    """split="trial": the test set is every omega of whole trials, none of whose units is
    trained on; the thesis's split draws each omega's test units apart."""
    from irl.study import repetition_split

    d = SimulationBank.from_dataset(load_dataset(root), level="trial", group="trial")
    assert d.meta["group"] == "the unit's trial number" and np.unique(d.group).size == 6
    cfg = preset("smoke", split="trial", test_fraction=0.2)
    for seed in range(5):
        tr, te = repetition_split(d.omega, d.group, cfg, np.random.default_rng(seed))
        held = set(d.group[te])
        assert 1 <= len(held) < 6 and not held & set(d.group[tr])
        assert set(d.omega[te]) == set(d.omega[tr]) == set(d.omegas)
        assert sorted(np.concatenate([tr, te])) == list(range(len(d)))
    units = SimulationBank.from_dataset(load_dataset(root), level="trial")
    tr, te = repetition_split(units.omega, units.group, preset("smoke"), np.random.default_rng(0))
    assert len(set(d.group[te])) > 1  # the thesis's split mixes trials
    with pytest.raises(ValueError, match="needs the trial"):
        repetition_split(d.omega, None, cfg, np.random.default_rng(0))
    # 6 trials cannot fill one of 10 folds: refused, not dealt out as single trajectories
    with pytest.raises(ValueError, match="at least 10 trials at test fraction 0.1, got 6"):
        repetition_split(d.omega, d.group, preset("smoke", split="trial"),
                         np.random.default_rng(0))
    with pytest.raises(ValueError, match="split must be one of"):
        preset("smoke", split="omega")
    with pytest.raises(ValueError, match="group must be"):
        SimulationBank.from_dataset(load_dataset(root), level="trial", group="subject")
