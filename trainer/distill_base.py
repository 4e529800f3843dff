"""Online (DAgger-style) distillation shared by stage 1b (teacher -> E + D) and stage 2 (E -> E_kp).

Each iteration collects ``num_steps_per_env`` ticks in which every env is driven, per tick, by the frozen
expert with probability beta (annealed from 1 to 0) and otherwise by the student; every tick is labelled by
the expert. The student then trains for ``num_learning_epochs`` x ``num_mini_batches`` on windows of
``distill_unroll`` consecutive ticks (so losses may link consecutive ticks of an episode).
"""

from __future__ import annotations

import abc
import dataclasses
import time

import torch
from tensordict import TensorDict

from anybody_studio.policy.bundle import Bundle
from trainer.config import TrainConfig
from trainer.distributed import DistInfo
from trainer.episode_stats import EpisodeStats
from trainer.motion_library import MotionLibrary
from trainer.runner import Stage
from trainer.threads import update_threads
from trainer.tracking_env import TrackingEnv
from trainer.warm_start import load_modules, warm_start_meta


def teacher_mix(mix: tuple[float, float, int], iteration: int) -> float:
    """DAgger beta (probability that the expert's action is executed) at ``iteration``: linear start -> end."""
    start, end, span = mix
    frac = min(1.0, iteration / max(span, 1))
    return start + (end - start) * frac


