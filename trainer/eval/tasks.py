"""Table 2: downstream-task success of the frozen stage-2 controller and of each stage-3 (residual) bundle.

Each table row (a reach scene family, or writing) runs ``episodes`` episodes per policy in the stage-3 task env
(:class:`trainer.tasks.base.KeypointTaskEnv`) without domain randomisation or pushes. Every policy sees the
same episodes: the env's generator is seeded per row and batch, and policies never draw from it. The policy
is deterministic: ``z = E_kp(o)`` for the stage-2 controller, ``z = normalize(E_kp(o) + alpha * g(o, E_kp(o)))``
with a stage-3 corrector (the mean of the stage-3 Gaussian; the deployed
:class:`~anybody_studio.policy.deployed.KeypointPolicy`). Success per episode:
:mod:`trainer.eval.task_metrics`.

Evaluation overrides of the tasks: reach episodes run to their time limit (``Task.run_to_time_limit``: the
training success that ends an episode once the wrist has been within 8 cm for 100 steps is off, so "at the end
of the episode" means the time limit; a writing episode still ends with its word) and a row restricts the scene
family.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from anybody_studio.policy.bundle import Bundle, BundleError
from anybody_studio.policy.deployed import KeypointPolicy
from trainer.config import DomainRandConfig, EnvConfig
from trainer.eval.metrics import bootstrap_ci, finite_mean
from trainer.eval.recorder import FirstEpisodeRecorder, first_reasons
from trainer.eval.run_config import BootstrapConfig
from trainer.eval.tables import TASK_ROWS, TaskRow
from trainer.eval.task_metrics import TaskEpisode, score_task_episode
from trainer.stage3_policy import unpack_policy_obs

#: Column names of table 2.
WITHOUT, WITH = "without_rl", "with_rl"


@dataclass(frozen=True, kw_only=True)
class TaskEvalConfig(BootstrapConfig):
    """How table 2 is run."""

    episodes: int = 200
    """Episodes per row and policy."""
    baseline: bool = True
    """Also run the stage-2 controller alone (the "w/o RL" column); off when only stage-3 bundles are compared."""


def task_env_config(num_envs: int, num_threads: int = 0) -> EnvConfig:
    """The stage-3 env for evaluation: flat ground, nominal robot, no pushes."""
    return EnvConfig(num_envs=num_envs, domain_rand=DomainRandConfig(enabled=False), num_threads=num_threads)


def configure_for_eval(task, row: TaskRow) -> None:
    """Pin a task to a table row: reach episodes that run to their time limit, in the row's scene family."""
    task.run_to_time_limit()
    if row.task == "reach":
        if row.family not in task.families:
            raise ValueError(f"reach task has no scene family {row.family!r} (it has {', '.join(task.families)})")
        task.families = (row.family,)


class TaskProbe(Protocol):
    """Extra per-tick values of a task batch's first episodes (e.g. :mod:`trainer.eval.writing_profile`)."""

    def start(self, env) -> None:
        """Called once the first episodes are laid out (after the env's restart)."""

    def tick(self, env) -> dict[str, np.ndarray]:
        """(N, ...) values to record after each step."""

    def finish(self, recorder: FirstEpisodeRecorder) -> None:
        """Called with the batch's recorder once every first episode has ended."""


def row_batches(row: TaskRow, cfg: TaskEvalConfig) -> list[tuple[int, int]]:
    """(envs, seed) of each batch of ``row``'s episodes: the same episodes whatever else is run beside the row."""
    r = TASK_ROWS.index(row)
    batch = max(1, min(cfg.batch_size, cfg.episodes))
    starts = range(0, cfg.episodes, batch)
    return [(min(batch, cfg.episodes - start), cfg.seed + 1000 * r + k) for k, start in enumerate(starts)]


