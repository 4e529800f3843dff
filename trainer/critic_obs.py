"""Privileged critic observations (training only; the deployed policy never sees them)."""

from __future__ import annotations

import torch

from anybody_studio.policy.rotations import quat_conjugate, quat_mul, quat_to_rot6d, to_anchor_frame
from anybody_studio.robot import facts as F
from anybody_studio.sim.state import RobotState
from trainer.motion_library import ReferenceFrames

TRACK_IDS = list(F.TRACKING_BODY_IDS)
ANCHOR_ID = F.body_index(F.ANCHOR_BODY)
FEET_IDS = [F.body_index(b) for b in F.FEET_BODIES]
#: 14 x 3 robot body pos + 14 x 6 robot body ori + 14 x 3 reference body pos + base height + 2 foot forces
CRITIC_EXTRA_DIM = 14 * 3 + 14 * 6 + 14 * 3 + 1 + 2


def critic_observation(state: RobotState, ref: ReferenceFrames, contact_forces: torch.Tensor) -> torch.Tensor:
    """(N, CRITIC_EXTRA_DIM) body poses in the robot anchor frame, the reference bodies there too,
    pelvis height and the feet's normal forces (in units of body weight)."""
    a_pos, a_quat = state.body_pos_w[:, ANCHOR_ID], state.body_quat_w[:, ANCHOR_ID]
    n = state.num_envs
    body_pos = to_anchor_frame(a_pos, a_quat, state.body_pos_w[:, TRACK_IDS])
    rel_q = quat_mul(quat_conjugate(a_quat)[:, None].expand(n, len(TRACK_IDS), 4), state.body_quat_w[:, TRACK_IDS])
    ref_pos = to_anchor_frame(a_pos, a_quat, ref.body_pos_w[:, TRACK_IDS])
    feet = contact_forces[:, FEET_IDS, 2] / (F.TOTAL_MASS * 9.81)
    return torch.cat(
        [
            body_pos.reshape(n, -1),
            quat_to_rot6d(rel_q).reshape(n, -1),
            ref_pos.reshape(n, -1),
            state.root_pos_w[:, 2:3],
            feet,
        ],
        -1,
    )
