"""Template datasets from the reference optimal-control solver (:mod:`squatsim.optimal.nlp`).

The comtraj template format of Algorithm 4, with one optimal rise per (omega, trial) unit in
place of PPO's top-10 episodes: trial 1 starts from the env's noise-free squat, the other trials
from start poses perturbed by uniform noise on the joint angles (the spread IRL-DANN needs).
Every solution is replayed in the simulator, and the replay is what the unit stores. Units are
written as they finish, so a re-run resumes; the manifest records how the spread was made.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from comtraj import (
    RISE_END,
    RISE_ONSET,
    Episode,
    SimulationBank,
    TrajectoryError,
    area,
    observe,
    omega_folder,
    resample_x_of_y,
    rise_duration,
    unit_exists,
    write_manifest,
    write_unit,
)
from plumbing.files import atomic_file, write_json_atomic
from squatsim.optimal.nlp import (
    ANCHOR_OMEGAS,
    CONTROL_DT,
    AnchoredSolver,
    OptimalConfig,
    OptimalSolver,
    load_solution,
    replay,
    save_solution,
    start_state,
)
from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.task import WELL_POSED_PHYSICS, WELL_POSED_TASK, TaskConfig

GRID = tuple(round(0.1 * i, 1) for i in range(11))


def perturbed_starts(body: BodyModel, trials: int, noise: float, seed: int) -> np.ndarray:
    """``trials`` start states (6,): the noise-free squat first, then angles perturbed by
    uniform noise of ``noise`` rad (velocities at rest), from ``numpy.random.SeedSequence``."""
    base = start_state(body)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    starts = [base]
    for _ in range(trials - 1):
        x = base.copy()
        x[:3] += rng.uniform(-noise, noise, 3)
        starts.append(x)
    return np.array(starts)


def write_optimal_templates(
    out: str | Path,
    omegas: tuple[float, ...] = GRID,
    *,
    body: BodyModel = REFERENCE_BODY,
    trials: int = 3,
    start_noise: float = 0.03,
    seed: int = 0,
    task: dict | None = None,
    config: OptimalConfig | None = None,
    anchors: tuple[float, ...] = ANCHOR_OMEGAS,
    log=print,
) -> Path:
    """Solve every (omega, trial) and write the dataset to ``out`` (resumes finished units).

    Each unit is the better of two solves (:class:`~squatsim.optimal.nlp.AnchoredSolver`): warm
    from the unit before it (odd trials up the omegas, even trials down), and from the nearest
    cold anchor of ``anchors``. The solutions and anchors are kept (``out/solutions``,
    ``out/anchors``), so that a resumed run goes on exactly as one not stopped would."""
    task = dict(WELL_POSED_TASK if task is None else task)
    config = config or OptimalConfig(**WELL_POSED_PHYSICS)
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if not all(0.0 <= w <= 1.0 for w in omegas):
        raise ValueError(f"omegas must lie in [0, 1], got {list(omegas)}")
    out = Path(out)
    starts = perturbed_starts(body, trials, start_noise, seed)
    env_kwargs = {**task, **config.env_kwargs(), "body_height": body.height,
                  "body_mass": body.mass, "body_sex": body.sex}
    record = json.loads(json.dumps({
        "solver_kind": "optimal", "omegas": list(omegas), "trials": trials, "seed": seed,
        "spread": {"how": "start pose perturbed", "trial_1": "the env's noise-free squat",
                   "others": f"joint angles + uniform noise of +-{start_noise} rad, at rest",
                   "seed": seed},
        "body": {"height": body.height, "mass": body.mass, "sex": body.sex},
        "task": task, "optimal": asdict(config),
        "starts": _starts_record(anchors),
        "solver": {"kind": "optimal", "env_kwargs": env_kwargs},
    }))
    manifest = out / "manifest.json"
    if manifest.exists():  # a resumed dataset must be the one it was begun as
        _refuse_other_settings(manifest, json.loads(manifest.read_text()).get("config", {}),
                               record, tuple(record), "config.")
    else:
        write_manifest(out, record)
    solver = AnchoredSolver(body, TaskConfig(**task), config, anchors, log=log,
                            cache=out / "anchors")
    for trial, x0 in enumerate(starts, start=1):
        # up the omegas, then down for the next trial: each solve's chain seed is the omega
        # next to it, not the other end of the grid
        for omega in (omegas if trial % 2 else omegas[::-1]):
            solution = out / "solutions" / f"{omega_folder(omega)}_trial_{trial:03d}.npz"
            if unit_exists(out, omega, trial):
                if solution.exists():  # the next unit starts from it, as in a run not stopped
                    solver.chain.last = load_solution(solution)
                continue
            t0 = time.perf_counter()
            sol = solver.solve(float(omega), start=x0)
            save_solution(sol, solution)
            rep = replay(sol, body, TaskConfig(omega=float(omega), **task), start=x0,
                         config=config)
            episode = Episode(time=rep.time, com_x=rep.com[:, 0], com_y=rep.com[:, 1],
                              torque=rep.torque, episode_return=rep.episode_return,
                              success=rep.success, seed=trial,
                              termination_reason=rep.termination_reason)
            write_unit(out, float(omega), trial, [episode], top_k=1, seed=seed, metadata={
                "start": x0.tolist(), "steps": sol.steps, "converged": sol.converged,
                "status": sol.status, "predicted_return": sol.predicted_return,
                "start_won": solver.last_won, "returns_tried": solver.last_tries,
                "solve_seconds": round(time.perf_counter() - t0, 3)})
            log(f"omega {omega:.2f} trial {trial}: {rep.termination_reason}, return "
                f"{rep.episode_return:.2f} (solver {sol.predicted_return:.2f}), "
                f"{sol.duration:.2f} s rise, {time.perf_counter() - t0:.1f} s")
    return out


def tradeoff_study(omegas: tuple[float, ...] = GRID, *,
                   time_limits: tuple[float, ...] = (8.0, 12.0),
                   body: BodyModel = REFERENCE_BODY, task: dict | None = None,
                   config: OptimalConfig | None = None, log=print) -> dict:
    """What omega does to the optimum, and whether the time limit matters (issue 11, section 2).

    Solves the grid from the noise-free start under each time limit, replays every solution in
    the simulator, and returns per (limit, omega) the steps, returns, normalised area and total
    torque (N m s, the sum over joints of the time integral of |torque|), the Spearman
    correlations with omega under the first limit, and the largest relative difference in rise
    duration and mean absolute difference of the normalised path between the limits.
    """
    from scipy.stats import spearmanr

    task = dict(WELL_POSED_TASK if task is None else task)
    config = config or OptimalConfig(**WELL_POSED_PHYSICS)
    rows: dict[float, list[dict]] = {}
    for limit in time_limits:
        solver = OptimalSolver(body, TaskConfig(**task, time_limit=limit), config)
        rows[limit] = []
        for omega in omegas:
            t0 = time.perf_counter()
            sol = solver.solve(float(omega))
            rep = replay(sol, body, TaskConfig(omega=float(omega), time_limit=limit, **task),
                         config=config)
            path = resample_x_of_y((rep.com[:, 0], rep.com[:, 1]))
            row = {"omega": float(omega), "time_limit": limit, "steps": sol.steps,
                   "duration": sol.duration, "solver_return": sol.predicted_return,
                   "env_return": rep.episode_return, "outcome": rep.termination_reason,
                   "area": float(area(path)),
                   "total_torque": float(np.abs(rep.torque).sum() * (rep.time[1] - rep.time[0])),
                   "peak_lean": float(rep.com[:, 0].max()), "path": path.tolist(),
                   "seconds": round(time.perf_counter() - t0, 2)}
            rows[limit].append(row)
            log(f"limit {limit:g} s, omega {omega:.1f}: {row['outcome']}, {row['duration']:.2f} s, "
                f"return {row['env_return']:.2f} (solver {row['solver_return']:.2f}), area "
                f"{row['area']:.3f}, torque {row['total_torque']:.0f} N m s, {row['seconds']} s")
    first, *others = time_limits
    base = rows[first]
    w = [r["omega"] for r in base]
    summary = {key: float(spearmanr(w, [r[key] for r in base])[0])
               for key in ("area", "total_torque", "duration", "peak_lean")}
    for limit in others:
        summary[f"duration_rel_diff_{limit:g}"] = max(
            abs(a["duration"] - b["duration"]) / a["duration"] for a, b in zip(base, rows[limit]))
        summary[f"path_mad_{limit:g}"] = max(
            float(np.mean(np.abs(np.subtract(a["path"], b["path"]))))
            for a, b in zip(base, rows[limit]))
    summary["all_stood_up"] = all(r["outcome"] == "success" for rs in rows.values() for r in rs)
    return {"rows": {f"{k:g}": v for k, v in rows.items()}, "summary": summary,
            "task": task, "optimal": asdict(config)}


#: solver settings added after sets were recorded, at the values those sets were made with: the
#: pattern search before the parabola (docs/deviations.md O2), no effort floor before it (O13)
_SOLVER_BEFORE = {"search": "pattern", "effort_floor": 0.0}


def with_solver_settings(record: dict) -> dict:
    """A record whose solver settings (``"optimal"``) name the ones added since it was made."""
    if isinstance(record.get("optimal"), dict):
        record = {**record, "optimal": {**_SOLVER_BEFORE, **record["optimal"]}}
    return record


def _refuse_other_settings(path: Path, recorded: dict, wanted: dict, keys: tuple[str, ...],
                           prefix: str = "") -> None:
    """``ValueError`` naming ``path`` and the first of ``keys`` whose recorded value is not the
    one a resumed run would use: a folder is resumed only with the settings it was begun with
    (solver settings added since it was made at the values it was made with,
    :func:`with_solver_settings`)."""
    recorded = with_solver_settings(recorded)
    for key in keys:
        if recorded.get(key) != wanted[key]:
            raise ValueError(f"{path}: field '{prefix}{key}' is {recorded.get(key)!r}, not "
                             f"{wanted[key]!r}: it was begun with other settings (resume it "
                             f"with those, or give another --out)")


def _starts_record(anchors: tuple[float, ...]) -> str:
    """How each solve was started, for the config a dataset or bank records."""
    return (f"two per rise, the better kept: the rise solved before it (warm chain, bank rises "
            f"in order of omega) and the nearest "
            f"cold anchor at omegas {[float(w) for w in anchors]}")


# -- banks of optimal rises (parameter recovery, issue 11 section 4) ---------------------------

#: what must agree between banks for their rise ``i`` to be the same draw (omega and start)
_DRAW_FIELDS = ("seed", "omega", "start_noise_rad", "body", "task")


def solve_bank(out: str | Path, n: int, *, seed: int = 0, body: BodyModel = REFERENCE_BODY,
               start_noise: float = 0.03, task: dict | None = None,
               config: OptimalConfig | None = None, shard: int = 0, shards: int = 1,
               anchors: tuple[float, ...] = ANCHOR_OMEGAS, log=print) -> Path:
    """Solve ``n`` optimal rises at omegas drawn uniformly from [0, 1], each from its own start
    perturbed by uniform noise of ``start_noise`` rad on the joint angles, and replay each in
    the simulator; one JSON record per rise in ``out/solutions`` (finished ones are skipped, so
    a re-run resumes). ``shard`` of ``shards`` takes every ``shards``-th draw, so that several
    processes can share one bank. Draw ``i`` depends on ``seed`` and ``i`` only, so a larger
    ``n`` extends a bank. Rises are solved in order of omega, each warm-started from the last."""
    task = dict(WELL_POSED_TASK if task is None else task)
    config = config or OptimalConfig(**WELL_POSED_PHYSICS)
    if n < 1 or not 0 <= shard < shards:
        raise ValueError(f"solve_bank: need n >= 1 and 0 <= shard < shards, got {n}, "
                         f"{shard}, {shards}")
    # draw i comes from its own stream, so a bank of n is the first n of a larger one
    draws = [np.random.default_rng(np.random.SeedSequence([seed, i])).uniform(0.0, 1.0, 4)
             for i in range(n)]
    omegas = np.array([d[0] for d in draws])
    noise = np.array([start_noise * (2.0 * d[1:] - 1.0) for d in draws])
    if not anchors:
        raise ValueError("solve_bank: give at least one anchor omega")
    anchor_omegas = tuple(float(w) for w in anchors)
    out = Path(out)
    (out / "solutions").mkdir(parents=True, exist_ok=True)
    config_path = out / "config.json"
    begun = json.loads(json.dumps({
        "n": n, "seed": seed, "omega": "uniform on [0, 1]", "start_noise_rad": start_noise,
        "body": {"height": body.height, "mass": body.mass, "sex": body.sex}, "task": task,
        "optimal": asdict(config), "starts": _starts_record(anchor_omegas)}))
    if config_path.exists():  # a resumed bank keeps the settings it was begun with, and grows
        record = json.loads(config_path.read_text())
        _refuse_other_settings(config_path, record, begun, (*_DRAW_FIELDS, "optimal", "starts"))
        if n > record.get("n", 0):
            config_path.write_text(json.dumps({**record, "n": n}, indent=1))
    else:
        config_path.write_text(json.dumps(begun, indent=1))
    solver = AnchoredSolver(body, TaskConfig(**task), config, anchor_omegas, log=log,
                            cache=out / "anchors")
    todo = [i for i in sorted(range(shard, n, shards), key=lambda j: omegas[j])
            if not (out / "solutions" / f"{i:05d}.json").exists()]
    for i in todo:
        path = out / "solutions" / f"{i:05d}.json"
        x0 = start_state(body)
        x0[:3] += noise[i]
        t0 = time.perf_counter()
        sol = solver.solve(float(omegas[i]), start=x0)
        rep = replay(sol, body, TaskConfig(omega=float(omegas[i]), **task), start=x0,
                     config=config)
        record = {"index": i, "omega": float(omegas[i]), "start": x0.tolist(),
                  "steps": sol.steps, "converged": sol.converged, "status": sol.status,
                  "predicted_return": sol.predicted_return,
                  "episode_return": rep.episode_return, "success": rep.success,
                  "start_won": solver.last_won, "returns_tried": solver.last_tries,
                  "termination_reason": rep.termination_reason, "time": rep.time.tolist(),
                  "com": rep.com.tolist(), "solve_seconds": round(time.perf_counter() - t0, 2)}
        with atomic_file(path, "w") as fh:
            json.dump(record, fh)
        log(f"rise {i}: omega {omegas[i]:.3f}, {rep.termination_reason}, {sol.duration:.2f} s, "
            f"return {rep.episode_return:.2f} (solver {sol.predicted_return:.2f}), "
            f"{record['solve_seconds']} s")
    return out


def solution_files(out: str | Path, n: int | None = None) -> list[Path]:
    """The rise records :func:`solve_bank` wrote in ``out/solutions`` (draw ``i`` is
    ``{i:05d}.json``), in draw order; with ``n``, those of draws ``0 .. n-1`` only."""
    return sorted(f for f in (Path(out) / "solutions").glob("*.json")
                  if n is None or (f.stem.isdigit() and int(f.stem) < n))


def merge_banks(sources: list[str | Path], out: str | Path) -> Path:
    """The best solution of each draw over banks of the same draws (``solve_bank`` with the
    same seed, start noise, body and task, solved by different searches): a multi-start solve
    put together from finished banks. Per draw index the kept rise is the one that stood up in
    the simulator, then converged, then has the highest solver return; the record notes which
    bank it came from. Writes ``out/solutions`` and ``out/config.json`` (the sources and their
    solver settings); :func:`bank_from_solutions` reads it like any bank."""
    roots = [Path(s) for s in sources]
    if len(roots) < 2:
        raise ValueError("merge_banks: give at least two banks")
    configs = []
    for root in roots:
        try:
            configs.append(json.loads((root / "config.json").read_text()))
        except (OSError, ValueError) as err:
            raise ValueError(f"{root / 'config.json'}: not a bank's config ({err})") from None
    for root, config in zip(roots[1:], configs[1:]):
        for key in _DRAW_FIELDS:
            if config.get(key) != configs[0].get(key):
                raise ValueError(f"{root / 'config.json'}: field {key!r} is {config.get(key)!r},"
                                 f" not {configs[0].get(key)!r} as in {roots[0]}: not the same "
                                 f"draws")
    best: dict[int, tuple[tuple, dict]] = {}
    for root in roots:
        for f in solution_files(root):
            try:
                rec = json.loads(f.read_text())
                key = (bool(rec["success"]), bool(rec["converged"]),
                       float(rec["predicted_return"]))
                index = int(rec["index"])
            except (OSError, ValueError, KeyError, TypeError) as err:
                raise ValueError(f"{f}: not a bank rise record ({err!r})") from None
            if index not in best or key > best[index][0]:  # the first bank wins a tie
                best[index] = (key, {**rec, "merged_from": str(root)})
    if not best:
        raise ValueError(f"merge_banks: no solutions/*.json in {[str(r) for r in roots]}")
    out = Path(out)
    (out / "solutions").mkdir(parents=True, exist_ok=True)
    for index, (_, rec) in sorted(best.items()):
        with atomic_file(out / "solutions" / f"{index:05d}.json", "w") as fh:
            json.dump(rec, fh)
    write_json_atomic(out / "config.json", {
        **{k: configs[0].get(k) for k in _DRAW_FIELDS}, "n": max(best) + 1,
        "starts": "the best of each draw over the merged banks (stood up, converged, then the "
                  "highest solver return)",
        "merged": [{"bank": str(r), "n": c.get("n"), "optimal": c.get("optimal"),
                    "starts": c.get("starts"),
                    "kept": sum(rec["merged_from"] == str(r) for _, rec in best.values())}
                   for r, c in zip(roots, configs)]}, sort_keys=False)
    return out


def bank_from_solutions(out: str | Path, *, rate: float = 100.0, noise: float = 0.002,
                        seed: int = 0, n_points: int = 60,
                        rise_window: tuple[float, float] = (RISE_ONSET, RISE_END),
                        n: int | None = None, observations: int = 1) -> SimulationBank:
    """The :class:`comtraj.SimulationBank` of the rises :func:`solve_bank` wrote: each
    successful rise observed at ``rate`` Hz with Gaussian noise of ``noise`` m
    (:func:`comtraj.observe`), then its x = f(y) path and its rise duration by the rule used for
    recorded data (:func:`comtraj.rise_duration` with ``rise_window``, the onset and end
    fractions, recorded in the bank for timing recorded trials alike). With ``n``, only draws
    ``0 .. n-1`` (a bank since grown by a larger ``n`` gives the same smaller bank). Rises that
    failed are dropped and counted. With ``observations`` > 1 each rise is observed that many
    times, each with noise of its own, in rows that share the rise's group: more draws of the
    measurement for the same solves (1 gives the bank of one observation a rise)."""
    if not (isinstance(observations, int) and observations >= 1):
        raise ValueError(f"observations: need a whole number >= 1, got {observations!r}")
    low, high = rise_window
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"rise window: need 0 <= onset < end <= 1, got {low}, {high}")
    root = Path(out)
    files = solution_files(root, n)
    if not files:
        raise ValueError(f"{root}: no solutions/*.json (run solve_bank first)")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    keep_w, keep_x, keep_d, keep_i = [], [], [], []
    counts = {"solutions": len(files), "success": 0, "usable": 0}
    for f in files:
        rec = json.loads(f.read_text())
        if not rec["success"]:
            continue
        counts["success"] += 1
        for _ in range(observations):
            t, com = observe(np.array(rec["time"]), np.array(rec["com"]), rate, noise, rng)
            try:
                x = resample_x_of_y((com[:, 0], com[:, 1]), n_points)
                d = rise_duration(t, com[:, 0], com[:, 1], low, high)
            except TrajectoryError:
                continue
            counts["usable"] += 1
            keep_w.append(rec["omega"])
            keep_x.append(x)
            keep_d.append(d)
            keep_i.append(rec["index"])
    if not keep_w:
        raise ValueError(f"{root}: no successful rise to put in the bank")
    config = json.loads((root / "config.json").read_text())
    meta = {"source": "squatsim.optimal (reference optimal-control solver)",
            "solutions": str(root), "config": config, "counts": counts, "synthetic": False,
            "observation": {"rate_hz": rate, "noise_m": noise, "seed": seed,
                            "per_rise": observations},
            "duration": f"rise onset to end, {low:.0%} to {high:.0%} of the rise "
                        f"(comtraj.rise_duration)", "rise_window": [low, high], "index": keep_i}
    return SimulationBank(omega=np.array(keep_w), X=np.array(keep_x),
                          group=np.array(keep_i, dtype=np.int64), meta=meta,
                          duration=np.array(keep_d))


def lean_study(omegas: tuple[float, ...] = (0.0, 0.5, 1.0),
               caps: tuple[float, ...] = (0.4, 0.3, 0.2), *, body: BodyModel = REFERENCE_BODY,
               task: dict | None = None, config: OptimalConfig | None = None,
               log=print) -> list[dict]:
    """What the forward lean is worth: the optimum at each omega with the COM's lean ahead of
    the MTP capped at each of ``caps`` (m, :attr:`OptimalConfig.max_com_x`) against the free
    optimum, from the noise-free start. Per (omega, cap): return, its effort and safety parts,
    rise duration, peak lean, normalised area and total torque of the replay."""
    task = dict(WELL_POSED_TASK if task is None else task)
    config = config or OptimalConfig(**WELL_POSED_PHYSICS)
    rows = []
    for omega in omegas:
        solver_free = OptimalSolver(body, TaskConfig(**task), config)
        free = solver_free.solve(float(omega))
        for cap in (None, *caps):
            cfg = replace(config, max_com_x=cap)
            sol = free if cap is None else OptimalSolver(body, TaskConfig(**task), cfg).solve(
                float(omega), warm_start=free)
            rep = replay(sol, body, TaskConfig(omega=float(omega), **task), config=config)
            effort = float(np.sum(sol.action[:-1] ** 2) / 3.0)
            row = {"omega": float(omega), "max_com_x": cap, "converged": sol.converged,
                   "steps": sol.steps, "duration": sol.duration,
                   "solver_return": sol.predicted_return, "env_return": rep.episode_return,
                   "outcome": rep.termination_reason, "effort_sum": effort,
                   "peak_lean": float(rep.com[:, 0].max()),
                   "area": float(area(resample_x_of_y((rep.com[:, 0], rep.com[:, 1])))),
                   "total_torque": float(np.abs(rep.torque).sum() * CONTROL_DT)}
            rows.append(row)
            log(f"omega {omega:.1f}, lean cap {cap}: {row['outcome']}, return "
                f"{row['env_return']:.2f}, effort {effort:.1f}, {sol.duration:.2f} s, peak lean "
                f"{row['peak_lean']:.2f} m, area {row['area']:.3f}")
    return rows
