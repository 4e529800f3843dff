"""Stage-3 PPO update: the encoder's latent read from the rollout vs the frozen encoder re-run per minibatch, and a
frozen corrector's iteration (critic warm-up) through rsl_rl's update vs the critic-only one.

    python benchmarks/bench_stage3_update.py [--envs 512] [--task writing] [--repeats 2]

Builds the cpu preset's stage 3 on the shipped KP5 bundle, collects one rollout and times ``PPO.update`` on it
both ways (same run, same rollout): with the latent the rollout stored (``LatentPolicy.with_latent``, what the
trainer does) and with that group dropped, so every minibatch of every epoch runs the encoder again (what it did
before). Then, with the corrector frozen as in the critic warm-up, rsl_rl's update (the actor run on every
minibatch for nothing) against ``trainer.critic_fit.update_critic_only``. Prints the times, their ratios and
the collection time for scale.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import time
from pathlib import Path

import torch

from anybody_studio.policy.bundle import load_bundle
from trainer.config import train_config
from trainer.critic_fit import update_critic_only
from trainer.distributed import DistInfo
from trainer.stage3 import Stage3
from trainer.stage3_policy import LATENT_GROUP
from trainer.threads import update_threads

KP5 = Path(__file__).resolve().parents[1] / "anybody_studio/policy/default/kp5.pt"


def timed_update(stage: Stage3, observations, state: dict, critic_only: bool = False) -> float:
    """Seconds of one update over the stored rollout with ``observations`` in place, from ``state``: rsl_rl's
    ``PPO.update`` or the critic-only one."""
    stage.alg.load(copy.deepcopy(state), None, strict=True)  # both ways start from the same weights and Adam state
    stage.alg.storage.observations = observations
    t = time.perf_counter()
    with update_threads(stage.device, stage.cfg.update_threads):
        update_critic_only(stage.alg) if critic_only else stage.alg.update()
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=512)
    p.add_argument("--task", default="writing", choices=["writing", "reach", "locomotion"])
    p.add_argument("--repeats", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(1)  # as the trainer does on the CPU backend
    cfg = train_config("cpu")
    cfg = cfg.replace(env=dataclasses.replace(cfg.env, num_envs=args.envs), stage3_critic_warmup=0)
    stage = Stage3(cfg, load_bundle(KP5), args.task, 0, "cpu", DistInfo(), {})
    stage.iterate()  # warm-up: one rollout and its update
    t0 = time.perf_counter()
    stage.collect()  # one more rollout into the storage, without its update
    collect = time.perf_counter() - t0
    state = copy.deepcopy(stage.alg.save())
    stored = stage.alg.storage.observations
    without = stored.exclude(LATENT_GROUP)
    cached = recomputed = frozen = critic = 0.0
    for _ in range(args.repeats):
        cached += timed_update(stage, stored.clone(), state)
        recomputed += timed_update(stage, without.clone(), state)
        stage.corrector.requires_grad_(False)  # the critic warm-up's iterations
        frozen += timed_update(stage, stored.clone(), state)
        critic += timed_update(stage, stored.clone(), state, critic_only=True)
        stage.corrector.requires_grad_(True)
    stage.close()
    cached, recomputed, frozen, critic = (t / args.repeats for t in (cached, recomputed, frozen, critic))
    samples = cfg.ppo.num_steps_per_env * args.envs
    print(f"stage 3 ({args.task}), {args.envs} envs, {samples:,} samples, {cfg.ppo.num_learning_epochs} epochs x "
          f"{cfg.ppo.num_mini_batches} minibatches; collection {collect:.2f} s")  # fmt: skip
    print(f"update, latent from the rollout: {cached:.2f} s; encoder re-run per minibatch: {recomputed:.2f} s")
    print(f"ratio re-run / from the rollout: {recomputed / cached:.2f}x")
    print(f"iteration (collect + update): {collect + cached:.2f} s vs {collect + recomputed:.2f} s "
          f"= {(collect + recomputed) / (collect + cached):.2f}x")  # fmt: skip
    print(f"frozen corrector (critic warm-up): rsl_rl's update {frozen:.2f} s, critic only {critic:.2f} s, "
          f"ratio {frozen / critic:.2f}x; iteration {(collect + frozen) / (collect + critic):.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
