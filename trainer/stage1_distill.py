"""Stage 1b: online distillation of the teacher into the spherical JC encoder E and decoder D.

    L1 = ||D(z_t, s_p) - a_teacher||^2 + 0.1 * (1 - cos(z_t, z_{t-1}))

The teacher's (possibly reference-residual) action is converted exactly to the absolute, default-relative
action space the student acts in. The smoothness term links consecutive ticks of the same episode.
"""

from __future__ import annotations

import dataclasses

import torch
import torch.nn.functional as Fn

from anybody_studio.policy import layout as L
from anybody_studio.policy.bundle import Bundle
from anybody_studio.policy.config import policy_config
from anybody_studio.policy.networks import Decoder, JointCommandEncoder
from trainer.config import TrainConfig
from trainer.distill_base import DistillationStage
from trainer.distributed import DistInfo
from trainer.motion_library import MotionLibrary


def smoothness(z: torch.Tensor, first: torch.Tensor) -> torch.Tensor:
    """Mean ``1 - cos(z_t, z_{t-1})`` over consecutive ticks (T, B, d) of the same episode."""
    link = ~first[1:]
    cos = Fn.cosine_similarity(z[1:], z[:-1], dim=-1)
    return ((1 - cos) * link).sum() / link.sum().clamp_min(1)


class DistillStage(DistillationStage):
    """Trains E + D from a frozen teacher bundle."""

    name = "stage1-distill"
    bundle_stage = "jc"
    iterations_key = "distill"
    obs_keys = ("jc", "proprio")
    teacher_mix_key = "distill_teacher_mix"

    def __init__(
        self,
        cfg: TrainConfig,
        motions: MotionLibrary,
        teacher: Bundle,
        seed: int,
        device: str,
        dist: DistInfo,
        meta,
        init: Bundle | None = None,
    ):
        if teacher.stage != "teacher":
            raise ValueError(f"stage1-distill needs a teacher bundle, got stage {teacher.stage!r}")
        self.teacher_bundle = teacher
        self.residual_teacher = bool(teacher.metadata.get("residual_actions", True))
        super().__init__(cfg, motions, seed, device, dist, meta, init)
        self.teacher = teacher.build("teacher", device).eval().requires_grad_(False)
        self.policy_config = policy_config(cfg.policy_preset)
        self.encoder = JointCommandEncoder(self.policy_config).to(device)
        self.decoder = Decoder(self.policy_config).to(device)
        self.finish_setup(cfg.distill_lr)

    def env_config(self):
        return dataclasses.replace(self.cfg.env, residual_actions=self.residual_teacher)

    def student_modules(self):
        return {"jc_encoder": self.encoder, "decoder": self.decoder}

    def update_normalizers(self, obs) -> None:
        self.encoder.backbone.proprio_norm.update(obs["proprio"])
        self.decoder.proprio_norm.update(obs["proprio"])
        goal = obs["jc"][:, L.JC_SLICES["goal"]]
        self.encoder.goal_norm.update(goal[obs["jc"][:, L.JC_SLICES["goal_mask"]].squeeze(-1) > 0])

    def expert(self, obs):
        return {"action": self.env.absolute_actions(self.teacher(obs["actor"]))}

    def student_action(self, obs):
        return self.decoder(self.encoder(obs["jc"]), obs["proprio"])

    def loss(self, batch):
        t, b = batch["jc"].shape[:2]
        z = self.encoder(batch["jc"].reshape(t * b, -1)).reshape(t, b, -1)
        action = self.decoder(z.reshape(t * b, -1), batch["proprio"].reshape(t * b, -1)).reshape(t, b, -1)
        bc = (action - batch["label_action"]).square().sum(-1).mean()
        smooth = smoothness(z, batch["first"])
        loss = bc + self.cfg.distill_smooth_weight * smooth
        return loss, {"bc_loss": float(bc.detach()), "smooth_loss": float(smooth.detach())}

    def extra_metrics(self, data):
        err = (data["student_action"] - data["label_action"]).square().sum(-1).mean()
        return {"distill/student_action_error": float(err)}

    def bundle_metadata(self) -> dict:
        return {**super().bundle_metadata(), "teacher_iteration": self.teacher_bundle.iteration}
