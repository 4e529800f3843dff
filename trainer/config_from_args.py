"""The training configuration a command line asks for: the preset, its schedule scaled to ``--iterations``,
and every option's override, each checked with a clear error before anything trains."""

from __future__ import annotations

import dataclasses

from anybody_studio.robot import facts as F
from trainer.config import TrainConfig, check_reward_term, train_config
from trainer.prior_penalty import joint_selection


def scale_schedule(cfg: TrainConfig, stage: str, iterations: int) -> TrainConfig:
    """``cfg`` with ``stage`` lasting ``iterations``; its schedule (DAgger anneal, mask curriculum) is stretched
    or shrunk in proportion, so a short run still goes through every phase."""
    if iterations < 1:
        raise ValueError(f"--iterations must be at least 1, got {iterations}")
    ratio = iterations / cfg.iterations_for(stage)

    def scaled(n: int) -> int:
        return max(1, round(n * ratio))

    if stage == "teacher":
        return cfg.replace(iterations=iterations)
    if stage == "distill":
        start, end, length = cfg.distill_teacher_mix
        return cfg.replace(distill_iterations=iterations, distill_teacher_mix=(start, end, scaled(length)))
    if stage == "stage2":
        start, end, length = cfg.stage2_teacher_mix
        return cfg.replace(
            stage2_iterations=iterations,
            stage2_warmup=scaled(cfg.stage2_warmup),
            stage2_anneal=scaled(cfg.stage2_anneal),
            stage2_teacher_mix=(start, end, scaled(length)),
        )
    # The critic warm-up is the fresh critic's fitting budget, not a phase: it keeps its length (at most half
    # the run). Scaled down, a 150-iteration run had 3 warm-up iterations and its PPO drifted on a critic
    # that had not fit (docs/training.md, run 4).
    return cfg.replace(
        stage3_iterations=iterations, stage3_critic_warmup=min(cfg.stage3_critic_warmup, iterations // 2)
    )


def resolve_config(args, stage: str) -> TrainConfig:
    """The preset with the command line's overrides (``args``: a ``trainer.cli`` stage's options, each read
    only where that stage has it); ``iterations`` applies to ``stage``."""
    cfg = train_config(args.preset)
    if args.iterations is not None:
        cfg = scale_schedule(cfg, stage, args.iterations)
    if args.num_envs is not None:
        cfg = cfg.replace(env=dataclasses.replace(cfg.env, num_envs=args.num_envs))
    if args.steps_per_env is not None:
        if args.steps_per_env < 1:
            raise ValueError("--steps-per-env must be at least 1")
        cfg = cfg.replace(ppo=dataclasses.replace(cfg.ppo, num_steps_per_env=args.steps_per_env))
    entropy = getattr(args, "entropy_coef", None)
    if entropy is not None:
        if entropy < 0:
            raise ValueError("--entropy-coef must be at least 0")
        cfg = cfg.replace(ppo=dataclasses.replace(cfg.ppo, entropy_coef=entropy))
    joint = getattr(args, "joint_pos_reward", None)
    if joint is not None:
        rewards = dataclasses.replace(cfg.env.rewards, joint_pos=check_reward_term("--joint-pos-reward", joint))
        cfg = cfg.replace(env=dataclasses.replace(cfg.env, rewards=rewards))
    hold = getattr(args, "hold_fraction", None)
    if hold is not None:
        if not 0.0 <= hold <= 1.0:
            raise ValueError("--hold-fraction must be in [0, 1]")
        cfg = cfg.replace(env=dataclasses.replace(cfg.env, hold_fraction=hold))
    power = getattr(args, "sampling_power", None)
    if power is not None:
        if power <= 0:
            raise ValueError("--sampling-power must be positive")
        cfg = cfg.replace(env=dataclasses.replace(cfg.env, sampling_power=power))
    if not args.domain_rand:
        cfg = cfg.replace(
            env=dataclasses.replace(cfg.env, domain_rand=dataclasses.replace(cfg.env.domain_rand, enabled=False))
        )
    overrides = {
        "stage3_lr": getattr(args, "lr", None),
        "stage3_lr_schedule": getattr(args, "lr_schedule", None),
        "stage3_critic_lr": getattr(args, "critic_lr", None),
        "stage3_prior_kl": getattr(args, "prior_kl", None),
        "stage3_poi_precision": getattr(args, "poi_precision", None),
        "stage3_poi_vel_precision": getattr(args, "poi_vel_precision", None),
        "stage3_poi_tail": getattr(args, "poi_tail", None),
        "stage3_poi_limit": getattr(args, "poi_limit", None),
        "stage3_far_board_share": getattr(args, "far_board_share", None),
        "stage3_end_on_success": getattr(args, "end_on_success", None),
        "stage3_lr_ramp": getattr(args, "lr_ramp", None),
        "stage3_moment_warmup": getattr(args, "moment_warmup", None),
        "stage3_critic_refit": getattr(args, "critic_refit", None),
        "stage3_actor_ema": getattr(args, "actor_ema", None),
        "teacher_residual_l2": getattr(args, "residual_l2", None),
        "teacher_residual_joints": getattr(args, "residual_joints", None),
        "teacher_residual_steady": getattr(args, "residual_steady", None) or None,
    }
    warmup = getattr(args, "critic_warmup", None)
    if warmup is not None:
        if warmup < 0:
            raise ValueError("--critic-warmup must be at least 0")
        overrides["stage3_critic_warmup" if stage == "stage3" else "teacher_init_critic_warmup"] = warmup
    if overrides["stage3_lr"] is not None and not overrides["stage3_lr"] > 0:
        raise ValueError("--lr must be positive")
    if (overrides["stage3_lr_ramp"] or 0) < 0:
        raise ValueError("--lr-ramp must be at least 0")
    if not (overrides["stage3_poi_limit"] or 0.0) >= 0:
        raise ValueError("--poi-limit is a distance in m, at least 0 (0 is off)")
    if not 0.0 <= (overrides["stage3_far_board_share"] or 0.0) <= 1.0:
        raise ValueError("--far-board-share is a share of the words, in [0, 1] (0 is off)")
    if (overrides["stage3_moment_warmup"] or 0) < 0:
        raise ValueError("--moment-warmup must be at least 0")
    refit = overrides["stage3_critic_refit"]
    if refit is not None and (min(refit) < 0 or (refit[0] > 0) != (refit[1] > 0)):
        raise ValueError("--critic-refit EVERY LENGTH: both positive (or both 0 for off)")
    if not 0.0 <= (overrides["stage3_actor_ema"] or 0.0) < 1.0:
        raise ValueError("--actor-ema is a decay per iteration, in [0, 1) (0 is off)")
    if (overrides["teacher_residual_l2"] or 0.0) < 0:
        raise ValueError("--residual-l2 must be at least 0")
    if overrides["teacher_residual_joints"] is not None:
        if not overrides["teacher_residual_l2"]:
            raise ValueError("--residual-joints selects the joints of --residual-l2, which is not set")
        try:
            joint_selection(overrides["teacher_residual_joints"], F.JOINT_NAMES)
        except ValueError as e:
            raise ValueError(f"--residual-joints: {e}") from None
    extra_terms = {"stage3_poi_precision": ("--poi-precision", "sigma"),
                   "stage3_poi_vel_precision": ("--poi-vel-precision", "sigma"),
                   "stage3_poi_tail": ("--poi-tail", "threshold")}  # fmt: skip
    for key, (option, scale) in extra_terms.items():
        if overrides[key] is not None:
            overrides[key] = check_reward_term(option, overrides[key], scale)
    if overrides["teacher_residual_steady"] and not overrides["teacher_residual_l2"]:
        raise ValueError("--residual-steady changes --residual-l2, which is not set")
    if overrides["stage3_lr_schedule"] == "adaptive" and overrides["stage3_critic_lr"] is None:
        cfg = cfg.replace(stage3_critic_lr=None)  # the preset's own value-net rate needs the fixed schedule
    return cfg.replace(**{k: v for k, v in overrides.items() if v is not None})
