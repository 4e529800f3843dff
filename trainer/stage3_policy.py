"""The stage-3 policy over latents: frozen E_kp plus the residual corrector g, as an rsl_rl actor.

Mean ``normalize(E_kp(o) + alpha * g(o, E_kp(o)))``, a diagonal Gaussian with the corrector's learnable
log-std (init 0.1). Observations reach it flattened into one vector (rsl_rl stores 2-D observation groups):
``[kp_tokens 5x45 (NaN -> 0), kp_visible 5, proprio 450, boxes 5x7]``. The frozen encoder's latent rides along
as a group of its own (:meth:`LatentPolicy.with_latent`, once per env step), so the PPO update reads it from the
rollout instead of running the encoder again on every minibatch of every epoch.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict
from torch import nn

from anybody_studio.policy import layout as L

KP_DIM = L.NUM_KP * L.KP_TOKEN_DIM
LATENT_GROUP = "z_enc"
"""Observation group of the frozen encoder's latent (added by :meth:`LatentPolicy.with_latent`)."""
POLICY_OBS_DIM = KP_DIM + L.NUM_KP + L.PROPRIO_DIM + L.NUM_BOXES * L.BOX_DIM


def pack_policy_obs(kp_tokens, kp_visible, proprio, boxes) -> torch.Tensor:
    n = proprio.shape[0]
    tokens = torch.nan_to_num(kp_tokens, nan=0.0).reshape(n, KP_DIM)
    return torch.cat([tokens, kp_visible.to(proprio.dtype), proprio, boxes.reshape(n, -1)], -1)


def unpack_policy_obs(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(kp_tokens (N,5,45) with NaN for masked, kp_visible (N,5) bool, proprio (N,450), boxes (N,5,7))."""
    n = x.shape[0]
    a, b, c = KP_DIM, KP_DIM + L.NUM_KP, KP_DIM + L.NUM_KP + L.PROPRIO_DIM
    visible = x[:, a:b] > 0.5
    tokens = x[:, :a].reshape(n, L.NUM_KP, L.KP_TOKEN_DIM)
    tokens = torch.where(visible[..., None], tokens, torch.nan)
    return tokens, visible, x[:, b:c], x[:, c:].reshape(n, L.NUM_BOXES, L.BOX_DIM)


class LatentPolicy(nn.Module):
    """rsl_rl-compatible actor (the interface ``rsl_rl.algorithms.PPO`` calls) over latent actions."""

    is_recurrent = False

    def __init__(self, kp_encoder: nn.Module, corrector: nn.Module, obs_group: str = "policy"):
        super().__init__()
        self.kp_encoder = kp_encoder.eval().requires_grad_(False)
        self.corrector = corrector
        self.obs_group = obs_group
        self._mean: torch.Tensor | None = None
        self._z_enc: torch.Tensor | None = None

    def train(self, mode: bool = True):
        super().train(mode)
        self.kp_encoder.eval()  # frozen
        return self

    # -- the deterministic policy ---------------------------------------------------------------
    def with_latent(self, obs: TensorDict) -> TensorDict:
        """``obs`` with the frozen encoder's latent of its policy observations added (group :data:`LATENT_GROUP`)."""
        tokens, visible, proprio, _ = unpack_policy_obs(obs[self.obs_group])
        with torch.no_grad():
            obs[LATENT_GROUP] = self.kp_encoder(tokens, visible, proprio)
        return obs

    def latents(self, x: torch.Tensor, z_enc: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(z_enc, policy mean) for flattened observations; the encoder runs only when ``z_enc`` is not given."""
        tokens, visible, proprio, boxes = unpack_policy_obs(x)
        if z_enc is None:
            with torch.no_grad():
                z_enc = self.kp_encoder(tokens, visible, proprio)
        dz = self.corrector(tokens, visible, proprio, z_enc, boxes)
        return z_enc, self.corrector.corrected(z_enc, dz)

    def forward(self, obs, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        z_enc, mean = self.latents(obs[self.obs_group], obs.get(LATENT_GROUP, None))
        self._mean, self._z_enc = mean, z_enc
        if stochastic_output:
            return mean + self.output_std * torch.randn_like(mean)
        return mean

    # -- distribution interface used by PPO -----------------------------------------------------
    @property
    def output_std(self) -> torch.Tensor:
        return self.corrector.log_std.exp()

    @property
    def output_mean(self) -> torch.Tensor:
        return self._mean

    @property
    def output_distribution_params(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self._mean, self.output_std.expand_as(self._mean)

    @property
    def output_entropy(self) -> torch.Tensor:
        log_std = self.corrector.log_std.expand_as(self._mean)
        return (0.5 + 0.5 * math.log(2 * math.pi) + log_std).sum(-1)

    def get_output_log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        std = self.output_std
        return (-((outputs - self._mean) ** 2) / (2 * std**2) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)

    def prior_kl(self) -> torch.Tensor:
        """KL(pi || prior) per sample of the last forward, the prior being the encoder's own latent
        ``N(normalize(z_enc), std)`` at the same (detached) std: ``||mean - prior||^2 / (2 std^2)``."""
        prior = self.corrector.corrected(self._z_enc, torch.zeros_like(self._z_enc))
        std = self.output_std.detach()
        return (((self._mean - prior) / std) ** 2).sum(-1) / 2

    def get_kl_divergence(self, old, new) -> torch.Tensor:
        (m0, s0), (m1, s1) = old, new
        return (torch.log(s1 / s0) + (s0**2 + (m0 - m1) ** 2) / (2 * s1**2) - 0.5).sum(-1)

    def update_normalization(self, obs) -> None:
        """Input statistics are fixed (copied from the frozen encoder)."""

    def reset(self, dones=None, hidden_state=None) -> None:
        pass

    def get_hidden_state(self):
        return None

    def detach_hidden_state(self, dones=None) -> None:
        pass
