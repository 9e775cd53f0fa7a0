"""The reference optimal-control solver: its solution is the env's own, and it is optimal for
its own objective among its neighbours."""

import numpy as np
import pytest

from squatsim.optimal.nlp import OptimalConfig, OptimalSolver, _problem, replay, start_state
from squatsim.physics import dynamics
from squatsim.physics.body import REFERENCE_BODY
from squatsim.physics.task import WELL_POSED_PHYSICS, WELL_POSED_TASK, TaskConfig

TASK = TaskConfig(**WELL_POSED_TASK)
CONFIG = OptimalConfig(**WELL_POSED_PHYSICS)


@pytest.fixture(scope="module")
def solution():
    """Solved once (its tests share an xdist_group, so one worker solves it)."""
    return OptimalSolver(task=TASK, config=CONFIG).solve(0.5)


@pytest.mark.xdist_group("optimal-solution")
@pytest.mark.slow
def test_the_replay_in_the_simulator_earns_the_solvers_return(solution):
    assert solution.converged
    rep = replay(solution, task=TaskConfig(omega=0.5, **WELL_POSED_TASK), config=CONFIG)
    assert rep.success and rep.termination_reason == "success"
    assert rep.episode_return == pytest.approx(solution.predicted_return, abs=0.05)
    assert len(rep.time) - 1 == solution.steps  # it stands up on the solution's last step


@pytest.mark.xdist_group("optimal-solution")
@pytest.mark.slow
def test_open_loop_torques_reproduce_the_solution_until_instability_grows(solution):
    """The transcription is the simulator's integration: open loop, the first second of the
    rise matches the solution to rounding error amplified by the body's instability."""
    rep = replay(solution, task=TaskConfig(omega=0.5, **WELL_POSED_TASK), config=CONFIG,
                 kp=0.0, kd=0.0)
    terms = dynamics.chain_terms(REFERENCE_BODY, solution.q.T, solution.qd.T, 30.0,
                                 backward_only=True)
    com = np.array(terms.com).T
    np.testing.assert_allclose(rep.com[:40], com[:40], atol=1e-6)


@pytest.mark.xdist_group("optimal-solution")
@pytest.mark.slow
def test_neighbouring_step_counts_and_a_cold_start_do_not_beat_the_solution(solution):
    x0 = start_state()
    for k in (solution.steps - 1, solution.steps + 1):
        nlp = _problem(REFERENCE_BODY, TaskConfig(**WELL_POSED_TASK, omega=0.5), CONFIG, k)
        other = nlp.run(nlp.resample(solution, x0), 0.5, x0)
        assert not (other.converged and other.predicted_return > solution.predicted_return
                    + 1e-6)
    nlp = _problem(REFERENCE_BODY, TaskConfig(**WELL_POSED_TASK, omega=0.5), CONFIG,
                   solution.steps)
    cold = nlp.run(nlp.initial_guess(x0), 0.5, x0)
    assert cold.predicted_return <= solution.predicted_return + 1e-3


@pytest.mark.xdist_group("optimal-solution")
@pytest.mark.slow
def test_the_solution_respects_the_foot_and_the_joint_ranges(solution):
    body = REFERENCE_BODY
    tau = solution.action * np.array(body.torque_limits)
    q, qd = solution.q[:-1], solution.qd[:-1]
    qdd = dynamics.accelerations(body, q, qd, tau, 30.0, backward_only=True)
    terms = dynamics.chain_terms(body, q.T, qd.T, 30.0, backward_only=True)
    fz = dynamics.vertical_reaction(terms, body, qdd.T)
    cop = -tau[:, 0] / fz
    assert np.all(fz > 0)
    assert np.all(cop >= body.heel_x - 1e-6) and np.all(cop <= body.toe_x + 1e-6)
    ranges = np.array(body.joint_ranges)
    assert np.all(solution.q >= ranges[:, 0]) and np.all(solution.q <= ranges[:, 1])


