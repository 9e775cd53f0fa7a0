"""Analysis of a template dataset (thesis 5.6, 5.9.1): Figures 12 and 13 and their validation.

Per unit (omega, trial), over its top-k episodes: the normalised trajectory area (signed area
between the vertical axis and the normalised COM path, forward positive), the total torque
(sum over joints of the time integral of |torque|, N m s) and the rise duration
(:func:`comtraj.rise_duration`, s; beyond the thesis, the timing that carries omega in the
noisy task). Figure 13 shows both normalised by
their maximum over omegas, as mean and SEM over trials. The thesis's validation: both decrease
with omega (Spearman correlation of the per-omega means with omega <= -0.8 for each).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from comtraj import TemplateDataset, TrajectoryError, area, load_dataset, rise_duration
from comtraj.preprocess import height_grid
from plumbing.files import write_rows

SPEARMAN_BAR = -0.8


@dataclass(frozen=True)
class OmegaSummary:
    """Per-omega mean and SEM over trials of the area, the total torque and the rise duration."""

    omega: float
    n_trials: int
    area_mean: float
    area_sem: float
    torque_mean: float
    torque_sem: float
    success_rate: float
    duration_mean: float = float("nan")
    duration_sem: float = float("nan")


def unit_metrics(dataset: TemplateDataset) -> list[dict]:
    """Area, total torque and success rate of every unit; a unit without a usable successful
    episode has NaN area and torque (it still counts in the omega's success rate)."""
    rows = []
    for unit in dataset.units:
        # the omega its policy was trained at (another one when the policy pool chose so)
        source = float(unit.metadata.get("selection", {}).get("policy_omega", unit.omega))
        if unit.mean is None:
            rows.append({"omega": unit.omega, "trial": unit.trial, "area": float("nan"),
                         "total_torque": float("nan"), "duration": float("nan"),
                         "success_rate": unit.success_rate, "n_top": 0, "policy_omega": source})
            continue
        top = unit.processed()["topk_index"]
        episodes = unit.episodes()
        torque = [float(np.sum(np.abs(episodes[i].torque[1:]))
                        * np.mean(np.diff(episodes[i].time))) for i in top]
        rows.append({"omega": unit.omega, "trial": unit.trial,
                     "area": float(np.mean(area(unit.top_k_trajectories))),
                     "total_torque": float(np.mean(torque)),
                     "duration": _mean_duration([episodes[i] for i in top]),
                     "success_rate": unit.success_rate, "n_top": unit.n_top,
                     "policy_omega": source})
    return rows


def _mean_duration(episodes) -> float:
    """Mean rise duration (s) of the episodes whose rise can be timed (NaN if none)."""
    d = []
    for e in episodes:
        try:
            d.append(rise_duration(e.time, e.com_x, e.com_y))
        except TrajectoryError:
            continue
    return float(np.mean(d)) if d else float("nan")


def summarise(rows: list[dict]) -> list[OmegaSummary]:
    """Per omega: area and torque over the trials with a template (``n_trials``), success rate
    over all trials (a trial that never stood up counts with its 0)."""
    out = []
    for w in sorted({r["omega"] for r in rows}):
        sel = [r for r in rows if r["omega"] == w]
        used = [r for r in sel if r["n_top"] > 0]
        if not used:
            continue
        a = np.array([r["area"] for r in used])
        t = np.array([r["total_torque"] for r in used])
        d = np.array([r["duration"] for r in used])
        d = d[np.isfinite(d)]
        sem = (lambda v: float(stats.sem(v)) if len(v) > 1 else 0.0)  # noqa: E731
        out.append(OmegaSummary(w, len(used), float(a.mean()), sem(a), float(t.mean()), sem(t),
                                float(np.mean([r["success_rate"] for r in sel])),
                                float(d.mean()) if d.size else float("nan"),
                                sem(d) if d.size else float("nan")))
    return out


def spearman_trends(summary: list[OmegaSummary]) -> dict[str, float]:
    """Spearman correlation of per-omega mean area, total torque and rise duration with omega
    (NaN for fewer than 3 omegas, or a statistic that does not vary)."""
    w = [s.omega for s in summary]
    values = {"area": [s.area_mean for s in summary],
              "total_torque": [s.torque_mean for s in summary],
              "duration": [s.duration_mean for s in summary]}
    out = {}
    for name, v in values.items():
        ok = np.isfinite(v)
        usable = ok.sum() >= 3 and np.ptp(np.asarray(v)[ok]) > 0
        out[name] = float(stats.spearmanr(np.asarray(w)[ok], np.asarray(v)[ok])[0]) if usable \
            else float("nan")
    return out


def analyse(templates: str | Path, out: str | Path) -> dict:
    """Write fig12/fig13 PNGs and the CSVs behind them; return the numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ds = load_dataset(templates)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = unit_metrics(ds)
    summary = summarise(rows)
    if not summary:
        raise ValueError(f"{templates}: no unit has a successful episode to analyse")
    trends = spearman_trends(summary)
    omegas, mean_traj = ds.templates()

    write_rows(out / "unit_metrics.csv", rows)
    write_rows(out / "fig13_area_torque.csv", [s.__dict__ for s in summary])
    y = height_grid(ds.n_points)
    write_rows(out / "fig12_mean_trajectories.csv",
               [{"y": float(y[i]), **{f"x_omega_{w:.2f}": float(mean_traj[k, i])
                                      for k, w in enumerate(omegas)}} for i in range(len(y))])

    fig, ax = plt.subplots(figsize=(5, 6))
    colours = plt.cm.viridis(np.linspace(0, 1, len(omegas)))
    for k, w in enumerate(omegas):
        ax.plot(mean_traj[k], y, color=colours[k], label=f"ω={w:.1f}")
    ax.set(xlabel="normalised COM x (forward +)", ylabel="normalised COM height",
           title="Fig. 12: mean template per ω")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "fig12_mean_trajectories.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    w = np.array([s.omega for s in summary])
    for ax, key, label in ((axes[0], "area", "normalised area"),
                           (axes[1], "torque", "normalised total torque")):
        mean = np.array([getattr(s, f"{key}_mean") for s in summary])
        sem = np.array([getattr(s, f"{key}_sem") for s in summary])
        scale = np.max(np.abs(mean)) or 1.0
        ax.bar(w, mean / scale, width=0.07, yerr=sem / scale, capsize=3)
        name = "area" if key == "area" else "total_torque"
        ax.set(xlabel="ω", ylabel=label, title=f"Spearman ρ = {trends[name]:.2f}")
    fig.suptitle("Fig. 13: area and total torque per ω (mean ± SEM over trials)")
    fig.tight_layout()
    fig.savefig(out / "fig13_area_torque.png", dpi=120)
    plt.close(fig)
    return {"summary": summary, "spearman": trends,
            "neighbour_policies": sum(r["policy_omega"] != r["omega"] for r in rows),
            "units": len(rows),
            "passes": bool(trends["area"] <= SPEARMAN_BAR
                           and trends["total_torque"] <= SPEARMAN_BAR)}


def render_omega_videos(
    templates: str | Path, out: str | Path, omegas=None, *, width: int = 480, height: int = 480
) -> list[Path]:
    """Rollout videos of a template dataset, drawn by :mod:`squatsim.envs.render` (push arrow, COM
    trail, torques and outcome): one MP4 per omega with the policy of its first usable trial,
    acting as in the templates' evaluation (sampled actions unless ``eval_deterministic``), and
    the lowest against the highest omega side by side from the same start, as MP4 and as a PNG
    still at the strongest push. That comparison is the picture of what omega does."""
    from squatsim.envs.rollout import Rollout, load_policy, render_rollouts

    ds = load_dataset(templates)
    root, out = Path(templates), Path(out)
    conditioned = ds.manifest.get("config", {}).get("solver_kind") == "conditioned"
    chosen = []
    for w in ds.omegas:
        if omegas is not None and not np.any(np.isclose(w, omegas)):
            continue
        unit = next((u for u in ds.usable_units if np.isclose(u.omega, w)), None)
        if unit is not None:
            chosen.append((float(w), unit))

    def rollout(w: float, unit, seed: int) -> Rollout:
        policy = load_policy(root / unit.metadata["policy"], seed=seed,
                             deterministic=bool(unit.metadata.get("eval_deterministic", True)))
        kwargs = {"omega": w, **_env_kwargs(ds)}
        if conditioned:
            kwargs["omega_range"] = (w, w)  # the policy observes omega
        return Rollout(policy, kwargs, f"trial {unit.trial}")

    paths = []
    for w, unit in chosen:
        result = render_rollouts([rollout(w, unit, unit.seed)], out / f"rollout_omega_{w:.2f}.mp4",
                                 seed=unit.seed, width=width, height=height)
        paths.append(result.path)
    if len(chosen) > 1:
        (lo, first), (hi, last) = chosen[0], chosen[-1]
        name = f"rollouts_omega_{lo:.2f}_vs_{hi:.2f}"
        result = render_rollouts(
            [rollout(lo, first, first.seed), rollout(hi, last, first.seed)],
            out / f"{name}.mp4", seed=first.seed, width=width, height=height,
            still=out / f"{name}.png")
        paths += [result.path, result.still]
    return paths


def _env_kwargs(ds: TemplateDataset) -> dict:
    return dict(ds.manifest.get("config", {}).get("solver", {}).get("env_kwargs", {}))


def replay_top_episodes(dataset: TemplateDataset, env_kwargs: dict) -> list[dict]:
    """Each unit's top-k episodes replayed open loop (their recorded torques, from their own
    seeded start) in the env made with ``env_kwargs``: what those actions earn in that task.

    Per unit: the recorded top-k mean return, the replayed mean return and success rate, the
    mean number of steps before the replay ended, and its termination reasons. Replayed in the
    task they were recorded in, the returns repeat the recorded ones (a check of the replay).
    """
    from squatsim.envs.squat_to_stand import SquatToStandEnv

    rows = []
    for unit in dataset.usable_units:
        episodes = unit.episodes()
        top = unit.processed()["topk_index"]
        env = SquatToStandEnv(omega=unit.omega, **env_kwargs)
        limits = np.asarray(env.body.torque_limits, dtype=float)
        returns, successes, steps, reasons = [], [], [], {}
        for i in top:
            ep = episodes[i]
            env.reset(seed=ep.seed)
            total, info, k = 0.0, {}, 0
            for torque in ep.torque[1:]:
                _, reward, terminated, _, info = env.step((torque / limits).astype(np.float32))
                total, k = total + reward, k + 1
                if terminated:
                    break
            returns.append(total)
            successes.append(bool(info.get("success", False)))
            steps.append(k)
            reason = info.get("termination_reason", "unfinished")
            reasons[reason] = reasons.get(reason, 0) + 1
        rows.append({"omega": unit.omega, "trial": unit.trial,
                     "recorded_return": float(np.mean([episodes[i].episode_return for i in top])),
                     "replayed_return": float(np.mean(returns)),
                     "replayed_success": float(np.mean(successes)),
                     "replayed_steps": float(np.mean(steps)),
                     "recorded_steps": float(np.mean([len(episodes[i].time) - 1 for i in top])),
                     "termination_reasons": reasons})
    return rows


def gap_table(rows: list[dict], optimum: dict[float, float]) -> list[dict]:
    """Per omega, the mean over units of :func:`replay_top_episodes`' rows, beside the optimal
    return ``optimum[omega]`` (NaN where the optimum has no such omega)."""
    table = []
    for w in sorted({r["omega"] for r in rows}):
        mine = [r for r in rows if r["omega"] == w]
        table.append({"omega": w, "units": len(mine),
                      **{key: float(np.mean([r[key] for r in mine]))
                         for key in ("recorded_return", "replayed_return", "replayed_success",
                                     "replayed_steps")},
                      "optimal_return": optimum.get(round(w, 6), float("nan"))})
    return table
