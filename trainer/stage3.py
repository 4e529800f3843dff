"""Stage 3: residual latent-space PPO for a task (paper C.3). E_kp and D are frozen; the residual corrector g,
its latent log-std and an asymmetric value net train. The actor is frozen for the first iterations (critic
warm-up, with a fixed learning rate so the KL-adaptive schedule does not run away while the policy is still)
and, with ``stage3_critic_refit``, for periodic critic re-fits after it.
``stage3_prior_kl`` adds a pull toward the encoder's own latent to the PPO loss (trainer/prior_penalty.py).
With ``stage3_actor_ema`` the bundles deploy a moving average of the corrector's live weights.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import time

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from anybody_studio.policy.bundle import Bundle
from anybody_studio.policy.corrector import ResidualCorrector
from trainer.config import TrainConfig
from trainer.critic_fit import ppo_update
from trainer.distributed import DistInfo
from trainer.episode_stats import EpisodeStats
from trainer.prior_penalty import PriorKLLoss, attach_pull, rename_pull_loss
from trainer.runner import Stage
from trainer.stage3_policy import LatentPolicy
from trainer.tasks import make_task
from trainer.tasks.base import KeypointTaskEnv
from trainer.tasks.writing import WritingTask
from trainer.threads import update_threads
from trainer.warm_start import load_modules, warm_start_meta


class Stage3(Stage):
    """PPO over latents for one task, starting from a stage-2 KP5 bundle."""

    def __init__(
        self,
        cfg: TrainConfig,
        kp5: Bundle,
        task: str,
        seed: int,
        device: str,
        dist: DistInfo,
        meta: dict,
        init: Bundle | None = None,
    ):
        if cfg.stage3_lr_schedule not in ("adaptive", "fixed"):
            raise ValueError(f"stage3_lr_schedule must be 'adaptive' or 'fixed', got {cfg.stage3_lr_schedule!r}")
        if cfg.stage3_critic_lr is not None and cfg.stage3_lr_schedule != "fixed":
            raise ValueError("a value-net lr of its own (stage3_critic_lr) needs the fixed lr schedule: the adaptive "
                             "rule sets every parameter group to one rate")  # fmt: skip
        if cfg.stage3_moment_warmup and cfg.stage3_critic_lr is None:
            raise ValueError("the moment warm-up (stage3_moment_warmup) holds the corrector's rate at 0 while the "
                             "critic learns: it needs a value-net lr of its own (stage3_critic_lr)")  # fmt: skip
        if kp5.stage != "kp5":
            raise ValueError(f"stage3 needs a stage-2 KP5 bundle, got stage {kp5.stage!r}")
        torch.manual_seed(seed + dist.rank)
        self.name = f"stage3-{task}"
        self.cfg, self.device, self.dist, self.meta, self.kp5, self.task_name = cfg, device, dist, meta, kp5, task
        self.policy_config = kp5.config
        self.kp_encoder = kp5.build("kp_encoder", device).eval().requires_grad_(False)
        self.decoder = kp5.build("decoder", device).eval().requires_grad_(False)
        self.corrector = ResidualCorrector(self.policy_config).to(device)
        if init is not None:  # an earlier corrector of this task; the critic learns it during the warm-up
            self.meta = warm_start_meta(meta, init, "residual", task)
            load_modules(init, {"corrector": self.corrector})
        with torch.no_grad():  # the corrector reads proprio with the encoder's frozen statistics
            self.corrector.proprio_norm.load_state_dict(self.kp_encoder.backbone.proprio_norm.state_dict())
        task_spec = make_task(task)
        if not cfg.stage3_end_on_success:
            task_spec.run_to_time_limit()
        if cfg.stage3_far_board_share:
            if not isinstance(task_spec, WritingTask):
                raise ValueError(f"stage3_far_board_share lays out writing's boards; task {task!r} has none")
            task_spec.emphasise_far_boards(cfg.stage3_far_board_share)
        self.env = KeypointTaskEnv(
            cfg.env, task_spec, self.decoder, seed=seed + 1000 * dist.rank, device=device,
            stagger_first_episodes=True, poi_precision=cfg.stage3_poi_precision,
            poi_vel_precision=cfg.stage3_poi_vel_precision, poi_tail=cfg.stage3_poi_tail,
            poi_limit=cfg.stage3_poi_limit,
        )  # fmt: skip
        self.actor = LatentPolicy(self.kp_encoder, self.corrector)
        obs = self.actor.with_latent(self.env.get_observations())
        groups = {"actor": ["policy"], "critic": ["critic"]}
        with contextlib.redirect_stdout(io.StringIO()):
            critic = MLPModel(obs, groups, "critic", 1, hidden_dims=list(self.policy_config.value_hidden),
                              activation="elu", obs_normalization=True)  # fmt: skip
        p = cfg.ppo
        storage = RolloutStorage("rl", self.env.num_envs, p.num_steps_per_env, obs, [self.env.num_actions], device)
        self.alg = PPO(
            self.actor, critic, storage, num_learning_epochs=p.num_learning_epochs, num_mini_batches=p.num_mini_batches,
            clip_param=p.clip_param, gamma=p.gamma, lam=p.lam, value_loss_coef=p.value_loss_coef,
            entropy_coef=cfg.stage3_entropy_coef, learning_rate=cfg.stage3_lr, max_grad_norm=p.max_grad_norm,
            schedule="adaptive", desired_kl=p.desired_kl, device=device, multi_gpu_cfg=dist.rsl_rl_cfg(),
        )  # fmt: skip
        if cfg.stage3_critic_lr is not None:  # the value net learns at its own rate (one Adam, two groups)
            self.alg.optimizer = torch.optim.Adam(
                [{"params": list(self.corrector.parameters()), "lr": cfg.stage3_lr},
                 {"params": list(critic.parameters()), "lr": cfg.stage3_critic_lr}]
            )  # fmt: skip
        if cfg.stage3_prior_kl:
            attach_pull(self.alg, PriorKLLoss(cfg.stage3_prior_kl))
        if dist.enabled:
            self.alg.broadcast_parameters()
        self.total_iterations = cfg.iterations_for("stage3")
        self.steps_per_iteration = p.num_steps_per_env * cfg.env.num_envs * dist.world_size
        self.stats = EpisodeStats(device)
        self.obs = obs
        self.iteration = 0
        self.ema = self._new_ema()

    def iterate(self) -> dict[str, float]:
        cfg = self.cfg
        frozen = self.actor_frozen(self.iteration)
        since_warmup, ramp = self.iteration - cfg.stage3_critic_warmup, cfg.stage3_lr_ramp
        moments = -cfg.stage3_moment_warmup <= since_warmup < 0  # gradients reach Adam, not the weights
        self.corrector.requires_grad_(not frozen or moments)
        self.alg.schedule = "fixed" if frozen or 0 <= since_warmup < ramp else cfg.stage3_lr_schedule
        if moments:
            self.alg.optimizer.param_groups[0]["lr"] = 0.0
        elif 0 <= since_warmup <= ramp and (ramp > 0 or cfg.stage3_moment_warmup):
            # the ramp's last step (or, without one, the first after the moment warm-up) hands the full rate on
            self._set_actor_lr(cfg.stage3_lr * min(1.0, (since_warmup + 1) / max(ramp, 1)))
        elif since_warmup >= 0 and cfg.stage3_lr_schedule == "fixed":
            self._set_actor_lr(cfg.stage3_lr)  # the configured rate, also where a resumed optimizer had another
        if cfg.stage3_critic_lr is not None:  # the value net's configured rate, also after a resume from another
            self.alg.optimizer.param_groups[1]["lr"] = cfg.stage3_critic_lr
        self.alg.train_mode()
        t0 = time.time()
        successes = self.collect()
        t1 = time.time()
        with update_threads(self.device, self.cfg.update_threads):
            losses = ppo_update(self.alg, actor_frozen=frozen and not moments)  # moments: gradients reach Adam
        if self.ema is not None and not (frozen or moments):
            self.ema.update_parameters(self.corrector)
        self.iteration += 1
        out = self.stats.summary()
        done = torch.cat(successes)
        if len(done):
            out["success"] = float(done.mean())
        out.update({f"loss/{k}": float(v) for k, v in rename_pull_loss(self.alg, losses).items()})
        out.update(
            {
                "perf/collect_s": t1 - t0,
                "perf/update_s": time.time() - t1,
                "policy/lr": float(self.alg.optimizer.param_groups[0]["lr"]),
            }
        )
        out["policy/latent_std"] = float(self.actor.output_std.detach().mean())
        out["stage3/critic_warmup"] = float(frozen)  # the warm-up and every re-fit
        out["stage3/moment_warmup"] = float(moments)
        return out

    def actor_frozen(self, iteration: int) -> bool:
        """Whether the corrector stays still in this iteration: the critic warm-up, then each re-fit."""
        since_warmup = iteration - self.cfg.stage3_critic_warmup
        every, length = self.cfg.stage3_critic_refit
        return since_warmup < 0 or (every > 0 and since_warmup % (every + length) >= every)

    def collect(self) -> list[torch.Tensor]:
        """One rollout into PPO's storage, its returns computed; the success flags of the episodes that ended."""
        successes = []
        with torch.inference_mode():
            for _ in range(self.cfg.ppo.num_steps_per_env):
                z = self.alg.act(self.obs)
                obs, rewards, dones, extras = self.env.step(z)
                self.obs = self.actor.with_latent(obs)
                self.alg.process_env_step(self.obs, rewards, dones, extras)
                self.stats.add_step(rewards, extras)
                successes.append(extras["episodes"]["success"].float())
            self.alg.compute_returns(self.obs)
        return successes

    def _set_actor_lr(self, lr: float) -> None:
        """The corrector's rate: the first parameter group (its own beside ``stage3_critic_lr``'s, else the one
        group of both nets, whose rate the adaptive rule starts from)."""
        self.alg.optimizer.param_groups[0]["lr"] = lr
        if len(self.alg.optimizer.param_groups) == 1:
            self.alg.learning_rate = lr

    def _new_ema(self) -> AveragedModel | None:
        """The moving average of the corrector, starting from its current weights (None when it is off)."""
        if not self.cfg.stage3_actor_ema:
            return None
        return AveragedModel(self.corrector, multi_avg_fn=get_ema_multi_avg_fn(self.cfg.stage3_actor_ema))

    def deployed_corrector(self) -> ResidualCorrector:
        """The corrector a bundle of the run carries: the moving average where there is one."""
        return self.corrector if self.ema is None else self.ema.module

    def _bundle(self, extra_state: dict) -> Bundle:
        return Bundle.from_modules(
            "residual",
            self.policy_config,
            {"kp_encoder": self.kp_encoder, "decoder": self.decoder, "corrector": self.deployed_corrector()},
            iteration=self.iteration,
            task=self.task_name,
            metrics=self.stats.last_summary,
            metadata={**self.meta, "train_config": dataclasses.asdict(self.cfg), "kp5_iteration": self.kp5.iteration},
            extra_state=extra_state,
        )

    def checkpoint(self) -> Bundle:
        state = {"rsl_rl": self.alg.save(), "iteration": self.iteration}  # the live corrector is in rsl_rl's
        if self.ema is not None:
            state["corrector_ema"] = self.ema.state_dict()
        return self._bundle(state)

    def restore(self, bundle: Bundle) -> None:
        self.alg.load(bundle.extra_state["rsl_rl"], None, strict=True)
        self.iteration = int(bundle.extra_state["iteration"])
        self.ema = self._new_ema()  # a run that had none starts its average at the restored weights
        if self.ema is not None and "corrector_ema" in bundle.extra_state:
            self.ema.load_state_dict(bundle.extra_state["corrector_ema"])

    def final_bundle(self) -> Bundle:
        return self._bundle({})

    def close(self) -> None:
        self.env.close()
