"""The loop every training stage shares: resume, progress line, status file, tensorboard, checkpoints, signals.

A stage implements :class:`Stage`; :func:`run_stage` drives it. SIGINT/SIGTERM finish the current iteration,
write a final checkpoint and exit cleanly; an exception marks the run ``failed`` with its reason.
"""

from __future__ import annotations

import abc
import signal
import sys
import time
import traceback
from pathlib import Path

from torch.utils.tensorboard import SummaryWriter

from anybody_studio.policy.bundle import Bundle, load_bundle, save_bundle
from trainer.distributed import DistInfo
from trainer.episode_stats import EpisodeStats
from trainer.run_dir import RunDir


class Stage(abc.ABC):
    """One training stage: owns its envs, networks and optimiser."""

    name: str
    iteration: int = 0
    """Completed iterations."""
    total_iterations: int
    steps_per_iteration: int
    """Env steps (all ranks) one iteration collects."""
    meta: dict
    """Run facts recorded in every bundle (corpus, seed, preset, ``init_iteration``, ...)."""
    stats: EpisodeStats

    @abc.abstractmethod
    def iterate(self) -> dict[str, float]:
        """Run one iteration, increment :attr:`iteration`, return scalar metrics."""

    @abc.abstractmethod
    def checkpoint(self) -> Bundle:
        """A resumable bundle (trainer state in ``extra_state``)."""

    @abc.abstractmethod
    def restore(self, bundle: Bundle) -> None:
        """Continue from a bundle made by :meth:`checkpoint`."""

    @abc.abstractmethod
    def final_bundle(self) -> Bundle:
        """The stage's product: inference weights only."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release envs/threads."""

    def resume_from(self, bundle: Bundle) -> None:
        """:meth:`restore`, plus what the checkpoint remembers beyond the trainer state: the iterations behind
        a warm start (``meta``) and the last episode metrics (``stats``), so a run resumed and finished at once
        still ships them."""
        self.restore(bundle)
        if "init_iteration" in bundle.metadata:
            self.meta = {**self.meta, "init_iteration": bundle.metadata["init_iteration"]}
        if not self.stats.last_summary:
            self.stats.last_summary = dict(bundle.metrics)


class _StopFlag:
    def __init__(self):
        self.requested = False
        self.signal = None

    def __call__(self, signum, frame):
        self.requested = True
        self.signal = signal.Signals(signum).name


def _fmt_eta(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(seconds)
    return f"{s // 3600}h{(s % 3600) // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def progress_line(name: str, it: int, total: int, sps: float, eta: float, metrics: dict) -> str:
    shown = [f"{k} {v:.3g}" for k, v in metrics.items() if k in PROGRESS_KEYS]
    return f"[{name}] it {it}/{total} | {sps:,.0f} steps/s | ETA {_fmt_eta(eta)} | " + " | ".join(shown)


PROGRESS_KEYS = ("reward", "episode_length", "loss", "bc_loss", "cos_align", "success", "fail_rate")


def run_stage(stage: Stage, run_dir: RunDir, resume: bool, save_interval: int, dist: DistInfo = DistInfo()) -> int:
    """Train ``stage`` to its total iterations (or a stop signal). Returns a process exit code."""
    main = dist.is_main
    stop = _StopFlag()
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    writer = None
    try:
        if resume and run_dir.latest_path.is_file():
            stage.resume_from(load_bundle(run_dir.latest_path))
            print(f"[{stage.name}] resumed from {run_dir.latest_path} at iteration {stage.iteration}", flush=True)
        if main:
            run_dir.ensure()
            # Events logged after the restored checkpoint (step > its iteration) are from the lost stretch: purged.
            writer = SummaryWriter(str(run_dir.events), purge_step=stage.iteration + 1 if resume else None)
            run_dir.write_status(
                stage=stage.name, state="running", iteration=stage.iteration, total=stage.total_iterations,
                started=time.time(), error=None,
            )  # fmt: skip
        t_start, it_start = time.time(), stage.iteration
        metrics: dict = {}
        while stage.iteration < stage.total_iterations and not stop.requested:
            t0 = time.time()
            metrics = stage.iterate()
            dt = max(time.time() - t0, 1e-9)
            sps = stage.steps_per_iteration / dt
            done = stage.iteration - it_start
            eta = (time.time() - t_start) / max(done, 1) * (stage.total_iterations - stage.iteration)
            if not main:
                continue
            for k, v in metrics.items():
                writer.add_scalar(k if "/" in k else f"train/{k}", v, stage.iteration)
            writer.add_scalar("perf/steps_per_s", sps, stage.iteration)
            print(progress_line(stage.name, stage.iteration, stage.total_iterations, sps, eta, metrics), flush=True)
            status = dict(iteration=stage.iteration, steps_per_s=sps, eta_s=eta, metrics=metrics)
            if stage.iteration % save_interval == 0:
                status["latest_checkpoint"] = str(_save_checkpoint(stage, run_dir))
            run_dir.write_status(**status)
        if main:
            latest = _save_checkpoint(stage, run_dir)
            finished = stage.iteration >= stage.total_iterations
            if finished:
                save_bundle(stage.final_bundle(), run_dir.final_path)
            run_dir.write_status(
                state="finished" if finished else "stopped", iteration=stage.iteration, latest_checkpoint=str(latest),
                final_bundle=str(run_dir.final_path) if finished else None, stop_signal=stop.signal, metrics=metrics,
            )  # fmt: skip
            print(f"[{stage.name}] {'finished' if finished else 'stopped'} at iteration {stage.iteration}", flush=True)
        return 0
    except Exception as e:  # the run is marked failed with its reason; the caller exits non-zero
        if main:
            run_dir.write_status(
                state="failed", error=f"{type(e).__name__}: {e}", traceback=traceback.format_exc()[-4000:]
            )
        print(f"[{stage.name}] failed: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
        return 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if writer is not None:
            writer.close()
        stage.close()


def _save_checkpoint(stage: Stage, run_dir: RunDir) -> Path:
    bundle = stage.checkpoint()
    path = save_bundle(bundle, run_dir.checkpoint_path(stage.iteration))
    save_bundle(bundle, run_dir.latest_path)
    run_dir.prune_checkpoints()
    return path