@pytest.mark.xdist_group("optimal-solution")
@pytest.mark.slow
def test_capping_the_lean_is_obeyed_and_costs_return(solution):
    """The what-if lean cap binds: the capped optimum stays behind it and earns less."""
    capped = OptimalSolver(task=TASK, config=OptimalConfig(**WELL_POSED_PHYSICS, max_com_x=0.3))
    sol = capped.solve(0.5, warm_start=solution)
    terms = dynamics.chain_terms(REFERENCE_BODY, sol.q.T, sol.qd.T, 30.0, backward_only=True)
    free_terms = dynamics.chain_terms(REFERENCE_BODY, solution.q.T, solution.qd.T, 30.0,
                                      backward_only=True)
    assert sol.converged and np.max(terms.com[0][1:]) <= 0.3 + 1e-6
    assert np.max(free_terms.com[0]) > 0.35  # the free optimum leans further
    assert sol.predicted_return < solution.predicted_return


def test_bad_omega_and_start_are_refused():
    solver = OptimalSolver(task=TASK, config=CONFIG)
    with pytest.raises(ValueError, match="omega"):
        solver.solve(1.5)
    with pytest.raises(ValueError, match="start"):
        solver.solve(0.5, start=np.zeros(4))
    with pytest.raises(ValueError, match="support"):
        OptimalConfig(support="glue")


def test_the_step_count_search_reseeds_a_step_count_from_a_better_solution(monkeypatch):
    """At one step count a seed from another omega can land on a worse local optimum than a
    seed from the next step count's solution: each new best seeds its neighbours again, so the
    search walks on to the best step count (97 here) instead of stopping next to the bad one
    (a search that tries each step count once stops at 100)."""
    from squatsim.optimal.nlp import OptimalSolution

    def fake(k, ret):
        return OptimalSolution(omega=0.5, q=np.zeros((k + 1, 3)), qd=np.zeros((k + 1, 3)),
                               action=np.zeros((k, 3)), predicted_return=ret, converged=True,
                               status="fake", iterations=0, solve_seconds=0.0, raw=np.zeros(1))

    foreign = fake(99, 0.0)  # the solution of another omega, the search's first seed

    def solve_steps(self, k, omega, x0, seed, backoff=None):
        if seed is foreign:  # a worse local optimum
            return fake(k, 989.85 - 0.01 * abs(k - 101))
        return fake(k, 989.89 - 0.001 * (k - 97) ** 2)

    monkeypatch.setattr(OptimalSolver, "_solve_steps", solve_steps)
    sol = OptimalSolver(task=TASK, config=CONFIG).solve(0.5, warm_start=foreign)
    assert sol.steps == 97 and sol.predicted_return == pytest.approx(989.89)


def test_a_fail_fast_solve_stops_when_its_first_step_count_fails(monkeypatch):
    """``fail_fast=True``: a first step count that does not converge ends the solve there (its
    caller has a fallback); without it the search goes on to the counts that converge."""
    from squatsim.optimal.nlp import OptimalSolution

    def fake(k, converged):
        return OptimalSolution(omega=0.5, q=np.zeros((k + 1, 3)), qd=np.zeros((k + 1, 3)),
                               action=np.zeros((k, 3)), predicted_return=989.0 - abs(k - 95),
                               converged=converged, status="fake", iterations=0,
                               solve_seconds=0.0, raw=np.zeros(1))

    seed = fake(99, True)
    tried = []

    def solve_steps(self, k, omega, x0, seed, backoff=None):
        tried.append(k)
        return fake(k, converged=k != 99)  # the seed's own count fails

    monkeypatch.setattr(OptimalSolver, "_solve_steps", solve_steps)
    quick = OptimalSolver(task=TASK, config=CONFIG).solve(0.5, warm_start=seed, fail_fast=True)
    assert tried == [99] and not quick.converged
    tried.clear()
    full = OptimalSolver(task=TASK, config=CONFIG).solve(0.5, warm_start=seed)
    assert full.converged and len(tried) > 1


