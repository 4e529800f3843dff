"""Pulls toward a prior, added to rsl_rl's PPO loss on every minibatch as ``coef x loss``.

* Stage 3: ``KL(pi || prior)``, the prior being the stage-2 encoder's own latent (``LatentPolicy.prior_kl``).
  Without it, at a few thousand samples per iteration, the corrector's weights follow each batch's noise and
  the policy drifts off the encoder (docs/training.md, run 4).
* Stage 1a: the squared PD-target offset (rad^2, summed over the joints) that the teacher's mean residual
  action adds to the reference joints. The tracking rewards barely see a joint turned about a straight limb, so
  the teacher kept offsets of 0.3-1 rad there. The pull removes them, but also the offsets a PD needs to hold a
  loaded joint: at weights 0.01-0.1 the twist went and survival fell with it (docs/training.md, run 10). It
  can be limited to some joints (``joint_selection``); on the yaw joints and the wrists alone it still cost
  survival, since it also penalises the corrections those joints make in a step (run 11). Its ``steady`` form
  squares the minibatch's mean residual instead, so corrections that average out over the batch cost nothing
  and only the offset every state shares is pulled.

rsl_rl's PPO adds one auxiliary term to its loss, the mirror loss of its symmetry extension
(``loss += mirror_loss_coeff * compute_loss(...)`` after the actor's forward on the minibatch); these objects
fill that slot, data augmentation off.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import torch


class PriorPull:
    """The symmetry-extension interface of ``rsl_rl.algorithms.PPO.update``, computing a pull instead."""

    name = "prior_pull"
    """The key of the term in the logged losses."""
    use_data_augmentation = False
    use_mirror_loss = True

    def __init__(self, coef: float):
        if coef <= 0:
            raise ValueError(f"the {self.name} coefficient must be positive, got {coef}")
        self.mirror_loss_coeff = coef

    def augment_batch(self, batch, original_batch_size: int) -> None:
        """No augmentation: the minibatch stays as it is."""

    def compute_loss(self, actor, batch, original_batch_size: int) -> torch.Tensor:
        """The term on the minibatch, from the actor's forward that PPO has just run on it."""
        raise NotImplementedError


class PriorKLLoss(PriorPull):
    """Stage 3: the mean ``KL(pi || prior)`` of the minibatch."""

    name = "prior_kl"

    def compute_loss(self, actor, batch, original_batch_size: int) -> torch.Tensor:
        return actor.prior_kl()[:original_batch_size].mean()


class ResidualL2Loss(PriorPull):
    """Stage 1a: the mean over the minibatch of ``sum_j (scale_j x mean action_j)^2`` (rad^2), the residual's
    PD-target offset from the reference joints, over the joints that ``joints`` selects (default all); with
    ``steady``, ``sum_j (scale_j x minibatch mean of mean action_j)^2``: the offset the samples share."""

    name = "residual_l2"

    def __init__(
        self,
        coef: float,
        action_scale: Sequence[float] | torch.Tensor,
        joints: Sequence[bool] | None = None,
        steady: bool = False,
    ):
        super().__init__(coef)
        self.steady = steady
        scale = torch.as_tensor(action_scale, dtype=torch.float32)
        if joints is not None:
            keep = torch.as_tensor(joints, dtype=torch.bool)
            if keep.shape != scale.shape or not keep.any():
                raise ValueError(f"the residual pull needs a non-empty selection of the {len(scale)} joints")
            scale = scale * keep
        self.action_scale = scale

    def compute_loss(self, actor, batch, original_batch_size: int) -> torch.Tensor:
        mean = actor.output_mean[:original_batch_size]
        if self.steady:
            mean = mean.mean(0, keepdim=True)
        return (mean * self.action_scale.to(mean.device)).square().sum(-1).mean()


def joint_selection(pattern: str, joint_names: Sequence[str]) -> list[bool]:
    """Which of ``joint_names`` the regular expression ``pattern`` matches (``re.search``); an error names the
    pattern when it matches none."""
    try:
        regex = re.compile(pattern)
    except re.error as e:
        raise ValueError(f"bad joint pattern {pattern!r}: {e}") from None
    keep = [bool(regex.search(n)) for n in joint_names]
    if not any(keep):
        raise ValueError(f"joint pattern {pattern!r} matches none of the joints ({', '.join(joint_names)})")
    return keep


def attach_pull(alg, pull: PriorPull) -> None:
    """Make ``alg`` (an rsl_rl PPO without a symmetry extension) add ``pull`` to its loss."""
    if alg.symmetry is not None:
        raise ValueError("a prior pull takes rsl_rl's symmetry slot, which is already in use")
    alg.symmetry = pull


def rename_pull_loss(alg, losses: dict) -> dict:
    """``losses`` of ``alg.update()`` with the symmetry slot's entry under the attached pull's name."""
    if isinstance(alg.symmetry, PriorPull) and "symmetry" in losses:
        losses[alg.symmetry.name] = losses.pop("symmetry")
    return losses
