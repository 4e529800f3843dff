"""Stage 1a: the privileged teacher tracker, trained with rsl_rl's PPO on the tracking env.

The actor/critic are rsl_rl ``MLPModel``s during training; the shipped bundle holds the teacher as the
project's :class:`~anybody_studio.policy.networks.TeacherActor` (same weights, converted exactly), which is
what stage 1b loads.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import time

import torch
from rsl_rl.algorithms import PPO

from anybody_studio.policy.bundle import Bundle
from anybody_studio.policy.config import policy_config
from anybody_studio.policy.networks import TeacherActor
from anybody_studio.robot import facts as F
from trainer.config import TrainConfig
from trainer.critic_fit import ppo_update
from trainer.distributed import DistInfo
from trainer.episode_stats import EpisodeStats
from trainer.motion_library import MotionLibrary
from trainer.prior_penalty import ResidualL2Loss, attach_pull, joint_selection, rename_pull_loss
from trainer.runner import Stage
from trainer.threads import update_threads
from trainer.tracking_env import TrackingEnv
from trainer.warm_start import warm_start_meta


def rsl_rl_config(cfg: TrainConfig, dist: DistInfo) -> dict:
    """The configuration dict rsl_rl's ``PPO.construct_algorithm`` reads."""
    p = cfg.ppo
    return {
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": p.num_learning_epochs,
            "num_mini_batches": p.num_mini_batches,
            "clip_param": p.clip_param,
            "gamma": p.gamma,
            "lam": p.lam,
            "value_loss_coef": p.value_loss_coef,
            "entropy_coef": p.entropy_coef,
            "learning_rate": p.learning_rate,
            "max_grad_norm": p.max_grad_norm,
            "schedule": p.schedule,
            "desired_kl": p.desired_kl,
            "rnd_cfg": None,
            "symmetry_cfg": None,
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(policy_config(cfg.policy_preset).teacher_hidden),
            "activation": "elu",
            "obs_normalization": p.obs_normalization,
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": p.init_noise_std,
                "std_type": "scalar",
            },
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.critic_hidden),
            "activation": "elu",
            "obs_normalization": p.obs_normalization,
        },
        "obs_groups": {"actor": ["actor"], "critic": ["critic"]},
        "num_steps_per_env": p.num_steps_per_env,
        "multi_gpu": dist.rsl_rl_cfg(),
    }


def _copy_linears(src: torch.nn.Module, dst: torch.nn.Module, mismatch: str) -> None:
    """Copy the weights of ``src``'s Linear layers into ``dst``'s, in order (shapes must match)."""
    linears_src = [m for m in src.modules() if isinstance(m, torch.nn.Linear)]
    linears_dst = [m for m in dst.modules() if isinstance(m, torch.nn.Linear)]
    if [m.weight.shape for m in linears_src] != [m.weight.shape for m in linears_dst]:
        raise ValueError(mismatch)
    with torch.no_grad():
        for s, d in zip(linears_src, linears_dst, strict=True):
            d.weight.copy_(s.weight)
            d.bias.copy_(s.bias)


def mlp_model_to_module(model, target: torch.nn.Module) -> None:
    """Copy an rsl_rl ``MLPModel``'s normaliser and MLP into a project module with ``obs_norm`` and ``net``.

    rsl_rl normalises with ``(x - mean) / (std + eps)``; ours with ``(x - mean) / sqrt(var + eps^2)``; the
    variance is set so both agree exactly.
    """
    _copy_linears(model.mlp, target.net, "teacher MLP shapes differ between rsl_rl and the project network")
    with torch.no_grad():
        norm = model.obs_normalizer
        if isinstance(norm, torch.nn.Identity):
            target.obs_norm.mean.zero_()
            target.obs_norm.var.fill_(1.0 - target.obs_norm.eps**2)
        else:
            eps_src, eps_dst = norm.eps, target.obs_norm.eps
            target.obs_norm.mean.copy_(norm._mean.squeeze(0))
            target.obs_norm.var.copy_((norm._std.squeeze(0) + eps_src).square() - eps_dst**2)
            target.obs_norm.count.fill_(float(norm.count))


def module_to_mlp_model(source: torch.nn.Module, model) -> None:
    """The inverse of :func:`mlp_model_to_module`: load a project teacher into an rsl_rl ``MLPModel``."""
    _copy_linears(source.net, model.mlp, "the --init teacher's network sizes differ from this preset's")
    with torch.no_grad():
        norm = model.obs_normalizer
        if not isinstance(norm, torch.nn.Identity):
            std = torch.sqrt(source.obs_norm.var + source.obs_norm.eps**2) - norm.eps
            norm._mean.copy_(source.obs_norm.mean[None])
            norm._std.copy_(std[None])
            norm._var.copy_(std.square()[None])
            norm.count.fill_(int(source.obs_norm.count))


