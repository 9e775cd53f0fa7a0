"""The reference set on the noisy body: per omega the stochastic reference, judged by Monte Carlo
beside the deterministic baselines, and what omega does to its noisy rises.

Each omega's folder (``omega_0.50/``) holds the reference's nominal rise (``nominal.npz``, as
:func:`~squatsim.optimal.nlp.save_solution` writes it), its back-offs (``backoff.npz``) and a
``record.json``: the back-off iterates, the Monte-Carlo judgement on seeds the solver never saw
(success rate with its 95 % Wilson interval, mean return with its 95 % interval), the
execution metrics of the noisy rises, and with ``baselines`` the same judgement of the simple
controllers on the same noise draws. An omega's folder is written when it is done, so a re-run
resumes; the omegas are solved from the middle outwards, each from its neighbour
(:func:`squatsim.optimal.stochastic.solve_grid`'s order). ``summary.json`` gathers the rows and
the Spearman correlation of each metric with omega.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from comtraj import area, omega_folder, resample_x_of_y, rise_duration
from plumbing.files import atomic_file, write_json_atomic
from squatsim.optimal.nlp import (
    BACKOFF_MAX_ITER,
    CONTROL_DT,
    BackOff,
    OptimalConfig,
    OptimalSolution,
    OptimalSolver,
    load_solution,
    save_solution,
)
from squatsim.optimal.reference import _refuse_other_settings, with_solver_settings
from squatsim.optimal.stochastic import (
    LIMITS,
    Z95,
    StochasticConfig,
    StochasticSolution,
    _between,
    judge,
    solve_stochastic,
)
from squatsim.optimal.tracking import (
    Rollouts,
    TrackingController,
    closed_loop_rollouts,
    tracking_controller,
)
from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.task import TERMINATION_REASONS, TaskConfig

#: the margin-tightened baselines' outer search: support margin x load margin
BASELINE_SUPPORT_MARGINS = (0.2, 0.4, 0.6)
BASELINE_MIN_LOADS = (0.2, 0.4, 0.6)
#: the execution metrics, each reported per omega (mean over the successful rises) and as
#: its Spearman correlation with omega
METRICS = ("duration", "area", "peak_lean", "heel_margin", "toe_margin", "total_torque",
           "success_rate")
def execution_metrics(runs: Rollouts) -> dict:
    """Means over the successful rollouts of the rise duration (s, comtraj's rise window), the
    normalised area, the peak forward lean of the COM (m ahead of the MTP), the smallest
    distance of the COP to the heel and to the toe edge (m) and the total torque (N m s, the
    sum over joints of the time integral of |torque|); and the success rate."""
    values: dict[str, list[float]] = {k: [] for k in METRICS[:-1]}
    for i in np.flatnonzero(runs.success):
        t, com = runs.path(i)
        steps = len(t) - 1
        load = runs.support_slack[i, :steps, 2]
        values["duration"].append(rise_duration(t, com[:, 0], com[:, 1]))
        values["area"].append(float(area(resample_x_of_y((com[:, 0], com[:, 1])))))
        values["peak_lean"].append(float(com[:, 0].max()))
        values["heel_margin"].append(float(np.min(runs.support_slack[i, :steps, 0] / load)))
        values["toe_margin"].append(float(np.min(runs.support_slack[i, :steps, 1] / load)))
        values["total_torque"].append(float(np.abs(runs.torque[i, :steps]).sum() * CONTROL_DT))
    out = {k: float(np.mean(v)) if v else float("nan") for k, v in values.items()}
    out["success_rate"] = float(runs.success.mean())
    return out


def _paired(a: Rollouts, b: Rollouts) -> dict:
    """The mean of ``a``'s return minus ``b``'s over the same noise draws, with its 95 %
    interval."""
    d = a.returns - b.returns
    half = Z95 * float(d.std(ddof=1)) / math.sqrt(len(d))
    return {"mean": float(d.mean()), "interval": [float(d.mean()) - half, float(d.mean()) + half]}


def _baselines(omega: float, deterministic: OptimalSolution, reference_nominal: OptimalSolution,
               reference: Rollouts, *,
               body: BodyModel, task: TaskConfig, config: OptimalConfig,
               stochastic: StochasticConfig, judge_runs, log) -> dict:
    """The simple controllers at ``omega``, judged on the reference's noise draws: the
    reference's own rise with the first trackers' hold (O9), the deterministic optimum
    tracked by the LQR (with the first trackers' hold, and with the standing hold), and the
    best margin-tightened optimum (an outer search over the support and load margins, each
    candidate scored on the solver's Monte-Carlo seeds)."""
    out = {}
    runs = judge_runs(tracking_controller(reference_nominal, body, task, config, hold=False))
    out["reference_first_hold"] = {**judge(runs), "steps": reference_nominal.steps,
                                   "reference_minus_this": _paired(reference, runs)}
    for name, hold in (("optimum_lqr_first_hold", False), ("optimum_lqr", True)):
        controller = tracking_controller(deterministic, body, task, config, hold=hold)
        runs = judge_runs(controller)
        out[name] = {**judge(runs), "steps": deterministic.steps,
                     "reference_minus_this": _paired(reference, runs)}
    best = None
    for support in BASELINE_SUPPORT_MARGINS:
        for load in BASELINE_MIN_LOADS:
            tight = replace(config, support_margin=support, min_load=load)
            sol = OptimalSolver(body, task, tight).solve(omega, warm_start=deterministic)
            if not sol.converged:
                continue
            controller = tracking_controller(sol, body, task, config)
            score = closed_loop_rollouts(controller, omega, stochastic.start_noise,
                                         stochastic.episodes, stochastic.seed, body=body,
                                         task=task, config=config,
                                         motor_noise=stochastic.motor_noise).returns.mean()
            if best is None or score > best[0]:
                best = (float(score), support, load, sol, controller)
    if best is not None:
        _, support, load, sol, controller = best
        runs = judge_runs(controller)
        out["margin_tightened_lqr"] = {**judge(runs), "steps": sol.steps,
                                       "support_margin": support, "min_load": load,
                                       "reference_minus_this": _paired(reference, runs)}
        if log:
            log(f"  baseline margins {support}, {load}: success "
                f"{out['margin_tightened_lqr']['success_rate']:.3f}")
    return out


def _middle_out(omegas: list[float]) -> list[tuple[float, float | None]]:
    """(omega, the neighbour it starts from) in :func:`solve_grid`'s order."""
    order = sorted(omegas)
    mid = len(order) // 2
    pairs: list[tuple[float, float | None]] = [(order[mid], None)]
    pairs += [(order[i], order[i - 1]) for i in range(mid + 1, len(order))]
    pairs += [(order[i], order[i + 1]) for i in range(mid - 1, -1, -1)]
    return pairs


def _with_limits(record: dict) -> dict:
    """A record's stochastic settings with the limits it backed off: all of them, for the
    records made before ``StochasticConfig.limits``."""
    if isinstance(record.get("stochastic"), dict):
        record = {**record, "stochastic": {"limits": list(LIMITS), **record["stochastic"]}}
    return record


def _save_backoff(backoff: BackOff, path: Path) -> None:
    with atomic_file(path, "wb") as fh:
        np.savez(fh, support=backoff.support, torque=backoff.torque, joints=backoff.joints,
                 finish=backoff.finish)


def _load_backoff(path: Path) -> BackOff:
    with np.load(path) as f:
        return BackOff(f["support"], f["torque"], f["joints"], f["finish"])


def write_noisy_reference(out: str | Path, omegas, *, body: BodyModel = REFERENCE_BODY,
                          task: dict | None = None, config: OptimalConfig = OptimalConfig(),
                          stochastic: StochasticConfig = StochasticConfig(),
                          eval_episodes: int = 256, eval_seed: int = 1_000_000,
                          baselines: bool = False, log=print) -> dict:
    """Solve, judge and record the reference at each of ``omegas`` under ``out`` (resumable);
    return the summary (also ``summary.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    task_kwargs = dict(task or {})
    record = {"body": {"height": body.height, "mass": body.mass, "sex": body.sex},
              "task": task_kwargs, "optimal": asdict(config), "stochastic": stochastic.record(),
              "eval_episodes": eval_episodes, "eval_seed": eval_seed, "baselines": baselines}
    manifest = out / "manifest.json"
    if manifest.exists():
        wanted = json.loads(json.dumps(record))
        _refuse_other_settings(manifest, _with_limits(json.loads(manifest.read_text())),
                               wanted, tuple(wanted))
    else:
        write_json_atomic(manifest, record)
    base_task = TaskConfig(**task_kwargs)
    solver = OptimalSolver(body, base_task, config)
    chain = OptimalSolver(body, base_task, config)  # the deterministic optima, for baselines
    done: dict[float, StochasticSolution] = {}
    for omega, near in _middle_out([float(w) for w in omegas]):
        folder = out / omega_folder(omega)
        task_w = replace(base_task, omega=omega)
        if (folder / "record.json").exists():
            nominal = load_solution(folder / "nominal.npz")
            done[omega] = StochasticSolution(
                nominal, tracking_controller(nominal, body, task_w, config),
                _load_backoff(folder / "backoff.npz"))
            continue
        neighbour = done.get(near) if near is not None else None
        began = time.process_time()
        sol = solve_stochastic(omega, body=body, task=base_task, config=config,
                               stochastic=stochastic,
                               warm_start=None if neighbour is None else neighbour.nominal,
                               backoff=None if neighbour is None else neighbour.backoff,
                               solver=solver)
        solve_seconds = time.process_time() - began

        def judge_runs(controller: TrackingController, omega=omega, task_w=task_w) -> Rollouts:
            return closed_loop_rollouts(controller, omega, stochastic.start_noise,
                                        eval_episodes, eval_seed, body=body, task=task_w,
                                        config=config, motor_noise=stochastic.motor_noise)

        runs = judge_runs(sol.controller)
        row = {"omega": omega, "steps": sol.nominal.steps,
               "nominal_duration": sol.nominal.duration,
               "nominal_return": sol.nominal.predicted_return,
               "solve_cpu_seconds": solve_seconds, "iterates": sol.history,
               **({"kappa": sol.kappa} if stochastic.kappa_choices else {}),
               "judged": judge(runs), "metrics": execution_metrics(runs)}
        if baselines:
            deterministic = chain.solve(omega)
            row["baselines"] = _baselines(omega, deterministic, sol.nominal, runs, body=body,
                                          task=task_w,
                                          config=config, stochastic=stochastic,
                                          judge_runs=judge_runs, log=log)
        folder.mkdir(exist_ok=True)
        save_solution(sol.nominal, folder / "nominal.npz")
        _save_backoff(sol.backoff, folder / "backoff.npz")
        write_json_atomic(folder / "record.json", row)  # last: the omega is done
        done[omega] = sol
        if log:
            j = row["judged"]
            log(f"omega {omega:.2f}: {sol.nominal.steps} steps, success {j['success_rate']:.3f} "
                f"[{j['success_interval'][0]:.3f}, {j['success_interval'][1]:.3f}], mean "
                f"return {j['mean_return']:.1f}, {solve_seconds:.1f} s CPU")
    return summarise(out, omegas)


#: what must agree between reference sets for :func:`pick_noisy_reference` to compare them
_PICK_FIELDS = ("body", "task", "optimal", "eval_episodes", "eval_seed")
_PICK_STOCHASTIC = ("motor_noise", "start_noise", "episodes", "seed", "widen", "limits")


def pick_noisy_reference(sources: list[str | Path], out: str | Path, log=print) -> dict:
    """Per omega, the best of reference sets solved with different ``kappa`` (each
    :func:`write_noisy_reference`'s folder, on the same body, task, noise and seeds): the one
    whose kept iterate has the best Monte-Carlo mean return on the solver's own rollouts (the
    same seeds in every set), never the judgement's. The choice of
    :attr:`StochasticConfig.kappa_choices`, put together from finished sets (each kappa's
    chain of warm starts is its own set's); the manifest records the sets, each omega's
    ``record.json`` its kappa and the estimates it was chosen on. Returns the summary."""
    roots = [Path(x) for x in sources]
    if len(roots) < 2:
        raise ValueError("pick: give at least two noisy reference sets")
    manifests = []
    for root in roots:
        try:
            manifests.append(with_solver_settings(_with_limits(
                json.loads((root / "manifest.json").read_text()))))
        except (OSError, ValueError) as err:
            raise ValueError(f"{root / 'manifest.json'}: not a noisy reference's manifest "
                             f"({err})") from None
        if "picked_from" in manifests[-1] or manifests[-1]["stochastic"].get("kappa_choices"):
            raise ValueError(f"{root / 'manifest.json'}: field 'stochastic.kappa_choices': "
                             f"already a choice of kappas; give the sets it was made from")
    first = manifests[0]
    for root, m in zip(roots[1:], manifests[1:]):
        for key, mine, theirs in [(k, m.get(k), first.get(k)) for k in _PICK_FIELDS] + [
                (f"stochastic.{k}", m["stochastic"].get(k), first["stochastic"].get(k))
                for k in _PICK_STOCHASTIC]:
            if mine != theirs:
                raise ValueError(f"{root / 'manifest.json'}: field '{key}' is {mine!r}, not "
                                 f"{theirs!r} as in {roots[0]}: not the same body, task, "
                                 f"noise and seeds")
    kappas = [float(m["stochastic"]["kappa"]) for m in manifests]
    stochastic = StochasticConfig.from_record({**first["stochastic"],
                                               "kappa_choices": kappas[1:]})  # validates
    records: dict[float, list[tuple[float, Path, dict]]] = {}
    for root, kappa in zip(roots, kappas):
        for f in sorted(root.glob("omega_*/record.json")):
            try:
                rec = json.loads(f.read_text())
                estimate = max(float(it["mean_return"]) for it in rec["iterates"])
                omega = float(rec["omega"])
            except (OSError, ValueError, KeyError, TypeError) as err:
                raise ValueError(f"{f}: not a noisy reference's omega record ({err!r})") from None
            records.setdefault(omega, []).append((estimate, f.parent, {**rec, "kappa": kappa}))
    if not records:
        raise ValueError(f"pick: no finished omega in {[str(r) for r in roots]}")
    out = Path(out)
    manifest_path = out / "manifest.json"
    manifest = {**first, "stochastic": stochastic.record(),
                "picked_from": [str(r) for r in roots]}
    if manifest_path.exists() and json.loads(manifest_path.read_text()) != json.loads(
            json.dumps(manifest)):
        raise ValueError(f"{manifest_path}: field 'picked_from': this folder holds another "
                         f"reference set; give another --out")
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(manifest_path, manifest)
    for omega, candidates in sorted(records.items()):
        estimate, folder, rec = max(candidates, key=lambda c: c[0])  # the first set wins a tie
        target = out / omega_folder(omega)
        target.mkdir(exist_ok=True)
        for name in ("nominal.npz", "backoff.npz"):
            (target / name).write_bytes((folder / name).read_bytes())
        rec["picked"] = {"from": str(folder), "estimates": {
            str(c[2]["kappa"]): c[0] for c in candidates}}
        write_json_atomic(target / "record.json", rec)
        if log:
            log(f"omega {omega:.2f}: kappa {rec['kappa']:g} (solver's estimate "
                + ", ".join(f"{c[2]['kappa']:g}: {c[0]:.1f}" for c in candidates)
                + f"), judged mean return {rec['judged']['mean_return']:.1f}")
    return summarise(out, sorted(records))


def metric_spearman(omegas: list[float], metrics: list[dict]) -> dict[str, float]:
    """Each execution metric's Spearman with omega over the omegas where it is finite (NaN with
    fewer than 3 such omegas or a constant metric)."""
    spearman = {}
    for key in METRICS:
        values = [m[key] for m in metrics]
        ok = [i for i, v in enumerate(values) if np.isfinite(v)]
        spearman[key] = (float(spearmanr([omegas[i] for i in ok], [values[i] for i in ok])[0])
                         if len(ok) >= 3 and len({values[i] for i in ok}) > 1 else float("nan"))
    return spearman


def summarise(out: str | Path, omegas) -> dict:
    """The rows of the omegas recorded under ``out`` and each metric's Spearman with omega."""
    out = Path(out)
    rows = [json.loads((out / omega_folder(float(w)) / "record.json").read_text())
            for w in sorted(float(w) for w in omegas)]
    spearman = metric_spearman([r["omega"] for r in rows], [r["metrics"] for r in rows])
    summary = {"rows": rows, "spearman": spearman,
               "all_at_least_0.95": all(r["judged"]["success_rate"] >= 0.95 for r in rows),
               "solve_cpu_seconds": {"max": max(r["solve_cpu_seconds"] for r in rows),
                                     "total": sum(r["solve_cpu_seconds"] for r in rows)}}
    write_json_atomic(out / "summary.json", summary)
    return summary


# -- banks of noisy rises (parameter recovery on the noisy body) -----------------------------

def solve_noisy_bank(out: str | Path, n: int, *, seed: int = 0,
                     body: BodyModel = REFERENCE_BODY, task: dict | None = None,
                     config: OptimalConfig = OptimalConfig(),
                     stochastic: StochasticConfig = StochasticConfig(iterations=1),
                     reference: str | Path | None = None, at: tuple[float, ...] = (),
                     shard: int = 0, shards: int = 1, log=print) -> Path:
    """``n`` noisy rises at omegas drawn uniformly from [0, 1]: for each, the reference at its
    omega, executed once on the noisy body from the env's noisy start, with its own noise draw
    (seeded by ``seed`` and the draw's index). The reference at an omega is, by default, the
    back-off fixed point of :func:`~squatsim.optimal.stochastic.solve_stochastic` (in order of
    omega, each from the last one's rise and back-off); with ``reference`` (a folder
    :func:`write_noisy_reference` wrote on the same body, task and settings), it is one solve
    with the back-off interpolated in omega between that grid's two nearest omegas
    (:func:`interpolated_backoff`). One record per rise in ``out/solutions`` in
    :func:`~squatsim.optimal.reference.solve_bank`'s format, so
    :func:`~squatsim.optimal.reference.bank_from_solutions` observes them (finished rises
    are skipped: a re-run resumes; ``shard`` of ``shards`` takes every ``shards``-th draw).
    With ``at``, draw ``i`` is at omega ``at[i % len(at)]`` instead of uniform (a bank at the
    endpoints, say, where the task loses its effort or its safety term)."""
    if n < 1 or not 0 <= shard < shards:
        raise ValueError(f"noisy bank: need n >= 1 and 0 <= shard < shards, got {n}, {shard}, "
                         f"{shards}")
    if not all(0.0 <= w <= 1.0 for w in at):
        raise ValueError(f"noisy bank: omegas 'at' must lie in [0, 1], got {list(at)}")
    task_kwargs = dict(task or {})
    omegas = (np.array([float(at[i % len(at)]) for i in range(n)]) if at else
              np.array([np.random.default_rng(np.random.SeedSequence([seed, i])).uniform()
                        for i in range(n)]))
    out = Path(out)
    (out / "solutions").mkdir(parents=True, exist_ok=True)
    record = json.loads(json.dumps({
        "n": n, "seed": seed,
        "omega": f"in turn at {[float(w) for w in at]}" if at else "uniform on [0, 1]", "body": {
            "height": body.height, "mass": body.mass, "sex": body.sex},
        "task": task_kwargs, "optimal": asdict(config), "stochastic": stochastic.record(),
        "backoff_max_iter": BACKOFF_MAX_ITER,
        "execution": "one noisy rollout of the reference per draw, seed 10_000_000 + seed * "
                     "100_000 + index, the env's start noise"}))
    grid = None
    if reference is not None:
        grid = ReferenceGrid.read(reference, body=body, task=task_kwargs, config=config,
                                  stochastic=stochastic)
        record["reference"] = grid.record()
    config_path = out / "config.json"
    if config_path.exists():
        begun = json.loads(config_path.read_text())
        def comparable(r: dict) -> dict:  # the grid by what it holds, not where it lies
            grid_record = r.get("reference")
            return {**r, "reference": None if grid_record is None else {
                k: v for k, v in grid_record.items() if k != "path"}}

        _refuse_other_settings(config_path, comparable(_with_limits(begun)), comparable(record),
                               ("seed", "omega", "body", "task", "optimal", "stochastic",
                                "backoff_max_iter", "execution", "reference"))
        if n > begun.get("n", 0):
            write_json_atomic(config_path, {**begun, "n": n})
    else:
        write_json_atomic(config_path, record)
    base_task = TaskConfig(**task_kwargs)
    solver = OptimalSolver(body, base_task, config)
    last: StochasticSolution | None = None
    for i in sorted(range(shard, n, shards), key=lambda j: omegas[j]):
        path = out / "solutions" / f"{i:05d}.json"
        if path.exists():
            continue
        omega = float(omegas[i])
        t0 = time.process_time()
        if grid is None:
            sol = solve_stochastic(omega, body=body, task=base_task, config=config,
                                   stochastic=stochastic,
                                   warm_start=None if last is None else last.nominal,
                                   backoff=None if last is None else last.backoff,
                                   solver=solver)
        else:
            sol = grid.solve(omega, solver, None if last is None else last.nominal)
        runs = closed_loop_rollouts(sol.controller, omega, stochastic.start_noise, 1,
                                    10_000_000 + seed * 100_000 + i, body=body,
                                    task=replace(base_task, omega=omega), config=config,
                                    motor_noise=stochastic.motor_noise)
        times, com = runs.path(0)
        rec = {"index": i, "omega": omega, "steps": sol.nominal.steps,
               "predicted_return": sol.nominal.predicted_return,
               "episode_return": float(runs.returns[0]), "success": bool(runs.success[0]),
               "termination_reason": TERMINATION_REASONS[int(runs.code[0])],
               "time": times.tolist(), "com": com.tolist(), "iterates": sol.history,
               "solve_seconds": round(time.process_time() - t0, 2)}
        with atomic_file(path, "w") as fh:
            json.dump(rec, fh)
        last = sol
        if log:
            log(f"rise {i}: omega {omega:.3f}, {rec['termination_reason']}, "
                f"{rec['solve_seconds']} s CPU")
    return out


# -- the reference between the grid's omegas -------------------------------------------------

def interpolated_backoff(omegas: list[float], backoffs: list[BackOff], omega: float,
                         steps: int) -> BackOff:
    """The back-off at ``omega`` on ``steps`` control steps: linear in omega between the two
    nearest of the grid's ``omegas`` (sorted; the nearest one's outside them), each first
    stretched to ``steps`` (:meth:`BackOff.at`)."""
    if len(omegas) == 1:
        return backoffs[0].at(steps)
    j = int(np.clip(np.searchsorted(omegas, omega), 1, len(omegas) - 1))
    lo, hi = omegas[j - 1], omegas[j]
    share = float(np.clip((omega - lo) / (hi - lo), 0.0, 1.0))
    return _between(backoffs[j - 1].at(steps), backoffs[j].at(steps), share)


class ReferenceGrid:
    """A noisy reference set (:func:`write_noisy_reference`'s folder), read to give the
    reference between its omegas: one solve with the interpolated back-off."""

    def __init__(self, path: Path, manifest: dict, omegas: list[float],
                 nominals: list[OptimalSolution], backoffs: list[BackOff]) -> None:
        self.path, self.manifest = path, manifest
        self.omegas, self.nominals, self.backoffs = omegas, nominals, backoffs

    @classmethod
    def read(cls, path: str | Path, *, body: BodyModel, task: dict, config: OptimalConfig,
             stochastic: StochasticConfig) -> ReferenceGrid:
        """The grid under ``path``, refused (``ValueError`` naming the file and field) unless
        it was solved for the same body, task, solver and noise settings."""
        path = Path(path)
        manifest_path = path / "manifest.json"
        if not manifest_path.is_file():
            raise ValueError(f"{manifest_path}: no noisy reference here (squatsim optimal "
                             f"stochastic writes one)")
        manifest = json.loads(manifest_path.read_text())
        wanted = json.loads(json.dumps({
            "body": {"height": body.height, "mass": body.mass, "sex": body.sex},
            "task": task, "optimal": asdict(config)}))
        _refuse_other_settings(manifest_path, manifest, wanted, tuple(wanted))
        for key in ("motor_noise", "start_noise", "kappa", "widen"):
            if manifest["stochastic"].get(key) != stochastic.record()[key]:
                raise ValueError(f"{manifest_path}: field 'stochastic.{key}' is "
                                 f"{manifest['stochastic'].get(key)!r}, not "
                                 f"{stochastic.record()[key]!r}")
        folders = sorted((f for f in path.glob("omega_*") if (f / "record.json").is_file()),
                         key=lambda f: json.loads((f / "record.json").read_text())["omega"])
        if not folders:
            raise ValueError(f"{path}: no finished omega in the noisy reference")
        omegas = [float(json.loads((f / "record.json").read_text())["omega"]) for f in folders]
        return cls(path, manifest, omegas, [load_solution(f / "nominal.npz") for f in folders],
                   [_load_backoff(f / "backoff.npz") for f in folders])

    @classmethod
    def open(cls, path: str | Path) -> ReferenceGrid:
        """The grid under ``path`` for the body, task, solver and noise its manifest records
        (:attr:`body`, :attr:`task`, :attr:`config`, :attr:`stochastic`)."""
        manifest_path = Path(path) / "manifest.json"
        if not manifest_path.is_file():
            raise ValueError(f"{manifest_path}: no noisy reference here (squatsim optimal "
                             f"stochastic writes one)")
        manifest = json.loads(manifest_path.read_text())
        try:
            body = BodyModel.from_anthropometry(manifest["body"]["height"],
                                                manifest["body"]["mass"], manifest["body"]["sex"])
            config = OptimalConfig(**manifest["optimal"])
            stochastic = StochasticConfig.from_record(manifest["stochastic"])
            task = dict(manifest["task"])
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{manifest_path}: field {err}: not a noisy reference's "
                             f"manifest") from err
        return cls.read(path, body=body, task=task, config=config, stochastic=stochastic)

    @property
    def body(self) -> BodyModel:
        b = self.manifest["body"]
        return BodyModel.from_anthropometry(b["height"], b["mass"], b["sex"])

    @property
    def task(self) -> dict:
        return dict(self.manifest["task"])

    @property
    def config(self) -> OptimalConfig:
        return OptimalConfig(**self.manifest["optimal"])

    @property
    def stochastic(self) -> StochasticConfig:
        return StochasticConfig.from_record(self.manifest["stochastic"])

    def controller(self, index: int) -> TrackingController:
        """The feedback controller of the grid's ``index``-th omega, as it was judged."""
        omega = self.omegas[index]
        return tracking_controller(self.nominals[index], self.body,
                                   TaskConfig(**{**self.task, "omega": omega}), self.config)

    def record(self) -> dict:
        """What a bank records of the grid it was made from."""
        return {"path": str(self.path), "omegas": self.omegas,
                "stochastic": self.manifest["stochastic"],
                "method": "one solve per rise, warm from the rise before it (or the nearest "
                          "grid omega's), with the back-off linear in omega between the "
                          "grid's two nearest omegas"}

    def nearest(self, omega: float) -> int:
        return int(np.argmin(np.abs(np.array(self.omegas) - omega)))

    def solve(self, omega: float, solver: OptimalSolver,
              warm_start: OptimalSolution | None = None) -> StochasticSolution:
        """The reference at ``omega``: the rise with the interpolated back-off, else with the
        nearest grid omega's, else the deterministic optimum (the history says which)."""
        began = time.process_time()
        near = self.nearest(omega)
        warm = warm_start or self.nominals[near]
        tries = [("interpolated", interpolated_backoff(self.omegas, self.backoffs, omega,
                                                       warm.steps)),
                 ("nearest", self.backoffs[near].at(warm.steps)), ("none", None)]
        for source, backoff in tries:
            nominal = solver.solve(omega, None, warm, backoff)
            history = [{"backoff": source, "steps": nominal.steps,
                        "converged": bool(nominal.converged),
                        "nominal_return": nominal.predicted_return}]
            if nominal.converged:
                break
        controller = tracking_controller(nominal, solver.body, replace(solver.task,
                                                                       omega=omega),
                                         solver.config)
        return StochasticSolution(
            nominal, controller, (backoff or BackOff.zero(nominal.steps)).at(nominal.steps),
            history, time.process_time() - began)


def reference_states(grid_path: str | Path, omega: float | None = None,
                     omega_range: tuple[float, float] = (0.0, 1.0)
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The nominal states (q, qd) of a reference grid's rises, each but the last (standing) of
    a rise, with their rise's omega: ``(states (M, 6), omegas (M,))``; PPO's demonstrations
    (reference-state initialisation, Peng et al. 2018, DeepMimic; docs/deviations.md R16).
    With ``omega``: the rise of the grid omega nearest to it; without: every rise with its
    omega in ``omega_range``."""
    grid = ReferenceGrid.open(grid_path)
    if omega is not None:
        chosen = [grid.nearest(float(omega))]
    else:
        low, high = omega_range
        chosen = [i for i, w in enumerate(grid.omegas) if low - 1e-9 <= w <= high + 1e-9]
        if not chosen:
            raise ValueError(f"{grid.path}: no reference rise with omega in [{low}, {high}]")
    states, omegas = [], []
    for i in chosen:
        rise = grid.controller(i).reference[:-1]
        states.append(rise)
        omegas.append(np.full(len(rise), float(grid.omegas[i])))
    return np.concatenate(states), np.concatenate(omegas)
