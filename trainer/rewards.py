"""Teacher reward terms (paper table A.2), batched.

Tracking terms are ``w * exp(-e^2 / sigma^2)`` where ``e^2`` is the squared error averaged over the bodies
(or points) of the term; penalties are ``w * cost``. Definitions (docs/rewards.md):

* anchor terms: the torso in the world frame;
* body terms (14 tracking bodies): positions and orientations *relative to the anchor*: the reference pose
  is moved so that its anchor sits on the robot's anchor (horizontal position and heading), then compared in
  the world; velocities are world-frame;
* teleop extension: world-frame points head (torso + 0.43 m up), both palms, both foot soles on the
  extension bodies (torso, wrists, ankles); the VR 3-point set is head + palms; feet are the foot soles.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from anybody_studio.policy.rotations import quat_apply, quat_conjugate, quat_error_angle, quat_mul, yaw_quat
from anybody_studio.robot import facts as F
from trainer.config import RewardConfig

TRACK_IDS = list(F.TRACKING_BODY_IDS)
ANCHOR_ID = F.body_index(F.ANCHOR_BODY)
ALLOWED_CONTACT_IDS = [F.body_index(b) for b in F.CONTACT_ALLOWED_BODIES]
#: Teleop extension points: (name, body, offset in the body frame).
EXTENSION_POINTS = (
    ("head", F.ANCHOR_BODY, (0.0, 0.0, 0.43)),
    ("left_palm", "left_wrist_yaw_link", (0.08, 0.0, 0.0)),
    ("right_palm", "right_wrist_yaw_link", (0.08, 0.0, 0.0)),
    ("left_foot", "left_ankle_roll_link", (0.04, 0.0, -0.037)),
    ("right_foot", "right_ankle_roll_link", (0.04, 0.0, -0.037)),
)
EXT_BODY_IDS = [F.body_index(b) for _, b, _ in EXTENSION_POINTS]
EXT_OFFSETS = torch.tensor([o for _, _, o in EXTENSION_POINTS])
VR3 = [0, 1, 2]
FEET = [3, 4]


@dataclass
class Pose:
    """Body poses and velocities of N robots (or references) — what the reward terms read."""

    body_pos_w: torch.Tensor  # (N, 30, 3)
    body_quat_w: torch.Tensor  # (N, 30, 4)
    body_lin_vel_w: torch.Tensor  # (N, 30, 3)
    body_ang_vel_w: torch.Tensor  # (N, 30, 3)
    joint_pos: torch.Tensor | None = None  # (N, 29); the joint term is left out when either side lacks it


def kernel(err_sq: torch.Tensor, sigma: float) -> torch.Tensor:
    return torch.exp(-err_sq / sigma**2)


def anchor_relative(robot: Pose, ref: Pose) -> tuple[torch.Tensor, torch.Tensor]:
    """Reference body positions/orientations moved onto the robot's anchor (horizontal position + heading)."""
    r_anchor_pos = robot.body_pos_w[:, ANCHOR_ID]
    f_anchor_pos = ref.body_pos_w[:, ANCHOR_ID]
    dyaw = yaw_quat(quat_mul(robot.body_quat_w[:, ANCHOR_ID], quat_conjugate(ref.body_quat_w[:, ANCHOR_ID])))
    shift = torch.cat([r_anchor_pos[:, :2], f_anchor_pos[:, 2:]], dim=-1)
    pos = shift[:, None] + quat_apply(dyaw[:, None], ref.body_pos_w - f_anchor_pos[:, None])
    quat = quat_mul(dyaw[:, None].expand_as(ref.body_quat_w), ref.body_quat_w)
    return pos, quat


def extension_points(p: Pose) -> torch.Tensor:
    """(N, 5, 3) world positions of the teleop extension points."""
    q = p.body_quat_w[:, EXT_BODY_IDS]
    return p.body_pos_w[:, EXT_BODY_IDS] + quat_apply(q, EXT_OFFSETS.to(q))


def extension_point_velocities(p: Pose) -> torch.Tensor:
    """(N, 5, 3) world linear velocities of the extension points (v + w x r)."""
    q = p.body_quat_w[:, EXT_BODY_IDS]
    r = quat_apply(q, EXT_OFFSETS.to(q))
    return p.body_lin_vel_w[:, EXT_BODY_IDS] + torch.linalg.cross(p.body_ang_vel_w[:, EXT_BODY_IDS], r, dim=-1)


