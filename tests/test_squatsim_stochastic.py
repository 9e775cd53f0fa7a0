"""The reference on the noisy body (squatsim.optimal.stochastic): back-offs tighten the NLP's
limits and the replay keeps them, the tracker holds a standing body at rest, and the backed-off
rise stands up under the v2 body's noise where the deterministic optimum falls."""

import json
from pathlib import Path

import numpy as np
import pytest

from squatsim.optimal.nlp import BackOff, OptimalConfig, OptimalSolver, load_solution
from squatsim.optimal.stochastic import (
    DEFAULT_NOISE,
    StochasticConfig,
    evaluate,
    solve_stochastic,
    wilson_interval,
)
from squatsim.optimal.tracking import (
    closed_loop_rollouts,
    standing_hold,
    tracking_controller,
)
from squatsim.physics.batch import SquatBatch, StartConfig
from squatsim.physics.body import REFERENCE_BODY
from squatsim.physics.task import recorded_task
from squatsim_cli.optimal import stochastic as stochastic_cli

TEMPLATES = Path(__file__).resolve().parents[1] / "data" / "templates-optimal-v1"
WEIGHT = REFERENCE_BODY.mass * 9.81


@pytest.fixture(scope="module")
def rise():
    """The committed deterministic optimum at omega 1 (the noise-free squat) and its task."""
    config = json.loads((TEMPLATES / "manifest.json").read_text())["config"]
    solution = load_solution(TEMPLATES / "solutions" / "omega_1.00_trial_001.npz")
    return solution, recorded_task({**config["task"], "omega": 1.0})


def test_a_backoff_stretches_on_normalised_time_and_refuses_bad_values():
    b = BackOff(np.tile([[1.0, 2.0, 3.0]], (4, 1)) * np.arange(1, 5)[:, None],
                np.zeros((4, 3)), np.zeros((4, 3)), np.array([0.01, 0.02]))
    s = b.at(8)
    assert s.steps == 8 and np.array_equal(s.finish, b.finish)
    assert s.support[0, 2] == pytest.approx(3.0) and s.support[-1, 2] == pytest.approx(12.0)
    assert np.all(np.diff(s.support[:, 0]) >= 0)
    assert b.params().shape == (4 * 3 + 2,)
    with pytest.raises(ValueError, match=r"back-off: torque must be \(4, 3\) finite numbers"):
        BackOff(np.zeros((4, 3)), -np.ones((4, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="back-off: finish must be 2 finite numbers"):
        BackOff(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)), np.array([np.nan, 0]))


def test_a_load_backoff_is_kept_in_the_simulator(rise):
    """Backed off by 350 N of load at every step, the solved rise keeps at least the solver's
    own 20 % of body weight plus 350 N on the feet in every substep of its execution in the
    env's physics; the deterministic optimum does not."""
    solution, task = rise
    config = OptimalConfig()
    extra = 350.0
    support = np.zeros((solution.steps, 3))
    support[:, 2] = extra
    backoff = BackOff(support, np.zeros_like(support), np.zeros_like(support))
    tight = OptimalSolver(REFERENCE_BODY, task, config).solve(1.0, warm_start=solution,
                                                               backoff=backoff)
    assert tight.converged

    def least_load(sol):  # tracked without noise: the rise itself, kept on its path
        runs = closed_loop_rollouts(tracking_controller(sol, task=task), 1.0, 0.0, 1, 0,
                                    task=task)
        assert runs.success[0]
        return float(np.min(runs.support_slack[0, :sol.steps, 2]))

    floor = config.min_load * WEIGHT
    assert least_load(solution) < floor + extra - 50  # 389 N
    assert least_load(tight) >= floor + extra - 5.0
    assert tight.predicted_return < solution.predicted_return  # a tighter limit costs


def test_the_standing_hold_keeps_a_standing_body_at_rest(rise):
    solution, task = rise
    state, action, gain = standing_hold(solution.q[-1], task=task)
    batch = SquatBatch(1, task, StartConfig(noise_scale=0.0), REFERENCE_BODY,
                       **OptimalConfig().env_kwargs())
    batch.sim.set_state(0, state[:3] + 0.01, state[3:])  # nudged
    batch.sim.forward()
    for _ in range(50):
        x = np.hstack([batch.sim.qpos, batch.sim.qvel])[0]
        _, code, _ = batch.step(np.clip(action - gain @ (x - state), -1, 1)[None])
        assert code[0] in (0, 1)  # running or standing: never a fall
    x = np.hstack([batch.sim.qpos, batch.sim.qvel])[0]
    assert np.abs(x[3:]).max() < 0.05 and np.abs(x[:3] - state[:3]).max() < 0.01


