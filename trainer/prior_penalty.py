"""Stage 3's pull toward the prior: ``coef x KL(pi || prior)`` added to rsl_rl's PPO loss on every minibatch.

The prior is the stage-2 encoder's own latent (``LatentPolicy.prior_kl``). rsl_rl's PPO adds one auxiliary
term to its loss, the mirror loss of its symmetry extension (``loss += mirror_loss_coeff * compute_loss(...)``
after the actor's forward on the minibatch); this object fills that slot with the KL, data augmentation off.
Without it, at a few thousand samples per iteration, the corrector's weights follow each batch's noise and the
policy drifts off the encoder (docs/training.md, run 4).
"""

from __future__ import annotations

import torch


class PriorKLLoss:
    """The symmetry-extension interface of ``rsl_rl.algorithms.PPO.update``, computing the prior KL instead."""

    use_data_augmentation = False
    use_mirror_loss = True

    def __init__(self, coef: float):
        if coef <= 0:
            raise ValueError(f"the prior-KL coefficient must be positive, got {coef}")
        self.mirror_loss_coeff = coef

    def augment_batch(self, batch, original_batch_size: int) -> None:
        """No augmentation: the minibatch stays as it is."""

    def compute_loss(self, actor, batch, original_batch_size: int) -> torch.Tensor:
        """Mean KL of the minibatch, from the actor's forward that PPO has just run on it."""
        return actor.prior_kl()[:original_batch_size].mean()


def attach_prior_kl(alg, coef: float) -> None:
    """Make ``alg`` (an rsl_rl PPO without a symmetry extension) add ``coef x`` the prior KL to its loss."""
    if alg.symmetry is not None:
        raise ValueError("the prior-KL term takes rsl_rl's symmetry slot, which is already in use")
    alg.symmetry = PriorKLLoss(coef)
