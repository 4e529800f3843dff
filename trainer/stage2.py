"""Stage 2: the KP5 encoder E_kp distilled online from the frozen JC encoder E (decoder D frozen).

    L2 = (1 - cos(z_kp, sg z_jc)) + 0.05 * ||D(z_kp, s_p) - sg D(z_jc, s_p)||^2   (unsquared by flag)

E_kp is warm-started from E's backbone; its KP front-end starts fresh. Masks follow the three-phase
curriculum (:mod:`trainer.masking`), drawn per episode. Per-mode alignment is logged.
"""

from __future__ import annotations

import torch
import torch.nn.functional as Fn

from anybody_studio.editor.mask_modes import MASK_MODES
from anybody_studio.policy.bundle import Bundle
from anybody_studio.policy.networks import KeypointEncoder
from trainer.config import TrainConfig
from trainer.distill_base import DistillationStage
from trainer.distributed import DistInfo
from trainer.masking import MaskCurriculum
from trainer.motion_library import MotionLibrary


class KeypointStage(DistillationStage):
    """Trains E_kp from a frozen stage-1 JC bundle."""

    name = "stage2"
    bundle_stage = "kp5"
    iterations_key = "stage2"
    obs_keys = ("proprio", "kp_tokens", "kp_visible")
    teacher_mix_key = "stage2_teacher_mix"

    def __init__(
        self,
        cfg: TrainConfig,
        motions: MotionLibrary,
        jc: Bundle,
        seed: int,
        device: str,
        dist: DistInfo,
        meta,
        init: Bundle | None = None,
    ):
        if jc.stage != "jc":
            raise ValueError(f"stage2 needs a stage-1 JC bundle, got stage {jc.stage!r}")
        self.jc_bundle = jc
        super().__init__(cfg, motions, seed, device, dist, meta, init)
        self.policy_config = jc.config
        self.jc_encoder = jc.build("jc_encoder", device).eval().requires_grad_(False)
        self.decoder = jc.build("decoder", device).eval().requires_grad_(False)
        self.kp_encoder = KeypointEncoder(self.policy_config).to(device)
        self.kp_encoder.warm_start_from(self.jc_encoder)
        self.curriculum = MaskCurriculum(cfg.stage2_warmup, cfg.stage2_anneal)
        n = self.env.num_envs
        self.mode = torch.zeros(n, dtype=torch.long, device=device)
        self.env.kp_visible = torch.ones(n, 5, dtype=torch.bool, device=device)
        self._draw_masks(torch.arange(n, device=device))
        self.env.reset_hooks.append(self._draw_masks)
        self.env.obs = self.env._observe()  # rebuild with the KP tokens
        self.finish_setup(cfg.stage2_lr)

    def _draw_masks(self, ids: torch.Tensor) -> None:
        visible, mode = self.curriculum.sample(len(ids), self._curriculum_iteration, self.generator)
        self.env.kp_visible[ids], self.mode[ids] = visible, mode

    @property
    def _curriculum_iteration(self) -> int:
        # A warm-started encoder has been through the curriculum already: it trains on the final mask mix.
        offset = self.cfg.stage2_warmup + self.cfg.stage2_anneal if self.warm_started else 0
        return self.iteration + offset

    def student_modules(self):
        return {"kp_encoder": self.kp_encoder}

    def bundle_modules(self):
        return {"kp_encoder": self.kp_encoder, "decoder": self.decoder}

    def expert(self, obs):
        z = self.jc_encoder(obs["jc"])
        return {"action": self.decoder(z, obs["proprio"]), "z": z, "mode": self.mode.clone()}

    def student_action(self, obs):
        z = self.kp_encoder(obs["kp_tokens"], obs["kp_visible"], obs["proprio"])
        return self.decoder(z, obs["proprio"])

    def _student(self, batch) -> tuple[torch.Tensor, torch.Tensor]:
        t, b = batch["proprio"].shape[:2]
        flat = {k: v.reshape(t * b, *v.shape[2:]) for k, v in batch.items()}
        z = self.kp_encoder(flat["kp_tokens"], flat["kp_visible"], flat["proprio"])
        return z, self.decoder(z, flat["proprio"])

    def loss(self, batch):
        z, action = self._student(batch)
        z_jc = batch["label_z"].reshape(z.shape)
        a_jc = batch["label_action"].reshape(action.shape)
        align = (1 - Fn.cosine_similarity(z, z_jc, dim=-1)).mean()
        diff = (action - a_jc).square().sum(-1)
        anchor = (diff if self.cfg.stage2_squared_anchor else diff.clamp_min(1e-12).sqrt()).mean()
        loss = align + self.cfg.stage2_action_weight * anchor
        return loss, {"cos_align": float(align.detach()), "action_anchor": float(anchor.detach())}

    def extra_metrics(self, data):
        """Per-mode latent cosine to the JC latent and action error, on this iteration's ticks."""
        with torch.no_grad():
            z, action = self._student(data)
        mode = data["label_mode"].reshape(-1)
        cos = Fn.cosine_similarity(z, data["label_z"].reshape(z.shape), dim=-1)
        err = (action - data["label_action"].reshape(action.shape)).square().sum(-1).sqrt()
        out = {
            "masking/keep_prob": self.curriculum.keep_prob(self._curriculum_iteration),
            "masking/phase": self.curriculum.phase(self._curriculum_iteration),
        }
        for i, name in enumerate(MASK_MODES):
            sel = mode == i
            if sel.any():
                out[f"mode_cos/{name}"] = float(cos[sel].mean())
                out[f"mode_action_error/{name}"] = float(err[sel].mean())
        return out

    def bundle_metadata(self) -> dict:
        return {**super().bundle_metadata(), "jc_iteration": self.jc_bundle.iteration}
