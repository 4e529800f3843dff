"""PNG plots of the evaluation (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from anybody_studio.robot import facts as F  # noqa: E402
from trainer.eval.tracking import TrackingResults  # noqa: E402


def _err(values: list[float], cis: list[tuple[float, float]]) -> np.ndarray:
    v = np.asarray(values, float)
    lo = np.asarray([c[0] for c in cis], float)
    hi = np.asarray([c[1] for c in cis], float)
    return np.nan_to_num(np.stack([v - lo, hi - v]).clip(min=0.0))


def plot_modes(results: TrackingResults, path: Path) -> Path:
    """Bars per table-1 row: ours (with bootstrap intervals) beside the paper, for SR, POI pos and vel error."""
    rows = results.rows
    labels = [r.row.label.replace(" (", "\n(") for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(3, 1, figsize=(11, 10), sharex=True)
    panels = (
        ("SR (%)", "success_rate", "success_ci", "success_rate"),
        ("POI pos. err. (cm)", "pos_err_cm", "pos_err_ci", "pos_err_cm"),
        ("POI vel. err. (m/s)", "vel_err", "vel_err_ci", "vel_err"),
    )
    for ax, (title, key, ci_key, paper_key) in zip(axes, panels, strict=True):
        ours = [getattr(r.overall, key) if r.overall else np.nan for r in rows]
        cis = [getattr(r.overall, ci_key) if r.overall else (np.nan, np.nan) for r in rows]
        paper = [getattr(r.row.paper, paper_key) if r.row.paper else np.nan for r in rows]
        ax.bar(x - 0.2, ours, 0.4, yerr=_err(ours, cis), capsize=3, label="ours", color="tab:blue")
        ax.bar(x + 0.2, paper, 0.4, label="paper", color="tab:gray")
        ax.set_ylabel(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(loc="lower right")
    axes[-1].set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    fig.suptitle(f"Table 1: tracking under keypoint command modes ({len(results.clips)} held-out clips)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_error_over_time(results: TrackingResults, path: Path, num_clips: int = 3) -> Path:
    """POI position error over time of every row on the first ``num_clips`` clips (by name); x marks a failure."""
    clips = sorted(range(len(results.clips)), key=lambda c: results.clips[c])[:num_clips]
    fig, axes = plt.subplots(len(clips), 1, figsize=(11, 3.2 * max(len(clips), 1)), squeeze=False)
    for ax, c in zip(axes[:, 0], clips, strict=True):
        for rec in (r for r in results.episodes if r.episode.clip == c):
            row = results.rows[rec.episode.row].row
            name = row.label if len(row.variants) == 1 else f"{row.label} [{row.variants[rec.episode.variant][0]}]"
            t = (np.arange(len(rec.pos_err_cm_series)) + 1) * F.CONTROL_DT
            (line,) = ax.plot(t, rec.pos_err_cm_series, lw=1.2, label=name)
            if not rec.result.success:
                ax.plot(t[-1:], rec.pos_err_cm_series[-1:], "x", color=line.get_color(), ms=9)
        ax.set_title(f"{results.clips[c]} ({results.families[c]})", fontsize=10)
        ax.set_ylabel("POI pos. err. (cm)")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_tasks(results, path: Path) -> Path:
    """Table-2 bars per row: success without / with stage 3, ours (with intervals) beside the paper."""
    rows = results.rows
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(10, 4.5))
    bars = (
        ("without_rl", "ours w/o RL", "tab:blue", -0.3, None),
        (None, "paper w/o RL", "lightsteelblue", -0.1, "paper_without"),
        ("with_rl", "ours w/ RL", "tab:orange", 0.1, None),
        (None, "paper w/ RL", "navajowhite", 0.3, "paper_with"),
    )
    for column, label, color, dx, paper_key in bars:
        if paper_key is not None:
            ax.bar(x + dx, [getattr(r.row, paper_key) for r in rows], 0.2, label=label, color=color)
            continue
        cells = [r.cells.get(column) for r in rows]
        vals = [c.success_rate if c else np.nan for c in cells]
        cis = [c.success_ci if c else (np.nan, np.nan) for c in cells]
        ax.bar(x + dx, vals, 0.2, yerr=_err(vals, cis), capsize=3, label=label, color=color)
    ax.set_xticks(x, [r.row.label.replace(": ", ":\n") for r in rows], fontsize=8)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title("Table 2: downstream-task success without / with latent-space RL")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
