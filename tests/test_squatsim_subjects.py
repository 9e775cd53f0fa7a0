"""Demo subjects: the lab records each subject's successful attempts, resampled and noised, and
refuses a subject without a policy before it records anyone."""

import csv

import numpy as np
import pytest

import squatsim.studies.subjects as subjects
from comtraj import Episode, read_csv, write_manifest, write_unit
from squatsim.seeds import derived_seed


def _episode(seed: int, success: bool) -> Episode:
    t = np.linspace(0.0, 1.5, 76)
    y = 0.5 + 0.45 * (1 - np.cos(np.pi * t / 1.5)) / 2
    x = 0.1 * np.sin(np.pi * t / 1.5) * (1 + 0.01 * seed)
    return Episode(time=t, com_x=x, com_y=y, torque=np.zeros((76, 3)), episode_return=1.0,
                   success=success, seed=seed,
                   termination_reason="success" if success else "lost_footing")


#: subject k's attempt a is attempt number 1000 k + a (its legacy seed; the new seeds map to it)
ATTEMPT = {derived_seed("subject", 0, k, a): 1000 * k + a for k in range(4) for a in range(20)}
played: list[int] = []  # the seeds the fixture's run_episode was called with


@pytest.fixture
def templates(tmp_path, monkeypatch):
    """Per-omega templates at 0.2 and 0.5 whose 'policies' succeed unless the attempt number
    (:data:`ATTEMPT`) % 3 == 1; ``played`` lists the seeds."""
    root = tmp_path / "templates"
    write_manifest(root, {"solver_kind": "per-omega", "omegas": [0.2, 0.5], "trials": 1,
                          "seed": 0, "solver": {"env_kwargs": {}}})
    for w in (0.2, 0.5):
        write_unit(root, w, 1, [_episode(0, True)], top_k=1, seed=0,
                   metadata={"policy": f"policy_{w}.zip"})
    monkeypatch.setattr(subjects, "load_policy", lambda path: str(path))
    played.clear()

    def play(env, policy, seed):
        played.append(seed)
        n = ATTEMPT.get(seed, seed)
        return _episode(n, n % 3 != 1)

    monkeypatch.setattr(subjects, "run_episode", play)
    return root


def test_the_lab_records_successes_until_it_has_the_trials(templates, tmp_path):
    out = tmp_path / "subjects"
    summary = subjects.simulate_subjects(templates, out, subjects.DEFAULT_SUBJECTS[:2],
                                         trials=3, max_attempts=4)
    # subject01's attempts 0-3: 1 fails, so 3 trials take 4 attempts; subject02's 1000-1003:
    # two fail, so it stops at the attempt limit with 2
    assert [(r["trials"], r["attempts"]) for r in summary] == [(3, 4), (2, 4)]
    trials = read_csv(out / "subject01.csv")
    assert [t.trial for t in trials] == [1, 2, 3]
    assert all(np.allclose(np.diff(t.time), 0.01) for t in trials)  # the lab's 100 Hz
    with open(out / "truth.csv") as f:
        truth = list(csv.DictReader(f))
    assert [(r["subject"], float(r["omega"])) for r in truth] == [("subject01", 0.2),
                                                                  ("subject02", 0.5)]
    import json

    config = json.loads((out / "config.json").read_text())  # how they were made, beside them
    assert config["player"] == {"templates": str(templates), "env_kwargs": {}}
    assert (config["trials"], config["rate_hz"], config["noise_mm"], config["seed"]) == (
        3, 100.0, 2.0, 0)
    assert config["seeding"] == "seedsequence" and set(played) <= set(ATTEMPT)
    assert [r["name"] for r in config["subjects"]] == ["subject01", "subject02"]


def test_legacy_seeding_plays_the_old_seeds(templates, tmp_path):
    """seeding="legacy" repeats subjects whose config.json has no "seeding" (data/demo-subjects-v1):
    subject k's attempt a from seed + 1000 k + a."""
    out = tmp_path / "subjects"
    summary = subjects.simulate_subjects(templates, out, subjects.DEFAULT_SUBJECTS[:2],
                                         trials=3, max_attempts=4, seeding="legacy")
    assert played == [0, 1, 2, 3, 1000, 1001, 1002, 1003]
    assert [(r["trials"], r["attempts"]) for r in summary] == [(3, 4), (2, 4)]
    import json

    assert json.loads((out / "config.json").read_text())["seeding"] == "legacy"


def test_a_subject_without_a_policy_is_refused_before_anyone_is_recorded(templates, tmp_path):
    out = tmp_path / "subjects"
    with pytest.raises(ValueError, match="no usable policy for omega=0.8"):
        subjects.simulate_subjects(templates, out, subjects.DEFAULT_SUBJECTS, trials=1)
    assert not out.exists()