def test_the_anchored_solver_keeps_the_better_start_and_solves_each_anchor_once(monkeypatch):
    from squatsim.optimal.nlp import AnchoredSolver, OptimalSolution

    calls = []

    def solve(self, omega, start=None, warm_start=None):
        seed = warm_start or self.last
        calls.append((omega, None if seed is None else seed.omega))
        # the anchor at 0.3 leads to better optima than the chain, the one at 0.7 to worse
        if seed is None:
            ret = 900.0  # an anchor's cold solve
        elif seed.status == "anchor":
            ret = {0.3: 990.0, 0.7: 980.0}[seed.omega]
        else:
            ret = 985.0  # the chain
        sol = OptimalSolution(omega=omega, q=np.zeros((3, 3)), qd=np.zeros((3, 3)),
                              action=np.zeros((2, 3)), predicted_return=ret, converged=True,
                              status="anchor" if seed is None else "solved", iterations=0,
                              solve_seconds=0.0, raw=np.zeros(1))
        self.last = sol
        return sol

    monkeypatch.setattr(OptimalSolver, "solve", solve)
    solver = AnchoredSolver(task=TASK, config=CONFIG, anchors=(0.3, 0.7))
    first = solver.solve(0.25)  # no chain yet: the anchor alone
    assert first.predicted_return == 990.0 and solver.last_won == "anchor 0.3"
    second = solver.solve(0.75)  # the chain (985) beats the anchor at 0.7 (980)
    assert second.predicted_return == 985.0 and solver.last_won == "chain"
    assert solver.last_tries == {"chain": 985.0, "anchor 0.7": 980.0}
    solver.solve(0.35)
    assert [c for c in calls if c[1] is None] == [(0.3, None), (0.7, None)]  # each anchor once
    with pytest.raises(ValueError, match="anchor"):
        AnchoredSolver(task=TASK, config=CONFIG, anchors=())


def test_the_pattern_search_without_reseeding_tries_each_step_count_once(monkeypatch):
    """``search="pattern", reseed=False`` is the search before O2's re-seeding: on the landscape
    above it stops at 100 steps."""
    from squatsim.optimal.nlp import OptimalSolution

    def fake(k, ret):
        return OptimalSolution(omega=0.5, q=np.zeros((k + 1, 3)), qd=np.zeros((k + 1, 3)),
                               action=np.zeros((k, 3)), predicted_return=ret, converged=True,
                               status="fake", iterations=0, solve_seconds=0.0, raw=np.zeros(1))

    foreign = fake(99, 0.0)
    tried = []

    def solve_steps(self, k, omega, x0, seed, backoff=None):
        tried.append(k)
        if seed is foreign:
            return fake(k, 989.85 - 0.01 * abs(k - 101))
        return fake(k, 989.89 - 0.001 * (k - 97) ** 2)

    monkeypatch.setattr(OptimalSolver, "_solve_steps", solve_steps)
    plain = OptimalConfig(**WELL_POSED_PHYSICS, search="pattern", reseed=False)
    sol = OptimalSolver(task=TASK, config=plain).solve(0.5, warm_start=foreign)
    assert sol.steps == 100 and len(tried) == len(set(tried))


@pytest.mark.parametrize("start", [90, 60, 130])
def test_the_parabola_search_finds_the_best_step_count_in_fewer_solves(monkeypatch, start):
    """From a cold start the parabola through a bracket of step counts lands next to the best
    one (97 here, on a smooth landscape with a kink-free top); the pattern search gets there
    too, with more solves."""
    from squatsim.optimal.nlp import OptimalSolution

    def fake(k):
        ret = 989.89 - 0.001 * (k - 97) ** 2 - 1e-6 * (k - 97) ** 3
        return OptimalSolution(omega=0.5, q=np.zeros((k + 1, 3)), qd=np.zeros((k + 1, 3)),
                               action=np.zeros((k, 3)), predicted_return=ret, converged=True,
                               status="fake", iterations=0, solve_seconds=0.0, raw=np.zeros(1))

    counts = {}
    for search in ("parabola", "pattern"):
        tried = []

        def solve_steps(self, k, omega, x0, seed, backoff=None, tried=tried):
            tried.append(k)
            return fake(k)

        monkeypatch.setattr(OptimalSolver, "_solve_steps", solve_steps)
        config = OptimalConfig(**WELL_POSED_PHYSICS, search=search, initial_steps=start)
        sol = OptimalSolver(task=TASK, config=config).solve(0.5)
        assert sol.steps == 97, search
        counts[search] = len(tried)
    assert counts["parabola"] < counts["pattern"]
    with pytest.raises(ValueError, match="search"):
        OptimalConfig(search="golden")


