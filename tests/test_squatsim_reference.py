"""Template datasets from the reference solver load through comtraj, resume, and say how their
spread was made."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from comtraj import load_dataset
from squatsim.optimal.reference import perturbed_starts, write_optimal_templates
from squatsim.physics.body import REFERENCE_BODY

ROOT = Path(__file__).resolve().parent.parent


def test_perturbed_starts_keep_the_first_one_noise_free_and_are_seeded():
    a = perturbed_starts(REFERENCE_BODY, 4, 0.03, seed=1)
    b = perturbed_starts(REFERENCE_BODY, 4, 0.03, seed=1)
    np.testing.assert_array_equal(a, b)
    assert np.all(a[1:, 3:] == 0) and np.all(np.abs(a[1:, :3] - a[0, :3]) <= 0.03)
    assert not np.array_equal(a, perturbed_starts(REFERENCE_BODY, 4, 0.03, seed=2))


@pytest.mark.slow
def test_optimal_templates_load_and_resume(tmp_path):
    # one omega, two trials: trial 2 starts from a perturbed pose and its chain seed is trial
    # 1's rise; each unit is two solves of 5-16 s (the chain's, the anchor's), so the two omegas
    # of before (0.9, 0.8: five units solved) took 50-110 s on 2 cores
    out = tmp_path / "optimal"
    # the cold anchor at omega 0.9, as a run begun with the main command's committed set would
    # find it on disk (the solution a cold solve gives: 97 steps, return 992.4056; 11 s)
    (out / "anchors").mkdir(parents=True)
    shutil.copy(ROOT / "data" / "templates-optimal-v1" / "anchors" / "anchor_0.900000.npz",
                out / "anchors")
    lines: list[str] = []
    write_optimal_templates(out, (0.9,), trials=2, log=lines.append)
    assert not [line for line in lines if line.startswith("anchor")]  # the anchor on disk
    ds = load_dataset(out)
    assert len(ds.units) == 2 and len(ds.usable_units) == 2
    X, omega, trial = ds.trial_trajectories()
    assert X.shape == (2, ds.n_points) and sorted(set(trial)) == [1, 2]
    assert ds.manifest["config"]["spread"]["how"] == "start pose perturbed"
    assert all(u.success_rate == 1.0 for u in ds.units)
    starts = [u.metadata["start"] for u in sorted(ds.units, key=lambda u: u.trial)]
    assert starts[0] != starts[1]  # trial 2's start is perturbed
    lines.clear()
    write_optimal_templates(out, (0.9,), trials=2, log=lines.append)
    assert lines == []  # every unit was on disk: nothing solved again
    # a lost unit is solved again from the chain a run not stopped would have had (trial 1's
    # rise, read back from disk): the same
    lost = out / "units" / "omega_0.90" / "trial_002"
    before = json.loads((lost / "unit.json").read_text())["metadata"]
    assert before["returns_tried"].keys() == {"chain", "anchor 0.9"}
    shutil.rmtree(lost)
    write_optimal_templates(out, (0.9,), trials=2, log=lines.append)
    after = json.loads((lost / "unit.json").read_text())["metadata"]
    assert [line.split(":")[0] for line in lines] == ["omega 0.90 trial 2"]  # anchors on disk
    assert after["returns_tried"].keys() == {"chain", "anchor 0.9"}  # the chain was restored
    assert after["start_won"] == before["start_won"]
    assert after["predicted_return"] == pytest.approx(before["predicted_return"], abs=1e-6)


@pytest.mark.parametrize("args, message", [
    (["--omegas", "0,2"], "--omegas"),
    (["--trials", "0"], "--trials"),
    (["--start-noise", "1"], "--start-noise"),
])
def test_optimal_templates_option_errors(tmp_path, args, message):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "optimal_templates.py"),
                           "--out", str(tmp_path / "x"), *args],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    last = proc.stderr.strip().splitlines()[-1]  # the one-line error
    assert last.startswith("optimal_templates.py: error:") and message in last
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_optimal_bank_resumes_and_records_path_and_rise_duration(tmp_path):
    from comtraj import load_bank
    from squatsim.optimal.reference import bank_from_solutions, solve_bank

    out = tmp_path / "bank"
    lines: list[str] = []
    solve_bank(out, 2, seed=5, anchors=(0.8,), log=lines.append)  # omegas 0.805 and 0.774
    rises = [line for line in lines if line.startswith("rise")]
    assert len(rises) == 2 and all("success" in line for line in rises)
    assert [line.split(":")[0] for line in lines if line.startswith("anchor")] == [
        "anchor omega 0.8"]
    assert json.loads((out / "config.json").read_text())["starts"].endswith("[0.8]")
    with pytest.raises(ValueError, match="at least one anchor"):
        solve_bank(tmp_path / "none", 2, anchors=())
    assert not (tmp_path / "none").exists()  # refused before anything was written
    lines.clear()
    solve_bank(out, 2, seed=5, anchors=(0.8,), log=lines.append)
    assert lines == []  # both on disk: nothing solved again, no anchor either
    # a lost rise is solved again, from the anchor on disk (as another shard of the bank would)
    assert [p.name for p in (out / "anchors").iterdir()] == ["anchor_0.800000.npz"]
    first = sorted((out / "solutions").glob("*.json"))[0]
    kept = first.read_text()
    first.unlink()
    solve_bank(out, 2, seed=5, anchors=(0.8,), log=lines.append)
    assert [line.split(":")[0] for line in lines] == ["rise 0"]  # no anchor solved again
    again, before = json.loads(first.read_text()), json.loads(kept)
    assert again["predicted_return"] == pytest.approx(before["predicted_return"], abs=1e-6)
    bank = bank_from_solutions(out, rate=100.0, noise=0.002, seed=0)
    assert len(bank) == 2 and bank.X.shape == (2, 60)
    np.testing.assert_allclose(sorted(bank.omega), [0.774, 0.805], atol=1e-3)
    # the optimum rises in about 2 s at these omegas; the 5-95 % rule gives a bit less
    assert np.all((bank.duration > 1.0) & (bank.duration < 2.1))
    bank.save(tmp_path / "b.npz")
    assert load_bank(tmp_path / "b.npz").meta["observation"]["rate_hz"] == 100.0


def _fake_bank(root: Path, returns: dict[int, float], *, task: dict | None = None) -> Path:
    """A bank folder as solve_bank writes it, with a synthetic rise per draw (no solving)."""
    (root / "solutions").mkdir(parents=True)
    config = {"n": max(returns) + 1, "seed": 3, "omega": "uniform on [0, 1]",
              "start_noise_rad": 0.03, "body": {"height": 1.75, "mass": 75.0, "sex": "male"},
              "task": task or {"reward": "cost"}, "optimal": {"reseed": True}, "starts": "x"}
    (root / "config.json").write_text(json.dumps(config))
    t = np.linspace(0.0, 2.0, 201)
    s = (1 - np.cos(np.pi * t / 2.0)) / 2  # 0 -> 1, smooth
    for i, ret in returns.items():
        com = np.column_stack([0.3 * np.sin(np.pi * s) * (1 + 0.1 * i), 0.5 + 0.45 * s])
        rec = {"index": i, "omega": 0.1 * (i + 1), "success": True, "converged": True,
               "predicted_return": ret, "episode_return": ret, "time": t.tolist(),
               "com": com.tolist(), "start": [0.0] * 6}
        (root / "solutions" / f"{i:05d}.json").write_text(json.dumps(rec))
    return root


def test_templates_resumed_with_other_settings_are_refused_before_anything_is_solved(
        tmp_path, run_command):
    from comtraj import write_manifest

    out = tmp_path / "t"
    # the main command's set as if begun in the 1-foot task (its record before the target was
    # written out), resumed with the command that made it
    config = json.loads((ROOT / "data" / "templates-optimal-v1" / "manifest.json").read_text())[
        "config"]
    write_manifest(out, {**config, "task": {"reward": "cost", "effort_power": 2.0,
                                            "height_weight": 0.1}})
    before = (out / "manifest.json").read_text()
    code, stdout, stderr = run_command("optimal", "templates", "--trials", "3", "--start-noise",
                                       "0.03", "--seed", "0", "--out", str(out))  # in process
    assert code == 2 and stdout == ""
    assert stderr.startswith(f"error: {out / 'manifest.json'}: field 'config.task' is ")
    assert "begun with other settings" in stderr and len(stderr.splitlines()) == 1
    assert (out / "manifest.json").read_text() == before
    assert not (out / "solutions").exists() and not list((out / "units").iterdir())


def test_a_bank_resumed_with_other_settings_is_refused_before_anything_is_solved(tmp_path):
    from squatsim.optimal.reference import solve_bank
    from squatsim.physics.task import WELL_POSED_TASK

    root = _fake_bank(tmp_path / "a", {0: 990.0}, task={"reward": "cost", "effort_power": 2.0,
                                                         "height_weight": 0.1})  # a 1-foot bank
    before = sorted(p.name for p in (root / "solutions").iterdir())
    with pytest.raises(ValueError) as err:
        solve_bank(root, 3, seed=3, task=dict(WELL_POSED_TASK))
    assert str(err.value).startswith(f"{root / 'config.json'}: field 'task' is ")
    assert "begun with other settings" in str(err.value)
    assert sorted(p.name for p in (root / "solutions").iterdir()) == before
    assert json.loads((root / "config.json").read_text())["n"] == 1  # not grown either


def test_merge_banks_keeps_the_best_solution_of_each_draw(tmp_path):
    from squatsim.optimal.reference import bank_from_solutions, merge_banks

    a = _fake_bank(tmp_path / "a", {0: 990.0, 1: 991.0, 2: 992.0})
    b = _fake_bank(tmp_path / "b", {0: 990.5, 1: 991.0})  # better on draw 0, a tie on draw 1
    out = merge_banks([a, b], tmp_path / "best")
    kept = {int(f.stem): json.loads(f.read_text()) for f in (out / "solutions").glob("*.json")}
    assert {i: r["predicted_return"] for i, r in kept.items()} == {0: 990.5, 1: 991.0, 2: 992.0}
    assert [kept[i]["merged_from"] for i in range(3)] == [str(b), str(a), str(a)]  # tie: first
    config = json.loads((out / "config.json").read_text())
    assert [m["kept"] for m in config["merged"]] == [2, 1] and config["seed"] == 3
    bank = bank_from_solutions(out, seed=3)
    assert len(bank) == 3 and sorted(bank.group.tolist()) == [0, 1, 2]


def test_merge_banks_refuses_banks_of_other_draws(tmp_path, run_command):
    a = _fake_bank(tmp_path / "a", {0: 990.0})
    b = _fake_bank(tmp_path / "b", {0: 991.0}, task={"reward": "thesis"})
    code, _, stderr = run_command("optimal", "merge", "--banks", str(a), str(b), "--out",
                                  str(tmp_path / "best"))  # in process
    assert code == 2
    assert stderr.strip() == (f"error: {b / 'config.json'}: field 'task' is "
                              f"{{'reward': 'thesis'}}, not {{'reward': 'cost'}} as in {a}: "
                              f"not the same draws")
    assert not (tmp_path / "best").exists()


@pytest.mark.parametrize("name", ["thesis", "well-posed"])
def test_optimal_templates_solve_the_named_task(tmp_path, monkeypatch, name):
    import squatsim.optimal.reference as reference
    from squatsim.physics.task import TASKS, TaskConfig
    from squatsim_cli.optimal import templates

    seen = {}
    monkeypatch.setattr(reference, "write_optimal_templates",
                        lambda out, omegas, **kw: seen.update(kw) or out)
    assert templates(["--omegas", "0.5", "--task", name, "--out", str(tmp_path / "t")]) == 0
    expected = TASKS[name]
    task = TaskConfig(**seen["task"])
    assert (task.reward, task.height_weight, task.effort_power) == (
        expected["reward"], expected["height_weight"], expected["effort_power"])
    assert (seen["config"].support, seen["config"].backward_push) == (
        expected["support"], expected["backward_push"])


def test_optimal_bank_solves_the_given_body_with_its_own_safety_target(tmp_path, monkeypatch):
    import squatsim.optimal.reference as reference
    from squatsim.physics.task import SquatTask, TaskConfig
    from squatsim_cli.optimal import bank

    seen = {}
    monkeypatch.setattr(reference, "solve_bank", lambda out, n, **kw: seen.update(kw))
    assert bank(["--n", "2", "--height", "1.64", "--mass", "58", "--sex", "female",
                 "--safe-com-x", "1.5", "--out", str(tmp_path / "b")]) == 0
    body = seen["body"]
    assert (body.height, body.mass, body.sex) == (1.64, 58.0, "female")
    target = SquatTask(TaskConfig(**seen["task"]), body).safe_com_x
    assert target == pytest.approx(1.5 * body.foot_length, abs=1e-6)
    assert bank(["--n", "2", "--height", "-1", "--out", str(tmp_path / "c")]) == 2


def test_safe_com_x_option_is_in_foot_lengths_and_checked(tmp_path, run_command):
    from squatsim.optimal.options import well_posed_task
    from squatsim.physics.task import WELL_POSED_TASK

    assert well_posed_task(None) == WELL_POSED_TASK
    from squatsim.physics.task import SquatTask, TaskConfig

    target = SquatTask(TaskConfig(**well_posed_task(2.0)), REFERENCE_BODY).safe_com_x
    assert target == pytest.approx(2 * REFERENCE_BODY.foot_length)
    code, _, stderr = run_command("optimal", "bank", "--n", "1", "--safe-com-x", "9", "--out",
                                  str(tmp_path / "b"))  # in process
    assert code == 2
    assert stderr.strip() == ("squatsim optimal bank: error: --safe-com-x: must be in [0, 4] "
                              "foot lengths, got 9.0")
    assert not (tmp_path / "b").exists()
    code, _, stderr = run_command("optimal", "study", "--task", "thesis", "--safe-com-x", "2",
                                  "--out", str(tmp_path / "s"))
    assert code == 2 and "only for the grid study of the well-posed task" in stderr


def test_bank_records_its_rise_window_and_recorded_trials_are_timed_alike(tmp_path):
    from comtraj import ComTrajectory, SimulationBank, rise_duration, write_csv
    from plumbing.files import DatasetError
    from squatsim.optimal.reference import bank_from_solutions

    root = _fake_bank(tmp_path / "a", {0: 990.0, 1: 991.0})
    plain = bank_from_solutions(root, seed=3, noise=0.0)
    early = bank_from_solutions(root, seed=3, noise=0.0, rise_window=(0.02, 0.95))
    assert plain.rise_window == (0.05, 0.95) and early.rise_window == (0.02, 0.95)
    assert np.all(early.duration > plain.duration + 0.01)  # an earlier onset, a longer rise
    early.save(tmp_path / "b.npz")
    from comtraj import load_bank
    assert load_bank(tmp_path / "b.npz").rise_window == (0.02, 0.95)
    assert SimulationBank(plain.omega, plain.X).rise_window == (0.05, 0.95)  # older banks
    with pytest.raises(DatasetError, match="meta field 'rise_window'"):
        _ = SimulationBank(plain.omega, plain.X, meta={"rise_window": [0.9, 0.1]}).rise_window
    with pytest.raises(ValueError, match="rise window"):
        bank_from_solutions(root, rise_window=(0.5, 0.2))
    # a recorded trial of the same rise, timed by the bank's rule
    rec = json.loads((root / "solutions" / "00000.json").read_text())
    t, com = np.array(rec["time"]), np.array(rec["com"])
    csv = tmp_path / "s.csv"
    write_csv(csv, [ComTrajectory(t, com[:, 0], com[:, 1], subject="s", trial="1")])
    trials = SimulationBank.from_csv([csv], {"s": 0.1}, 60, early.rise_window)
    assert trials.rise_window == (0.02, 0.95)
    assert trials.duration[0] == pytest.approx(rise_duration(t, com[:, 0], com[:, 1], 0.02))


@pytest.mark.parametrize("args,message", [
    (["--rise-onset", "0.6"], "--rise-onset must be in (0, 0.5), got 0.6"),
    (["--bank-file", "../x.npz"], "--bank-file must be a file name ending in .npz"),
    (["--observations", "0"], "--observations must be >= 1, got 0"),
])
def test_bank_timing_options_are_checked(tmp_path, args, message, run_command):
    code, _, stderr = run_command("optimal", "bank", "--n", "1", "--out", str(tmp_path / "b"),
                                  *args)  # in process
    assert code == 2 and message in stderr.strip().splitlines()[-1]
    assert not (tmp_path / "b").exists()


def test_bank_of_the_first_n_draws_stays_the_same_when_the_bank_grows(tmp_path):
    from squatsim.optimal.reference import bank_from_solutions

    small = bank_from_solutions(_fake_bank(tmp_path / "a", {0: 990.0, 1: 991.0}), seed=3)
    grown = _fake_bank(tmp_path / "b", {0: 990.0, 1: 991.0, 2: 992.0})
    again = bank_from_solutions(grown, seed=3, n=2)
    assert len(bank_from_solutions(grown, seed=3)) == 3 and len(again) == 2
    np.testing.assert_array_equal(again.X, small.X)  # the same noise draws too
    np.testing.assert_array_equal(again.duration, small.duration)


def test_a_solver_record_without_a_search_is_read_as_the_pattern_searchs():
    """Banks and template sets begun before the parabola search record none: they resume with
    ``search="pattern"`` (the search that made them) and are refused with the new default."""
    from squatsim.optimal.nlp import OptimalConfig
    from squatsim.optimal.reference import _refuse_other_settings

    old = {"optimal": {k: v for k, v in vars(OptimalConfig()).items() if k != "search"}}
    pattern = {"optimal": vars(OptimalConfig(search="pattern"))}
    _refuse_other_settings(Path("config.json"), old, pattern, ("optimal",))
    with pytest.raises(ValueError, match="config.json: field 'optimal' is .*'pattern'"):
        _refuse_other_settings(Path("config.json"), old, {"optimal": vars(OptimalConfig())},
                               ("optimal",))


def test_a_set_recorded_before_the_effort_floor_is_read_as_made_without_one():
    """The committed noisy grid's manifest names no ``effort_floor`` (O13): it is read with
    today's default solver settings, and refused for a solver with a floor."""
    import json
    from dataclasses import replace

    from squatsim.optimal.noisy_reference import ReferenceGrid

    root = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-grid"
    assert "effort_floor" not in json.loads((root / "manifest.json").read_text())["optimal"]
    grid = ReferenceGrid.open(root)
    assert grid.config.effort_floor == 0.0 and len(grid.omegas) == 11
    with pytest.raises(ValueError, match="manifest.json: field 'optimal' is .*begun with other"):
        ReferenceGrid.read(root, body=grid.body, task=grid.task,
                           config=replace(grid.config, effort_floor=0.03),
                           stochastic=grid.stochastic)


