"""Banks of a subject's own body: the subjects table, the cache by body and ``squatsim irl human
--subjects`` (the solver is replaced by a stand-in that writes rises, so these take seconds)."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from comtraj import ComTrajectory, load_bank, write_csv
from squatsim.studies import body_banks
from squatsim.studies.body_banks import (
    BankSpec,
    SubjectBody,
    SubjectsTableError,
    bank_config,
    bank_key,
    body_bank,
    cached_bank,
    group_by_body,
    read_subjects,
)

REPO = Path(__file__).resolve().parents[1]
HEADER = "subject,height_m,mass_kg,sex\n"
TABLE = HEADER + "a,1.68,64,male\nb,1.64,58.5,Female\n"


def _table(tmp_path, text=TABLE, name="subjects.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_subjects_table_gives_each_subject_a_body(tmp_path):
    subjects = read_subjects(_table(tmp_path, TABLE.replace("subject,", "note,subject,", 1)
                                    .replace("\na,", "\nx,a,").replace("\nb,", "\ny,b,")))
    assert subjects == {"a": SubjectBody("a", 1.68, 64.0, "male"),
                        "b": SubjectBody("b", 1.64, 58.5, "female")}
    body = subjects["b"].body()
    assert (body.height, body.mass, body.sex) == (1.64, 58.5, "female")


@pytest.mark.parametrize("text, message", [
    ("subject,height_m,sex\na,1.7,male\n", "missing column(s) mass_kg"),
    (HEADER + "a,tall,64,male\n", "row 2: field height_m: not a number: 'tall'"),
    (HEADER + "a,170,64,male\n", "row 2: field height_m: 170 m is outside [1, 2.3] m"),
    (HEADER + "a,1.7,-3,male\n", "row 2: field mass_kg: -3 kg is outside"),
    (HEADER + "a,1.7,64,male\nb,1.7,64,x\n", "row 3: field sex: unknown sex 'x'"),
    (HEADER + "a,1.7,64,male\na,1.8,64,male\n", "row 3: field subject: 'a' appears twice"),
    (HEADER + ",1.7,64,male\n", "row 2: field subject: empty"),
    (HEADER, "no subjects"),
])
def test_bad_subjects_table_is_one_line_naming_file_and_field(tmp_path, text, message):
    path = _table(tmp_path, text)
    with pytest.raises(SubjectsTableError) as err:
        read_subjects(path)
    assert str(err.value).startswith(f"{path}: ") and message in str(err.value)
    assert "\n" not in str(err.value)


def test_cache_key_is_the_body_and_the_bank_settings():
    a = SubjectBody("a", 1.68, 64.0, "male")
    same_body = SubjectBody("someone else", 1.68, 64.0, "male")
    assert bank_key(bank_config(a)) == bank_key(bank_config(same_body))
    others = [SubjectBody("a", 1.69, 64.0, "male"), SubjectBody("a", 1.68, 65.0, "male"),
              SubjectBody("a", 1.68, 64.0, "female")]
    keys = {bank_key(bank_config(b)) for b in [a, *others]}
    assert len(keys) == 4
    assert bank_key(bank_config(a, BankSpec(n=2))) != bank_key(bank_config(a))
    assert bank_key(bank_config(a, BankSpec(observations=1))) != bank_key(bank_config(a))
    assert bank_key(bank_config(a, BankSpec(seed=2))) != bank_key(bank_config(a))
    assert bank_key(bank_config(a, BankSpec(solver=body_banks.OptimalConfig(
        search="pattern")))) != bank_key(bank_config(a))


def test_cache_key_changes_with_the_code_that_makes_a_bank(monkeypatch):
    a = SubjectBody("a", 1.75, 75.0, "male")
    before = bank_key(bank_config(a))
    assert bank_config(a)["code"] == body_banks.code_digest()
    real = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda p: real(p) + (
        b"# changed" if p.name == "nlp.py" else b""))
    assert bank_key(bank_config(a)) != before


def _rise(omega):
    t = np.linspace(0.0, 1.4 + 0.3 * omega, 141)
    s = (1 - np.cos(np.pi * t / t[-1])) / 2
    return t, np.c_[(0.2 + 0.1 * omega) * np.sin(np.pi * s), 0.5 + 0.45 * s]


def fake_solve(calls):
    """A stand-in for ``solve_bank``: the records it writes, without solving anything."""
    def solve(out, n, *, seed, body, config, log, **_):
        calls.append((body.height, body.mass, body.sex, n))
        (out / "solutions").mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps({"n": n, "seed": seed}))
        for i in range(n):
            omega = (i + 0.5) / n
            t, com = _rise(omega)
            (out / "solutions" / f"{i:05d}.json").write_text(json.dumps(
                {"index": i, "omega": omega, "success": True, "time": t.tolist(),
                 "com": com.tolist()}))
        return out
    return solve


def test_second_call_reads_the_cached_bank_instead_of_solving(tmp_path):
    calls, logged = [], []
    spec = BankSpec(n=2, observations=2)
    a = SubjectBody("a", 1.68, 64.0, "male")
    assert cached_bank(a, spec, tmp_path) is None
    path = body_bank(a, spec, tmp_path, log=logged.append, solve=fake_solve(calls))
    assert calls == [(1.68, 64.0, "male", 2)] and path == cached_bank(a, spec, tmp_path)
    bank = load_bank(path)
    assert len(bank) == 4 and bank.duration is not None and sorted(set(bank.group)) == [0, 1]
    record = json.loads((path.parent / "body-bank.json").read_text())
    assert record["key"] == path.parent.name == bank_key(bank_config(a, spec))
    assert record["config"] == bank_config(a, spec)
    assert "building 2 optimal rises" in logged[0]
    again = body_bank(SubjectBody("a twin", 1.68, 64.0, "male"), spec, tmp_path,
                      log=logged.append, solve=fake_solve(calls))
    assert again == path and len(calls) == 1 and "reusing" in logged[-1]
    other = body_bank(SubjectBody("b", 1.64, 58.0, "female"), spec, tmp_path, log=logged.append,
                      solve=fake_solve(calls))
    assert other != path and len(calls) == 2


def test_the_experiment_s_push_gain_and_noise_are_part_of_the_key_and_choose_the_solver(
        tmp_path):
    from dataclasses import replace

    from squatsim.physics.noise import MotorNoise

    a = SubjectBody("a", 1.68, 64.0, "male")
    noise = MotorNoise(0.02, 0.005, 0.04)
    weak = BankSpec(n=2, solver=replace(BankSpec().solver, perturbation_gain=10.0))
    noisy = BankSpec(n=2, motor_noise=noise)
    keys = {bank_key(bank_config(a, s)) for s in (BankSpec(n=2), weak, noisy)}
    assert len(keys) == 3
    assert bank_config(a, weak)["experiment"] == {"perturbation_gain": 10.0,
                                                  "motor_noise": None}
    assert bank_config(a, noisy)["experiment"]["motor_noise"] == noise.record()
    seen = {}

    def solve(out, n, **kwargs):
        seen.update(kwargs)
        return fake_solve([])(out, n, **kwargs)

    body_bank(a, noisy, tmp_path, log=lambda m: None, solve=solve)
    assert seen["stochastic"].motor_noise == noise and "start_noise" not in seen
    assert seen["config"].perturbation_gain == 30.0
    seen.clear()
    body_bank(a, weak, tmp_path, log=lambda m: None, solve=solve)
    assert seen["config"].perturbation_gain == 10.0 and "stochastic" not in seen
    assert seen["start_noise"] == weak.start_noise


def test_human_with_the_experiment_s_settings_builds_a_reference_body_bank(tmp_path,
                                                                          monkeypatch, capsys):
    import irl.evaluate
    from squatsim.physics.body import REFERENCE_BODY
    from squatsim_cli import main

    built, evaluated = [], {}

    def fake_bank(body, spec, cache, *, log=print, **runner):
        built.append((body, spec))
        return tmp_path / "bank.npz"

    monkeypatch.setattr(body_banks, "body_bank", fake_bank)
    monkeypatch.setattr(irl.evaluate, "evaluate_human_groups",
                        lambda groups, templates, out, **kw: evaluated.update(groups=groups) or 0)
    f = _subject_csv(tmp_path, "a.csv", ["a"])
    out = tmp_path / "o"
    opts = ["irl", "human", str(f), "--templates", "T", "--out", str(out), "--methods", "tm"]
    assert main([*opts, "--perturbation-gain", "10", "--motor-noise", "0.02",
                 "--motor-noise-floor", "0.005"]) == 0
    (body, spec), = built
    assert body == REFERENCE_BODY and spec.solver.perturbation_gain == 10.0
    assert spec.motor_noise.record() == {"signal": 0.02, "floor": 0.005, "lowpass": 0.04}
    assert evaluated["groups"] == [("reference-body", [f], tmp_path / "bank.npz")]
    record = json.loads((out / "experiment.json").read_text())
    assert record["perturbation_gain"] == 10.0 and record["motor_noise"]["signal"] == 0.02
    assert record["banks"] == {"reference-body": str(tmp_path / "bank.npz")}
    with pytest.raises(SystemExit):
        main([*opts, "--perturbation-gain", "10", "--bank", "b.npz"])
    assert "--bank: give either a bank or the experiment's" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*opts, "--motor-noise", "-1"])
    assert "--motor-noise" in capsys.readouterr().err


def _subject_csv(tmp_path, name, subjects):
    trajs = []
    for s in subjects:
        t, com = _rise(0.5)
        trajs.append(ComTrajectory(t, com[:, 0], com[:, 1], subject=s, trial="1"))
    return write_csv(tmp_path / name, trajs)


def test_files_are_grouped_by_body_and_bad_files_are_reported_alone(tmp_path):
    table = _table(tmp_path, TABLE + "c,1.68,64,male\n")
    subjects = read_subjects(table)
    fa = _subject_csv(tmp_path, "a.csv", ["a"])
    fb = _subject_csv(tmp_path, "b.csv", ["b"])
    fc = _subject_csv(tmp_path, "c.csv", ["c"])  # the same body as a
    stranger = _subject_csv(tmp_path, "z.csv", ["z"])
    mixed = _subject_csv(tmp_path, "ab.csv", ["a", "b"])
    broken = tmp_path / "broken.csv"
    broken.write_text("time,com_x\n0,0\n")
    groups, errors = group_by_body([fa, stranger, fb, broken, fc, mixed], subjects, table=table)
    assert [([s.subject for s in who], files) for who, files in groups] == [
        (["a", "c"], [fa, fc]), (["b"], [fb])]
    assert len(errors) == 3
    assert errors[0] == f"{stranger}: field subject: 'z' not in the subjects table {table}"
    assert errors[1].startswith(f"{broken}: ")
    assert errors[2].startswith(f"{mixed}: field subject: subjects a, b have different bodies")


def test_human_with_subjects_builds_a_bank_per_body_and_evaluates_each(tmp_path, monkeypatch,
                                                                       capsys):
    import irl.evaluate
    from squatsim_cli import main

    built, evaluated = [], {}

    def fake_bank(body, spec, cache, *, log=print, **runner):
        built.append((body.subject, spec.n, spec.observations, cache))
        return tmp_path / f"{body.subject}.npz"

    def fake_groups(groups, templates, out, **kwargs):
        evaluated.update(groups=groups, templates=templates, out=out, **kwargs)
        return 1 if kwargs["failed"] else 0

    monkeypatch.setattr(body_banks, "body_bank", fake_bank)
    monkeypatch.setattr(irl.evaluate, "evaluate_human_groups", fake_groups)
    table = _table(tmp_path)
    fa, fb = _subject_csv(tmp_path, "a.csv", ["a"]), _subject_csv(tmp_path, "b.csv", ["b"])
    stranger = _subject_csv(tmp_path, "z.csv", ["z"])
    opts = ["--templates", "T", "--out", str(tmp_path / "o"), "--bank-cache",
            str(tmp_path / "cache"), "--bank-size", "2", "--methods", "tm"]
    args = ["irl", "human", str(fa), str(fb), *opts, "--subjects", str(table)]
    assert main(args) == 0
    assert built == [("a", 2, 10, tmp_path / "cache"), ("b", 2, 10, tmp_path / "cache")]
    assert evaluated["groups"] == [("a", [fa], tmp_path / "a.npz"),
                                   ("b", [fb], tmp_path / "b.npz")]
    assert evaluated["methods"] == ["tm"] and evaluated["failed"] == []
    assert main(["irl", "human", str(fa), str(stranger), str(fb), *opts, "--subjects",
                 str(table)]) == 1  # the other files are still evaluated
    assert len(evaluated["groups"]) == 2 and "'z' not in the subjects table" in (
        capsys.readouterr().err)
    bad = _table(tmp_path, "subject,height_m,mass_kg\na,1.7,60\n", "bad.csv")
    assert main([*args[:-1], str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {bad}: missing column(s) sex (a subjects table needs subject, "
                   f"height_m, mass_kg, sex)"]
    with pytest.raises(SystemExit):
        main([*args, "--bank", "x.npz"])
    assert "--bank does not apply with --subjects" in capsys.readouterr().err


def test_human_without_subjects_is_the_old_command(tmp_path, monkeypatch):
    import irl.evaluate
    from squatsim_cli import main

    seen = {}
    monkeypatch.setattr(irl.evaluate, "evaluate_human", lambda **kw: seen.update(kw) or 0)
    assert main(["irl", "human", "f.csv", "--templates", "T", "--out", "o", "--timing",
                 "--bank", "b.npz"]) == 0
    assert seen == dict(files=[Path("f.csv")], templates=Path("T"), out=Path("o"), model=None,
                        methods=["tm", "dann"], units="m", forward_sign=1, truth=None,
                        augment=100, preset_name="quick", seed=0, bank=[Path("b.npz")], npe=None,
                        alpha=0.01, timing=True)


def test_groups_are_evaluated_on_their_own_banks_and_summarised_together(tmp_path,
                                                                         monkeypatch):
    import irl.evaluate
    import irl.human

    calls = []

    def fake_evaluate(files, templates, out, *, bank_path, timing, truth, **kw):
        calls.append((files, bank_path, timing, out))
        res = irl.human.HumanResult()
        s = Path(files[0]).stem
        res.per_trial = [{"subject": s, "trial": "1", "file": str(files[0]), "method": "IRL-TM",
                          "omega": 0.5}]
        res.per_subject = [{"subject": s, "n_trials": 1, "method": "IRL-TM", "omega_mean": 0.5,
                            "omega_std": 0.0, "n_flagged": 0, "posterior_mean": 0.5,
                            "ci90_low": 0.4, "ci90_high": 0.6, "omega_true": truth[s]}]
        return res

    monkeypatch.setattr(irl.human, "evaluate_subjects", fake_evaluate)
    truth = tmp_path / "truth.csv"
    truth.write_text("subject,omega\na,0.4\nb,0.7\n")
    rc = irl.evaluate.evaluate_human_groups(
        [("a", [Path("a.csv")], Path("a.npz")), ("b", [Path("b.csv")], Path("b.npz"))],
        Path("T"), tmp_path / "o", methods=["tm"], truth=truth)
    assert rc == 0
    assert [(c[1], c[2], c[3]) for c in calls] == [(Path("a.npz"), True, tmp_path / "o" / "a"),
                                                   (Path("b.npz"), True, tmp_path / "o" / "b")]
    rows = list(csv.DictReader((tmp_path / "o" / "omega_estimates.csv").open()))
    assert [(r["subject"], r["omega_true"]) for r in rows] == [("a", "0.400000"),
                                                               ("b", "0.700000")]
    assert "| a | 1 | 0 | 0.50 ± 0.00 | 0.50 [0.40, 0.60] | 0.40 |" in (
        tmp_path / "o" / "omega_table.md").read_text()
