"""Figures of the IRL evaluation (thesis Figures 12-19 and 21-26) and of the parameter-recovery
study (:mod:`irl.recovery`) and its calibration (:mod:`irl.calibration`). Matplotlib, Agg
backend."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from comtraj import area  # noqa: E402
from comtraj.preprocess import height_grid  # noqa: E402

if TYPE_CHECKING:
    from irl.calibration import CalibrationResult

BLUE, ORANGE = "tab:blue", "tab:orange"


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _syn(synthetic: bool) -> str:
    return "  [SYNTHETIC DATA]" if synthetic else ""


def _title(ax, text: str, synthetic: bool) -> None:
    ax.set_title(text + _syn(synthetic), fontsize=10)


def templates(omegas, X, path: Path, *, synthetic=False, std=None) -> Path:
    """Figure 12: mean trajectory per omega (x = horizontal COM, y = normalised height)."""
    fig, ax = plt.subplots(figsize=(5, 5))
    y = height_grid(X.shape[1])
    cmap = plt.get_cmap("viridis")
    for i, w in enumerate(omegas):
        c = cmap(i / max(len(omegas) - 1, 1))
        ax.plot(X[i], y, color=c, label=f"ω={w:.2f}")
        if std is not None:
            ax.fill_betweenx(y, X[i] - std[i], X[i] + std[i], color=c, alpha=0.1)
    ax.set_xlabel("COM x (units of the rise, forward +)")
    ax.set_ylabel("normalised COM height")
    ax.legend(fontsize=7, ncol=2)
    _title(ax, "Templates (mean over trials)", synthetic)
    return _save(fig, path)


def area_per_omega(X, omega, path: Path, *, synthetic=False) -> Path:
    """Figure 13 (area part): trajectory area per omega, mean +/- SEM over trials."""
    a = area(X)
    om = np.unique(omega)
    m = np.asarray([a[omega == w].mean() for w in om])
    s = np.asarray([a[omega == w].std(ddof=1) / np.sqrt((omega == w).sum())
                    if (omega == w).sum() > 1 else 0 for w in om])
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.errorbar(om, m, yerr=s, fmt="o-", capsize=3)
    ax.set_xlabel("ω")
    ax.set_ylabel("signed area (rise²)")
    _title(ax, "Trajectory area per ω (± SEM)", synthetic)
    return _save(fig, path)


def mse_bars(labels: Sequence, mean, std, path: Path, *, xlabel: str, title: str,
             synthetic=False) -> Path:
    """Figures 14 and 17: bars = mean MSE over repetitions, error lines = std."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    pos = np.arange(len(labels))
    ax.bar(pos, mean, yerr=std, capsize=3, color=BLUE)
    ax.set_xticks(pos, [str(int(v)) if float(v).is_integer() else str(v) for v in labels])
    ax.set_xlabel(xlabel)
    ax.set_ylabel("test MSE of ω")
    _title(ax, title, synthetic)
    return _save(fig, path)


def predictions(omega_true, pred, path: Path, *, title: str, synthetic=False) -> Path:
    """Figures 15 and 18: prediction of each test trajectory (blue) against the truth (orange)."""
    order = np.argsort(omega_true, kind="stable")
    fig, ax = plt.subplots(figsize=(7, 3.5))
    i = np.arange(order.size)
    ax.plot(i, omega_true[order], color=ORANGE, lw=2, label="ground truth")
    ax.scatter(i, pred[order], s=6, color=BLUE, alpha=0.6, label="prediction")
    ax.set_xlabel("test trajectory (sorted by true ω; all repetitions)")
    ax.set_ylabel("ω")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8)
    _title(ax, title, synthetic)
    return _save(fig, path)


def heatmap(omega_true, pred, path: Path, *, title: str, synthetic=False) -> Path:
    """Figures 21 and 24: share of predictions per (true ω, predicted ω bin); rows sum to 1."""
    om = np.unique(omega_true)
    edges = np.linspace(-0.05, 1.05, 12)
    H = np.zeros((om.size, edges.size - 1))
    for i, w in enumerate(om):
        h, _ = np.histogram(np.clip(pred[omega_true == w], 0, 1), bins=edges)
        H[i] = h / max(h.sum(), 1)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    im = ax.imshow(H.T, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=1)
    ax.set_xticks(np.arange(om.size), [f"{w:.1f}" for w in om], fontsize=7)
    centres = 0.5 * (edges[:-1] + edges[1:])
    ax.set_yticks(np.arange(centres.size), [f"{c:.1f}" for c in centres], fontsize=7)
    ax.set_xlabel("true ω")
    ax.set_ylabel("predicted ω (bin centre)")
    fig.colorbar(im, ax=ax, label="share of test trajectories")
    _title(ax, title, synthetic)
    return _save(fig, path)