def test_a_bank_can_observe_each_rise_several_times_in_rows_of_one_group(tmp_path):
    """``observations=3``: three rows a rise, each with noise of its own, sharing the rise's
    group; one observation is the bank as before."""
    from squatsim.optimal.reference import bank_from_solutions

    root = _fake_bank(tmp_path / "a", {0: 990.0, 1: 991.0})
    one = bank_from_solutions(root, seed=3)
    three = bank_from_solutions(root, seed=3, observations=3)
    assert len(one) == 2 and len(three) == 6
    np.testing.assert_array_equal(three.group, [0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(three.omega, np.repeat(one.omega, 3))
    assert not np.array_equal(three.X[0], three.X[1])  # noise of its own
    np.testing.assert_allclose(three.X[:3].mean(axis=0), one.X[0], atol=0.02)
    assert three.meta["observation"]["per_rise"] == 3
    with pytest.raises(ValueError, match="observations"):
        bank_from_solutions(root, observations=0)


def test_task_and_config_builds_the_named_task_with_its_options():
    from squatsim.optimal.options import TaskOptionError, task_and_config
    from squatsim.physics.task import THESIS_TASK, WELL_POSED_TASK

    task, config = task_and_config()
    assert task == WELL_POSED_TASK and (config.support, config.search) == ("foot", "parabola")
    task, config = task_and_config("thesis", search="pattern", support_margin=0.1,
                                   charge_last_step=True, success_steps=3)
    assert task == {**THESIS_TASK, "charge_last_step": True, "success_steps": 3}
    assert (config.support, config.search, config.support_margin) == ("thesis", "pattern", 0.1)
    task, _ = task_and_config(safe_com_x=1.0)
    assert task["safe_com_x"] == pytest.approx(REFERENCE_BODY.foot_length, abs=1e-6)
    for kwargs, option in ((dict(min_load=1.0), "min_load"), (dict(success_steps=0),
                                                               "success_steps"),
                           (dict(task="thesis", safe_com_x=1.0), "safe_com_x"),
                           (dict(search="grid"), "search")):
        with pytest.raises(TaskOptionError) as err:
            task_and_config(**kwargs)
        assert err.value.option == option