def run_task_batch(
    policy: Bundle, row: TaskRow, num_envs: int, seed: int, cfg: TaskEvalConfig, probe: TaskProbe | None = None
) -> list[TaskEpisode]:
    """``num_envs`` first episodes of ``row`` under ``policy`` (a KP5 or residual bundle)."""
    from trainer.tasks import make_task
    from trainer.tasks.base import KeypointTaskEnv

    net = KeypointPolicy.from_bundle(policy, cfg.device)
    env = KeypointTaskEnv(
        task_env_config(num_envs, cfg.num_threads), make_task(row.task), net.decoder, seed, cfg.device
    )
    try:
        configure_for_eval(env.task, row)
        obs = env.restart()
        targets = env.task.target.cpu().numpy().copy() if row.task == "reach" else [None] * num_envs
        lead_in = [None] * num_envs
        if row.task == "writing":
            lead_in = env.task.lead_in_ticks(env.dt).tolist()
        rec = FirstEpisodeRecorder(num_envs)
        if probe is not None:
            probe.start(env)
        while not rec.all_done:
            with torch.inference_mode():
                _, z, _ = net(*unpack_policy_obs(obs["policy"]))
            obs, _, done, extras = env.step(z)
            extra = probe.tick(env) if probe is not None else {}
            rec.record(err=extras["tracking_error"]["poi_pos"].cpu().numpy(), **extra)
            done_np = done.bool().cpu().numpy()
            terminated = done_np & ~extras["time_outs"].cpu().numpy()
            rec.end(done_np, terminated, first_reasons(extras["termination"], num_envs))
    finally:
        env.close()
    if probe is not None:
        probe.finish(rec)
    return [
        score_task_episode(
            row.task, rec.series(i, "err"), bool(rec.terminated[i]), rec.reason[i], targets[i], lead_in[i]
        )
        for i in range(num_envs)
    ]


@dataclass
class TaskCell:
    """One policy on one row."""

    bundle: str
    """Which bundle ran (its path or label)."""
    episodes: list[TaskEpisode]
    success_rate: float
    success_ci: tuple[float, float]
    final_err_cm: float
    """Mean over episodes of the final POI error."""


@dataclass
class TaskRowResult:
    row: TaskRow
    cells: dict[str, TaskCell | None]
    """:data:`WITHOUT` and :data:`WITH` (None when not run: the baseline switched off, or no stage-3 bundle for
    the row's task given)."""


@dataclass
class TaskResults:
    rows: list[TaskRowResult]
    seconds: float


def _cell(label: str, episodes: list[TaskEpisode], rng, cfg: TaskEvalConfig) -> TaskCell:
    s = np.array([e.success for e in episodes], float)
    draws = rng.integers(0, len(s), size=(cfg.bootstrap, len(s)))
    return TaskCell(
        bundle=label,
        episodes=episodes,
        success_rate=float(100.0 * s.mean()),
        success_ci=bootstrap_ci(100.0 * s, draws, cfg.ci_level),
        final_err_cm=finite_mean(np.array([e.final_err_cm for e in episodes])),
    )


def finetuned_by_task(bundles: list[tuple[str, Bundle]]) -> dict[str, tuple[str, Bundle]]:
    """The stage-3 bundle of each table-2 task; a task given twice, or one table 2 has no row for, is an error."""
    tasks = {r.task for r in TASK_ROWS}
    out: dict[str, tuple[str, Bundle]] = {}
    for label, b in bundles:
        if b.task not in tasks:
            raise BundleError(
                f"{label} is a stage-3 bundle for task {b.task!r}; table 2 has {', '.join(sorted(tasks))}"
            )
        if b.task in out:
            raise BundleError(f"two stage-3 bundles for task {b.task!r}: {out[b.task][0]} and {label}")
        out[b.task] = (label, b)
    return out


def evaluate_tasks(
    kp_bundle: Bundle,
    finetuned: list[tuple[str, Bundle]],
    cfg: TaskEvalConfig = TaskEvalConfig(),
    kp_label: str = "kp5",
    rows: tuple[TaskRow, ...] = TASK_ROWS,
    progress=None,
) -> TaskResults:
    """Run table 2: every row with the KP5 bundle (unless ``cfg.baseline`` is off), and with the stage-3 bundle
    of its task when one is given."""
    if cfg.episodes < 1:
        raise ValueError("episodes must be at least 1")
    if not cfg.baseline and not finetuned:
        raise ValueError("with the baseline off (--no-baseline) and no stage-3 bundle there is nothing to run")
    t0 = time.time()
    by_task = finetuned_by_task(finetuned)
    rng = np.random.default_rng(cfg.seed)
    out = []
    for row in rows:
        cells: dict[str, TaskCell | None] = {}
        policies = {WITHOUT: (kp_label, kp_bundle) if cfg.baseline else None, WITH: by_task.get(row.task)}
        for column, entry in policies.items():
            if entry is None:
                cells[column] = None
                continue
            label, bundle = entry
            episodes: list[TaskEpisode] = []
            for n, seed in row_batches(row, cfg):
                episodes += run_task_batch(bundle, row, n, seed, cfg)
            cells[column] = _cell(label, episodes, rng, cfg)
            if progress is not None:
                progress(row.key, column)
        out.append(TaskRowResult(row, cells))
    return TaskResults(out, time.time() - t0)
