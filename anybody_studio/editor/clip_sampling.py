"""Read a :class:`~anybody_studio.motion.MotionClip` at arbitrary times: keypoints, poses, full robot states."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from anybody_studio.motion import MotionClip
from anybody_studio.motion import quat as Q
from anybody_studio.robot import facts as F

KP5_INDEX = np.array(F.KP5_BODY_IDS)


def clamp_time(clip: MotionClip, t: float) -> float:
    """``t`` limited to the clip's span [0, duration]."""
    return float(min(max(t, 0.0), clip.duration))


def frame_at(clip: MotionClip, t: float) -> int:
    """The frame nearest to time ``t`` (clamped to the clip)."""
    return int(round(clamp_time(clip, t) * clip.fps))


def _lerp_rows(a: np.ndarray, t: float, fps: float) -> np.ndarray:
    """Linear interpolation of per-frame arrays ``a`` (T, ...) at time ``t`` (clamped)."""
    n = len(a)
    s = min(max(t * fps, 0.0), n - 1)
    i0 = min(int(np.floor(s)), max(n - 2, 0))
    i1 = min(i0 + 1, n - 1)
    f = s - i0
    return (1.0 - f) * a[i0] + f * a[i1]


def bodies_at(
    clip: MotionClip, t: float, bodies: Sequence[int] | np.ndarray = KP5_INDEX
) -> tuple[np.ndarray, np.ndarray]:
    """World positions and linear velocities (K, 3) of bodies (BODY_NAMES indices) at time ``t``."""
    idx = np.asarray(bodies)
    return (
        _lerp_rows(clip.body_pos_w[:, idx], t, clip.fps),
        _lerp_rows(clip.body_lin_vel_w[:, idx], t, clip.fps),
    )


def reference_state(clip: MotionClip, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo ``qpos`` (36,) and ``qvel`` (35,) of the clip at ``frame`` (root angular velocity in the body frame)."""
    frame = int(min(max(frame, 0), clip.num_frames - 1))
    q = clip.root_quat[frame]
    ang_b = Q.rotate(Q.conjugate(q), clip.root_ang_vel_w[frame])
    qpos = np.concatenate([clip.root_pos[frame], q, clip.joint_pos[frame]])
    qvel = np.concatenate([clip.root_lin_vel_w[frame], ang_b, clip.joint_vel[frame]])
    return qpos, qvel
