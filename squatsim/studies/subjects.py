"""Demo "subjects": simulated people at known omegas, recorded like a motion-capture lab.

Each subject has a body of its own size and a true omega; its trials are episodes of the
template dataset's policy for that omega (of a conditioned dataset: its conditioned policy, for
any omega), played on the subject's body, with the COM path
resampled to the lab's rate (default 100 Hz) and Gaussian measurement noise added. The CSVs use
the schema the IRL tools read, and ``truth.csv`` (subject, omega) lets a newcomer compare true and
estimated omega; ``config.json`` records how they were made (player, task, lab, seeds: subject
``k``'s attempt ``a`` plays from ``derived_seed("subject", seed, k, a)``, :mod:`squatsim.seeds`;
a ``config.json`` without ``seeding`` was made by its legacy seeds, ``seeding="legacy"``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from comtraj import LEGACY_SEEDING, SEEDING, ComTrajectory, load_dataset, observe, write_csv
from plumbing.files import write_json_atomic, write_rows
from squatsim.envs.rollout import load_policy, run_episode
from squatsim.envs.squat_to_stand import SquatToStandEnv
from squatsim.physics.body import BodyModel
from squatsim.seeds import derived_seed


@dataclass(frozen=True)
class DemoSubject:
    name: str
    omega: float
    height: float
    mass: float
    sex: str = "male"


DEFAULT_SUBJECTS = (
    DemoSubject("subject01", 0.2, 1.68, 64.0, "male"),
    DemoSubject("subject02", 0.5, 1.80, 82.0, "male"),
    DemoSubject("subject03", 0.8, 1.64, 58.0, "female"),
    DemoSubject("subject04", 1.0, 1.72, 70.0, "female"),
)


def simulate_subjects(
    templates: str | Path,
    out: str | Path,
    subjects: tuple[DemoSubject, ...] = DEFAULT_SUBJECTS,
    trials: int = 5,
    rate_hz: float = 100.0,
    noise_mm: float = 2.0,
    seed: int = 0,
    max_attempts: int = 20,
    seeding: str = SEEDING,
) -> list[dict]:
    """Write one CSV per subject (successful trials only) and ``truth.csv``; return a summary."""
    ds = load_dataset(templates)
    root = Path(templates)
    config = ds.manifest.get("config", {})
    env_kwargs = dict(config.get("solver", {}).get("env_kwargs", {}))
    conditioned = config.get("solver_kind") == "conditioned"
    plays = []
    for s in subjects:  # every subject's policy is found before anything is played
        units = ds.usable_units if conditioned else [
            u for u in ds.usable_units if np.isclose(u.omega, s.omega)]
        if not units:
            raise ValueError(f"{templates}: no usable policy for omega={s.omega} ({s.name})")
        plays.append(max(units, key=lambda u: u.success_rate))

    def attempts(k: int, s: DemoSubject, body: BodyModel) -> Iterator[Attempt]:
        policy = load_policy(root / plays[k].metadata["policy"])
        extra = {"omega_range": (s.omega, s.omega)} if conditioned else {}
        env = SquatToStandEnv(omega=s.omega, body=body, **env_kwargs, **extra)
        for attempt in range(max_attempts):
            episode = run_episode(env, policy,
                                  seed=derived_seed("subject", seed, k, attempt, seeding=seeding))
            yield Attempt(episode.success, episode.termination_reason, episode.time,
                          np.column_stack([episode.com_x, episode.com_y]))

    return _record_subjects(out, subjects, trials, rate_hz, noise_mm, seed, seeding, attempts,
                            source="simulated {name}",
                            player={"templates": str(templates), "env_kwargs": env_kwargs})


def simulate_optimal_subjects(
    out: str | Path,
    subjects: tuple[DemoSubject, ...] = DEFAULT_SUBJECTS,
    trials: int = 5,
    rate_hz: float = 100.0,
    noise_mm: float = 2.0,
    seed: int = 0,
    start_noise: float = 0.03,
    log=print,
    seeding: str = SEEDING,
) -> list[dict]:
    """As :func:`simulate_subjects`, but each trial is the reference solver's optimum
    (:mod:`squatsim.optimal.nlp`) for the subject's own body and omega in the well-posed task, from
    a start perturbed by ``start_noise`` rad (:func:`squatsim.optimal.reference.perturbed_starts`;
    the
    first trial from the noise-free squat), replayed in the simulator. Each trial is solved as
    template units are (:class:`~squatsim.optimal.nlp.AnchoredSolver`), so that subjects and
    templates sit in the same families of optima."""
    from squatsim.optimal.nlp import AnchoredSolver, OptimalConfig, replay
    from squatsim.optimal.reference import perturbed_starts
    from squatsim.physics.task import WELL_POSED_PHYSICS, WELL_POSED_TASK, TaskConfig

    config = OptimalConfig(**WELL_POSED_PHYSICS)
    starts_rule = ("seed + 1000 k" if seeding == LEGACY_SEEDING
                   else "squatsim.seeds.derived_seed('starts', seed, k)")

    def attempts(k: int, s: DemoSubject, body: BodyModel) -> Iterator[Attempt]:
        solver = AnchoredSolver(body, TaskConfig(**WELL_POSED_TASK), config)
        task = TaskConfig(omega=s.omega, **WELL_POSED_TASK)
        starts_seed = derived_seed("starts", seed, k, seeding=seeding)
        for x0 in perturbed_starts(body, trials, start_noise, starts_seed):
            rep = replay(solver.solve(s.omega, start=x0), body, task, start=x0, config=config)
            yield Attempt(rep.success, rep.termination_reason, rep.time, rep.com)

    return _record_subjects(out, subjects, trials, rate_hz, noise_mm, seed, seeding, attempts,
                            source="simulated {name} (optimal)", log=log, player={
                                "solver": "optimal", "task": dict(WELL_POSED_TASK),
                                "physics": dict(WELL_POSED_PHYSICS),
                                "start_noise_rad": start_noise,
                                "starts": "trial 1 the noise-free squat, the others perturbed "
                                          f"(squatsim.optimal.reference.perturbed_starts, "
                                          f"{starts_rule} for subject k)"})


def simulate_noisy_subjects(
    out: str | Path,
    reference: str | Path,
    subjects: tuple[DemoSubject, ...] = DEFAULT_SUBJECTS,
    trials: int = 5,
    rate_hz: float = 100.0,
    noise_mm: float = 2.0,
    seed: int = 0,
    max_attempts: int = 20,
    log=print,
) -> list[dict]:
    """As :func:`simulate_subjects`, but each subject is the noisy body's reference for its own
    body and omega (:func:`~squatsim.optimal.stochastic.solve_stochastic`, in the task, solver
    and noise of the reference grid ``reference``, which the templates were made from), and its
    attempts are noisy executions of it: the body's motor noise, the env's noisy start, attempt
    ``a`` of subject ``k`` seeded ``derived_seed("subject", seed, k, 0) + a``."""
    from dataclasses import replace

    from squatsim.optimal.noisy_reference import ReferenceGrid
    from squatsim.optimal.stochastic import solve_stochastic
    from squatsim.optimal.tracking import closed_loop_rollouts
    from squatsim.physics.task import TERMINATION_REASONS, TaskConfig

    grid = ReferenceGrid.open(reference)
    task, config, stochastic = TaskConfig(**grid.task), grid.config, grid.stochastic

    def attempts(k: int, s: DemoSubject, body: BodyModel) -> Iterator[Attempt]:
        sol = solve_stochastic(s.omega, body=body, task=task, config=config,
                               stochastic=stochastic)
        if log:
            log(f"{s.name}: the reference for its body at omega {s.omega:g}: "
                f"{sol.nominal.steps} steps, {sol.solve_seconds:.0f} s CPU")
        runs = closed_loop_rollouts(sol.controller, s.omega, stochastic.start_noise,
                                    max_attempts, derived_seed("subject", seed, k, 0),
                                    body=body, task=replace(task, omega=s.omega),
                                    config=config, motor_noise=stochastic.motor_noise)
        for i in range(max_attempts):
            yield Attempt(bool(runs.success[i]), TERMINATION_REASONS[int(runs.code[i])],
                          *runs.path(i))

    return _record_subjects(out, subjects, trials, rate_hz, noise_mm, seed, SEEDING, attempts,
                            source="simulated {name} (noisy reference)", log=log, player={
                                "solver": "noisy reference", "task": grid.task,
                                "optimal": asdict(config), "stochastic": stochastic.record(),
                                "reference": {k: v for k, v in grid.record().items()
                                              if k != "path"},
                                "reference_path": str(reference),
                                "attempts": "noisy executions of the subject's own reference: "
                                            "the body's motor noise and the env's start noise, "
                                            "attempt a seeded derived_seed('subject', seed, k, "
                                            "0) + a"})


@dataclass(frozen=True)
class Attempt:
    """One attempt of a subject to stand up: its outcome and COM path (time (T,), com (T, 2))."""

    success: bool
    outcome: str
    time: np.ndarray
    com: np.ndarray


def _record_subjects(out: str | Path, subjects: tuple[DemoSubject, ...], trials: int,
                     rate_hz: float, noise_mm: float, seed: int, seeding: str,
                     attempts: Callable[[int, DemoSubject, BodyModel], Iterator[Attempt]],
                     source: str, player: dict, log=None) -> list[dict]:
    """The lab: each subject's attempts until ``trials`` succeed, each success resampled to
    ``rate_hz`` with Gaussian noise of ``noise_mm``; one CSV per subject, ``truth.csv`` and
    ``config.json`` (``player``: who played the trials, the lab's settings, the seed and its
    ``seeding``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "config.json", {
        "player": player, "trials": trials, "rate_hz": rate_hz, "noise_mm": noise_mm,
        "seed": seed, "seeding": seeding, "subjects": [asdict(s) for s in subjects]})
    rng = np.random.default_rng(seed)
    summary = []
    for k, s in enumerate(subjects):
        body = BodyModel.from_anthropometry(s.height, s.mass, s.sex)  # type: ignore[arg-type]
        recorded, tried = [], 0
        for attempt in attempts(k, s, body):
            tried += 1
            if log:
                log(f"{s.name} trial {len(recorded) + 1}: {attempt.outcome}")
            if attempt.success:
                t, com = observe(attempt.time, attempt.com, rate_hz, noise_mm / 1000.0, rng)
                recorded.append(ComTrajectory(t, com[:, 0], com[:, 1], subject=s.name,
                                              trial=len(recorded) + 1,
                                              source=source.format(name=s.name)))
            if len(recorded) == trials:
                break
        if recorded:
            write_csv(out / f"{s.name}.csv", recorded)
        summary.append({"subject": s.name, "omega": s.omega, "height": s.height,
                        "mass": s.mass, "sex": s.sex, "trials": len(recorded),
                        "attempts": tried})
    write_rows(out / "truth.csv", summary)
    return summary