def test_the_parabola_leaves_out_a_probe_that_did_not_converge(monkeypatch):
    """Below 72 steps the solves fail (as a far probe from a poor seed does): the parabola is
    not drawn through a failed probe's return (at 70), so the search does not jump to its
    vertex (82 here) and walks from 78 down to the best step count, 73."""
    from squatsim.optimal.nlp import OptimalSolution

    tried = []

    def solve_steps(self, k, omega, x0, seed, backoff=None):
        tried.append(k)
        ok = k >= 72
        return OptimalSolution(omega=0.5, q=np.zeros((k + 1, 3)), qd=np.zeros((k + 1, 3)),
                               action=np.zeros((k, 3)),
                               predicted_return=989.89 - 0.001 * (k - 73) ** 2 if ok else -2772.0,
                               converged=ok, status="fake", iterations=0, solve_seconds=0.0,
                               raw=np.zeros(1))

    monkeypatch.setattr(OptimalSolver, "_solve_steps", solve_steps)
    sol = OptimalSolver(task=TASK, config=CONFIG).solve(0.5)
    assert tried[:4] == [90, 86, 78, 70]
    assert sol.steps == 73 and 82 not in tried


def test_the_grid_is_solved_from_the_middle_out_with_each_step_count_predicted(monkeypatch):
    """The optimum's step count moves smoothly with omega (70 + 30 omega here): after the
    middle omega and its first neighbour, each solve starts at the step count the line through
    its two nearest solved omegas predicts, and needs just that one and its two neighbours."""
    from squatsim.optimal.nlp import OptimalSolution

    tried = []

    def solve_steps(self, k, omega, x0, seed, backoff=None):
        tried.append((omega, k))
        best = 70 + 30 * omega
        return OptimalSolution(omega=omega, q=np.zeros((k + 1, 3)), qd=np.zeros((k + 1, 3)),
                               action=np.zeros((k, 3)),
                               predicted_return=900 + omega - 0.01 * (k - best) ** 2,
                               converged=True, status="fake", iterations=0, solve_seconds=0.0,
                               raw=np.zeros(1))

    monkeypatch.setattr(OptimalSolver, "_solve_steps", solve_steps)
    grid = [round(0.1 * i, 1) for i in range(11)]
    solutions = OptimalSolver(task=TASK, config=CONFIG).solve_grid(grid)
    assert [s.omega for s in solutions] == grid
    assert [s.steps for s in solutions] == [round(70 + 30 * w) for w in grid]
    order = list(dict.fromkeys(w for w, _ in tried))
    assert order == [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 0.4, 0.3, 0.2, 0.1, 0.0]
    for w in (0.7, 0.8, 0.9, 1.0, 0.4, 0.3, 0.2, 0.1, 0.0):  # two solved omegas to predict from
        ks = [k for v, k in tried if v == w]
        assert ks[0] == round(70 + 30 * w) and len(ks) == 3, (w, ks)
    with pytest.raises(ValueError, match="at least one omega"):
        OptimalSolver(task=TASK, config=CONFIG).solve_grid([])


@pytest.mark.parametrize("support", ["foot", "thesis"])
def test_the_compiled_substep_and_its_derivatives_equal_the_interpreted_ones(monkeypatch,
                                                                            tmp_path, support):
    """The substep's C code (CasADi's jit, where a compiler is found) does the interpreter's
    arithmetic: the same values and Jacobians at random states, accelerations and torques."""
    import shutil

    import casadi as ca

    import squatsim.optimal.nlp as optimal
    from squatsim.optimal.nlp import _step_functions

    config = OptimalConfig(**{**WELL_POSED_PHYSICS, "support": support})
    funcs, files = {}, {}
    for jit in ("0", "1"):  # the jit writes its C code and library where gettempdir says
        folder = tmp_path / f"jit{jit}"
        folder.mkdir()
        monkeypatch.setattr(optimal.tempfile, "gettempdir", lambda folder=folder: str(folder))
        monkeypatch.setenv("SQUATSIM_OPTIMAL_JIT", jit)
        funcs[jit] = _step_functions.__wrapped__(REFERENCE_BODY, config)[0]
        files[jit] = sorted(p.suffix for p in folder.iterdir())
    assert files["0"] == []
    if shutil.which("gcc") or shutil.which("cc"):  # compiled, not silently interpreted
        assert ".so" in files["1"], files["1"]
    rng = np.random.default_rng(0)
    for _ in range(5):
        args = [rng.uniform(-1, 1, 3) for _ in range(4)]
        outs = {}
        for k, f in funcs.items():  # the values, then the Jacobian's blocks
            values = f.call(args)
            outs[k] = [np.asarray(ca.DM(v)) for v in values + f.jacobian().call(args + values)]
        assert len(outs["0"]) == len(outs["1"]) > 1
        for a, b in zip(outs["0"], outs["1"]):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


