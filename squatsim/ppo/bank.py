"""Simulated (omega, trajectory) pairs from omega-conditioned policies, for posterior estimators.

One conditioned policy gives a trajectory for any omega, so a bank of simulations at omegas drawn
from a prior (or at chosen off-grid omegas) costs only rollouts. Each successful episode is
processed as in section 5.5 (the 60-point x = f(y) curve) and stored with its omega in a
:class:`comtraj.SimulationBank`; failed or unusable episodes are dropped and counted.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from comtraj import (
    RISE_END,
    RISE_ONSET,
    SEEDING,
    SimulationBank,
    TrajectoryError,
    observe,
    resample_x_of_y,
    rise_duration,
)
from squatsim.ppo.solver import SolverConfig, conditioned_env_kwargs, evaluate_policy
from squatsim.seeds import derived_seed


def conditioned_policies(templates: str | Path) -> tuple[list[Path], SolverConfig]:
    """The saved policies of a conditioned template dataset and its solver configuration."""
    root = Path(templates)
    manifest = root / "manifest.json"
    try:
        config = json.loads(manifest.read_text())["config"]
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{manifest}: not a template manifest ({err})") from None
    if config.get("solver_kind") != "conditioned":
        raise ValueError(f"{manifest}: field solver_kind: need 'conditioned' templates (made with "
                         f"--solver conditioned), got {config.get('solver_kind', 'per-omega')!r}")
    paths = sorted((root / "policies" / "conditioned").glob("trial_*/policy.zip"))
    if not paths:
        raise ValueError(f"{root}: no conditioned policies under policies/conditioned/")
    return paths, SolverConfig.from_dict(config["solver"])


def simulate_bank(
    templates: str | Path,
    omegas: np.ndarray,
    seed: int = 0,
    *,
    deterministic: bool = False,
    n_points: int = 60,
    chunk: int = 256,
    seeding: str = SEEDING,
    observation: tuple[float, float] | None = None,
    observations: int = 1,
    rise_window: tuple[float, float] = (RISE_ONSET, RISE_END),
) -> SimulationBank:
    """Roll out every conditioned policy of ``templates`` once per omega in ``omegas``.

    Episodes are split evenly over the policies; only successful, usable episodes are kept.
    Policy ``k``'s chunk from its omega ``start`` plays from the seed
    ``derived_seed("bank", seed, k, start)`` (:mod:`squatsim.seeds`; ``meta`` records
    ``seeding``; ``seeding="legacy"`` repeats a bank whose meta has none).
    Every rollout is an independent draw from the (fixed) simulator, so each is its own
    ``group``; which policy played it is in ``meta["policy_trial"]``; ``duration`` is the rise's
    duration by the rule used for recorded data (:func:`comtraj.rise_duration`, s).
    """
    from stable_baselines3 import PPO

    omegas = np.asarray(omegas, dtype=float)
    if not (isinstance(observations, int) and observations >= 1):
        raise ValueError(f"observations: need a whole number >= 1, got {observations!r}")
    if observations > 1 and observation is None:
        raise ValueError("observations: more than one needs an observation (rate, noise)")
    if observation is not None and not (observation[0] > 0 and observation[1] >= 0):
        raise ValueError(f"observation: need a rate > 0 Hz and a noise >= 0 m, got {observation}")
    low, high = rise_window
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"rise window: need 0 <= onset < end <= 1, got {low}, {high}")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    if omegas.ndim != 1 or not len(omegas) or not np.all((omegas >= 0) & (omegas <= 1)):
        raise ValueError("omegas: need a non-empty 1-D array in [0, 1]")
    paths, solver = conditioned_policies(templates)
    env_kwargs = conditioned_env_kwargs(solver)
    keep_w, keep_x, keep_t, keep_g, keep_d = [], [], [], [], []
    counts = {"episodes": 0, "success": 0, "usable": 0}
    for k, path in enumerate(paths):
        trial = int(path.parent.name.split("_")[1])
        model = PPO.load(path, device="cpu")
        mine = omegas[k::len(paths)]
        for start in range(0, len(mine), chunk):
            w = mine[start:start + chunk]
            first = derived_seed("bank", seed, k, start, seeding=seeding)
            episodes = evaluate_policy(model, w, len(w), seed=first, env_kwargs=env_kwargs,
                                       deterministic=deterministic)
            for wi, ep in zip(w, episodes):
                counts["episodes"] += 1
                if not ep.success:
                    continue
                counts["success"] += 1
                rise = counts["episodes"] - 1
                for t, cx, cy in _observed(ep, observation, observations, rng):
                    try:
                        x = resample_x_of_y((cx, cy), n_points)
                        d = rise_duration(t, cx, cy, low, high)
                    except TrajectoryError:
                        continue
                    counts["usable"] += 1
                    keep_x.append(x)
                    keep_w.append(wi)
                    keep_t.append(trial)
                    keep_g.append(rise)
                    keep_d.append(d)
    if not keep_w:
        raise ValueError(f"{templates}: no successful episode to put in the bank")
    meta = {"source": "squatsim conditioned policies", "templates": str(templates),
            "policies": [str(p) for p in paths], "seed": seed, "seeding": seeding,
            "deterministic": deterministic, "solver": solver.to_dict(), "counts": counts,
            "synthetic": False, "rise_window": [low, high]}
    if observation is not None:
        meta["observation"] = {"rate_hz": observation[0], "noise_m": observation[1],
                               "seed": seed, "per_rise": observations}
    meta["policy_trial"] = [int(t) for t in keep_t]
    return SimulationBank(omega=np.array(keep_w), X=np.array(keep_x),
                          group=np.array(keep_g, dtype=np.int64), meta=meta,
                          duration=np.array(keep_d))


def _observed(episode, observation: tuple[float, float] | None, observations: int,
              rng: np.random.Generator):
    """``(time, com_x, com_y)`` of each observation of one rise: the simulator's own path, or
    ``observations`` lab-like recordings of it."""
    if observation is None:
        yield episode.time, episode.com_x, episode.com_y
        return
    com = np.column_stack([episode.com_x, episode.com_y])
    for _ in range(observations):
        t, c = observe(np.asarray(episode.time), com, observation[0], observation[1], rng)
        yield t, c[:, 0], c[:, 1]
