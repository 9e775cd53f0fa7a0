"""evaluate_human: estimates per subject, outputs, and every bad-input case (SYNTHETIC data)."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from comtraj import SimulationBank, load_dataset
from irl.dann import DANN, DANNConfig
from irl.posterior import NPE, npe_config
from irl.synthetic import write_synthetic_subjects
from squatsim_cli.human import human as evaluate_human_main

torch.set_num_threads(1)
REPO = Path(__file__).resolve().parents[1]
# the module's tests share the models ``setup`` trains: one xdist worker runs them all
pytestmark = pytest.mark.xdist_group("irl-human")


@pytest.fixture(scope="module")
def setup(tmp_path_factory, synthetic_templates):
    base = tmp_path_factory.mktemp("human")
    root = synthetic_templates(seed=4)
    model = DANN(DANNConfig(n_steps=300, hidden=64)).fit(load_dataset(root))
    model_path = model.save(base / "model.pt")
    bank = SimulationBank.from_dataset(load_dataset(root))
    NPE(npe_config(n_steps=300, seed=0)).fit(bank).save(base / "npe.pt")
    subjects = write_synthetic_subjects(base / "subj", {"s_low": 0.1, "s_high": 0.9}, n_trials=3)
    return root, model_path, subjects, base


def _models(model_path):
    """--model and --npe of the fixture (trained once, so the runs below only evaluate)."""
    return ["--model", str(model_path), "--npe", str(model_path.with_name("npe.pt"))]


GOOD = "time,com_x,com_y\n" + "\n".join(
    f"{i * 0.01},{0.05 * np.sin(i / 10):.4f},{0.6 + 0.015 * i:.4f}" for i in range(30)
)
ROWS = GOOD.split("\n")


def _with(i, text):
    r = list(ROWS)
    r[i] = text
    return "\n".join(r)


BAD = {
    "empty": ("", "empty file"),
    "missing_column": (GOOD.replace("com_y", "height", 1), "row 1: missing column 'com_y'"),
    "non_numeric": (_with(5, "0.04,x1,0.66"), "row 6: column com_x: non-numeric value 'x1'"),
    "nan": (_with(3, "0.02,nan,0.63"), "row 4: column com_x: non-finite"),
    "inf": (_with(3, "0.02,0.0,inf"), "row 4: column com_y: non-finite"),
    "too_few": ("\n".join(ROWS[:5]), "too few samples: 4"),
    "time_not_increasing": (_with(10, "0.01,0.0,0.75"), "row 11: time not strictly increasing"),
    "never_rises": ("time,com_x,com_y\n" + "\n".join(f"{i * 0.01},0,0.9" for i in range(30)),
                    "never rises"),
}


def test_estimates_with_saved_model(setup, tmp_path, capsys):
    root, model_path, subjects, base = setup
    rc = evaluate_human_main(["--templates", str(root), *_models(model_path), "--out",
                              str(tmp_path), "--truth", str(base / "subj" / "truth.csv"),
                              *map(str, subjects)])
    assert rc == 0
    rows = list(csv.DictReader((tmp_path / "omega_estimates.csv").open()))
    assert [r["method"] for r in rows] == ["IRL-TM", "IRL-DANN"] * 2
    assert {r["subject"] for r in rows} == {"s_low", "s_high"}
    assert all(r["n_trials"] == "3" for r in rows)
    est = {(r["subject"], r["method"]): float(r["omega_mean"]) for r in rows}
    for m in ("IRL-TM", "IRL-DANN"):
        assert est[("s_low", m)] < est[("s_high", m)]
    assert "true ω" in (tmp_path / "omega_table.md").read_text()
    assert (tmp_path / "human_tm.png").is_file() and (tmp_path / "human_dann.png").is_file()
    assert len(list(csv.DictReader((tmp_path / "omega_per_trial.csv").open()))) == 12


@pytest.mark.slow
def test_trains_and_saves_model_without_model_arg(setup, tmp_path):
    root, _, subjects, _ = setup
    rc = evaluate_human_main(["--templates", str(root), "--out", str(tmp_path), "--preset",
                              "smoke", "--augment", "5", str(subjects[0])])
    assert rc == 0 and (tmp_path / "irl_dann.pt").is_file()
    assert DANN.load(tmp_path / "irl_dann.pt").info["K"] == 5


@pytest.mark.parametrize("case", sorted(BAD))
def test_each_bad_file_reported_others_still_processed(setup, tmp_path, capsys, case):
    root, model_path, subjects, _ = setup
    text, expected = BAD[case]
    bad = tmp_path / f"{case}.csv"
    bad.write_text(text)
    rc = evaluate_human_main(["--templates", str(root), *_models(model_path), "--methods",
                              "tm,dann", "--out", str(tmp_path / "o"), str(subjects[0]), str(bad),
                              str(subjects[1])])
    err = capsys.readouterr().err
    assert rc == 1
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and str(bad) in lines[0] and expected in lines[0], err
    rows = list(csv.DictReader((tmp_path / "o" / "omega_estimates.csv").open()))
    assert {r["subject"] for r in rows} == {"s_low", "s_high"}


@pytest.mark.slow
def test_script_subprocess_several_bad_files(setup, tmp_path):
    root, model_path, subjects, _ = setup
    bads = []
    for case in ("empty", "nan", "never_rises"):
        p = tmp_path / f"{case}.csv"
        p.write_text(BAD[case][0])
        bads.append(str(p))
    cmd = [sys.executable, "scripts/evaluate_human.py", "--templates", str(root),
           *_models(model_path), "--out", str(tmp_path / "o"), *bads, str(subjects[0])]
    p = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 1
    errs = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(errs) == 3 and all(b in e for b, e in zip(bads, errs, strict=True))
    assert "1 file(s) evaluated, 3 failed" in p.stdout
    assert (tmp_path / "o" / "omega_estimates.csv").is_file()


def test_all_bad_exits_nonzero_and_fatal_errors(setup, tmp_path, capsys):
    root, model_path, _, _ = setup
    bad = tmp_path / "e.csv"
    bad.write_text("")
    assert evaluate_human_main(["--templates", str(root), *_models(model_path), "--out",
                                str(tmp_path / "o"), str(bad)]) == 1
    assert evaluate_human_main(["--templates", str(tmp_path / "none"), "--out", str(tmp_path),
                                str(bad)]) == 2
    assert evaluate_human_main(["--templates", str(root), "--model", str(tmp_path / "m.pt"),
                                "--out", str(tmp_path), str(bad)]) in (1, 2)
    assert "error:" in capsys.readouterr().err


def test_units_and_forward_sign(setup, tmp_path):
    root, model_path, subjects, _ = setup
    mm = tmp_path / "mm.csv"
    with open(subjects[0]) as fh, mm.open("w") as out:
        r = csv.DictReader(fh)
        out.write("subject,trial,time,com_x,com_y\n")
        for row in r:
            out.write(f"{row['subject']},{row['trial']},{row['time']},"
                      f"{-1000 * float(row['com_x'])},{1000 * float(row['com_y'])}\n")
    a, b = tmp_path / "a", tmp_path / "b"
    assert evaluate_human_main(["--templates", str(root), *_models(model_path), "--out",
                                str(a), str(subjects[0])]) == 0
    assert evaluate_human_main(["--templates", str(root), *_models(model_path), "--out",
                                str(b), "--units", "mm", "--forward-sign", "-1", str(mm)]) == 0
    ra = list(csv.DictReader((a / "omega_estimates.csv").open()))
    rb = list(csv.DictReader((b / "omega_estimates.csv").open()))
    for x, y in zip(ra, rb, strict=True):
        assert float(x["omega_mean"]) == pytest.approx(float(y["omega_mean"]), abs=1e-5)


def test_posterior_interval_and_flag_columns(setup, tmp_path, capsys):
    root, model_path, subjects, _ = setup
    rc = evaluate_human_main(["--templates", str(root), *_models(model_path), "--out",
                              str(tmp_path), *map(str, subjects)])
    assert rc == 0
    trials = list(csv.DictReader((tmp_path / "omega_per_trial.csv").open()))
    for r in trials:
        lo, m, hi = float(r["ci90_low"]), float(r["posterior_mean"]), float(r["ci90_high"])
        assert 0 <= lo < m < hi <= 1 and 0 < float(r["misspec_p"]) <= 1
        assert r["flagged"] == "False"  # simulated-like subjects are not flagged
    rows = list(csv.DictReader((tmp_path / "omega_estimates.csv").open()))
    assert all(r["n_flagged"] == "0" for r in rows)
    post = {(r["subject"], r["method"]): float(r["posterior_mean"]) for r in rows}
    for m in ("IRL-TM", "IRL-DANN"):
        assert post[("s_low", m)] < post[("s_high", m)]
    table = (tmp_path / "omega_table.md").read_text()
    assert "posterior [90 % CI]" in table and "flagged" in table


def _absurd_csv(path, subject="s_low"):
    """A trial whose COM moves backwards in a large zig-zag: no simulation looks like it."""
    t = np.arange(0, 3, 0.01)
    y = 0.6 + 0.45 * (3 * (t / 3) ** 2 - 2 * (t / 3) ** 3)
    x = -0.25 * np.sin(np.pi * (y - 0.6) / 0.45) + 0.08 * np.sign(np.sin(40 * t))
    path.write_text("subject,trial,time,com_x,com_y\n" + "".join(
        f"{subject},99,{a:.3f},{b:.5f},{c:.5f}\n" for a, b, c in zip(t, x, y, strict=True)))
    return path


def test_flagged_trial_listed_but_left_out_of_subject_mean(setup, tmp_path, capsys):
    root, model_path, subjects, _ = setup
    odd = _absurd_csv(tmp_path / "odd.csv")
    base_out, out = tmp_path / "base", tmp_path / "with_odd"
    assert evaluate_human_main(["--templates", str(root), *_models(model_path), "--out",
                                str(base_out), str(subjects[0])]) == 0
    assert evaluate_human_main(["--templates", str(root), *_models(model_path), "--out",
                                str(out), str(subjects[0]), str(odd)]) == 0
    log = capsys.readouterr().out
    assert "flagged: s_low trial 99" in log and "statistic=" in log
    trials = list(csv.DictReader((out / "omega_per_trial.csv").open()))
    odd_rows = [r for r in trials if r["trial"] == "99"]
    assert len(odd_rows) == 2 and all(r["flagged"] == "True" for r in odd_rows)
    assert all(float(r["misspec_p"]) < 0.01 for r in odd_rows)
    a = {r["method"]: r for r in csv.DictReader((base_out / "omega_estimates.csv").open())}
    b = {r["method"]: r for r in csv.DictReader((out / "omega_estimates.csv").open())}
    for m in ("IRL-TM", "IRL-DANN"):  # the same trials, computed in another batch: equal to
        # rounding, and the CSV's sixth decimal may round either way (1.5e-6: one unit of it)
        assert b[m]["n_trials"] == "4" and b[m]["n_flagged"] == "1"
        for key in ("omega_mean", "ci90_low"):
            assert float(b[m][key]) == pytest.approx(float(a[m][key]), abs=1.5e-6), (m, key)


def test_bank_option_and_bad_bank(setup, tmp_path, capsys):
    root, model_path, subjects, _ = setup
    bank = SimulationBank.from_dataset(load_dataset(root)).save(tmp_path / "bank.npz")
    assert evaluate_human_main(["--templates", str(root), *_models(model_path), "--bank",
                                str(bank), "--out", str(tmp_path / "o"), str(subjects[0])]) == 0
    assert f"simulation bank: {bank}" in capsys.readouterr().out
    rc = evaluate_human_main(["--templates", str(root), *_models(model_path), "--bank",
                              str(tmp_path / "nope.npz"), "--out", str(tmp_path / "p"),
                              str(subjects[0])])
    err = capsys.readouterr().err
    assert rc == 2 and "nope.npz: simulation bank not found" in err


def test_too_few_simulations_for_the_misspecification_test_is_one_line(setup, tmp_path,
                                                                          capsys,
                                                                          synthetic_templates):
    _, _, subjects, _ = setup
    tiny = synthetic_templates(omegas=(0.0, 1.0), n_trials=2, n_episodes=1, top_k=1, seed=1)
    code = evaluate_human_main(["--templates", str(tiny), "--methods", "tm", "--out",
                                str(tmp_path / "o"), str(subjects[0])])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith(f"error: {tiny}: the misspecification test needs more than")


@pytest.mark.slow
def test_timing_gives_every_method_the_rise_duration_and_needs_a_timed_bank(setup, tmp_path,
                                                                           capsys):
    root, model_path, subjects, _ = setup
    args = ["--templates", str(root), "--timing", "--preset", "smoke", "--out", str(tmp_path / "o"),
            str(subjects[0])]  # smoke budgets: this checks what the timing reaches, not accuracy
    assert evaluate_human_main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "field duration: --timing needs a --bank" in err[0]
    plain = SimulationBank.from_dataset(load_dataset(root))
    rng = np.random.default_rng(0)
    timed = SimulationBank(plain.omega, plain.X, plain.group, plain.meta,
                           duration=np.exp(1.2 - plain.omega + rng.normal(0, 0.05, len(plain))))
    bank = timed.save(tmp_path / "timed.npz")
    assert evaluate_human_main([*args[:-1], "--bank", str(bank), "--npe",
                                str(model_path.with_name("npe.pt")), str(subjects[0])]) == 2
    assert "NPE expects 60 points, the bank has 61" in capsys.readouterr().err
    # the trials are timed by the bank's own rule, so a bank with a broken one is refused
    broken = SimulationBank(timed.omega, timed.X, timed.group,
                            {**timed.meta, "rise_window": [0.9, 0.1]}, timed.duration)
    broken_path = broken.save(tmp_path / "broken.npz")
    assert evaluate_human_main([*args[:-1], "--bank", str(broken_path), str(subjects[0])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"error: {broken_path}: SimulationBank: meta field 'rise_window'")
    assert evaluate_human_main([*args[:-1], "--bank", str(bank), str(subjects[0])]) == 0
    out = capsys.readouterr().out
    assert "IRL-TM (path + duration)" in out and "IRL-DANN (path + duration)" in out
    rows = list(csv.DictReader((tmp_path / "o" / "omega_per_trial.csv").open()))
    assert {r["method"] for r in rows} == {"IRL-TM", "IRL-DANN"} and len(rows) == 2 * 3
    assert all(0.0 <= float(r["omega"]) <= 1.0 for r in rows)


def test_timed_trials_use_the_window_they_are_given(tmp_path):
    """With --timing, each trial's appended log-duration is timed by the bank's window."""
    from comtraj import ComTrajectory, rise_duration, write_csv
    from irl.human import HumanResult, _read_trials

    t = np.linspace(0.0, 2.0, 201)
    s = (1 - np.cos(np.pi * t / 2.0)) / 2
    x, y = 0.3 * np.sin(np.pi * s), 0.5 + 0.45 * s
    f = write_csv(tmp_path / "s.csv", [ComTrajectory(t, x, y, subject="s", trial="1")])
    for window in (None, (0.02, 0.95)):
        [trial] = _read_trials([f], 60, "m", 1, 60.0, HumanResult(), print, window)
        assert trial["x"][-1] == pytest.approx(60.0 * np.log(rise_duration(t, x, y,
                                                                           *(window or ()))))
    early = _read_trials([f], 60, "m", 1, 60.0, HumanResult(), print, (0.02, 0.95))[0]["x"][-1]
    plain = _read_trials([f], 60, "m", 1, 60.0, HumanResult(), print, None)[0]["x"][-1]
    assert early > plain + 0.1  # the earlier onset makes a longer rise


def test_a_folder_of_subjects_lists_its_trials_not_its_tables(tmp_path):
    from irl.human import trial_files

    for name in ("truth.csv", "subjects.csv", "b.csv", "a.csv", "notes.txt"):
        (tmp_path / name).write_text("x\n")
    assert [p.name for p in trial_files(tmp_path)] == ["a.csv", "b.csv"]


def test_several_banks_are_pooled(setup, tmp_path, capsys):
    """``--bank A --bank B``: the posteriors and the test see both banks' simulations."""
    root, model_path, subjects, _ = setup
    full = SimulationBank.from_dataset(load_dataset(root))
    half = len(full) // 2
    a = full.take(np.arange(half)).save(tmp_path / "a.npz")
    b = full.take(np.arange(half, len(full))).save(tmp_path / "b.npz")
    args = ["--templates", str(root), *_models(model_path), str(subjects[0])]
    assert evaluate_human_main([*args[:-1], "--bank", str(a), "--bank", str(b), "--out",
                                str(tmp_path / "pooled"), str(subjects[0])]) == 0
    out = capsys.readouterr().out
    assert (f"simulation bank: {len(full)} simulations of {a} ({half}) + {b} "
            f"({len(full) - half})") in out
    assert evaluate_human_main([*args[:-1], "--bank", str(full.save(tmp_path / "f.npz")),
                                "--out", str(tmp_path / "whole"), str(subjects[0])]) == 0
    capsys.readouterr()
    pooled = (tmp_path / "pooled" / "omega_per_trial.csv").read_text()
    whole = (tmp_path / "whole" / "omega_per_trial.csv").read_text()
    assert pooled == whole  # pooling the halves is the whole bank