def test_a_rough_cold_solution_that_wins_is_solved_again_to_the_full_tolerance(monkeypatch):
    """The parabola search's cold solves stop at ROUGH_TOL (they seed the search); when one is
    the best at the end, it is solved again warm from itself, and that solution is returned."""
    import squatsim.optimal.nlp as optimal
    from squatsim.optimal.nlp import OptimalSolution

    def fake(k, ret, rough, status="fake"):
        return OptimalSolution(omega=0.5, q=np.zeros((k + 1, 3)), qd=np.zeros((k + 1, 3)),
                               action=np.zeros((k, 3)), predicted_return=ret, converged=True,
                               status=status, iterations=0, solve_seconds=0.0,
                               raw=np.zeros(1), rough=rough)

    # the best step count is the first, cold one
    def solve_steps(self, k, omega, x0, seed, backoff=None):
        return fake(k, 990.0 - 0.01 * abs(k - 90), rough=seed is None)

    class Polish:
        def resample(self, sol, x0):
            return sol.raw

        def run(self, init, omega, x0, warm=False, rough=False, backoff=None):
            assert warm and not rough
            return fake(90, 990.0001, rough=False, status="polished")

    monkeypatch.setattr(OptimalSolver, "_solve_steps", solve_steps)
    monkeypatch.setattr(optimal, "_problem", lambda *args: Polish())
    sol = OptimalSolver(task=TASK, config=CONFIG).solve(0.5)
    assert sol.steps == 90 and not sol.rough and sol.status == "polished"


@pytest.mark.slow
def test_with_the_last_step_charged_the_solution_is_still_the_simulators():
    """The what-if task that charges the standing step (TaskConfig.charge_last_step): the
    solver's objective is the env's return of that task, and no more than the free-step
    optimum (every rise pays at least as much)."""
    from pathlib import Path

    from squatsim.optimal.nlp import load_solution

    task = TaskConfig(omega=0.5, charge_last_step=True, **WELL_POSED_TASK)
    free = load_solution(Path(__file__).resolve().parents[1] / "data" / "templates-optimal-v1"
                         / "solutions" / "omega_0.50_trial_001.npz")  # the committed optimum
    # warm from the free optimum (1 step away; a cold start at omega 1 took minutes)
    charged = OptimalSolver(task=task, config=CONFIG).solve(0.5, warm_start=free)
    assert charged.converged
    rep = replay(charged, task=task, config=CONFIG)
    assert rep.success
    assert rep.episode_return == pytest.approx(charged.predicted_return, abs=0.05)
    assert charged.predicted_return <= free.predicted_return + 1e-6
    # the free optimum replayed in the charged task pays its last torque
    assert replay(free, task=task, config=CONFIG).episode_return < free.predicted_return