def cnmp_validation(validation: dict, path: Path, *, synthetic=False) -> Path:
    """Figures 16 and 23: CNMP inputs (blue) and mean +/- std of CNMP outputs (orange) per ω."""
    oms = sorted(validation)
    n = len(oms)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3 * cols, 3 * rows), squeeze=False)
    for ax, w in zip(axes.flat, oms, strict=False):
        v = validation[w]
        y = height_grid(v["inputs"].shape[1])
        for x in v["inputs"]:
            ax.plot(x, y, color=BLUE, lw=0.6, alpha=0.6)
        g = v["generated"]
        if len(g):
            m, s = g.mean(0), g.std(0)
            ax.plot(m, y, color=ORANGE, lw=2)
            ax.fill_betweenx(y, m - s, m + s, color=ORANGE, alpha=0.3)
        ax.set_title(f"ω={w:.2f}", fontsize=9)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle("CNMP inputs (blue) vs generated mean ± std (orange)" + _syn(synthetic),
                 fontsize=10)
    return _save(fig, path)


def per_omega_mse(po: dict, path: Path, *, synthetic=False) -> Path:
    """Figure 19: per-omega MSE with SEM bars, IRL-DANN (blue) and IRL-TM (orange)."""
    om = po["omega"]
    pos = np.arange(om.size)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.bar(pos - 0.2, po["dann_mse"], 0.4, yerr=po["dann_sem"], capsize=2, color=BLUE,
           label="IRL-DANN")
    ax.bar(pos + 0.2, po["tm_mse"], 0.4, yerr=po["tm_sem"], capsize=2, color=ORANGE,
           label="IRL-TM")
    ax.set_xticks(pos, [f"{w:.1f}" for w in om])
    ax.set_xlabel("true ω")
    ax.set_ylabel("MSE (± SEM)")
    ax.legend(fontsize=8)
    _title(ax, "Per-ω MSE", synthetic)
    return _save(fig, path)