def test_wilson_interval_covers_its_rate():
    low, high = wilson_interval(243, 256)
    assert low < 243 / 256 < high and high - low < 0.06
    assert wilson_interval(256, 256)[1] == 1.0


@pytest.mark.slow
def test_the_backed_off_rise_stands_up_where_the_optimum_falls(rise):
    """Under the v2 body's noise the deterministic optimum at omega 1, tracked by the LQR
    with the standing hold, falls in about half the rises; one back-off re-solve (32 rollouts)
    stands up in nearly all, judged on 128 other seeds, and its mean return is higher."""
    solution, task = rise
    plain = evaluate(tracking_controller(solution, task=task), 1.0, episodes=128, task=task)
    sol = solve_stochastic(1.0, task=task, warm_start=solution,
                           stochastic=StochasticConfig(iterations=1, episodes=32))
    judged = evaluate(sol.controller, 1.0, episodes=128, task=task)
    assert plain["success_rate"] <= 0.75
    assert judged["success_rate"] >= 0.95
    assert judged["mean_return"] > plain["mean_return"] + 100
    assert sol.history[0]["success_rate"] <= 0.8 and len(sol.history) == 2


def test_rollouts_stop_recording_when_an_episode_ends(rise):
    solution, task = rise
    runs = closed_loop_rollouts(tracking_controller(solution, task=task), 1.0, 0.01, 6, 0,
                                task=task, motor_noise=DEFAULT_NOISE)
    for i in range(6):
        k = runs.end_step[i]
        assert np.isfinite(runs.com[i, :k + 1]).all() and np.isnan(runs.com[i, k + 1:]).all()
    assert runs.state.shape[1] == runs.com.shape[1] == runs.com_speed.shape[1] + 1


