"""Demo "subjects": simulated people at known omegas, recorded like a motion-capture lab.

Each subject has a body of its own size and a true omega; its trials are episodes of the
template dataset's policy for that omega (of a conditioned dataset: its conditioned policy, for
any omega), played on the subject's body, with the COM path
resampled to the lab's rate (default 100 Hz) and Gaussian measurement noise added. The CSVs use
the schema the IRL tools read, and ``truth.csv`` (subject, omega) lets a newcomer compare true and
estimated omega.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from comtraj import ComTrajectory, load_dataset, observe, write_csv
from comtraj.files import write_rows
from squatsim.body import BodyModel
from squatsim.envs.squat_to_stand import SquatToStandEnv
from squatsim.rollout import load_policy, run_episode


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
) -> list[dict]:
    """Write one CSV per subject (successful trials only) and ``truth.csv``; return a summary."""
    ds = load_dataset(templates)
    root, out = Path(templates), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config = ds.manifest.get("config", {})
    env_kwargs = dict(config.get("solver", {}).get("env_kwargs", {}))
    conditioned = config.get("solver_kind") == "conditioned"
    rng = np.random.default_rng(seed)
    summary = []
    for k, s in enumerate(subjects):
        units = ds.usable_units if conditioned else [
            u for u in ds.usable_units if np.isclose(u.omega, s.omega)]
        if not units:
            raise ValueError(f"{templates}: no usable policy for omega={s.omega} ({s.name})")
        unit = max(units, key=lambda u: u.success_rate)
        policy = load_policy(root / unit.metadata["policy"])
        body = BodyModel.from_anthropometry(s.height, s.mass, s.sex)  # type: ignore[arg-type]
        extra = {"omega_range": (s.omega, s.omega)} if conditioned else {}
        env = SquatToStandEnv(omega=s.omega, body=body, **env_kwargs, **extra)
        recorded, attempts = [], 0
        while len(recorded) < trials and attempts < max_attempts:
            episode = run_episode(env, policy, seed=seed + 1000 * k + attempts)
            attempts += 1
            if not episode.success:
                continue
            t, com = observe(episode.time, np.column_stack([episode.com_x, episode.com_y]),
                             rate_hz, noise_mm / 1000.0, rng)
            recorded.append(ComTrajectory(t, com[:, 0], com[:, 1], subject=s.name,
                                          trial=len(recorded) + 1, source=f"simulated {s.name}"))
        if recorded:
            write_csv(out / f"{s.name}.csv", recorded)
        summary.append({"subject": s.name, "omega": s.omega, "height": s.height,
                        "mass": s.mass, "sex": s.sex, "trials": len(recorded),
                        "attempts": attempts})
    write_rows(out / "truth.csv", summary)
    return summary


def simulate_optimal_subjects(
    out: str | Path,
    subjects: tuple[DemoSubject, ...] = DEFAULT_SUBJECTS,
    trials: int = 5,
    rate_hz: float = 100.0,
    noise_mm: float = 2.0,
    seed: int = 0,
    start_noise: float = 0.03,
    log=print,
) -> list[dict]:
    """As :func:`simulate_subjects`, but each trial is the reference solver's optimum
    (:mod:`squatsim.optimal`) for the subject's own body and omega in the well-posed task, from
    a start perturbed by ``start_noise`` rad (:func:`squatsim.reference.perturbed_starts`; the
    first trial from the noise-free squat), replayed in the simulator. Each trial is solved as
    template units are (:class:`~squatsim.optimal.AnchoredSolver`), so that subjects and
    templates sit in the same families of optima."""
    from squatsim.optimal import AnchoredSolver, OptimalConfig, replay
    from squatsim.reference import perturbed_starts
    from squatsim.task import WELL_POSED_PHYSICS, WELL_POSED_TASK, TaskConfig

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config = OptimalConfig(**WELL_POSED_PHYSICS)
    rng = np.random.default_rng(seed)
    summary = []
    for k, s in enumerate(subjects):
        body = BodyModel.from_anthropometry(s.height, s.mass, s.sex)  # type: ignore[arg-type]
        solver = AnchoredSolver(body, TaskConfig(**WELL_POSED_TASK), config)
        task = TaskConfig(omega=s.omega, **WELL_POSED_TASK)
        recorded = []
        for x0 in perturbed_starts(body, trials, start_noise, seed + 1000 * k):
            rep = replay(solver.solve(s.omega, start=x0), body, task, start=x0, config=config)
            log(f"{s.name} trial {len(recorded) + 1}: {rep.termination_reason}")
            if not rep.success:
                continue
            t, com = observe(rep.time, rep.com, rate_hz, noise_mm / 1000.0, rng)
            recorded.append(ComTrajectory(t, com[:, 0], com[:, 1], subject=s.name,
                                          trial=len(recorded) + 1,
                                          source=f"simulated {s.name} (optimal)"))
        if recorded:
            write_csv(out / f"{s.name}.csv", recorded)
        summary.append({"subject": s.name, "omega": s.omega, "height": s.height,
                        "mass": s.mass, "sex": s.sex, "trials": len(recorded),
                        "attempts": trials})
    write_rows(out / "truth.csv", summary)
    return summary