def _load_action_std(init: Bundle, model) -> None:
    """Continue a warm start at the exploration noise its run had reached (bundles record ``action_std``);
    an older bundle without it keeps the preset's initial std."""
    std = init.metadata.get("action_std")
    if std is None:
        return
    param = model.distribution.std_param
    if len(std) != param.numel():
        raise ValueError(f"the --init teacher has {len(std)} action stds, this env has {param.numel()} actions")
    with torch.no_grad():
        param.copy_(torch.as_tensor(std, dtype=param.dtype))


class TeacherStage(Stage):
    """PPO on the tracking env with the teacher observation."""

    name = "stage1-teacher"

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
        self.cfg, self.device, self.dist, self.meta = cfg, device, dist, meta
        self.env = TrackingEnv(cfg.env, motions, seed=seed + 1000 * dist.rank, device=device)
        self.alg_cfg = rsl_rl_config(cfg, dist)
        with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the model summaries
            self.alg = PPO.construct_algorithm(self.env.get_observations(), self.env, self.alg_cfg, device)
        self.actor_frozen_until = 0
        if init is not None:  # warm start: the actor (and its input statistics) of an earlier teacher
            self.meta = warm_start_meta(meta, init, "teacher")
            module_to_mlp_model(init.build("teacher"), self.alg.actor)
            _load_action_std(init, self.alg.actor)
            self.actor_frozen_until = cfg.teacher_init_critic_warmup
        if cfg.teacher_residual_l2:
            joints = cfg.teacher_residual_joints
            keep = joint_selection(joints, F.JOINT_NAMES) if joints else None
            pull = ResidualL2Loss(cfg.teacher_residual_l2, self.env.action_scale, keep, cfg.teacher_residual_steady)
            attach_pull(self.alg, pull)
        if dist.enabled:
            self.alg.broadcast_parameters()
        self.total_iterations = cfg.iterations
        self.steps_per_iteration = cfg.ppo.num_steps_per_env * cfg.env.num_envs * dist.world_size
        self.stats = EpisodeStats(device)
        self.obs = self.env.get_observations()
        self.iteration = 0

    def iterate(self) -> dict[str, float]:
        frozen = self.iteration < self.actor_frozen_until  # a fresh critic first learns the warm actor's values
        self.alg.actor.requires_grad_(not frozen)
        self.alg.train_mode()
        t0 = time.time()
        self.collect()
        t1 = time.time()
        with update_threads(self.device, self.cfg.update_threads):
            losses = ppo_update(self.alg, actor_frozen=frozen)
        t2 = time.time()
        self.iteration += 1
        out = self.stats.summary()
        out.update({f"loss/{k}": float(v) for k, v in rename_pull_loss(self.alg, losses).items()})
        out["perf/collect_s"], out["perf/update_s"] = t1 - t0, t2 - t1
        out["policy/lr"] = float(self.alg.learning_rate)
        out["policy/action_std"] = float(self.alg.actor.output_std.detach().mean())
        out["policy/actor_frozen"] = float(frozen)
        out.update(self.env.sampler.summary())
        return out

    def collect(self) -> None:
        """One rollout into PPO's storage, its returns computed."""
        with torch.inference_mode():
            for _ in range(self.cfg.ppo.num_steps_per_env):
                actions = self.alg.act(self.obs)
                self.obs, rewards, dones, extras = self.env.step(actions)
                self.alg.process_env_step(self.obs, rewards, dones, extras)
                self.stats.add_step(rewards, extras)
            self.alg.compute_returns(self.obs)

    # -- bundles -------------------------------------------------------------------------------
    def _modules(self) -> dict[str, torch.nn.Module]:
        pc = policy_config(self.cfg.policy_preset)
        teacher = TeacherActor(pc)
        mlp_model_to_module(self.alg.actor, teacher)
        return {"teacher": teacher}

    def _bundle(self, extra_state: dict) -> Bundle:
        return Bundle.from_modules(
            "teacher",
            policy_config(self.cfg.policy_preset),
            self._modules(),
            iteration=self.iteration,
            metrics=self.stats.last_summary,
            metadata={
                **self.meta,
                "train_config": dataclasses.asdict(self.cfg),
                "residual_actions": self.cfg.env.residual_actions,
                "action_std": self.alg.actor.distribution.std_param.detach().cpu().tolist(),
            },
            extra_state=extra_state,
        )

    def checkpoint(self) -> Bundle:
        return self._bundle(
            {
                "rsl_rl": self.alg.save(),
                "sampler": self.env.sampler.state_dict(),
                "iteration": self.iteration,
                "actor_frozen_until": self.actor_frozen_until,
            }
        )

    def restore(self, bundle: Bundle) -> None:
        st = bundle.extra_state
        self.alg.load(st["rsl_rl"], None, strict=True)
        self.env.sampler.load_state_dict(st["sampler"])
        self.iteration = int(st["iteration"])
        self.actor_frozen_until = int(st.get("actor_frozen_until", 0))

    def final_bundle(self) -> Bundle:
        return self._bundle({})

    def close(self) -> None:
        self.env.close()
