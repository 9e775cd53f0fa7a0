"""Demo "subjects": simulated people at known omegas, recorded like a motion-capture lab.

Each subject has a body of its own size and a true omega; its trials are episodes of the
template dataset's policy for that omega (of a conditioned dataset: its conditioned policy, for
any omega), played on the subject's body, with the COM path
resampled to the lab's rate (default 100 Hz) and Gaussian measurement noise added. The CSVs use
the schema the IRL tools read, and ``truth.csv`` (subject, omega) lets a newcomer compare true and
estimated omega.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from comtraj import ComTrajectory, load_dataset, write_csv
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


def record_trial(time: np.ndarray, com_x: np.ndarray, com_y: np.ndarray, rate_hz: float,
                 noise_m: float, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Resample a simulated COM path at ``rate_hz`` (cubic) and add measurement noise (m)."""
    t = np.arange(0.0, time[-1] + 1e-9, 1.0 / rate_hz)
    x = CubicSpline(time, com_x)(t) + rng.normal(0, noise_m, t.size)
    y = CubicSpline(time, com_y)(t) + rng.normal(0, noise_m, t.size)
    return t, x, y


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
            t, x, y = record_trial(episode.time, episode.com_x, episode.com_y, rate_hz,
                                   noise_mm / 1000.0, rng)
            recorded.append(ComTrajectory(t, x, y, subject=s.name, trial=len(recorded) + 1,
                                          source=f"simulated {s.name}"))
        if recorded:
            write_csv(out / f"{s.name}.csv", recorded)
        summary.append({"subject": s.name, "omega": s.omega, "height": s.height,
                        "mass": s.mass, "sex": s.sex, "trials": len(recorded),
                        "attempts": attempts})
    with open(out / "truth.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)
    return summary
