"""Figures 6-9, Table 3 and the Welch tests of thesis section 4.7, from the runs on disk.

Every figure is written as PNG with its numbers as CSV and Markdown next to it.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from pong.game import ACTION_NAMES  # noqa: E402

WINDOWS = {"0-10%": (0.0, 0.1), "10-20%": (0.1, 0.2), "40-100%": (0.4, 1.0)}
PAIRS = (("AC", "PDAC", "fig8_AC_vs_PDAC"), ("NAC", "NPDAC", "fig9_NAC_vs_NPDAC"))
COLOURS = {"AC": "tab:blue", "PDAC": "tab:orange", "NAC": "tab:green", "NPDAC": "tab:red"}


def mean_sem(values: Any) -> tuple[float, float]:
    """Mean and standard error of the mean (nan SEM for fewer than two values)."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return float("nan"), float("nan")
    sem = float(np.std(v, ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")
    return float(v.mean()), sem


def window_mean_length(lengths: list[int], lo: float, hi: float) -> float:
    """Mean frame count of the episodes in the [lo, hi) fraction of a run's episodes."""
    n = len(lengths)
    a, b = int(round(lo * n)), max(int(round(hi * n)), int(round(lo * n)) + 1)
    return float(np.mean(lengths[a:b]))


def welch(a: list[float], b: list[float]) -> tuple[float, float]:
    """Welch's t-test (t, p); nan where either group has fewer than two runs or no variance."""
    if len(a) < 2 or len(b) < 2 or (np.var(a) == 0 and np.var(b) == 0):
        return float("nan"), float("nan")
    res = stats.ttest_ind(a, b, equal_var=False)
    return float(res.statistic), float(res.pvalue)


def _fmt(x: float, digits: int = 2) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _write_table(folder: Path, stem: str, header: list[str], rows: list[list[Any]]) -> str:
    with open(folder / f"{stem}.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)
    cells = [[_fmt(c) if isinstance(c, float) else str(c) for c in row] for row in rows]
    md = "| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
    md += "".join("| " + " | ".join(r) + " |\n" for r in cells)
    (folder / f"{stem}.md").write_text(md)
    return md


def _by_agent(runs: list[dict]) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = {}
    for run in runs:
        groups.setdefault(run["agent"], []).append(run)
    return groups


def figure6_actions(groups: dict[str, list[dict]], folder: Path) -> str:
    """Training action frequencies per agent, mean and SEM over repetitions."""
    rows, fig = [], plt.figure(figsize=(6, 3.5))
    width = 0.8 / max(len(groups), 1)
    for k, (agent, runs) in enumerate(groups.items()):
        freqs = np.array(
            [np.asarray(r["action_counts"]) / np.sum(r["action_counts"]) for r in runs]
        )
        stats_ = [mean_sem(freqs[:, a]) for a in range(3)]
        rows += [[agent, ACTION_NAMES[a], m, s] for a, (m, s) in enumerate(stats_)]
        plt.bar(
            np.arange(3) + k * width,
            [m for m, _ in stats_],
            width,
            yerr=[0 if not np.isfinite(s) else s for _, s in stats_],
            capsize=3,
            label=agent,
            color=COLOURS.get(agent),
        )
    plt.xticks(np.arange(3) + width * (len(groups) - 1) / 2, ACTION_NAMES)
    plt.ylabel("frequency during training")
    plt.title("Figure 6: action frequencies")
    plt.legend()
    plt.tight_layout()
    fig.savefig(folder / "fig6_action_frequencies.png", dpi=120)
    plt.close(fig)
    return _write_table(folder, "fig6_action_frequencies", ["agent", "action", "mean", "sem"], rows)


def figure7_length_and_reward(groups: dict[str, list[dict]], folder: Path) -> str:
    """Mean frame count per training episode and mean maximum test reward per agent."""
    rows = []
    for agent, runs in groups.items():
        length = mean_sem([np.mean(r["episode_lengths"]) for r in runs])
        best = mean_sem([r["max_test_reward"] for r in runs])
        rows.append([agent, len(runs), length[0], length[1], best[0], best[1]])
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.5))
    names = [r[0] for r in rows]
    colours = [COLOURS.get(a) for a in names]
    for ax, (m, s), label in (
        (axes[0], (2, 3), "mean frames per episode"),
        (axes[1], (4, 5), "mean max test reward"),
    ):
        ax.bar(
            names,
            [r[m] for r in rows],
            yerr=[np.nan_to_num(r[s]) for r in rows],
            capsize=3,
            color=colours,
        )
        ax.set_ylabel(label)
    fig.suptitle("Figure 7: game length and maximum test reward")
    fig.tight_layout()
    fig.savefig(folder / "fig7_length_and_max_reward.png", dpi=120)
    plt.close(fig)
    return _write_table(
        folder,
        "fig7_length_and_max_reward",
        ["agent", "runs", "mean_frames", "sem_frames", "max_test_reward", "sem_max_test_reward"],
        rows,
    )


def _curves(
    runs: list[dict], key: str, points: int = 60
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Test metric vs training frames, interpolated onto a grid common to the runs."""
    xs = [np.array([t["frames"] for t in r["tests"]], dtype=float) for r in runs]
    ys = [np.array([t[key] for t in r["tests"]], dtype=float) for r in runs]
    lo, hi = max(x[0] for x in xs), min(x[-1] for x in xs)
    grid = np.linspace(lo, hi, points) if hi > lo else np.array([lo])
    values = np.array([np.interp(grid, x, y) for x, y in zip(xs, ys)])
    sem = (
        values.std(axis=0, ddof=1) / np.sqrt(len(runs))
        if len(runs) > 1
        else np.full(grid.size, np.nan)
    )
    return grid, values.mean(axis=0), sem


def figure_pair(
    groups: dict[str, list[dict]], pair: tuple[str, str, str], folder: Path, stage_frames: list[int]
) -> None:
    """Figures 8 and 9: test reward and test game length vs training frames for two agents."""
    a, b, stem = pair
    present = [x for x in (a, b) if groups.get(x) and all(r["tests"] for r in groups[x])]
    if not present:
        return
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    rows = []
    for agent in present:
        for ax, key, label in (
            (axes[0], "reward_sum", "test reward (sum over test episodes)"),
            (axes[1], "mean_length", "test game length (frames)"),
        ):
            grid, mean, sem = _curves(groups[agent], key)
            ax.plot(grid, mean, label=agent, color=COLOURS.get(agent))
            if np.isfinite(sem).all():
                ax.fill_between(grid, mean - sem, mean + sem, alpha=0.25, color=COLOURS.get(agent))
            ax.set_xlabel("training frames")
            ax.set_ylabel(label)
            rows += [[agent, key, float(g), float(m), float(s)] for g, m, s in zip(grid, mean, sem)]
    for ax in axes:
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        for f in stage_frames:
            ax.axvline(f, color="grey", ls=":", lw=0.8)
        ax.legend()
    fig.suptitle(
        f"{stem.split('_')[0].replace('fig', 'Figure ')}: {a} vs {b} (dotted: stage switches)"
    )
    fig.tight_layout()
    fig.savefig(folder / f"{stem}.png", dpi=120)
    plt.close(fig)
    _write_table(folder, stem, ["agent", "metric", "frames", "mean", "sem"], rows)


def table3_windows(groups: dict[str, list[dict]], folder: Path) -> str:
    """Table 3: mean frame count per training episode +/- SEM in three windows of training."""
    rows = []
    for agent, runs in groups.items():
        row: list[Any] = [agent]
        for lo, hi in WINDOWS.values():
            m, s = mean_sem([window_mean_length(r["episode_lengths"], lo, hi) for r in runs])
            row.append(f"{_fmt(m, 0)} +/- {_fmt(s, 0)}")
        rows.append(row)
    return _write_table(folder, "table3_frames_per_episode", ["agent", *WINDOWS], rows)


def welch_tests(groups: dict[str, list[dict]], folder: Path) -> tuple[str, list[dict]]:
    """Welch tests AC vs PDAC and NAC vs NPDAC on max test reward and mean episode length."""
    metrics = {
        "max_test_reward": lambda r: r["max_test_reward"],
        "mean_episode_length": lambda r: float(np.mean(r["episode_lengths"])),
    }
    rows, records = [], []
    for a, b, _ in PAIRS:
        if a not in groups or b not in groups:
            continue
        for name, get in metrics.items():
            va, vb = [get(r) for r in groups[a]], [get(r) for r in groups[b]]
            t, p = welch(va, vb)
            rows.append([f"{a} vs {b}", name, float(np.mean(va)), float(np.mean(vb)), t, p])
            records.append(
                {
                    "pair": f"{a} vs {b}",
                    "metric": name,
                    "mean_a": np.mean(va),
                    "mean_b": np.mean(vb),
                    "t": t,
                    "p": p,
                    "n_a": len(va),
                    "n_b": len(vb),
                }
            )
    md = _write_table(
        folder, "welch_tests", ["comparison", "metric", "mean first", "mean second", "t", "p"], rows
    )
    return md, records


def analyse_experiment(out: str | Path) -> dict[str, Any]:
    """Write every figure and table for the runs in out/ into out/results/ and a summary."""
    from pong.experiment import CONFIG_FILE, load_runs

    out = Path(out)
    runs = load_runs(out)
    if not runs:
        raise ValueError(f"no finished runs in {out}")
    config = json.loads((out / CONFIG_FILE).read_text())
    folder = out / "results"
    folder.mkdir(exist_ok=True)
    groups = _by_agent(runs)
    fig6 = figure6_actions(groups, folder)
    fig7 = figure7_length_and_reward(groups, folder)
    for pair in PAIRS:
        figure_pair(groups, pair, folder, config.get("stage_frames", []))
    table3 = table3_windows(groups, folder)
    welch_md, welch_records = welch_tests(groups, folder)
    total_frames = sum(r["frames"] for r in runs)
    total_wall = sum(r["wall_s"] for r in runs)
    summary = (
        f"# EPD Pong results ({config.get('preset')} preset, {len(runs)} runs)\n\n"
        f"Training frames: {total_frames:,}; summed run time {total_wall:.0f} s "
        f"({total_frames / total_wall:,.0f} training frames per run-second).\n\n"
        f"## Figure 7: mean frames per episode and max test reward\n\n{fig7}\n"
        f"## Table 3: mean frames per episode (+/- SEM) by window of training\n\n{table3}\n"
        f"## Welch tests\n\n{welch_md}\n"
        f"## Figure 6: action frequencies during training\n\n{fig6}\n"
        "Figures: fig6_action_frequencies.png, fig7_length_and_max_reward.png, "
        "fig8_AC_vs_PDAC.png, fig9_NAC_vs_NPDAC.png\n"
    )
    (folder / "summary.md").write_text(summary)
    return {"folder": str(folder), "welch": welch_records}