def error_distribution(tm_err, dann_err, path: Path, *, welch: dict, synthetic=False) -> Path:
    """Figure 25: distribution of squared errors of both methods, Welch's p in the title."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    hi = max(float(np.max(tm_err)), float(np.max(dann_err)), 1e-6)
    bins = np.linspace(0, hi, 40)
    ax.hist(dann_err, bins=bins, alpha=0.6, color=BLUE, label="IRL-DANN")
    ax.hist(tm_err, bins=bins, alpha=0.6, color=ORANGE, label="IRL-TM")
    ax.set_yscale("log")
    ax.set_xlabel("squared error of ω (test trajectories)")
    ax.set_ylabel("count")
    ax.legend(fontsize=8)
    _title(ax, f"Errors; Welch t={welch['t']:.2f}, df={welch['df']:.1f}, p={welch['p']:.2g}",
           synthetic)
    return _save(fig, path)


def human_over_templates(items: list[dict], tmpl_omegas, tmpl_X, tmpl_std, path: Path, *,
                         method: str, synthetic_templates=False) -> Path:
    """Figures 22 and 26: each subject's trajectories (blue) over the template of the rounded
    estimate (orange dashed, ± std over trials)."""
    n = len(items)
    cols = min(max(n, 1), 5)
    rows = int(np.ceil(max(n, 1) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.8 * cols, 3 * rows), squeeze=False)
    y = height_grid(tmpl_X.shape[1])
    for ax, it in zip(axes.flat, items, strict=False):
        j = int(np.argmin(np.abs(tmpl_omegas - it["omega_mean"])))
        for x in it["X"]:
            ax.plot(x, y, color=BLUE, lw=0.8, alpha=0.7)
        ax.plot(tmpl_X[j], y, "--", color=ORANGE, lw=2)
        ax.fill_betweenx(y, tmpl_X[j] - tmpl_std[j], tmpl_X[j] + tmpl_std[j], color=ORANGE,
                         alpha=0.25)
        ax.set_title(f"{it['subject']}: ω={it['omega_mean']:.2f}±{it['omega_std']:.2f}\n"
                     f"template ω={tmpl_omegas[j]:.2f}", fontsize=8)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(f"{method}: subjects (blue) over the template of their estimate (orange)"
                 + ("  [SYNTHETIC TEMPLATES]" if synthetic_templates else ""), fontsize=10)
    return _save(fig, path)


def recovery_estimates(omega_true, estimates: Sequence[dict], titles: Sequence[str], path: Path,
                       *, synthetic=False) -> Path:
    """Parameter recovery: one panel per method, each test trajectory's estimate against its
    true ω (jittered; with the 90 % interval where the estimate has ``lo``/``hi``), the mean
    estimate per true ω and the identity."""
    om = np.unique(omega_true)
    fig, axes = plt.subplots(1, len(estimates), figsize=(3.6 * len(estimates), 3.8),
                             squeeze=False)
    jitter = np.random.default_rng(0).uniform(-0.012, 0.012, omega_true.size)
    for ax, e, title in zip(axes[0], estimates, titles, strict=True):
        x = omega_true + jitter
        if "lo" in e:
            # a posterior with more than 95 % of its mass at one end can have its mean outside
            # its equal-tailed interval: draw no bar on that side then
            yerr = np.maximum([e["mean"] - e["lo"], e["hi"] - e["mean"]], 0.0)
            ax.errorbar(x, e["mean"], yerr=yerr, fmt="o",
                        ms=2, lw=0.5, alpha=0.5, color=BLUE, label="mean, 90 % CI")
        else:
            ax.plot(x, e["mean"], "o", ms=2, alpha=0.5, color=BLUE, label="estimate")
        ax.plot(om, [e["mean"][omega_true == w].mean() for w in om], "s", color="k",
                ms=4, label="mean per ω")
        ax.plot([0, 1], [0, 1], "--", color=ORANGE, lw=1, label="identity")
        ax.set_xlim(-0.02, 1.02)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("true ω")
        ax.set_ylabel("estimated ω")
        ax.legend(fontsize=6, loc="upper left")
        ax.set_title(title, fontsize=9)
    fig.suptitle("Parameter recovery on the test bank" + _syn(synthetic), fontsize=10)
    return _save(fig, path)


def confusion(omegas, matrices: Sequence[np.ndarray], titles: Sequence[str], path: Path, *,
              synthetic=False) -> Path:
    """Confusion matrices, one panel per method: true test ω (rows) against the estimate rounded
    to the nearest test ω (columns), rows summing to 1."""
    fig, axes = plt.subplots(1, len(matrices), figsize=(3.4 * len(matrices), 3.4), squeeze=False)
    ticks = [f"{w:g}" for w in omegas]
    for ax, M, title in zip(axes[0], matrices, titles, strict=True):
        im = ax.imshow(M, origin="lower", cmap="viridis", vmin=0, vmax=1)
        ax.set_xticks(range(omegas.size), ticks, fontsize=6, rotation=90)
        ax.set_yticks(range(omegas.size), ticks, fontsize=6)
        ax.set_xlabel("estimate (nearest test ω)")
        ax.set_ylabel("true ω")
        ax.set_title(title, fontsize=9)
    fig.suptitle("Confusion: true ω vs estimate rounded to the nearest test ω" + _syn(synthetic),
                 fontsize=10)
    fig.colorbar(im, ax=axes[0, -1], label="share of trajectories")
    return _save(fig, path)


def distinguishability(omegas, A, path: Path, *, synthetic=False) -> Path:
    """Identifiability: ``A[i, j]``, the 1-NN accuracy of telling trajectories of ``omegas[i]``
    from those of ``omegas[j]`` (0.5 = indistinguishable)."""
    ticks = [f"{w:g}" for w in omegas]
    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    im = ax.imshow(A, origin="lower", cmap="magma", vmin=0.5, vmax=1)
    ax.set_xticks(range(omegas.size), ticks, fontsize=7, rotation=90)
    ax.set_yticks(range(omegas.size), ticks, fontsize=7)
    ax.set_xlabel("ω")
    ax.set_ylabel("ω")
    fig.colorbar(im, ax=ax, label="1-NN accuracy telling the two apart")
    ax.set_title("Identifiability: pairwise distinguishability" + _syn(synthetic), fontsize=9)
    return _save(fig, path)


def calibration(results: Sequence[CalibrationResult], path: Path, *,
                synthetic: bool = False) -> Path:
    """Per method (:class:`irl.calibration.CalibrationResult`): SBC rank histogram (with the
    uniform expectation) and coverage curve."""
    n = len(results)
    fig, axes = plt.subplots(2, max(n, 1), figsize=(3.6 * max(n, 1), 6.4), squeeze=False)
    for j, r in enumerate(results):
        ax = axes[0, j]
        bins = np.arange(r.n_rank_bins + 1) * (r.n_samples + 1) / r.n_rank_bins - 0.5
        ax.hist(r.ranks, bins=bins, color="tab:blue", alpha=0.8)
        exp = r.n / r.n_rank_bins
        sd = np.sqrt(exp * (1 - 1 / r.n_rank_bins))
        ax.axhspan(exp - 2 * sd, exp + 2 * sd, color="grey", alpha=0.25)
        ax.axhline(exp, color="k", lw=1)
        ax.set_xlabel(f"rank of true ω among {r.n_samples} draws")
        ax.set_ylabel("count")
        ax.set_title(f"{r.method}\nSBC ranks (χ² p={r.rank_chi2_p:.2g}, KS p={r.pit_ks_p:.2g})",
                     fontsize=9)
        ax = axes[1, j]
        grid = np.r_[0.0, r.levels, 1.0]
        ax.fill_between(grid, grid - r.tol, grid + r.tol, color="grey", alpha=0.25,
                        label=f"±{100 * r.tol:.0f} points")
        ax.plot([0, 1], [0, 1], "k--", lw=1, label="nominal")
        ax.plot(r.levels, r.coverage, "o-", color="tab:orange", ms=3, label="empirical")
        ax.set_xlabel("credible level")
        ax.set_ylabel("coverage")
        ax.legend(fontsize=7)
        ax.set_title(f"{r.method}\ncoverage of central intervals (n={r.n})", fontsize=9)
    fig.suptitle("Calibration on held-out simulations" + _syn(synthetic), fontsize=10)
    return _save(fig, Path(path))