def _sq(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared distance averaged over the body axis: (N, B, 3) -> (N,)."""
    return (a - b).square().sum(-1).mean(-1)


def _ang_sq(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return quat_error_angle(a, b).square().mean(-1)


def tracking_errors(robot: Pose, ref: Pose) -> dict[str, torch.Tensor]:
    """Squared errors ``e^2`` (N,) of every tracking term."""
    a = ANCHOR_ID
    rel_pos, rel_quat = anchor_relative(robot, ref)
    t = TRACK_IDS
    e = EXT_BODY_IDS
    r_ext, f_ext = extension_points(robot), extension_points(ref)
    errors = {
        "anchor_pos": (robot.body_pos_w[:, a] - ref.body_pos_w[:, a]).square().sum(-1),
        "anchor_ori": quat_error_angle(robot.body_quat_w[:, a], ref.body_quat_w[:, a]).square(),
        "anchor_lin_vel": (robot.body_lin_vel_w[:, a] - ref.body_lin_vel_w[:, a]).square().sum(-1),
        "body_pos": _sq(robot.body_pos_w[:, t], rel_pos[:, t]),
        "body_ori": _ang_sq(robot.body_quat_w[:, t], rel_quat[:, t]),
        "body_lin_vel": _sq(robot.body_lin_vel_w[:, t], ref.body_lin_vel_w[:, t]),
        "body_ang_vel": _sq(robot.body_ang_vel_w[:, t], ref.body_ang_vel_w[:, t]),
        "ext_pos": _sq(r_ext, f_ext),
        "vr3_pos": _sq(r_ext[:, VR3], f_ext[:, VR3]),
        "feet_pos": _sq(r_ext[:, FEET], f_ext[:, FEET]),
        "ext_ori": _ang_sq(robot.body_quat_w[:, e], ref.body_quat_w[:, e]),
        "ext_ang_vel": _sq(robot.body_ang_vel_w[:, e], ref.body_ang_vel_w[:, e]),
        "ext_lin_vel": _sq(extension_point_velocities(robot), extension_point_velocities(ref)),
    }
    if robot.joint_pos is not None and ref.joint_pos is not None:
        errors["joint_pos"] = (robot.joint_pos - ref.joint_pos).square().mean(-1)
    return errors


def penalty_costs(
    contact_forces: torch.Tensor,
    action: torch.Tensor,
    last_action: torch.Tensor,
    joint_pos: torch.Tensor,
    joint_acc: torch.Tensor,
    joint_torque: torch.Tensor,
    soft_limit_factor: float,
) -> dict[str, torch.Tensor]:
    """Unweighted penalty costs (N,)."""
    force = contact_forces.norm(dim=-1)
    mask = torch.ones(force.shape[-1], dtype=torch.bool, device=force.device)
    mask[ALLOWED_CONTACT_IDS] = False
    lo = torch.as_tensor(F.JOINT_LOWER, dtype=joint_pos.dtype, device=joint_pos.device)
    hi = torch.as_tensor(F.JOINT_UPPER, dtype=joint_pos.dtype, device=joint_pos.device)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * soft_limit_factor
    excess = (joint_pos - (mid + half)).clamp_min(0) + ((mid - half) - joint_pos).clamp_min(0)
    return {
        "undesired_contacts": (force[:, mask] > 1.0).float().sum(-1),
        "action_rate": (action - last_action).square().sum(-1),
        "joint_limit": excess.sum(-1),
        "joint_acc": joint_acc.square().sum(-1),
        "joint_torque": joint_torque.square().sum(-1),
    }


def total_reward(
    cfg: RewardConfig, errors: dict[str, torch.Tensor], costs: dict[str, torch.Tensor], dt: float
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Weighted sum of all terms; also returns each weighted term (for logging)."""
    scale = dt if cfg.scale_by_dt else 1.0
    terms: dict[str, torch.Tensor] = {}
    for name, e2 in errors.items():
        w, sigma = getattr(cfg, name)
        terms[name] = scale * w * kernel(e2, sigma)
    for name, c in costs.items():
        terms[name] = scale * getattr(cfg, name) * c
    return torch.stack(list(terms.values())).sum(0), terms
