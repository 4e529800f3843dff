"""Training curves as PNG from run folders' tensorboard events (``anybody-train curves``)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_scalars(run: Path, tags: tuple[str, ...]) -> dict[str, np.ndarray]:
    """tag -> (n, 2) array of (iteration, value) from ``RUN/events``; tags the run lacks are left out."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = Path(run) / "events"
    if not events.is_dir():
        raise FileNotFoundError(f"{run}: no events/ folder (is it a run folder?)")
    acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
    acc.Reload()
    available = set(acc.Tags().get("scalars", []))
    out = {}
    for tag in tags:
        if tag in available:
            points = [(e.step, e.value) for e in acc.Scalars(tag) if math.isfinite(e.value)]
            if points:
                out[tag] = np.asarray(points, dtype=float)
    return out


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first points average what exists so far)."""
    if window <= 1 or len(values) == 0:
        return values
    c = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def run_labels(runs: list[Path]) -> dict[Path, str]:
    """Legend label per run: its folder name, with the parent's when two runs share a name."""
    names = [r.name for r in runs]
    return {r: f"{r.parent.name}/{r.name}" if names.count(r.name) > 1 else r.name for r in runs}


def plot_runs(runs: list[Path], out: Path, tags: tuple[str, ...], window: int = 20) -> Path:
    """One panel per tag, one line per run (raw values faint, moving average solid)."""
    data = {Path(r): read_scalars(Path(r), tags) for r in runs}
    shown = [t for t in tags if any(t in d for d in data.values())]
    if not shown:
        raise ValueError(f"none of the tags {list(tags)} were logged in {[str(r) for r in runs]}")
    labels = run_labels(list(data))
    fig, axes = plt.subplots(len(shown), 1, figsize=(9, 2.6 * len(shown)), sharex=False, squeeze=False)
    for ax, tag in zip(axes[:, 0], shown, strict=True):
        for i, (run, scalars) in enumerate(data.items()):
            if tag not in scalars:
                continue
            it, v = scalars[tag].T
            color = f"C{i}"
            ax.plot(it, v, color=color, alpha=0.25, lw=0.8)
            ax.plot(it, smooth(v, window), color=color, lw=1.6, label=labels[run])
        ax.set_ylabel(tag.split("/", 1)[-1])
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