class DistillationStage(Stage):
    """The collection/update loop; subclasses define the expert labels, the student and the loss."""

    bundle_stage: str
    iterations_key: str
    """Which of the config's iteration counts this stage runs (see TrainConfig.iterations_for)."""
    obs_keys: tuple[str, ...]
    """Observation groups stored for the update."""
    teacher_mix_key: str
    """The config field of this stage's DAgger schedule (start, end, iterations)."""

    def __init__(
        self,
        cfg: TrainConfig,
        motions: MotionLibrary,
        seed: int,
        device: str,
        dist: DistInfo,
        meta: dict,
        init: Bundle | None = None,
    ):
        torch.manual_seed(seed + dist.rank)
        self.cfg, self.device, self.dist, self.meta, self.init = cfg, device, dist, meta, init
        if init is not None:
            self.meta = warm_start_meta(meta, init, self.bundle_stage)
        self.env = TrackingEnv(self.env_config(), motions, seed=seed + 1000 * dist.rank, device=device)
        self.generator = torch.Generator(device=device).manual_seed(seed + 7)
        self.total_iterations = cfg.iterations_for(self.iterations_key)
        self.steps_per_iteration = cfg.ppo.num_steps_per_env * cfg.env.num_envs * dist.world_size
        self.stats = EpisodeStats(device)
        self.iteration = 0

    @property
    def warm_started(self) -> bool:
        """Started from an ``--init`` bundle (also when resumed from such a run's checkpoint)."""
        return "init_iteration" in self.meta

    def finish_setup(self, lr: float) -> None:
        """Call once the student modules exist: warm-start them from ``init`` (if any), build the optimiser."""
        if self.init is not None:
            load_modules(self.init, self.student_modules())
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr)
        if self.dist.enabled:
            for p in self.parameters():
                torch.distributed.broadcast(p.data, src=0)

    # -- subclass hooks -------------------------------------------------------------------------
    def env_config(self):
        return self.cfg.env

    @abc.abstractmethod
    def student_modules(self) -> dict[str, torch.nn.Module]:
        """Trainable modules by bundle name (plus frozen ones the deployed bundle needs: see bundle_modules)."""

    def bundle_modules(self) -> dict[str, torch.nn.Module]:
        return self.student_modules()

    def parameters(self) -> list[torch.nn.Parameter]:
        return [p for m in self.student_modules().values() for p in m.parameters() if p.requires_grad]

    @abc.abstractmethod
    def expert(self, obs: TensorDict) -> dict[str, torch.Tensor]:
        """Labels for a tick; must include ``action`` (absolute action space)."""

    @abc.abstractmethod
    def student_action(self, obs: TensorDict) -> torch.Tensor:
        """The student's action (absolute action space) for a tick (inference)."""

    @abc.abstractmethod
    def loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Loss on a (T, B, ...) window of stored ticks (``first`` (T, B) marks episode starts)."""

    def update_normalizers(self, obs: TensorDict) -> None:  # noqa: B027 - optional hook
        """Update input normalisers of the student from a tick's observations."""

    def extra_metrics(self, data: dict[str, torch.Tensor]) -> dict[str, float]:
        return {}

    # -- loop -----------------------------------------------------------------------------------
    def _collect(self, beta: float) -> dict[str, torch.Tensor]:
        env = self.env
        buf: dict[str, list[torch.Tensor]] = {}
        first = env.episode_length_buf == 0
        with torch.inference_mode():
            for _ in range(self.cfg.ppo.num_steps_per_env):
                obs = env.get_observations()
                self.update_normalizers(obs)
                labels = self.expert(obs)
                student = self.student_action(obs)
                use_expert = torch.rand(env.num_envs, generator=self.generator, device=self.device) < beta
                action = torch.where(use_expert[:, None], labels["action"], student)
                tick = {k: obs[k] for k in self.obs_keys} | {f"label_{k}": v for k, v in labels.items()}
                tick["first"] = first
                tick["student_action"] = student
                for k, v in tick.items():
                    buf.setdefault(k, []).append(v)
                _, rewards, dones, extras = env.step(student, targets=env.default_joint_pos + env.action_scale * action)
                self.stats.add_step(rewards, extras)
                first = dones.bool()
        return {k: torch.stack(v).clone() for k, v in buf.items()}

    def iterate(self) -> dict[str, float]:
        schedule = getattr(self.cfg, self.teacher_mix_key)
        # A warm-started student is past the anneal: it collects with the schedule's final mix at once.
        beta = teacher_mix(schedule, self.iteration + (schedule[2] if self.warm_started else 0))
        t0 = time.time()
        data = self._collect(beta)
        t1 = time.time()
        with update_threads(self.device, self.cfg.update_threads):
            losses = self._update(data)
        self.iteration += 1
        out = self.stats.summary()
        out.update(losses)
        out.update(self.extra_metrics(data))
        out.update(self.env.sampler.summary())  # fail_rate follows the draws; sampler/mean_failure compares runs
        out.update({"distill/teacher_mix": beta, "perf/collect_s": t1 - t0, "perf/update_s": time.time() - t1})
        return out

    def _update(self, data: dict[str, torch.Tensor]) -> dict[str, float]:
        steps, n = data["first"].shape
        unroll = min(self.cfg.distill_unroll, steps)
        windows = [(s, min(s + unroll, steps)) for s in range(0, steps, unroll)]
        logs: dict[str, float] = {}
        count = 0
        params = self.parameters()
        for _ in range(self.cfg.ppo.num_learning_epochs):
            perm = torch.randperm(n, generator=self.generator, device=self.device)
            for envs in perm.chunk(self.cfg.ppo.num_mini_batches):
                for a, b in windows:
                    loss, parts = self.loss({k: v[a:b, envs] for k, v in data.items()})
                    self.optimizer.zero_grad()
                    loss.backward()
                    self._all_reduce_grads(params)
                    torch.nn.utils.clip_grad_norm_(params, self.cfg.ppo.max_grad_norm)
                    self.optimizer.step()
                    for k, v in parts.items():
                        logs[k] = logs.get(k, 0.0) + v
                    count += 1
        return {k: v / max(count, 1) for k, v in logs.items()}

    def _all_reduce_grads(self, params) -> None:
        if not self.dist.enabled:
            return
        for p in params:
            if p.grad is not None:
                torch.distributed.all_reduce(p.grad)
                p.grad /= self.dist.world_size

    # -- bundles -------------------------------------------------------------------------------
    def bundle_metadata(self) -> dict:
        return {**self.meta, "train_config": dataclasses.asdict(self.cfg)}

    def _bundle(self, extra_state: dict) -> Bundle:
        return Bundle.from_modules(
            self.bundle_stage,
            self.policy_config,
            self.bundle_modules(),
            iteration=self.iteration,
            metrics=self.stats.last_summary,
            metadata=self.bundle_metadata(),
            extra_state=extra_state,
        )

    def checkpoint(self) -> Bundle:
        return self._bundle(
            {
                "optimizer": self.optimizer.state_dict(),
                "sampler": self.env.sampler.state_dict(),
                "iteration": self.iteration,
            }
        )

    def restore(self, bundle: Bundle) -> None:
        for name, module in self.student_modules().items():
            module.load_state_dict(bundle.weights[name])
        self.optimizer.load_state_dict(bundle.extra_state["optimizer"])
        self.env.sampler.load_state_dict(bundle.extra_state["sampler"])
        self.iteration = int(bundle.extra_state["iteration"])

    def final_bundle(self) -> Bundle:
        return self._bundle({})

    def close(self) -> None:
        self.env.close()
