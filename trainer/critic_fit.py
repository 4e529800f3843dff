"""PPO's update for an iteration whose actor is frozen (a critic warm-up or re-fit): the value net's steps only.

rsl_rl's ``PPO.update`` runs the actor on every minibatch for the surrogate loss, also when none of its weights
can move. With the actor frozen the surrogate, entropy and pull terms give it no gradient, so the critic's steps
do not depend on them: this update makes the same ones (the same minibatches, the clipped value loss, gradient
clipping, the optimizer's step, the normalisers' updates) without the actor's forward passes
(``benchmarks/bench_stage3_update.py`` times both). It logs the value loss alone.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from torch import nn

from trainer.prior_penalty import PriorPull


def fits_critic_only(alg: PPO) -> bool:
    """Whether :func:`update_critic_only` makes ``alg.update()``'s critic steps: no recurrent nets, no RND, and
    no symmetry extension but a pull (which touches the actor alone)."""
    feedforward = not (alg.actor.is_recurrent or alg.critic.is_recurrent)
    return feedforward and not alg.rnd and (alg.symmetry is None or isinstance(alg.symmetry, PriorPull))


def ppo_update(alg: PPO, actor_frozen: bool) -> dict[str, float]:
    """``alg.update()``, or where the actor is frozen and it can, the same critic steps without the actor's work."""
    return update_critic_only(alg) if actor_frozen and fits_critic_only(alg) else alg.update()


def update_critic_only(alg: PPO) -> dict[str, float]:
    """One update of ``alg``'s value net on its stored rollout, which it then clears; the mean value loss."""
    if not fits_critic_only(alg):
        raise ValueError("a critic-only update needs feed-forward nets and no RND or symmetry augmentation")
    total, count = 0.0, 0
    for batch in alg.storage.mini_batch_generator(alg.num_mini_batches, alg.num_learning_epochs):
        with torch.amp.autocast(
            device_type=torch.device(alg.device).type, enabled=alg.use_mixed_precision, dtype=torch.bfloat16
        ):
            values = alg.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
            loss = _value_loss(alg, values, batch.values, batch.returns)
        alg.optimizer.zero_grad()
        (alg.value_loss_coef * loss).backward()
        if alg.is_multi_gpu:
            alg.reduce_parameters()
        nn.utils.clip_grad_norm_(alg.critic.parameters(), alg.max_grad_norm)
        alg.optimizer.step()
        total, count = total + loss.item(), count + 1
    obs = alg.storage.observations.flatten(0, 1)
    alg.actor.update_normalization(obs)
    alg.critic.update_normalization(obs)
    alg.storage.clear()
    return {"value": total / max(count, 1)}


def _value_loss(alg: PPO, values: torch.Tensor, old: torch.Tensor, returns: torch.Tensor) -> torch.Tensor:
    if not alg.use_clipped_value_loss:
        return (returns - values).pow(2).mean()
    clipped = old + (values - old).clamp(-alg.clip_param, alg.clip_param)
    return torch.max((values - returns).pow(2), (clipped - returns).pow(2)).mean()