@pytest.mark.slow
def test_the_command_resumes_and_refuses_other_settings(tmp_path, capsys):
    out = tmp_path / "st"
    args = ["--omegas", "1", "--iterations", "0", "--episodes", "4", "--eval-episodes", "4",
            "--out", str(out)]
    assert stochastic_cli(args) == 0
    record = json.loads((out / "omega_1.00" / "record.json").read_text())
    assert record["judged"]["episodes"] == 4 and len(record["iterates"]) == 1
    assert json.loads((out / "manifest.json").read_text())["stochastic"]["motor_noise"] == {
        "signal": 0.02, "floor": 0.005, "lowpass": 0.04}
    mtime = (out / "omega_1.00" / "record.json").stat().st_mtime_ns
    assert stochastic_cli(args) == 0  # resumed: nothing redone
    assert (out / "omega_1.00" / "record.json").stat().st_mtime_ns == mtime
    capsys.readouterr()
    assert stochastic_cli([*args[:-2], "--kappa", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "field 'stochastic'" in err and "manifest.json" in err


@pytest.mark.slow
def test_a_noisy_bank_records_one_noisy_rise_per_draw_and_resumes(tmp_path):
    from squatsim.optimal.noisy_reference import solve_noisy_bank
    from squatsim.optimal.reference import bank_from_solutions

    few = StochasticConfig(iterations=0, episodes=4)
    out = solve_noisy_bank(tmp_path / "bank", 2, seed=3, stochastic=few, log=None)
    records = [json.loads(p.read_text()) for p in sorted((out / "solutions").glob("*.json"))]
    assert [r["index"] for r in records] == [0, 1]
    for r in records:
        assert len(r["com"]) == len(r["time"]) and r["time"][0] == 0.0
        assert 0.0 <= r["omega"] <= 1.0 and len(r["iterates"]) == 1
    stamps = [p.stat().st_mtime_ns for p in sorted((out / "solutions").glob("*.json"))]
    solve_noisy_bank(out, 2, seed=3, stochastic=few, log=None)  # resumed: nothing redone
    assert [p.stat().st_mtime_ns for p in sorted((out / "solutions").glob("*.json"))] == stamps
    if any(r["success"] for r in records):
        bank = bank_from_solutions(out)
        assert len(bank) == sum(r["success"] for r in records)
    with pytest.raises(ValueError, match="field 'stochastic'"):
        solve_noisy_bank(out, 2, seed=3, stochastic=StochasticConfig(iterations=1), log=None)


def test_the_backoff_between_grid_omegas_is_linear_in_omega_and_the_nearest_outside():
    from squatsim.optimal.noisy_reference import interpolated_backoff

    def flat(v: float, steps: int = 4) -> BackOff:
        return BackOff(np.full((steps, 3), v), np.full((steps, 3), 2 * v),
                       np.full((steps, 3), 3 * v), np.array([v, v]))

    grid = [0.2, 0.4, 0.8]
    offs = [flat(1.0), flat(3.0, steps=6), flat(5.0)]
    mid = interpolated_backoff(grid, offs, 0.3, 5)
    assert mid.steps == 5
    assert np.allclose(mid.support, 2.0) and np.allclose(mid.joints, 6.0)
    assert np.allclose(mid.finish, 2.0)
    assert np.allclose(interpolated_backoff(grid, offs, 0.7, 4).torque, 2 * 4.5)
    assert np.allclose(interpolated_backoff(grid, offs, 0.0, 4).support, 1.0)  # below: nearest
    assert np.allclose(interpolated_backoff(grid, offs, 1.0, 4).support, 5.0)  # above: nearest
    assert np.allclose(interpolated_backoff([0.5], [flat(7.0)], 0.1, 3).support, 7.0)


@pytest.mark.slow
def test_a_bank_from_the_committed_grid_solves_each_rise_once_with_its_backoff(tmp_path):
    """Each rise of a bank made from the committed reference grid is one solve with the
    back-off interpolated between the grid's omegas, recorded as such; a grid made with other
    noise settings is refused with the file and field named."""
    from squatsim.optimal.noisy_reference import solve_noisy_bank

    grid = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-grid"
    task = json.loads((grid / "manifest.json").read_text())["task"]
    out = solve_noisy_bank(tmp_path / "bank", 2, seed=5, task=task, reference=grid, log=None)
    config = json.loads((out / "config.json").read_text())
    assert config["reference"]["omegas"] == pytest.approx([i / 10 for i in range(11)])
    records = [json.loads(p.read_text()) for p in sorted((out / "solutions").glob("*.json"))]
    assert len(records) == 2
    for r in records:
        assert [h["backoff"] for h in r["iterates"]] == ["interpolated"]
        assert r["iterates"][0]["converged"] and len(r["com"]) == len(r["time"])
    with pytest.raises(ValueError, match=r"manifest.json: field 'stochastic.kappa'"):
        solve_noisy_bank(tmp_path / "other", 1, seed=5, task=task, reference=grid, log=None,
                         stochastic=StochasticConfig(kappa=2.0))
    # at the endpoints in turn: the draws' omegas, and a resume under the other rule refused
    ends = solve_noisy_bank(tmp_path / "ends", 2, seed=5, task=task, reference=grid, log=None,
                            at=(1.0, 0.0))
    assert [json.loads(p.read_text())["omega"]
            for p in sorted((ends / "solutions").glob("*.json"))] == [1.0, 0.0]
    with pytest.raises(ValueError, match=r"config.json: field 'omega'"):
        solve_noisy_bank(tmp_path / "ends", 2, seed=5, task=task, reference=grid, log=None)


def test_only_the_named_limits_are_backed_off(rise):
    from squatsim.optimal.stochastic import spread_backoff

    solution, task = rise
    controller = tracking_controller(solution, task=task)
    runs = closed_loop_rollouts(controller, 1.0, 0.01, 8, 0, task=task,
                                motor_noise=DEFAULT_NOISE)
    full = spread_backoff(runs, controller, 3.0)
    assert full.support.max() > 0 and full.torque.max() > 0 and full.joints.max() > 0
    some = spread_backoff(runs, controller, 3.0, limits=("support", "finish"))
    assert np.array_equal(some.support, full.support)
    assert np.array_equal(some.finish, full.finish)
    assert not some.torque.any() and not some.joints.any()
    assert StochasticConfig(limits=("finish", "support")).limits == ("support", "finish")
    assert StochasticConfig(limits=("support",)).record()["limits"] == ["support"]
    with pytest.raises(ValueError, match="stochastic: limits must be some of support, torque"):
        StochasticConfig(limits=("support", "heel"))
    with pytest.raises(ValueError, match="stochastic: limits"):
        StochasticConfig(limits=())


def test_a_fixed_resolve_keeps_the_step_count_and_skips_the_search(rise):
    """``resolve="fixed"``: each backed-off re-solve is one solve at the last iterate's step
    count (``solve_at``), never the search; the default searches (``solve``), and
    ``"fail-fast"`` searches with ``fail_fast`` on every backed-off solve."""
    from squatsim.optimal.stochastic import solve_stochastic

    solution, task = rise

    class Solver:  # returns the committed optimum for every solve, and records each call
        def __init__(self):
            self.calls = []

        def solve(self, omega, start=None, warm_start=None, backoff=None, fail_fast=False):
            self.calls.append(("fail-fast" if fail_fast else "search", backoff is not None))
            return solution

        def solve_at(self, steps, omega, warm_start, start=None, backoff=None):
            self.calls.append(("fixed", steps, backoff.steps))
            return solution

    for resolve, kind in (("fixed", "fixed"), ("search", "search"), ("fail-fast", "fail-fast")):
        solver = Solver()
        s = StochasticConfig(iterations=2, episodes=4, resolve=resolve)
        solve_stochastic(1.0, task=task, stochastic=s, solver=solver)
        assert solver.calls[0] == ("search", False)  # the deterministic optimum: a search
        resolves = solver.calls[1:]
        assert resolves and all(c[0] == kind for c in resolves)
        if kind == "fixed":
            assert all(c[1] == c[2] == solution.steps for c in resolves)
    assert "resolve" not in StochasticConfig().record()  # records made before it: unchanged
    assert StochasticConfig.from_record(StochasticConfig(resolve="fixed").record()).resolve == (
        "fixed")
    with pytest.raises(ValueError, match="resolve must be one of search, fail-fast, fixed"):
        StochasticConfig(resolve="none")


def test_kappa_choices_iterate_each_kappa_from_the_same_first_rise(rise):
    """With ``kappa_choices`` the deterministic optimum is solved once and its closed loop
    rolled out once; each kappa's first re-solve is backed off by that kappa times the same
    spread (2x for kappa 2 against 1, where no cap binds), and every iterate's record names
    its kappa. Without choices the records are as before (no kappa)."""
    solution, task = rise

    class Solver:  # the committed optimum for every solve; records each back-off
        def __init__(self):
            self.backoffs = []

        def solve(self, omega, start=None, warm_start=None, backoff=None, fail_fast=False):
            self.backoffs.append(backoff)
            return solution

    solver = Solver()
    s = StochasticConfig(kappa=1.0, kappa_choices=(2.0,), iterations=1, episodes=8)
    sol = solve_stochastic(1.0, task=task, stochastic=s, solver=solver)
    assert solver.backoffs[0] is None and len(solver.backoffs) == 3  # one first solve
    one, two = solver.backoffs[1].torque, solver.backoffs[2].torque
    free = (two > 0) & (two < 0.4)
    assert free.any() and np.allclose(two[free], 2 * one[free])
    assert [h["kappa"] for h in sol.history] == [1.0, 1.0, 2.0, 2.0]
    assert sol.history[0] == {**sol.history[2], "kappa": 1.0}  # the first loop, shared
    kept = max(sol.history, key=lambda h: h["mean_return"])
    assert sol.kappa == kept["kappa"]
    plain = solve_stochastic(1.0, task=task, solver=Solver(),
                             stochastic=StochasticConfig(iterations=0, episodes=4))
    assert "kappa" not in plain.history[0]
    assert "kappa_choices" not in StochasticConfig().record()
    assert StochasticConfig.from_record(s.record()).kappa_choices == (2.0,)
    for bad in ((1.0,), (2.0, 2.0), (11.0,)):
        with pytest.raises(ValueError, match="stochastic: kappa"):
            StochasticConfig(kappa=1.0, kappa_choices=bad)


GRIDS = Path(__file__).resolve().parents[1] / "results"


def test_a_pick_keeps_per_omega_the_set_the_solver_estimates_best(tmp_path, capsys):
    """``--pick-from`` the committed kappa-3 and kappa-4.5 sets: per omega the set whose kept
    iterate has the best Monte-Carlo mean return on the solver's own rollouts (not the
    judgement), its files copied and its kappa recorded; the result opens as a reference grid;
    sets on other settings are refused."""
    from squatsim.optimal.noisy_reference import ReferenceGrid

    three, four = GRIDS / "optimal-stochastic-grid", GRIDS / "optimal-stochastic-kappa45"
    out = tmp_path / "picked"
    assert stochastic_cli(["--pick-from", str(three), str(four), "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stochastic"]["kappa"] == 3.0
    assert manifest["stochastic"]["kappa_choices"] == [4.5]
    for folder in sorted(three.glob("omega_*")):
        rec = json.loads((out / folder.name / "record.json").read_text())
        estimates = {}
        for kappa, grid in (("3.0", three), ("4.5", four)):
            if (grid / folder.name / "record.json").exists():
                its = json.loads((grid / folder.name / "record.json").read_text())["iterates"]
                estimates[kappa] = max(it["mean_return"] for it in its)
        assert rec["picked"]["estimates"] == estimates
        chosen = max(estimates, key=estimates.get)
        assert rec["kappa"] == float(chosen)
        source = three if chosen == "3.0" else four
        assert rec["judged"] == json.loads(
            (source / folder.name / "record.json").read_text())["judged"]
        assert (out / folder.name / "nominal.npz").read_bytes() == (
            source / folder.name / "nominal.npz").read_bytes()
    grid = ReferenceGrid.open(out)
    assert len(grid.omegas) == 11 and grid.stochastic.kappa_choices == (4.5,)
    other = tmp_path / "other"
    other.mkdir()
    m = json.loads((four / "manifest.json").read_text())
    m["stochastic"]["seed"] = 5
    (other / "manifest.json").write_text(json.dumps(m))
    capsys.readouterr()
    assert stochastic_cli(["--pick-from", str(three), str(other), "--out",
                           str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "field 'stochastic.seed'" in err
    assert str(other / "manifest.json") in err


def test_the_first_guess_from_the_push_is_near_the_references_step_counts(capsys):
    """``push_lean_steps`` (``--initial-steps auto``): the step count of a rise balanced against
    the push grows with the push's gain and lies within 7 steps of the committed noisy
    references' at their middle omega (gains 10, 20, 30), where the fixed guess of 90 is 48
    steps off at gain 10; a bad ``--initial-steps`` is one line naming the flag."""
    from squatsim.optimal.nlp import push_lean_steps

    for name, gain in (("optimal-stochastic-gain10", 10), ("optimal-stochastic-gain20", 20),
                       ("optimal-stochastic-grid", 30)):
        record = json.loads((GRIDS / name / "omega_0.50" / "record.json").read_text())
        assert abs(push_lean_steps(perturbation_gain=gain) - record["steps"]) <= 7, name
    guesses = [push_lean_steps(perturbation_gain=g) for g in (0, 10, 20, 30)]
    assert guesses == sorted(guesses) and guesses[0] >= 10
    for bad in ("5", "soon"):
        with pytest.raises(SystemExit):
            stochastic_cli(["--initial-steps", bad, "--out", "unused"])
        err = capsys.readouterr().err.strip().splitlines()
        assert "--initial-steps: a number in [10, 1000] or 'auto'" in err[-1]


def test_bad_kappa_choices_and_a_pick_with_solve_options_are_one_line_naming_the_flag(capsys):
    for bad, says in ((["--kappa-choices", "11"], "--kappa-choices: values must lie in [0, 10]"),
                      (["--kappa-choices", "3"], "kappa_choices must differ from kappa"),
                      (["--pick-from", "a", "b", "--omegas", "0.5"],
                       "--pick-from solves nothing, so --omegas would be ignored"),
                      (["--pick-from", "a", "b", "--effort-floor", "0.03"],
                       "so --effort-floor would be ignored"),
                      (["--effort-floor", "0.5"],
                       "--effort-floor: optimal: effort_floor must be a number in [0, 0.1]")):
        with pytest.raises(SystemExit):
            stochastic_cli([*bad, "--out", "unused"])
        assert says in capsys.readouterr().err.strip().splitlines()[-1]


def test_the_back_off_iteration_settles_when_the_closed_loop_no_longer_changes():
    """Two iterates on the same 64 seeded rollouts with the same success share and mean return
    (to 0.1) are a fixed point, falls or none (omega 0's floored iterates: 62 of 64 stood up,
    931.98 then 931.92); a changed share or a moved mean is not."""
    from squatsim.optimal.stochastic import _settled

    def it(success, mean):
        return {"success_rate": success, "mean_return": mean}

    assert _settled([it(62 / 64, 931.98), it(62 / 64, 931.92)])
    assert _settled([it(1.0, 995.73), it(1.0, 995.73)])
    assert not _settled([it(62 / 64, 931.98), it(63 / 64, 931.98)])
    assert not _settled([it(62 / 64, 931.98), it(62 / 64, 932.2)])