@pytest.mark.slow
def test_the_effort_floor_costs_omega_0_at_most_its_charge_and_reports_the_tasks_return():
    """O13: at omega 0, with the effort charged at weight 0.03, IPOPT needs fewer iterations
    than for the plain problem from the same start; the rise it reports earns its return in the
    env (the floor's charge is not in it), spends less effort than the plain optimum, and is
    below it by no more than the floor's charge on it. At omega 0.5, above the floor, the
    problem is the plain one."""
    from dataclasses import replace
    from pathlib import Path

    from squatsim.optimal.nlp import load_solution

    solutions = Path(__file__).resolve().parents[1] / "data" / "templates-optimal-v1" / "solutions"
    floored_config = replace(CONFIG, effort_floor=0.03)

    def charged_effort(sol) -> float:  # the task's effort term summed over the running steps
        return float((sol.action[:-1] ** 2).sum() / 3.0)

    task = TaskConfig(omega=0.0, **WELL_POSED_TASK)
    seed = load_solution(solutions / "omega_0.00_trial_001.npz")  # a committed omega-0 rise
    plain, floored = (OptimalSolver(task=task, config=config).solve_at(seed.steps, 0.0, seed)
                      for config in (CONFIG, floored_config))
    assert plain.converged and floored.converged
    assert floored.iterations < plain.iterations
    rep = replay(floored, task=task, config=CONFIG)
    assert rep.success
    assert rep.episode_return == pytest.approx(floored.predicted_return, abs=0.05)
    assert charged_effort(floored) < charged_effort(plain)
    assert (plain.predicted_return - 0.03 * charged_effort(plain) - 1e-3
            <= floored.predicted_return <= plain.predicted_return + 1e-3)

    half = load_solution(solutions / "omega_0.50_trial_001.npz")
    x0 = start_state()
    runs = [_problem(REFERENCE_BODY, TaskConfig(omega=0.5, **WELL_POSED_TASK), config,
                     half.steps) for config in (CONFIG, floored_config)]
    plain_half, floored_half = (nlp.run(nlp.resample(half, x0), 0.5, x0, warm=True)
                                for nlp in runs)
    assert plain_half.converged and floored_half.converged
    assert floored_half.predicted_return == pytest.approx(plain_half.predicted_return, abs=1e-6)


@pytest.mark.slow
def test_with_the_success_test_passed_steps_in_a_row_the_solution_is_still_the_simulators():
    """The what-if task whose success test must pass on 5 control steps in a row
    (TaskConfig.success_steps): the env stands the solution up on its last step, at the
    solver's return."""
    # at omega 0.5: its optimum (94 steps) lies next to the search's first step count (90), so
    # the cold solve takes about 13 s; at omega 1 (131 steps) the search walked far and the
    # larger NLPs took 60-90 s on 2 cores, for the same check
    task = TaskConfig(omega=0.5, success_steps=5, **WELL_POSED_TASK)
    solution = OptimalSolver(task=task, config=CONFIG).solve(0.5)
    assert solution.converged
    rep = replay(solution, task=task, config=CONFIG)
    assert rep.success and len(rep.time) - 1 == solution.steps
    assert rep.episode_return == pytest.approx(solution.predicted_return, abs=0.05)


@pytest.mark.slow
def test_with_the_xcom_safety_measure_the_solution_is_still_the_simulators():
    """The XCoM safety option (TaskConfig.safety="xcom_heel"): the solver's objective charges
    the extrapolated COM's heel margin as the env does, so the replay earns its return, and its
    safety terms are the env's formula on the replayed states."""
    from pathlib import Path

    from squatsim.optimal.nlp import load_solution

    task = TaskConfig(omega=0.5, safety="xcom_heel", **WELL_POSED_TASK)
    seed = load_solution(Path(__file__).resolve().parents[1] / "data" / "templates-optimal-v1"
                         / "solutions" / "omega_0.50_trial_001.npz")
    solution = OptimalSolver(task=task, config=CONFIG).solve(0.5, warm_start=seed)
    assert solution.converged
    rep = replay(solution, task=task, config=CONFIG)
    assert rep.success
    assert rep.episode_return == pytest.approx(solution.predicted_return, abs=0.05)
    # the lean-based optimum, replayed in the XCoM task, earns no more than this one
    assert replay(seed, task=task, config=CONFIG).episode_return <= (
        solution.predicted_return + 0.05)


@pytest.mark.parametrize("support", ["foot", "thesis"])
def test_every_substep_s_equations_of_motion_are_constraints_with_either_support(support):
    """The NLP ties every 2 ms substep's three accelerations to the torques, whatever the
    support: with the pinned MTP (no support limits) the substep function has one output,
    and reading it as a list once kept one equation of 3 x 10 x steps."""
    from squatsim.optimal.nlp import FRAME_SKIP

    config = OptimalConfig(**{**WELL_POSED_PHYSICS, "support": support})
    steps = 4
    nlp = _problem(REFERENCE_BODY, TASK, config, steps)
    equalities = int(np.sum((nlp.lbg == 0.0) & (nlp.ubg == 0.0)))
    assert equalities == 3 + 3 * steps * FRAME_SKIP  # the start, then every substep's
